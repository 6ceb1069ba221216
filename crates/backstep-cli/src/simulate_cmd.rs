//! `backstep simulate`: run the closed loop and write `summary.json`, `trajectory.csv`, plots.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use backstep::adaptive::AdaptiveController;
use backstep::sim::{simulate, Controller, ExactBackstepping, OpenLoop, Trajectory};
use backstep::transport::Scheme;
use backstep::{GainSource, Gains, NumericalGains};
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

/// Run `backstep simulate`.
pub fn run(args: &SimulateArgs) -> Result<()> {
    let exp = experiment(args)?;
    let sim = &exp.sim;
    let mut numerical = NumericalGains::new(&sim.plant, sim.n)?;
    let source: &mut dyn GainSource = &mut numerical;
    let gain_source = source.name().to_string();
    let mut exact;
    let mut open = OpenLoop;
    let mut adaptive;
    let controller: &mut dyn Controller = match args.controller {
        ControllerKind::Exact => {
            exact = ExactBackstepping::new(source, &sim.plant.m)?;
            &mut exact
        }
        ControllerKind::OpenLoop => &mut open,
        ControllerKind::Adaptive => {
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
    let name = controller.name().to_string();
    let steps = sim.steps();
    let stride = (steps / 250).max(1);
    let mut snaps = Snapshots::default();
    let pb = progress_bar(steps);
    let start = Instant::now();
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
    pb.finish_and_clear();
    let wall_seconds = start.elapsed().as_secs_f64();
    let m_hat_final = tr.m_hat.last().copied();

    let summary = Summary {
        controller: &name,
        gain_source: if args.controller == ControllerKind::OpenLoop {
            "none"
        } else {
            &gain_source
        },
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
        config: &exp,
    };
    write_json(&args.out.join("summary.json"), &summary)?;
    write_atomic(
        &args.out.join("trajectory.csv"),
        trajectory_csv(&tr).as_bytes(),
    )?;
    if args.plots {
        write_plots(&args.out, &exp, &tr, &snaps)?;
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
    println!("wrote {}", args.out.display());
    Ok(())
}

fn trajectory_csv(tr: &Trajectory) -> String {
    let mut s = String::from("t,u,psi_norm,phi_norm,norm,kernel_seconds");
    let adaptive = !tr.m_hat.is_empty();
    if adaptive {
        s.push_str(",m_hat1,m_hat2,m_hat3,m_hat4");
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
