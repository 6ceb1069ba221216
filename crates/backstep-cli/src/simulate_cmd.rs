//! `backstep simulate`: run the closed loop and write `summary.json`, `trajectory.csv`, plots.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use backstep::adaptive::AdaptiveController;
use backstep::sim::{simulate, Controller, ExactBackstepping, OpenLoop, Trajectory};
use backstep::transport::Scheme;
use backstep::{GainSource, Gains, KernelSolver, Kernels, NumericalGains, PlantParams};
use backstep_neural::{default_model_dir, NeuralGains};
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::Serialize;

use crate::experiment::Experiment;
use crate::output::{write_atomic, write_json};
use crate::plots::{heat_map, line_plot, HeatMap, LinePlot, Series};

/// Which controller closes the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// Backstepping with the true parameters.
    Exact,
    /// U = 0.
    OpenLoop,
    /// Adaptive backstepping, gains from the numerical kernel solver.
    Adaptive,
    /// Adaptive backstepping, gains from the trained neural operator (Û).
    AdaptiveNeural,
}

impl ControllerKind {
    /// The name used in reports (`exact`, `open-loop`, `adaptive`, `adaptive-neural`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Exact => "exact",
            Self::OpenLoop => "open-loop",
            Self::Adaptive => "adaptive",
            Self::AdaptiveNeural => "adaptive-neural",
        }
    }
}

/// Arguments of `backstep simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Controller.
    #[arg(long, value_enum, default_value_t = ControllerKind::Adaptive)]
    pub controller: ControllerKind,
    /// Experiment TOML (default: the paper's case, as in experiments/paper.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Grid intervals N (dx = 1/N); overrides the config.
    #[arg(long)]
    pub n: Option<usize>,
    /// Time step; overrides the config.
    #[arg(long)]
    pub dt: Option<f64>,
    /// Final time; overrides the config.
    #[arg(long)]
    pub t_final: Option<f64>,
    /// Transport scheme (characteristic or upwind); overrides the config.
    #[arg(long)]
    pub scheme: Option<Scheme>,
    /// Output folder.
    #[arg(long, default_value = "out/simulate")]
    pub out: PathBuf,
    /// Also write figures (PNG and SVG) into the output folder.
    #[arg(long)]
    pub plots: bool,
    /// Trained operator folder for `adaptive-neural` (default: the bundled models/deeponet).
    #[arg(long)]
    pub model: Option<PathBuf>,
}

#[derive(Serialize)]
struct Summary<'a> {
    controller: &'a str,
    gain_source: &'a str,
    n: usize,
    dt: f64,
    steps: usize,
    t_final: f64,
    scheme: Scheme,
    t: &'a [f64],
    norm: &'a [f64],
    u: &'a [f64],
    final_norm: f64,
    kernel_seconds_total: f64,
    wall_seconds: f64,
    m_true: [f64; 4],
    #[serde(skip_serializing_if = "Option::is_none")]
    m_hat_final: Option<[f64; 4]>,
    /// Neural runs: time average of the triangle mean of |α − α̂| + |β − β̂|.
    #[serde(skip_serializing_if = "Option::is_none")]
    kernel_error_mean: Option<f64>,
    /// Neural runs: (1/T)∫∫∫ (|α̃| + |β̃|) dξ dx dt, the formula of SPEC §5 (= mean / 2).
    #[serde(skip_serializing_if = "Option::is_none")]
    kernel_error_integral: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    model: Option<String>,
    config: &'a Experiment,
}

/// Snapshots of ψ, φ for the heat maps.
#[derive(Default)]
struct Snapshots {
    t: Vec<f64>,
    psi: Vec<Vec<f64>>,
    phi: Vec<Vec<f64>>,
}

fn progress_bar(steps: usize) -> ProgressBar {
    let pb = ProgressBar::with_draw_target(Some(steps as u64 + 1), ProgressDrawTarget::hidden());
    pb.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} steps  t = {msg}  eta {eta}")
            .expect("valid template"),
    );
    pb
}

/// Apply command-line overrides to the experiment and validate it.
pub fn experiment(args: &SimulateArgs) -> Result<Experiment> {
    let mut exp = match &args.config {
        Some(p) => Experiment::load(p)?,
        None => Experiment::default(),
    };
    if let Some(n) = args.n {
        exp.sim.n = n;
    }
    if let Some(dt) = args.dt {
        exp.sim.dt = dt;
    }
    if let Some(t) = args.t_final {
        exp.sim.t_final = t;
    }
    if let Some(s) = args.scheme {
        exp.sim.scheme = s;
    }
    exp.check()?;
    Ok(exp)
}

/// Load the trained operator for this plant and grid.
pub fn load_neural(model: Option<&Path>, plant: &PlantParams, n: usize) -> Result<NeuralGains> {
    let dir = model
        .map(Path::to_path_buf)
        .unwrap_or_else(default_model_dir);
    NeuralGains::load(&dir, plant, n)
        .with_context(|| format!("cannot use the model in {}", dir.display()))
}

/// Mean |α − α̂| + |β − β̂| over the triangle for each recorded m̂ (every `stride`-th step;
/// the others repeat the last value).
pub fn kernel_errors(
    plant: &PlantParams,
    neural: &mut NeuralGains,
    m_hat: &[[f64; 4]],
    stride: usize,
) -> Result<Vec<f64>> {
    let n = neural.n();
    let mut solver = KernelSolver::new(n)?;
    let (mut exact, mut approx) = (Kernels::zeros(n), Kernels::zeros(n));
    let mut out = Vec::with_capacity(m_hat.len());
    let mut last = 0.0;
    for (k, m) in m_hat.iter().enumerate() {
        if k % stride == 0 || k + 1 == m_hat.len() {
            solver.kernels(&plant.with_m(*m)?, &mut exact)?;
            neural.kernels(m, &mut approx)?;
            last = exact.mean_abs_diff(&approx)?;
        }
        out.push(last);
    }
    Ok(out)
}

/// Run `backstep simulate`.
pub fn run(args: &SimulateArgs) -> Result<()> {
    let exp = experiment(args)?;
    let sim = &exp.sim;
    let mut numerical = NumericalGains::new(&sim.plant, sim.n)?;
    let mut neural = match args.controller {
        ControllerKind::AdaptiveNeural => {
            Some(load_neural(args.model.as_deref(), &sim.plant, sim.n)?)
        }
        _ => None,
    };
    let name = args.controller.name();
    let steps = sim.steps();
    let stride = (steps / 250).max(1);
    let mut snaps = Snapshots::default();
    let pb = progress_bar(steps);
    let start = Instant::now();
    let (tr, gain_source) = {
        let source: &mut dyn GainSource = match neural.as_mut() {
            Some(nn) => nn,
            None => &mut numerical,
        };
        let gain_source = match args.controller {
            ControllerKind::OpenLoop => "none".to_string(),
            _ => source.name().to_string(),
        };
        let mut exact;
        let mut open = OpenLoop;
        let mut adaptive;
        let controller: &mut dyn Controller = match args.controller {
            ControllerKind::Exact => {
                exact = ExactBackstepping::new(source, &sim.plant.m)?;
                &mut exact
            }
            ControllerKind::OpenLoop => &mut open,
            ControllerKind::Adaptive | ControllerKind::AdaptiveNeural => {
                adaptive = AdaptiveController::new(
                    exp.adaptive,
                    &sim.plant,
                    sim.n,
                    sim.dt,
                    sim.scheme,
                    source,
                )?;
                &mut adaptive
            }
        };
        let tr = simulate(sim, controller, |k, t, state| {
            if k % stride == 0 || k == steps {
                snaps.t.push(t);
                snaps.psi.push(state.psi.clone());
                snaps.phi.push(state.phi.clone());
            }
            if pb.is_hidden() && start.elapsed().as_secs_f64() > 1.0 {
                pb.set_draw_target(ProgressDrawTarget::stderr());
            }
            if k % 20 == 0 {
                pb.set_position(k as u64);
                pb.set_message(format!("{t:.2}"));
            }
        })
        .with_context(|| format!("{name} run failed"))?;
        (tr, gain_source)
    };
    pb.finish_and_clear();
    let wall_seconds = start.elapsed().as_secs_f64();
    let m_hat_final = tr.m_hat.last().copied();
    let kernel_error = match neural.as_mut() {
        Some(nn) => Some(kernel_errors(&sim.plant, nn, &tr.m_hat, 1)?),
        None => None,
    };
    let kernel_error_mean = kernel_error.as_ref().map(|e| time_average(&tr.t, e));

    let summary = Summary {
        controller: name,
        gain_source: &gain_source,
        n: sim.n,
        dt: sim.dt,
        steps,
        t_final: sim.t_final,
        scheme: sim.scheme,
        t: &tr.t,
        norm: &tr.norm,
        u: &tr.u,
        final_norm: *tr.norm.last().unwrap_or(&f64::NAN),
        kernel_seconds_total: tr.kernel_seconds_total(),
        wall_seconds,
        m_true: sim.plant.m,
        m_hat_final,
        kernel_error_mean,
        kernel_error_integral: kernel_error_mean.map(|e| e / 2.0),
        model: neural.as_ref().map(|_| {
            args.model
                .clone()
                .unwrap_or_else(default_model_dir)
                .display()
                .to_string()
        }),
        config: &exp,
    };
    write_json(&args.out.join("summary.json"), &summary)?;
    write_atomic(
        &args.out.join("trajectory.csv"),
        trajectory_csv(&tr, kernel_error.as_deref()).as_bytes(),
    )?;
    if args.plots {
        write_plots(&args.out, &exp, &tr, &snaps)?;
        if let (Some(nn), Some(err)) = (neural.as_mut(), kernel_error.as_ref()) {
            write_neural_plots(&args.out, &sim.plant, nn, &tr, err)?;
        }
    }

    println!(
        "{name}: N = {}, dt = {}, {} steps, ‖ψ‖+‖φ‖: {:.3e} → {:.3e}, kernel time {:.3} s, wall {:.2} s",
        sim.n,
        sim.dt,
        steps,
        tr.norm[0],
        summary.final_norm,
        summary.kernel_seconds_total,
        wall_seconds
    );
    if let Some(m) = m_hat_final {
        println!("m̂(T) = {:.4?}  (true m = {:?})", m, sim.plant.m);
    }
    if let Some(e) = kernel_error_mean {
        println!("kernel error |α−α̂|+|β−β̂|: time-averaged triangle mean {e:.3e} (SPEC §5 integral {:.3e})", e / 2.0);
    }
    println!("wrote {}", args.out.display());
    Ok(())
}

/// (1/T) ∫ e dt by the trapezoidal rule on the sample times.
pub fn time_average(t: &[f64], e: &[f64]) -> f64 {
    let span = t[t.len() - 1] - t[0];
    if span <= 0.0 {
        return e[0];
    }
    let integral: f64 = t
        .windows(2)
        .zip(e.windows(2))
        .map(|(t, e)| 0.5 * (t[1] - t[0]) * (e[0] + e[1]))
        .sum();
    integral / span
}

fn trajectory_csv(tr: &Trajectory, kernel_error: Option<&[f64]>) -> String {
    let mut s = String::from("t,u,psi_norm,phi_norm,norm,kernel_seconds");
    let adaptive = !tr.m_hat.is_empty();
    if adaptive {
        s.push_str(",m_hat1,m_hat2,m_hat3,m_hat4");
    }
    if kernel_error.is_some() {
        s.push_str(",kernel_error");
    }
    s.push('\n');
    for k in 0..tr.t.len() {
        let _ = write!(
            s,
            "{},{},{},{},{},{}",
            tr.t[k], tr.u[k], tr.psi_norm[k], tr.phi_norm[k], tr.norm[k], tr.kernel_seconds[k]
        );
        if adaptive {
            let m = tr.m_hat[k];
            let _ = write!(s, ",{},{},{},{}", m[0], m[1], m[2], m[3]);
        }
        if let Some(e) = kernel_error {
            let _ = write!(s, ",{}", e[k]);
        }
        s.push('\n');
    }
    s
}

fn series(name: &str, t: &[f64], y: impl Iterator<Item = f64>, dashed: bool) -> Series {
    Series {
        name: name.into(),
        points: t.iter().copied().zip(y).collect(),
        dashed,
    }
}

fn write_plots(dir: &Path, exp: &Experiment, tr: &Trajectory, snaps: &Snapshots) -> Result<()> {
    let sim = &exp.sim;
    let x = backstep::grid::points(sim.n);
    // Keep heat maps readable on fine grids: at most ~200 columns.
    let xstride = (sim.n / 200).max(1);
    let cols: Vec<usize> = (0..=sim.n).step_by(xstride).collect();
    for (stem, title, vals) in [
        ("psi", "ψ(x, t)", &snaps.psi),
        ("phi", "φ(x, t)", &snaps.phi),
    ] {
        heat_map(
            dir,
            stem,
            &HeatMap {
                title: title.into(),
                x_label: "t".into(),
                y_label: "x".into(),
                t: snaps.t.clone(),
                x: cols.iter().map(|&j| x[j]).collect(),
                values: vals
                    .iter()
                    .map(|v| cols.iter().map(|&j| v[j]).collect())
                    .collect(),
            },
        )?;
    }
    line_plot(
        dir,
        "norm",
        &LinePlot {
            title: "‖ψ‖ + ‖φ‖".into(),
            x_label: "t".into(),
            y_label: "L² norm".into(),
            log_y: true,
            series: vec![series("‖ψ‖ + ‖φ‖", &tr.t, tr.norm.iter().copied(), false)],
        },
    )?;
    line_plot(
        dir,
        "control",
        &LinePlot {
            title: "Boundary control U(t)".into(),
            x_label: "t".into(),
            y_label: "U".into(),
            log_y: false,
            series: vec![series("U", &tr.t, tr.u.iter().copied(), false)],
        },
    )?;
    if tr.m_hat.is_empty() {
        return Ok(());
    }
    let mut s = Vec::new();
    for i in 0..4 {
        s.push(series(
            &format!("m{} estimate", i + 1),
            &tr.t,
            tr.m_hat.iter().map(|m| m[i]),
            false,
        ));
        s.push(series(
            &format!("m{} true", i + 1),
            &tr.t,
            tr.t.iter().map(|_| sim.plant.m[i]),
            true,
        ));
    }
    line_plot(
        dir,
        "m_hat",
        &LinePlot {
            title: "Parameter estimates (solid) and true values (dashed)".into(),
            x_label: "t".into(),
            y_label: "m".into(),
            log_y: false,
            series: s,
        },
    )?;
    // Gains α(1,·), β(1,·) from m̂ at a few times.
    let mut solver = NumericalGains::new(&sim.plant, sim.n)?;
    let mut g = Gains::zeros(sim.n);
    let mut sa = Vec::new();
    let mut sb = Vec::new();
    for t in [0.0, 1.0, 2.0, 5.0, sim.t_final] {
        let Some(k) = tr.t.iter().position(|&s| s >= t - 1e-9) else {
            continue;
        };
        solver.gains(&tr.m_hat[k], &mut g)?;
        sa.push(series(
            &format!("t = {}", tr.t[k]),
            &x,
            g.alpha.iter().copied(),
            false,
        ));
        sb.push(series(
            &format!("t = {}", tr.t[k]),
            &x,
            g.beta.iter().copied(),
            false,
        ));
    }
    for (stem, title, s) in [
        (
            "gains_alpha",
            "Gain α(1, ξ) from the estimate at time t",
            sa,
        ),
        ("gains_beta", "Gain β(1, ξ) from the estimate at time t", sb),
    ] {
        line_plot(
            dir,
            stem,
            &LinePlot {
                title: title.into(),
                x_label: "ξ".into(),
                y_label: "gain".into(),
                log_y: false,
                series: s,
            },
        )?;
    }
    Ok(())
}

fn write_neural_plots(
    dir: &Path,
    plant: &PlantParams,
    neural: &mut NeuralGains,
    tr: &Trajectory,
    err: &[f64],
) -> Result<()> {
    line_plot(
        dir,
        "kernel_error",
        &LinePlot {
            title: "Mean |α − α_NO| + |β − β_NO| over the triangle".into(),
            x_label: "t".into(),
            y_label: "error".into(),
            log_y: true,
            series: vec![series(
                "neural vs numerical",
                &tr.t,
                err.iter().copied(),
                false,
            )],
        },
    )?;
    // α, α̂, α̃ and β, β̂, β̃ on the triangle at the final estimate.
    let n = neural.n();
    let m = *tr.m_hat.last().unwrap_or(&plant.m);
    let exact = backstep::solve_kernels(&plant.with_m(m)?, n)?;
    let mut approx = Kernels::zeros(n);
    neural.kernels(&m, &mut approx)?;
    let x = backstep::grid::points(n);
    let tri = |f: &dyn Fn(usize) -> f64| -> Vec<Vec<f64>> {
        (0..=n)
            .map(|i| {
                (0..=n)
                    .map(|j| {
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
    let maps: [(&str, String, Vec<Vec<f64>>); 6] = [
        (
            "kernel_alpha",
            "α (numerical)".into(),
            tri(&|k| exact.alpha[k]),
        ),
        (
            "kernel_alpha_hat",
            "α_NO (neural operator)".into(),
            tri(&|k| approx.alpha[k]),
        ),
        (
            "kernel_alpha_err",
            "α − α_NO".into(),
            tri(&|k| exact.alpha[k] - approx.alpha[k]),
        ),
        (
            "kernel_beta",
            "β (numerical)".into(),
            tri(&|k| exact.beta[k]),
        ),
        (
            "kernel_beta_hat",
            "β_NO (neural operator)".into(),
            tri(&|k| approx.beta[k]),
        ),
        (
            "kernel_beta_err",
            "β − β_NO".into(),
            tri(&|k| exact.beta[k] - approx.beta[k]),
        ),
    ];
    for (stem, title, values) in maps {
        heat_map(
            dir,
            stem,
            &HeatMap {
                title: format!("{title} at the final estimate"),
                x_label: "x".into(),
                y_label: "ξ".into(),
                t: x.clone(),
                x: x.clone(),
                values,
            },
        )?;
    }
    Ok(())
}
