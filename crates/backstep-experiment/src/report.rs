//! The kernel report of `backstep kernel` / `backstep.kernels` and the observer-gain report
//! of `backstep kernel --observer` / `backstep.observer_gains`.

use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use backstep::grid::check_triangle;
use backstep::kernel::observer_gains::{dual_known, dual_m};
use backstep::kernel::{Canonical, ControlKernelSource, ConvolutionSolver, ObserverSolver, Sensor};
use backstep::plant::CheckedPlant;
use backstep::{Gains, Kernels, PlantGainSource, PlantGains, VaryingPlant};
use backstep_neural::NeuralObserverGains;
use serde::Serialize;

use crate::source::{load_neural, observer_model_dir, outside_box};
use crate::Spelling;

/// Where the kernels come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Source {
    /// The marching Goursat solver.
    #[default]
    Numerical,
    /// The trained DeepONet (`--model`, default the bundled one).
    Neural,
}

impl std::str::FromStr for Source {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "numerical" => Ok(Self::Numerical),
            "neural" => Ok(Self::Neural),
            other => Err(format!(
                "unknown kernel source {other:?}: use \"numerical\" or \"neural\""
            )),
        }
    }
}

/// Refuse a model folder with the numerical source (only the operator reads one), named as
/// `spelling` names the settings.
pub fn check_model(source: Source, model_given: bool, spelling: Spelling) -> Result<()> {
    if model_given && source != Source::Neural {
        bail!(
            "{} is only read with {}",
            spelling.setting("model", "--model"),
            spelling.setting("source=\"neural\"", "--source neural")
        );
    }
    Ok(())
}

/// One kernel solve: the gains, the triangle's maxima, and the triangle when asked for.
#[derive(Debug)]
pub struct Solved {
    /// α(1, ξ_j), β(1, ξ_j).
    pub gains: Gains,
    /// max |α|, max |β| over the triangle.
    pub max_abs: (f64, f64),
    /// Both kernels on the triangle (`full`).
    pub kernels: Option<Kernels>,
    /// Seconds of the timed solve.
    pub seconds: f64,
    /// Set when the couplings lay outside the operator's training box and the numerical
    /// solver answered instead (`allow_extrapolation`).
    pub fallback: Option<&'static str>,
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |a, b| a.max(b.abs()))
}

impl Solved {
    fn from_kernels(k: Kernels, seconds: f64) -> Self {
        Self {
            gains: k.gains(),
            max_abs: (max_abs(&k.alpha), max_abs(&k.beta)),
            kernels: Some(k),
            seconds,
            fallback: None,
        }
    }
}

/// The kernels of `plant` (checked here) on `n` intervals from `source`: the gains (timed) and
/// the triangle's maxima in O(N) memory, the whole triangle with `full`. The operator refuses
/// couplings outside its training box unless `allow_extrapolation`, which answers them with
/// the numerical solver.
pub fn solve_kernels(
    plant: &VaryingPlant,
    n: usize,
    full: bool,
    source: Source,
    model: Option<&Path>,
    allow_extrapolation: bool,
    spelling: Spelling,
) -> Result<Solved> {
    let plant = plant.checked()?;
    match source {
        Source::Numerical => solve_numerical(&plant, n, full),
        Source::Neural => solve_neural(&plant, n, full, model, allow_extrapolation, spelling),
    }
}

/// The numerical solve of the true plant: the constant march when every coefficient is a
/// number, the varying one otherwise.
fn solve_numerical(plant: &CheckedPlant, n: usize, full: bool) -> Result<Solved> {
    let mut solver = PlantGains::new(plant, n)?;
    if full {
        check_triangle(n)?;
        let mut k = Kernels::zeros(n);
        let t0 = Instant::now();
        solver.kernels(&mut k)?;
        return Ok(Solved::from_kernels(k, t0.elapsed().as_secs_f64()));
    }
    let mut gains = Gains::zeros(n);
    let t0 = Instant::now();
    solver.plant_gains(&mut gains)?;
    let seconds = t0.elapsed().as_secs_f64();
    let max_abs = solver.gains_and_max_abs(&mut gains)?;
    Ok(Solved {
        gains,
        max_abs,
        kernels: None,
        seconds,
        fallback: None,
    })
}

/// The operator's gains (timed) and its triangle (for the maxima, and with `full`), for the
/// plant's family at θ = its m.
fn solve_neural(
    checked: &CheckedPlant,
    n: usize,
    full: bool,
    model: Option<&Path>,
    allow_extrapolation: bool,
    spelling: Spelling,
) -> Result<Solved> {
    if let Err(e) = check_triangle(n) {
        if full {
            return Err(e.into());
        }
        // The operator's triangle maxima need the triangle; the solver's do not.
        bail!(
            "the operator's triangle maxima (alpha_max_abs, beta_max_abs) at N = {n} need {} of memory: use N ≤ {} with the operator, or the numerical solver ({}), which reports the same keys in O(N) memory",
            backstep::grid::human_bytes(backstep::grid::triangle_bytes(n)),
            backstep::grid::max_triangle_n(),
            spelling.setting("source=\"numerical\"", "--source numerical"),
        );
    }
    let plant = checked.plant();
    let Some(theta) = plant.theta() else {
        bail!("the neural operator takes constants θ_i in m_i(x) = θ_i g_i(x): write m as four numbers and put the x-dependence in the shapes g (or use --source numerical)");
    };
    let mut neural = load_neural(model, &plant.family(), n)?;
    let bound = neural.info().m_bar;
    if outside_box(&theta, &bound) {
        if !allow_extrapolation {
            bail!(
                "m = {theta:?} lies outside the box [−m̄, m̄] with m̄ = {bound:?} that the operator was trained on; use couplings inside it, the numerical solver ({}), or {} (the numerical solver answers outside the box)",
                spelling.setting("source=\"numerical\"", "--source numerical"),
                spelling.setting("allow_extrapolation=True", "--allow-extrapolation"),
            );
        }
        let mut solved = solve_numerical(checked, n, full)?;
        solved.fallback = Some("domain");
        return Ok(solved);
    }
    let mut k = Kernels::zeros(n);
    let t0 = Instant::now();
    if full {
        neural.kernels(&theta, &mut k)?;
        return Ok(Solved::from_kernels(k, t0.elapsed().as_secs_f64()));
    }
    let mut gains = Gains::zeros(n);
    neural.gains(&theta, &mut gains)?;
    let seconds = t0.elapsed().as_secs_f64();
    neural.kernels(&theta, &mut k)?;
    Ok(Solved {
        gains,
        kernels: None,
        ..Solved::from_kernels(k, seconds)
    })
}

/// The JSON of `backstep kernel` (the triangle rows only with `full`).
#[derive(Debug, Serialize)]
pub struct KernelReport {
    /// Intervals N.
    pub n: usize,
    /// The grid ξ_j = j/N.
    pub xi: Vec<f64>,
    /// α(1, ξ_j).
    pub alpha_row: Vec<f64>,
    /// β(1, ξ_j).
    pub beta_row: Vec<f64>,
    /// max |α| over the triangle.
    pub alpha_max_abs: f64,
    /// max |β| over the triangle.
    pub beta_max_abs: f64,
    /// Seconds of the solve.
    pub solve_seconds: f64,
    /// `domain` when the numerical solver answered for couplings outside the operator's box.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fallback: Option<&'static str>,
    /// α on the triangle, row i holding ξ_0..ξ_i (`full`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub alpha: Option<Vec<Vec<f64>>>,
    /// β on the triangle (`full`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub beta: Option<Vec<Vec<f64>>>,
}

impl KernelReport {
    /// The report of a solve on `n` intervals.
    pub fn new(n: usize, s: &Solved) -> Self {
        Self {
            n,
            xi: backstep::grid::points(n),
            alpha_row: s.gains.alpha.clone(),
            beta_row: s.gains.beta.clone(),
            alpha_max_abs: s.max_abs.0,
            beta_max_abs: s.max_abs.1,
            solve_seconds: s.seconds,
            fallback: s.fallback,
            alpha: s.kernels.as_ref().map(Kernels::alpha_rows),
            beta: s.kernels.as_ref().map(Kernels::beta_rows),
        }
    }
}

/// The output-injection gains of a boundary observer (`backstep kernel --observer`).
#[derive(Debug, Serialize)]
pub struct ObserverReport {
    /// Intervals N.
    pub n: usize,
    /// `anti-collocated` or `collocated`.
    pub sensor: &'static str,
    /// The grid x_k.
    pub x: Vec<f64>,
    /// p1(x_k).
    pub p1: Vec<f64>,
    /// p2(x_k).
    pub p2: Vec<f64>,
    /// Seconds of the solve.
    pub solve_seconds: f64,
}

/// The observer gains p1, p2 of `plant` (checked here) for `sensor` on `n` intervals, from
/// the observer solver or from the operator of the plant's dual (constant coefficients).
pub fn observer_gains(
    plant: &VaryingPlant,
    sensor: Sensor,
    n: usize,
    source: Source,
    model: Option<&Path>,
) -> Result<ObserverReport> {
    let checked = plant.checked()?;
    let context = || {
        format!(
            "observer kernels for the {} sensor (the controller kernels of a dual plant, docs/observers.md)",
            sensor.name()
        )
    };
    let (g, solve_seconds) = match source {
        Source::Numerical => {
            let mut solver =
                ObserverSolver::for_checked(&checked, sensor, n).with_context(context)?;
            let t0 = Instant::now();
            let g = solver.gains().with_context(context)?;
            (g, t0.elapsed().as_secs_f64())
        }
        Source::Neural => {
            let Some(p) = plant.as_constant() else {
                bail!("observer gains from the operator need constant coefficients (use --source numerical)");
            };
            let p = p.check()?;
            let dir = observer_model_dir(model, sensor);
            let mut neural = NeuralObserverGains::load(&dir, &p.known(), sensor, n)
                .with_context(|| {
                    let d = dual_known(&p.known(), sensor).ok();
                    format!(
                        "cannot use the model in {} for the {} observer (it must be trained for the dual plant λ* = {}, μ* = {}, q* = {})",
                        dir.display(),
                        sensor.name(),
                        d.map_or(f64::NAN, |d| d.lambda),
                        d.map_or(f64::NAN, |d| d.mu),
                        d.map_or(f64::NAN, |d| d.q),
                    )
                })?;
            let bound = neural.neural().info().m_bar;
            if outside_box(&dual_m(&p.m, sensor), &bound) {
                bail!(
                    "m = {:?} lies outside the box [−m̄, m̄] with m̄ = {bound:?} that the dual plant's operator was trained on (its m* = {:?}); use couplings inside it, or the numerical solver",
                    p.m,
                    dual_m(&p.m, sensor)
                );
            }
            let t0 = Instant::now();
            let g = neural.gains(&p.m)?;
            (g, t0.elapsed().as_secs_f64())
        }
    };
    Ok(ObserverReport {
        n,
        sensor: sensor.name(),
        x: backstep::grid::points(n),
        p1: g.p1,
        p2: g.p2,
        solve_seconds,
    })
}

/// The observer canonical form of a plant (`backstep kernel --canonical`).
#[derive(Debug, Clone, Serialize)]
pub struct CanonicalReport {
    /// Intervals N.
    pub n: usize,
    /// The grid x_k.
    pub x: Vec<f64>,
    /// θ(x_k).
    pub theta: Vec<f64>,
    /// κ(x_k).
    pub kappa: Vec<f64>,
    /// The input gain ρ = e^{m4/μ}.
    pub rho: f64,
    /// The control kernel g(x_k) of θ (μ g = −θ + g ∗ θ).
    pub g: Vec<f64>,
    /// Seconds of the two solves.
    pub solve_seconds: f64,
}

/// ρ, θ, κ and the control kernel g of `plant` (constant coefficients, q ≠ 0) on `n`
/// intervals.
pub fn canonical_form(plant: &VaryingPlant, n: usize) -> Result<CanonicalReport> {
    let Some(p) = plant.as_constant() else {
        bail!("the canonical form is computed for constant coefficients, and this plant's λ, μ or m vary in x (or its shapes g are not 1)");
    };
    let t0 = Instant::now();
    let c = Canonical::of(&p, n)?;
    let mut g = vec![0.0; n + 1];
    ConvolutionSolver::new(p.mu, n)?.control_kernel(&c.theta, &mut g)?;
    Ok(CanonicalReport {
        n,
        x: backstep::grid::points(n),
        theta: c.theta,
        kappa: c.kappa,
        rho: c.rho,
        g,
        solve_seconds: t0.elapsed().as_secs_f64(),
    })
}
