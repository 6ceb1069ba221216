//! `backstep kernel`: solve the kernels for given parameters and print the gains.

use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::time::Instant;

use std::fmt::Write as _;

use anyhow::{bail, Context, Result};
use backstep::grid::check_triangle;
use backstep::kernel::observer::dual_known;
use backstep::kernel::{ObserverSolver, Sensor};
use backstep::plant::Coefficient;
use backstep::{GainSource, Gains, GeneralGains, GeneralPlant, KernelSolver, Kernels, PlantParams};
use backstep_neural::NeuralObserverGains;
use clap::{Args, ValueEnum};
use serde::Serialize;

use crate::args::{parse_m, PlantArgs};
use crate::source::{load_neural, observer_model_dir};

/// Output format of `backstep kernel`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// One JSON object.
    Json,
    /// CSV: `xi,alpha,beta` for the gains, `x,xi,alpha,beta` with `--full`, `x,p1,p2` with
    /// `--observer`.
    Csv,
}

/// Where the kernels come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Source {
    /// The marching Goursat solver.
    Numerical,
    /// The trained DeepONet (`--model`, default the bundled one).
    Neural,
}

/// Arguments of `backstep kernel`.
#[derive(Debug, Args)]
pub struct KernelArgs {
    /// Read the plant from the [sim.plant] table of an experiment file (its coefficients may
    /// be expressions of x); the flags below override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// λ, μ, q.
    #[command(flatten)]
    pub plant: PlantArgs,
    /// Couplings m1,m2,m3,m4 [default: 0.4,0.6,1.0,0.8; with --config: the file's].
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub m: Option<Vec<f64>>,
    /// Intervals per side of the kernel grid (2 ≤ N ≤ 100000; with --full the triangle must
    /// fit in 4 GiB, N ≤ 23168).
    #[arg(long, default_value_t = 50, allow_hyphen_values = true)]
    pub n: usize,
    /// Also output both kernels on the whole triangle.
    #[arg(long)]
    pub full: bool,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Json)]
    pub format: Format,
    /// Kernel source.
    #[arg(long, value_enum, default_value_t = Source::Numerical)]
    pub source: Source,
    /// Trained operator folder for `--source neural` (default: the bundled models/deeponet;
    /// with --observer anti-collocated, models/deeponet-observer).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Solve the observer kernels for this sensor instead, anti-collocated (y0 = φ(0)) or
    /// collocated (y1 = ψ(1)), and print the output-injection gains p1(x), p2(x); with
    /// --source neural from the operator of the plant's dual (constant coefficients).
    #[arg(long)]
    pub observer: Option<Sensor>,
}

/// `--observer`: the injection gains on the grid.
#[derive(Serialize)]
struct ObserverReport {
    n: usize,
    sensor: &'static str,
    x: Vec<f64>,
    p1: Vec<f64>,
    p2: Vec<f64>,
    solve_seconds: f64,
}

#[derive(Serialize)]
struct KernelReport {
    n: usize,
    xi: Vec<f64>,
    alpha_row: Vec<f64>,
    beta_row: Vec<f64>,
    /// max |α| over the triangle.
    alpha_max_abs: f64,
    /// max |β| over the triangle.
    beta_max_abs: f64,
    solve_seconds: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    alpha: Option<Vec<Vec<f64>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    beta: Option<Vec<Vec<f64>>>,
}

/// What a solve produced: the gains, the triangle maxima, and the triangle with `--full`.
struct Solved {
    gains: Gains,
    max_abs: (f64, f64),
    kernels: Option<Kernels>,
    seconds: f64,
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
        }
    }
}

/// The plant: the paper's, or the config file's [sim.plant], with the flags applied.
fn plant(args: &KernelArgs) -> Result<GeneralPlant> {
    let base = match &args.config {
        Some(path) => crate::experiment::Experiment::load(path)?.sim.plant,
        None => GeneralPlant::default(),
    };
    let mut plant = args.plant.apply_general(base)?;
    if let Some(m) = &args.m {
        plant.m = parse_m(m)?.map(Coefficient::Constant);
    }
    plant.check()?;
    Ok(plant)
}

/// Run `backstep kernel`.
pub fn run(args: &KernelArgs) -> Result<()> {
    let plant = plant(args)?;
    if args.model.is_some() && args.source != Source::Neural {
        bail!("--model is only read with --source neural");
    }
    if let Some(sensor) = args.observer {
        return observer(&plant, sensor, args);
    }
    let solved = match (args.source, plant.as_constant()) {
        (Source::Numerical, Some(p)) => solve_numerical(&p, args)?,
        (Source::Numerical, None) => solve_general(&plant, args)?,
        (Source::Neural, _) => solve_neural(&plant, args)?,
    };
    let mut out = BufWriter::new(std::io::stdout().lock());
    write_report(&mut out, args, &solved)?;
    out.flush()?;
    Ok(())
}

/// The observer gains p1, p2 of `plant` for `sensor`, timed, as JSON or CSV `x,p1,p2`.
fn observer(plant: &GeneralPlant, sensor: Sensor, args: &KernelArgs) -> Result<()> {
    if args.full {
        bail!("--observer prints the injection gains p1, p2 only (no --full)");
    }
    let context = || {
        format!(
            "observer kernels for the {} sensor (the controller kernels of a dual plant, docs/observers.md)",
            sensor.name()
        )
    };
    let (g, solve_seconds) = match args.source {
        Source::Numerical => {
            let mut solver = ObserverSolver::new(plant, sensor, args.n).with_context(context)?;
            let t0 = Instant::now();
            let g = solver.gains().with_context(context)?;
            (g, t0.elapsed().as_secs_f64())
        }
        Source::Neural => {
            let Some(p) = plant.as_constant() else {
                bail!("observer gains from the operator need constant coefficients (use --source numerical)");
            };
            let p = p.check()?;
            let dir = observer_model_dir(args.model.as_deref(), sensor);
            let mut neural = NeuralObserverGains::load(&dir, &p.known(), sensor, args.n)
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
            let t0 = Instant::now();
            let g = neural.gains(&p.m)?;
            (g, t0.elapsed().as_secs_f64())
        }
    };
    let x = backstep::grid::points(args.n);
    let text = match args.format {
        Format::Json => {
            let report = ObserverReport {
                n: args.n,
                sensor: sensor.name(),
                x,
                p1: g.p1,
                p2: g.p2,
                solve_seconds,
            };
            let mut s = serde_json::to_string(&report)?;
            s.push('\n');
            s
        }
        Format::Csv => {
            let mut s = String::from("x,p1,p2\n");
            for k in 0..=args.n {
                let _ = writeln!(s, "{},{},{}", x[k], g.p1[k], g.p2[k]);
            }
            s
        }
    };
    // A closed pipe surfaces as an I/O error, which `main` ends quietly.
    crate::output::print(&text)
}

/// Numerical solve: the gains (and triangle maxima) in O(N) memory, or the full triangle.
fn solve_numerical(p: &PlantParams, args: &KernelArgs) -> Result<Solved> {
    let mut solver = KernelSolver::new(args.n)?;
    if args.full {
        check_triangle(args.n)?;
        let mut k = Kernels::zeros(args.n);
        let t0 = Instant::now();
        solver.kernels(p, &mut k)?;
        return Ok(Solved::from_kernels(k, t0.elapsed().as_secs_f64()));
    }
    let mut gains = Gains::zeros(args.n);
    let t0 = Instant::now();
    solver.gains(p, &mut gains)?;
    let seconds = t0.elapsed().as_secs_f64();
    let max_abs = solver.gains_and_max_abs(p, &mut gains)?;
    Ok(Solved {
        gains,
        max_abs,
        kernels: None,
        seconds,
    })
}

/// The varying-coefficient march: the gains (and triangle maxima) in O(N) memory, or the
/// full triangle.
fn solve_general(plant: &GeneralPlant, args: &KernelArgs) -> Result<Solved> {
    let mut solver = GeneralGains::actual(plant, args.n)?;
    if args.full {
        check_triangle(args.n)?;
        let mut k = Kernels::zeros(args.n);
        let t0 = Instant::now();
        solver.kernels(&[1.0; 4], &mut k)?;
        return Ok(Solved::from_kernels(k, t0.elapsed().as_secs_f64()));
    }
    let mut gains = Gains::zeros(args.n);
    let t0 = Instant::now();
    solver.gains(&[1.0; 4], &mut gains)?;
    let seconds = t0.elapsed().as_secs_f64();
    let max_abs = solver.gains_and_max_abs(&[1.0; 4], &mut gains)?;
    Ok(Solved {
        gains,
        max_abs,
        kernels: None,
        seconds,
    })
}

/// The operator's gains (timed) and its triangle (for the maxima, and with `--full`), for the
/// plant's family at θ = its m (a model of that family: the bundled one for constant
/// coefficients).
fn solve_neural(plant: &GeneralPlant, args: &KernelArgs) -> Result<Solved> {
    check_triangle(args.n)?;
    let Some(theta) = plant.theta() else {
        bail!("the neural operator takes constants θ_i in m_i(x) = θ_i g_i(x): write m as four numbers and put the x-dependence in the shapes g (or use --source numerical)");
    };
    let mut neural = load_neural(args.model.as_deref(), &plant.family(), args.n)?;
    let mut k = Kernels::zeros(args.n);
    let t0 = Instant::now();
    if args.full {
        neural.kernels(&theta, &mut k)?;
        return Ok(Solved::from_kernels(k, t0.elapsed().as_secs_f64()));
    }
    let mut gains = Gains::zeros(args.n);
    neural.gains(&theta, &mut gains)?;
    let seconds = t0.elapsed().as_secs_f64();
    neural.kernels(&theta, &mut k)?;
    Ok(Solved {
        gains,
        ..Solved::from_kernels(k, seconds)
    })
}

/// Write the report to `out`, streaming (the full triangle can be gigabytes of text).
fn write_report(out: &mut impl Write, args: &KernelArgs, s: &Solved) -> std::io::Result<()> {
    let xi = backstep::grid::points(args.n);
    let g = &s.gains;
    let full = s.kernels.as_ref().filter(|_| args.full);
    match (args.format, full) {
        (Format::Json, _) => {
            let report = KernelReport {
                n: args.n,
                alpha_row: g.alpha.clone(),
                beta_row: g.beta.clone(),
                xi,
                alpha_max_abs: s.max_abs.0,
                beta_max_abs: s.max_abs.1,
                solve_seconds: s.seconds,
                alpha: full.map(Kernels::alpha_rows),
                beta: full.map(Kernels::beta_rows),
            };
            serde_json::to_writer(&mut *out, &report).map_err(|e| match e.io_error_kind() {
                Some(kind) => kind.into(),
                None => std::io::Error::other(e),
            })?;
            writeln!(out)
        }
        (Format::Csv, Some(k)) => {
            writeln!(out, "x,xi,alpha,beta")?;
            for i in 0..=args.n {
                for j in 0..=i {
                    writeln!(
                        out,
                        "{},{},{},{}",
                        xi[i],
                        xi[j],
                        k.alpha_at(i, j),
                        k.beta_at(i, j)
                    )?;
                }
            }
            Ok(())
        }
        (Format::Csv, None) => {
            writeln!(out, "xi,alpha,beta")?;
            for j in 0..=args.n {
                writeln!(out, "{},{},{}", xi[j], g.alpha[j], g.beta[j])?;
            }
            Ok(())
        }
    }
}
