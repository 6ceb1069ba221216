//! The figures of `backstep simulate`.
//!
//! * `psi`, `phi`: heat maps of ψ(x, t), φ(x, t) over the transient, t ∈ [0, [`transient_end`]];
//!   `psi_full`, `phi_full`: the same over the whole run; `psi_surface`, `phi_surface`: the
//!   transient as 3-D surfaces (at most [`SURFACE_QUADS`]² quads).
//! * `norm` (‖ψ‖ + ‖φ‖, log scale; for output-feedback runs beside the estimation error
//!   ‖ψ − ψ̂‖ + ‖φ − φ̂‖), `control` (U).
//! * Adaptive runs: `m_hat` (estimates solid, true values dashed), `gains_alpha`, `gains_beta`
//!   (the gains from m̂ at a few times; times whose curves coincide share one legend entry).
//! * Neural runs: `kernel_error` and the kernels on the triangle at the final estimate
//!   (`kernel_alpha`, `kernel_alpha_hat`, `kernel_alpha_err`, and the same for β); guarded
//!   runs also `guard` (the discrepancy of each check against the tolerance, fallback steps
//!   marked) and `guard_norm` (the norm beside that of the same run without the guard).

use std::path::Path;

use anyhow::Result;
use backstep::kernel::Canonical;
use backstep::plant::VaryingFamily;
use backstep::sim::Trajectory;
use backstep::{GainSource, Gains, Kernels, VaryingGains};
use backstep_neural::guard::GuardStep;
use backstep_neural::metrics::KernelErrors;
use backstep_neural::{GuardReport, KernelOperator};

use super::{
    heat_map, line_plot, surface, tick_label, ColourMap, Dash, HeatMap, LinePlot, Scale, Series,
    Surface,
};
use backstep_experiment::Experiment;

/// Heat maps keep at most this many grid columns (readable and small SVGs on fine grids).
pub const MAX_COLUMNS: usize = 200;
/// Snapshots of a run: about this many, evenly spaced in steps.
pub const SNAPSHOTS: usize = 600;
/// Heat maps keep at most this many time rows.
const MAX_ROWS: usize = 300;
/// Surfaces have at most this many quads along each axis.
pub const SURFACE_QUADS: usize = 60;
/// The transient ends once ‖ψ‖ + ‖φ‖ stays below this fraction of its initial value.
pub const SETTLED: f64 = 1e-3;
/// The transient shown is at most this many transport times 1/λ + 1/μ.
pub const MAX_TRANSPORT_TIMES: f64 = 3.0;

/// Snapshots of ψ, φ for the heat maps and surfaces, on at most [`MAX_COLUMNS`] + 1 grid
/// columns (the first and last always among them).
#[derive(Default)]
pub struct Snapshots {
    /// Indices of the kept grid points.
    pub cols: Vec<usize>,
    /// Their positions x_j.
    pub x: Vec<f64>,
    /// Sample times.
    pub t: Vec<f64>,
    /// ψ at each sample time, at the kept columns.
    pub psi: Vec<Vec<f64>>,
    /// φ at each sample time, at the kept columns.
    pub phi: Vec<Vec<f64>>,
}

impl Snapshots {
    /// Empty snapshots for a grid of `n` intervals.
    pub fn new(n: usize) -> Self {
        let stride = n.div_ceil(MAX_COLUMNS).max(1);
        let mut cols: Vec<usize> = (0..=n).step_by(stride).collect();
        if cols.last() != Some(&n) {
            cols.push(n);
        }
        let grid = backstep::grid::points(n);
        Self {
            x: cols.iter().map(|&j| grid[j]).collect(),
            cols,
            ..Self::default()
        }
    }

    /// Record ψ, φ at time `t`.
    pub fn record(&mut self, t: f64, psi: &[f64], phi: &[f64]) {
        self.t.push(t);
        self.psi.push(self.cols.iter().map(|&j| psi[j]).collect());
        self.phi.push(self.cols.iter().map(|&j| phi[j]).collect());
    }
}

/// `len` indices from 0 to `n − 1`, evenly spread (all of them when `n ≤ len`).
fn spread(n: usize, len: usize) -> Vec<usize> {
    if n <= len || len < 2 {
        return (0..n).collect();
    }
    (0..len)
        .map(|i| (i * (n - 1) + (len - 1) / 2) / (len - 1))
        .collect()
}

/// The end of the transient shown in `psi.png`, `phi.png` and the surfaces.
///
/// The first time after which the norm stays below [`SETTLED`] × its initial value, rounded up
/// to a multiple of half a power of ten (4.3 → 4.5, 0.43 → 0.45), then kept between one and
/// [`MAX_TRANSPORT_TIMES`] transport times `transport` = 1/λ + 1/μ and at most `t_final`. A norm
/// that never settles gives the upper limit.
pub fn transient_end(t: &[f64], norm: &[f64], transport: f64, t_final: f64) -> f64 {
    let cap = (MAX_TRANSPORT_TIMES * transport).min(t_final);
    let floor = transport.min(cap);
    let Some(&n0) = norm.first() else {
        return cap;
    };
    let threshold = SETTLED * n0;
    let len = t.len().min(norm.len());
    // The sample after the last one above the threshold (or any that is not a number).
    let settle = match (0..len)
        .rev()
        .find(|&k| norm[k] > threshold || norm[k].is_nan())
    {
        None => t.first().copied().unwrap_or(0.0),
        Some(k) if k + 1 < len => t[k + 1],
        Some(_) => return cap,
    };
    if settle <= 0.0 || !settle.is_finite() {
        return floor;
    }
    let step = 0.5 * 10f64.powf(settle.log10().floor());
    let rounded = (settle / step - 1e-9).ceil() * step;
    rounded.clamp(floor, cap)
}

pub(crate) fn series(name: &str, t: &[f64], y: impl Iterator<Item = f64>, colour: usize) -> Series {
    Series::solid(name, t.iter().copied().zip(y).collect(), colour)
}

/// The rows `rows` of snapshot field `vals` as a heat map.
fn heat(
    title: String,
    value: &str,
    snaps: &Snapshots,
    vals: &[Vec<f64>],
    rows: &[usize],
) -> HeatMap {
    HeatMap {
        title,
        x_label: "t".into(),
        y_label: "x".into(),
        value_label: value.into(),
        t: rows.iter().map(|&k| snaps.t[k]).collect(),
        x: snaps.x.clone(),
        values: rows.iter().map(|&k| vals[k].clone()).collect(),
        scale: Scale::Auto,
        colours: None,
    }
}

/// Gains from the estimate at a few times, as one curve per group of times whose curves
/// coincide (within 2 % of the plot's range: they would be drawn nearly on top of each other).
fn gain_curves(x: &[f64], curves: Vec<(f64, Vec<f64>)>) -> Vec<Series> {
    let (lo, hi) = curves
        .iter()
        .flat_map(|c| c.1.iter().copied())
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    let tol = 0.02 * (hi - lo).max(1e-12);
    let mut groups: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
    for (t, g) in curves {
        let same = groups.iter_mut().find(|(_, rep)| {
            rep.iter()
                .zip(&g)
                .all(|(a, b)| (a - b).abs() <= tol || (a.is_nan() && b.is_nan()))
        });
        match same {
            Some((times, _)) => times.push(t),
            None => groups.push((vec![t], g)),
        }
    }
    const DASHES: [Dash; 4] = [Dash::Solid, Dash::Long, Dash::Dashed, Dash::Dotted];
    groups
        .into_iter()
        .enumerate()
        .map(|(i, (times, g))| {
            let label = times
                .iter()
                .map(|t| tick_label(*t, 1.0))
                .collect::<Vec<_>>()
                .join(", ");
            Series::solid(
                format!("t = {label}"),
                x.iter().copied().zip(g).collect(),
                i,
            )
            .stroked(DASHES[i % DASHES.len()], 2)
        })
        .collect()
}

/// The gains the controller applied at trajectory entry k, written into the buffer.
pub type AppliedGains<'a> = dyn FnMut(usize, &mut Gains) -> Result<()> + 'a;

/// ψ, φ heat maps and surfaces, ‖ψ‖+‖φ‖, U, and for adaptive runs m̂ against m and the gains
/// applied at a few times, from `applied` (`source` names where they came from in the
/// titles). `done` is called with each figure's name once written.
pub fn write_plots(
    dir: &Path,
    exp: &Experiment,
    tr: &Trajectory,
    snaps: &Snapshots,
    (source, applied): (&str, &mut AppliedGains),
    done: &mut dyn FnMut(&str),
) -> Result<()> {
    let sim = &exp.sim;
    let plant = &sim.plant;
    let transport = plant.finite_time()?;
    let t_end = transient_end(&tr.t, &tr.norm, transport, sim.t_final);
    let all: Vec<usize> = spread(snaps.t.len(), MAX_ROWS);
    let in_window = snaps.t.iter().filter(|&&t| t <= t_end + 1e-9).count();
    let window = spread(in_window, MAX_ROWS);
    let coarse = spread(in_window, SURFACE_QUADS + 1);
    let xs = spread(snaps.x.len(), SURFACE_QUADS + 1);
    let t_end_label = tick_label(t_end, t_end);
    for (stem, name, vals) in [("psi", "ψ", &snaps.psi), ("phi", "φ", &snaps.phi)] {
        heat_map(
            dir,
            stem,
            &heat(
                format!("{name}(x, t), transient 0 ≤ t ≤ {t_end_label}"),
                name,
                snaps,
                vals,
                &window,
            ),
        )?;
        done(stem);
        let full = format!("{stem}_full");
        heat_map(
            dir,
            &full,
            &heat(format!("{name}(x, t), whole run"), name, snaps, vals, &all),
        )?;
        done(&full);
        let stem3 = format!("{stem}_surface");
        surface(
            dir,
            &stem3,
            &Surface {
                title: format!("{name}(x, t), 0 ≤ t ≤ {t_end_label}"),
                t_label: "t".into(),
                x_label: "x".into(),
                value_label: name.into(),
                t: coarse.iter().map(|&k| snaps.t[k]).collect(),
                x: xs.iter().map(|&j| snaps.x[j]).collect(),
                values: coarse
                    .iter()
                    .map(|&k| xs.iter().map(|&j| vals[k][j]).collect())
                    .collect(),
                scale: Scale::Auto,
            },
        )?;
        done(&stem3);
    }
    let mut norms = vec![series("‖ψ‖ + ‖φ‖", &tr.t, tr.norm.iter().copied(), 0)];
    let observed = !tr.estimation_error.is_empty();
    if observed {
        // The label spells the estimate out: the font has no combining circumflex for ψ̂.
        norms.push(series(
            "estimation error",
            &tr.t,
            tr.estimation_error.iter().copied(),
            1,
        ));
    }
    line_plot(
        dir,
        "norm",
        &LinePlot {
            title: if observed {
                let noise = exp.observer.noise;
                let sensor = exp.observer.sensor.name();
                if noise > 0.0 {
                    format!("‖ψ‖ + ‖φ‖ and estimation error, {sensor} sensor, noise σ = {noise}")
                } else {
                    format!("‖ψ‖ + ‖φ‖ and estimation error, {sensor} sensor")
                }
            } else {
                "‖ψ‖ + ‖φ‖".into()
            },
            x_label: "t".into(),
            y_label: "L² norm".into(),
            log_y: true,
            integer_x: false,
            series: norms,
        },
    )?;
    done("norm");
    line_plot(
        dir,
        "control",
        &LinePlot {
            title: "Boundary control U(t)".into(),
            x_label: "t".into(),
            y_label: "U".into(),
            log_y: false,
            integer_x: false,
            series: vec![series("U", &tr.t, tr.u.iter().copied(), 0)],
        },
    )?;
    done("control");
    if tr.m_hat.is_empty() {
        return Ok(());
    }
    // Adaptive runs estimate constants θ (the m of the plant).
    let theta = plant.theta().unwrap_or([f64::NAN; 4]);
    // With shapes g the estimates are the θ_i of m_i(x) = θ_i g_i(x), as the README names them.
    let symbol = if plant.g.iter().all(|g| g.as_number() == Some(1.0)) {
        "m"
    } else {
        "θ"
    };
    let mut s = Vec::new();
    for i in 0..4 {
        s.push(series(
            &format!("{symbol}{} estimate", i + 1),
            &tr.t,
            tr.m_hat.iter().map(|m| m[i]),
            i,
        ));
        s.push(
            series(
                &format!("{symbol}{} true", i + 1),
                &tr.t,
                tr.t.iter().map(|_| theta[i]),
                i,
            )
            .stroked(Dash::Dashed, 1),
        );
    }
    line_plot(
        dir,
        "m_hat",
        &LinePlot {
            title: "Parameter estimates (solid) and true values (dashed)".into(),
            x_label: "t".into(),
            y_label: symbol.into(),
            log_y: false,
            integer_x: false,
            series: s,
        },
    )?;
    done("m_hat");
    // Gains α(1,·), β(1,·) applied at a few times: the estimate moves most early on.
    let x = backstep::grid::points(sim.n);
    let mut g = Gains::zeros(sim.n);
    let (mut ca, mut cb) = (Vec::new(), Vec::new());
    let mut last = None;
    for t in [0.0, 0.5, 1.0, 1.5, 2.0, 5.0, sim.t_final] {
        let Some(k) = tr.t.iter().position(|&s| s >= t - 1e-9) else {
            continue;
        };
        if last == Some(k) {
            continue;
        }
        last = Some(k);
        applied(k, &mut g)?;
        ca.push((tr.t[k], g.alpha.clone()));
        cb.push((tr.t[k], g.beta.clone()));
    }
    for (stem, title, curves) in [
        ("gains_alpha", "α(1, ξ)", ca),
        ("gains_beta", "β(1, ξ)", cb),
    ] {
        line_plot(
            dir,
            stem,
            &LinePlot {
                title: format!("Gain {title} applied at time t ({source} gains)"),
                x_label: "ξ".into(),
                y_label: "gain".into(),
                log_y: false,
                integer_x: false,
                series: gain_curves(&x, curves),
            },
        )?;
        done(stem);
    }
    Ok(())
}

/// Adaptive output feedback: `rho_hat` (ρ̂ against the true ρ), `theta_kappa` (θ̂, κ̂ at the
/// end of the run against the true θ, κ) and `prediction_error` (|ε| on a log scale).
pub fn write_canonical_plots(
    dir: &Path,
    tr: &Trajectory,
    truth: &Canonical,
    done: &mut dyn FnMut(&str),
) -> Result<()> {
    line_plot(
        dir,
        "rho_hat",
        &LinePlot {
            title: "Input gain estimate ρ̂ (solid) and true ρ (dashed)".into(),
            x_label: "t".into(),
            y_label: "ρ".into(),
            log_y: false,
            integer_x: false,
            series: vec![
                series("ρ estimate", &tr.t, tr.rho_hat.iter().copied(), 0),
                series("ρ true", &tr.t, tr.t.iter().map(|_| truth.rho), 0).stroked(Dash::Dashed, 1),
            ],
        },
    )?;
    done("rho_hat");
    let x = backstep::grid::points(truth.theta.len() - 1);
    let curve = |v: &[f64]| x.iter().copied().zip(v.iter().copied()).collect::<Vec<_>>();
    let t_end = tr.t.last().copied().unwrap_or(0.0);
    line_plot(
        dir,
        "theta_kappa",
        &LinePlot {
            title: format!(
                "Estimates at t = {} (solid) and true values (dashed)",
                tick_label(t_end, t_end)
            ),
            x_label: "x".into(),
            y_label: "value".into(),
            log_y: false,
            integer_x: false,
            series: vec![
                Series::solid("θ estimate", curve(&tr.theta_hat), 0),
                Series::solid("θ true", curve(&truth.theta), 0).stroked(Dash::Dashed, 1),
                Series::solid("κ estimate", curve(&tr.kappa_hat), 1),
                Series::solid("κ true", curve(&truth.kappa), 1).stroked(Dash::Dashed, 1),
            ],
        },
    )?;
    done("theta_kappa");
    line_plot(
        dir,
        "prediction_error",
        &LinePlot {
            title: "Prediction error |ε| = |y − ŷ| of the canonical model".into(),
            x_label: "t".into(),
            y_label: "|ε|".into(),
            log_y: true,
            integer_x: false,
            series: vec![series(
                "|ε|",
                &tr.t,
                tr.prediction_error.iter().map(|e| e.abs()),
                0,
            )],
        },
    )?;
    done("prediction_error");
    Ok(())
}

/// `guard`: the guard's discrepancy at each check (`steps`, one per control step) against its
/// tolerance, with the fallback steps marked; with `bare`, `guard_norm`: ‖ψ‖ + ‖φ‖ of the run
/// beside the same run with the operator alone (which may have stopped early).
pub fn write_guard_plots(
    dir: &Path,
    steps: &[GuardStep],
    report: &GuardReport,
    tr: &Trajectory,
    bare: Option<&Trajectory>,
    done: &mut dyn FnMut(&str),
) -> Result<()> {
    let tolerance = report.tolerance;
    let at = |k: usize| tr.t.get(k).copied();
    let checks: Vec<(f64, f64)> = steps
        .iter()
        .enumerate()
        .filter_map(|(k, s)| Some((at(k)?, s.discrepancy?)))
        .collect();
    let falls: Vec<(f64, f64)> = steps
        .iter()
        .enumerate()
        .filter(|(_, s)| s.fallback.is_some())
        .filter_map(|(k, s)| Some((at(k)?, s.discrepancy.unwrap_or(tolerance))))
        .collect();
    let span = [tr.t.first(), tr.t.last()].map(|t| t.copied().unwrap_or(0.0));
    let mut lines = vec![
        Series::solid("discrepancy", checks, 0),
        Series::solid(
            "tolerance",
            span.iter().map(|&t| (t, tolerance)).collect(),
            1,
        )
        .stroked(Dash::Dashed, 2),
    ];
    if !falls.is_empty() {
        lines.push(Series::solid("fallback", falls, 3).stroked(Dash::Markers, 2));
    }
    line_plot(
        dir,
        "guard",
        &LinePlot {
            title: format!(
                "Guard: operator vs N_c = {} solve ({} checks, {} fallbacks)",
                report.n_coarse, report.checks, report.fallbacks
            ),
            x_label: "t".into(),
            y_label: "discrepancy".into(),
            log_y: false,
            integer_x: false,
            series: lines,
        },
    )?;
    done("guard");
    let Some(bare) = bare else {
        return Ok(());
    };
    line_plot(
        dir,
        "guard_norm",
        &LinePlot {
            title: "‖ψ‖ + ‖φ‖ with and without the guard".into(),
            x_label: "t".into(),
            y_label: "norm".into(),
            log_y: true,
            integer_x: false,
            series: vec![
                series("guarded operator", &tr.t, tr.norm.iter().copied(), 0),
                series("operator alone", &bare.t, bare.norm.iter().copied(), 1)
                    .stroked(Dash::Dashed, 2),
            ],
        },
    )?;
    done("guard_norm");
    Ok(())
}

/// The kernel error over time and α, β, their approximations and errors on the triangle at
/// the final estimate. `done` is called with each figure's name once written.
pub fn write_neural_plots(
    dir: &Path,
    family: &VaryingFamily,
    neural: &mut dyn KernelOperator,
    tr: &Trajectory,
    err: &KernelErrors,
    done: &mut dyn FnMut(&str),
) -> Result<()> {
    let times: Vec<f64> = err.index.iter().map(|&k| tr.t[k]).collect();
    line_plot(
        dir,
        "kernel_error",
        &LinePlot {
            title: "Mean |α − α̂| + |β − β̂| over the triangle".into(),
            x_label: "t".into(),
            y_label: "error".into(),
            log_y: true,
            integer_x: false,
            series: vec![series(
                "neural vs numerical",
                &times,
                err.value.iter().copied(),
                0,
            )],
        },
    )?;
    done("kernel_error");
    // α, α̂, α̃ and β, β̂, β̃ on the triangle at the final estimate.
    let n = neural.n();
    let Some(&m) = tr.m_hat.last() else {
        return Ok(());
    };
    let mut exact = Kernels::zeros(n);
    VaryingGains::family(family, n)?.kernels(&m, &mut exact)?;
    let mut approx = Kernels::zeros(n);
    neural.kernels(&m, &mut approx)?;
    // At most MAX_COLUMNS + 1 rows and columns (the first and last among them).
    let keep = spread(n + 1, MAX_COLUMNS + 1);
    let grid = backstep::grid::points(n);
    let x: Vec<f64> = keep.iter().map(|&i| grid[i]).collect();
    let tri = |f: &dyn Fn(usize) -> f64| -> Vec<Vec<f64>> {
        keep.iter()
            .map(|&i| {
                keep.iter()
                    .map(|&j| {
                        if j <= i {
                            f(backstep::grid::Triangle::index(i, j))
                        } else {
                            f64::NAN
                        }
                    })
                    .collect()
            })
            .collect()
    };
    // (file stem, title, colour bar label, values, colour map)
    type Map<'a> = (&'a str, &'a str, &'a str, Vec<Vec<f64>>, Scale);
    let maps: [Map; 6] = [
        (
            "kernel_alpha",
            "α (numerical)",
            "α",
            tri(&|k| exact.alpha[k]),
            Scale::Auto,
        ),
        (
            "kernel_alpha_hat",
            "α̂ (neural operator)",
            "α̂",
            tri(&|k| approx.alpha[k]),
            Scale::Auto,
        ),
        (
            "kernel_alpha_err",
            "α − α̂",
            "α − α̂",
            tri(&|k| exact.alpha[k] - approx.alpha[k]),
            Scale::Diverging,
        ),
        (
            "kernel_beta",
            "β (numerical)",
            "β",
            tri(&|k| exact.beta[k]),
            Scale::Auto,
        ),
        (
            "kernel_beta_hat",
            "β̂ (neural operator)",
            "β̂",
            tri(&|k| approx.beta[k]),
            Scale::Auto,
        ),
        (
            "kernel_beta_err",
            "β − β̂",
            "β − β̂",
            tri(&|k| exact.beta[k] - approx.beta[k]),
            Scale::Diverging,
        ),
    ];
    // A kernel and its approximation share one colour scale, so that their maps compare.
    let shared =
        |a: &[f64], b: &[f64]| ColourMap::for_values(a.iter().chain(b).copied(), Scale::Auto);
    let alpha_map = shared(&exact.alpha, &approx.alpha);
    let beta_map = shared(&exact.beta, &approx.beta);
    for (stem, title, value, values, scale) in maps {
        let colours = match stem {
            "kernel_alpha" | "kernel_alpha_hat" => Some(alpha_map),
            "kernel_beta" | "kernel_beta_hat" => Some(beta_map),
            _ => None,
        };
        heat_map(
            dir,
            stem,
            &HeatMap {
                title: format!("{title} at the final estimate"),
                x_label: "x".into(),
                y_label: "ξ".into(),
                value_label: value.into(),
                t: x.clone(),
                x: x.clone(),
                values,
                scale,
                colours,
            },
        )?;
        done(stem);
    }
    Ok(())
}

/// The figures of a run on the nonlinear plant: `field_a`, `field_b` (heat maps of the two
/// physical fields over x and t, in the units of the summary: density and speed, or depth and
/// discharge) and `deviation` (the relative deviation from equilibrium, log scale, beside
/// 10⁻³).
pub fn write_nonlinear_plots(
    dir: &Path,
    model: &backstep_experiment::ModelConfig,
    run: &backstep_experiment::NonlinearRun,
    tr: &Trajectory,
    done: &mut dyn FnMut(&str),
) -> Result<()> {
    let q = model.quantities();
    let rec = &run.records;
    let cols = spread(run.x.len(), MAX_COLUMNS);
    let rows = spread(rec.field_t.len(), MAX_ROWS);
    let x_km = model.kind == backstep_experiment::ModelKind::Arz || model.length() >= 5000.0;
    let (x_unit, x_factor) = if x_km { ("km", 1e-3) } else { ("m", 1.0) };
    for (c, stem) in [(0, "field_a"), (1, "field_b")] {
        let values = rows
            .iter()
            .map(|&k| {
                cols.iter()
                    .map(|&j| rec.fields[k][j][c] * q[c].factor)
                    .collect()
            })
            .collect();
        heat_map(
            dir,
            stem,
            &HeatMap {
                title: format!("{} {}(x, t)", q[c].name, q[c].symbol),
                x_label: "t (s)".into(),
                y_label: format!("x ({x_unit})"),
                value_label: format!("{} ({})", q[c].symbol, q[c].unit),
                t: rows.iter().map(|&k| rec.field_t[k]).collect(),
                x: cols.iter().map(|&j| run.x[j] * x_factor).collect(),
                values,
                scale: Scale::Auto,
                colours: None,
            },
        )?;
        done(stem);
    }
    let n = rec.deviation.len().min(tr.t.len());
    let threshold = tr.t[..n].iter().map(|&t| (t, 1e-3)).collect();
    line_plot(
        dir,
        "deviation",
        &LinePlot {
            title: format!(
                "Relative deviation ‖{a} − {a}*‖/{a}* + ‖{b} − {b}*‖/{b}* of the nonlinear plant",
                a = q[0].symbol,
                b = q[1].symbol
            ),
            x_label: "t (s)".into(),
            y_label: "deviation".into(),
            log_y: true,
            integer_x: false,
            series: vec![
                series(
                    "deviation",
                    &tr.t[..n],
                    rec.deviation[..n].iter().copied(),
                    0,
                ),
                Series::solid("10⁻³", threshold, 7).stroked(Dash::Dashed, 1),
            ],
        },
    )?;
    done("deviation");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decay(t_settle_above: f64) -> (Vec<f64>, Vec<f64>) {
        let t: Vec<f64> = (0..=2000).map(|k| k as f64 * 0.005).collect();
        let norm = t
            .iter()
            .map(|&s| if s <= t_settle_above { 4.6 } else { 1e-4 })
            .collect();
        (t, norm)
    }

    #[test]
    fn the_transient_ends_where_the_norm_stays_small_rounded_up() {
        // Paper's case: λ = μ = 1, transport time 2, cap 6; last sample above at 5.015.
        let (t, norm) = decay(5.015);
        assert_eq!(transient_end(&t, &norm, 2.0, 10.0), 5.5);
        let (t, norm) = decay(4.295);
        assert_eq!(transient_end(&t, &norm, 2.0, 10.0), 4.5);
        // A sample exactly on a rounded value stays there.
        let (t, norm) = decay(3.995);
        assert_eq!(transient_end(&t, &norm, 2.0, 10.0), 4.0);
    }

    #[test]
    fn the_transient_is_between_one_and_three_transport_times_and_within_the_run() {
        // Settles late: capped at 3 transport times.
        let (t, norm) = decay(8.0);
        assert_eq!(transient_end(&t, &norm, 2.0, 10.0), 6.0);
        // Never settles (open loop): the cap.
        let (t, norm) = decay(20.0);
        assert_eq!(transient_end(&t, &norm, 2.0, 10.0), 6.0);
        // Settles at once: one transport time.
        let (t, norm) = decay(0.1);
        assert_eq!(transient_end(&t, &norm, 2.0, 10.0), 2.0);
        // Never above the cap T.
        let (t, norm) = decay(8.0);
        assert_eq!(transient_end(&t, &norm, 2.0, 5.0), 5.0);
        assert_eq!(transient_end(&t, &norm, 4.0, 3.0), 3.0);
        // A zero initial state, a NaN, no samples.
        assert_eq!(transient_end(&t, &vec![0.0; t.len()], 2.0, 10.0), 2.0);
        let mut nan = norm.clone();
        nan[1999] = f64::NAN;
        assert_eq!(transient_end(&t, &nan, 2.0, 10.0), 6.0);
        assert_eq!(transient_end(&[], &[], 2.0, 10.0), 6.0);
    }

    #[test]
    fn spread_keeps_the_ends_and_the_count() {
        assert_eq!(spread(5, 10), vec![0, 1, 2, 3, 4]);
        let s = spread(1001, 61);
        assert_eq!(s.len(), 61);
        assert_eq!((s[0], s[60]), (0, 1000));
        assert!(s.windows(2).all(|w| w[1] > w[0]));
    }

    #[test]
    fn snapshots_keep_at_most_the_column_limit_and_both_boundaries() {
        for n in [2, 50, 199, 200, 201, 1000, 100_000] {
            let s = Snapshots::new(n);
            assert!(s.cols.len() <= MAX_COLUMNS + 2, "N = {n}: {}", s.cols.len());
            assert_eq!((s.cols[0], *s.cols.last().unwrap()), (0, n));
            assert_eq!((s.x[0], *s.x.last().unwrap()), (0.0, 1.0));
        }
    }

    #[test]
    fn coinciding_gain_curves_share_one_entry() {
        let x = vec![0.0, 0.5, 1.0];
        let curves = vec![
            (0.0, vec![-0.25, -0.22, -0.2]),
            (1.0, vec![-0.63, -0.53, -0.44]),
            (2.0, vec![-0.7, -0.6, -0.5]),
            (5.0, vec![-0.705, -0.6, -0.5]),
            (10.0, vec![-0.7, -0.601, -0.5]),
        ];
        let s = gain_curves(&x, curves);
        let names: Vec<&str> = s.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["t = 0", "t = 1", "t = 2, 5, 10"]);
        // Distinct colours and stroke patterns.
        assert_eq!(s[2].colour, 2);
        assert_ne!(s[0].dash, s[1].dash);
        assert_ne!(s[1].dash, s[2].dash);
    }
}
