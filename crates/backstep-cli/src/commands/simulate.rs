//! `backstep simulate`: run the closed loop and write `summary.json`, `trajectory.csv`, plots.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use backstep::adaptive::{AdaptiveController, Estimator};
use backstep::kernel::Sensor;
use backstep::sim::Trajectory;
use backstep::transport::Scheme;
use backstep::GainSource;
use backstep_experiment::{
    run as run_experiment, ActuationOverrides, ControllerKind, Experiment, NonlinearRun, Overrides,
    PlantKind, RunResult, RunSpec, Spelling,
};
use backstep_neural::guard::{Fallback, GuardStep};
use clap::Args;

use crate::args::{ActuationArgs, ActuatorArgs, PlantArgs};
use crate::output::{print, write_atomic, write_json, OutputDir};
use crate::plots::simulate::{
    write_canonical_plots, write_guard_plots, write_neural_plots, write_nonlinear_plots,
    write_plots, Snapshots, SNAPSHOTS,
};
use crate::progress::Bar;

/// Arguments of `backstep simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Controller.
    #[arg(long, value_enum, default_value_t = ControllerKind::Adaptive)]
    pub controller: ControllerKind,
    /// Experiment TOML (default: the paper's case, as in experiments/paper.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// λ, μ, q of the plant; each overrides the config.
    #[command(flatten)]
    pub plant: PlantArgs,
    /// True couplings m1,m2,m3,m4 of the plant; overrides the config.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub m: Option<Vec<f64>>,
    /// Reflection at the actuated end, the part the design keeps, the input delay.
    #[command(flatten)]
    pub actuation: ActuationArgs,
    /// The actuator's hold, saturation and rate limit (boxed: the flags of `simulate` are
    /// many).
    #[command(flatten)]
    pub actuator: Box<ActuatorArgs>,
    /// Grid intervals N (dx = 1/N, 4 ≤ N ≤ 100000: the transport schemes need 4); overrides
    /// the config.
    #[arg(long, allow_hyphen_values = true)]
    pub n: Option<usize>,
    /// Time step; overrides the config.
    #[arg(long, allow_hyphen_values = true)]
    pub dt: Option<f64>,
    /// Final time; overrides the config.
    #[arg(long, allow_hyphen_values = true)]
    pub t_final: Option<f64>,
    /// Transport scheme (characteristic or upwind); overrides the config.
    #[arg(long)]
    pub scheme: Option<Scheme>,
    /// Largest number of steps T/dt (default 10⁷); overrides the config's `max_steps`.
    #[arg(long, allow_hyphen_values = true)]
    pub max_steps: Option<usize>,
    /// Output folder.
    #[arg(long, default_value = "out/simulate")]
    pub out: PathBuf,
    /// Also write figures (PNG and SVG) into the output folder.
    #[arg(long)]
    pub plots: bool,
    /// Trained operator folder for `adaptive-neural` (default: the bundled models/deeponet).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// n + m [system] with exact or minimum-time: the gains from the solver (numerical) or
    /// from the family's trained operator (neural; --model, default the bundled
    /// models/nm-deeponet; guarded like adaptive-neural unless --no-guard).
    #[arg(long, value_enum, default_value_t = backstep_experiment::report::Source::Numerical)]
    pub gains: backstep_experiment::report::Source,
    /// adaptive-neural: use the operator unchecked, without fallback ([guard] enabled = false).
    #[arg(long)]
    pub no_guard: bool,
    /// adaptive-neural: check the operator every K-th control step; overrides [guard] every.
    #[arg(long, value_name = "K", allow_hyphen_values = true)]
    pub guard_every: Option<usize>,
    /// adaptive-neural: intervals N_c of the coarse check grid (even, 4..=1000; default 32);
    /// overrides [guard] n_coarse.
    #[arg(long, value_name = "N_C", allow_hyphen_values = true)]
    pub guard_n_coarse: Option<usize>,
    /// adaptive-neural: largest accepted discrepancy (default: the model's largest gains
    /// error in its accuracy.json); overrides [guard] tolerance.
    #[arg(long, value_name = "TOL", allow_hyphen_values = true)]
    pub guard_tolerance: Option<f64>,
    /// adaptive-neural: accept an adaptive bound m̄ beyond the operator's training box
    /// (estimates outside it use the numerical solver).
    #[arg(long)]
    pub allow_extrapolation: bool,
    /// adaptive-neural: evaluate the kernel error at every step on the whole triangle
    /// (default: at most 200 times on a sub-grid of at most 100 intervals; docs/metrics.md).
    #[arg(long)]
    pub full_diagnostics: bool,
    /// output-feedback: where the observer's measurement is taken, anti-collocated
    /// (y0 = φ(0), default) or collocated (y1 = ψ(1)); overrides [observer] sensor.
    #[arg(long)]
    pub sensor: Option<Sensor>,
    /// output-feedback, adaptive-output-feedback: standard deviation σ ≥ 0 of Gaussian noise
    /// on each sample of the measurement; overrides [observer] noise.
    #[arg(long, value_name = "SIGMA", allow_hyphen_values = true)]
    pub sensor_noise: Option<f64>,
    /// Keep every K-th sample (and the last) in summary.json and trajectory.csv (default: every
    /// sample up to 100000, else the stride that keeps at most 100000).
    #[arg(long, value_name = "K", allow_hyphen_values = true)]
    pub save_every: Option<usize>,
    /// output-feedback, adaptive-output-feedback: seed of the sensor noise (0 ≤ S < 2⁶⁴);
    /// overrides [observer] seed.
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub seed: Option<u64>,
    /// adaptive-output-feedback: the update law of ρ̂, θ̂, κ̂, gradient (default) or
    /// least-squares; overrides [adaptive_output] estimator.
    #[arg(long)]
    pub estimator: Option<Estimator>,
    /// The plant the loop closes on: linear (default; the [sim.plant], or the linearisation of
    /// the [model]) or nonlinear (the [model]'s PDE by finite volumes: experiments/traffic-arz.toml,
    /// experiments/channel-saint-venant.toml).
    #[arg(long = "plant", value_enum, value_name = "PLANT")]
    pub plant_kind: Option<PlantKind>,
    /// [model] experiments: the relative amplitude a of the initial wave (|a| < 1); overrides
    /// [model] amplitude.
    #[arg(long, value_name = "A", allow_hyphen_values = true)]
    pub amplitude: Option<f64>,
}

impl SimulateArgs {
    /// The flags as overrides of the experiment file.
    pub fn overrides(&self) -> Result<Overrides> {
        Ok(Overrides {
            plant: self.plant.overrides(self.m.as_deref())?,
            n: self.n,
            dt: self.dt,
            t_final: self.t_final,
            scheme: self.scheme,
            max_steps: self.max_steps,
            model: self.model.clone(),
            guard: self.no_guard.then_some(false),
            guard_every: self.guard_every,
            guard_n_coarse: self.guard_n_coarse,
            guard_tolerance: self.guard_tolerance,
            allow_extrapolation: self.allow_extrapolation,
            full_diagnostics: self.full_diagnostics,
            sensor: self.sensor,
            sensor_noise: self.sensor_noise,
            seed: self.seed,
            estimator: self.estimator,
            save_every: self.save_every,
            plant_kind: self.plant_kind,
            amplitude: self.amplitude,
        })
    }

    /// The reflection, the kept part and the actuator flags as overrides of the experiment.
    pub fn actuation_overrides(&self) -> ActuationOverrides {
        self.actuator.overrides(self.actuation.overrides())
    }

    /// The checked run these arguments ask for.
    pub fn spec(&self) -> Result<RunSpec> {
        let base = Experiment::load_or_default(self.config.as_deref())?;
        let base = self.actuation_overrides().apply(base)?;
        RunSpec::new(self.controller, base, &self.overrides()?, Spelling::Flag)
    }
}

/// Run `backstep simulate`.
pub fn run(args: &SimulateArgs) -> Result<()> {
    let process = Instant::now();
    if args.gains == backstep_experiment::report::Source::Neural {
        anyhow::bail!("--gains neural is for an n + m [system] file; the 2×2 plant's operator runs with --controller adaptive-neural");
    }
    let mut out = OutputDir::open(&args.out)?;
    let spec = args.spec()?;
    for w in &spec.warnings {
        eprintln!("warning: {w}");
    }
    let exp = &spec.experiment;
    let name = args.controller.name();
    let steps = exp.sim.steps();
    let stride = (steps / SNAPSHOTS).max(1);
    let mut snaps = Snapshots::new(exp.sim.n);
    let bar = Bar::new(
        steps as u64 + 1,
        "{bar:40} {pos}/{len} steps  t = {msg}  eta {eta}",
    );
    let start = Instant::now();
    let mut evaluation_bar = None;
    let mut r = run_experiment(
        &spec,
        &mut |k, t, state| {
            if args.plots && (k % stride == 0 || k == steps) {
                snaps.record(t, &state.psi, &state.phi);
            }
            if k % 20 == 0 {
                bar.tick(k as u64, || format!("{t:.2}"));
            }
        },
        &mut |k, total| {
            if k == 0 {
                bar.finish();
            }
            let b = evaluation_bar.get_or_insert_with(|| {
                Bar::new(
                    total as u64,
                    "{bar:40} {pos}/{len} kernel-error evaluations  eta {eta}",
                )
            });
            if k % 20 == 0 {
                b.tick(k as u64 + 1, String::new);
            }
        },
    )?;
    bar.finish();
    if let Some(b) = evaluation_bar {
        b.finish();
    }
    if let Some(w) = r.fallback_warning() {
        eprintln!("warning: {w}");
    }
    let summary = r.summary();
    let final_norm = r.trajectory.norm.last().copied().unwrap_or(f64::NAN);
    let files = Instant::now();
    out.clear_previous()?;
    write_json(&out.file("summary.json"), &summary)?;
    let per_step = r
        .kernel_error
        .as_ref()
        .map(|e| e.per_step(r.trajectory.t.len()));
    write_atomic(
        &out.file("trajectory.csv"),
        trajectory_csv(
            &r.trajectory,
            &r.saved(),
            per_step.as_deref(),
            r.guard_log(),
            r.nonlinear.as_ref().map(|n| (n, actuation_factor(exp))),
        )
        .as_bytes(),
    )?;
    if let (Some(n), Some(model)) = (r.nonlinear.as_ref(), exp.model.as_ref()) {
        write_atomic(&out.file("fields.csv"), fields_csv(model, n).as_bytes())?;
    }
    if let Some(e) = r.failure.take() {
        out.finish("backstep simulate")?;
        return Err(e).with_context(|| {
            format!(
                "{name} run failed (trajectory up to the failure written to {})",
                args.out.display()
            )
        });
    }
    let files_seconds = files.elapsed().as_secs_f64();
    let figures = Instant::now();
    if args.plots {
        figures_of(args, &mut r, &snaps, &mut out)?;
    }
    out.finish("backstep simulate")?;
    let figures_seconds = args.plots.then(|| figures.elapsed().as_secs_f64());

    // The printed wall time is the whole command's, the same as the total of the time line.
    let total = process.elapsed().as_secs_f64();
    let tr = &r.trajectory;
    let mut text = format!(
        "{name}: N = {}, dt = {}, {} steps to T = {}, ‖ψ‖+‖φ‖: {:.3e} → {:.3e}, kernel time {:.3} s, wall {:.2} s\n",
        exp.sim.n,
        exp.sim.dt,
        steps,
        exp.sim.horizon(),
        tr.norm[0],
        final_norm,
        tr.kernel_seconds_total(),
        total
    );
    if let Some(m) = tr.m_hat.last() {
        let plant = &exp.sim.plant;
        let truth = plant
            .theta()
            .map_or_else(|| format!("{:?}", plant.m), |t| format!("{t:?}"));
        let _ = writeln!(text, "m̂(T) = {:.4?}  (true m = {truth})", m);
    }
    if let (Some(rho_hat), Some(c)) = (tr.rho_hat.last(), r.canonical.as_ref()) {
        let _ = writeln!(
            text,
            "ρ̂(T) = {rho_hat:.4}  (true ρ = {:.4}); prediction error at T {:.3e}",
            c.rho,
            tr.prediction_error.last().copied().unwrap_or(f64::NAN)
        );
    }
    if let (Some(n), Some(model)) = (r.nonlinear.as_ref(), exp.model.as_ref()) {
        let d = &n.records.deviation;
        let q = model.quantities();
        let _ = writeln!(
            text,
            "nonlinear {} plant, {} cells: deviation ‖{a} − {a}*‖/{a}* + ‖{b} − {b}*‖/{b}* {:.3e} → {:.3e}{}",
            model.kind.name(),
            model.cells,
            d.first().copied().unwrap_or(f64::NAN),
            d.last().copied().unwrap_or(f64::NAN),
            settled(&tr.t, d).map_or_else(String::new, |t| format!(", below 1e-3 from t = {t}")),
            a = q[0].symbol,
            b = q[1].symbol,
        );
    }
    if let Some(e) = r.kernel_error_mean() {
        let _ = writeln!(
            text,
            "kernel error |α−α̂|+|β−β̂|: time-averaged triangle mean {e:.3e} (error integral {:.3e}, docs/metrics.md)",
            e / 2.0
        );
    }
    let _ = writeln!(
        text,
        "time: {}",
        time_parts(
            start.duration_since(process).as_secs_f64(),
            r.run_seconds,
            r.evaluation_seconds,
            files_seconds,
            figures_seconds,
            total
        )
    );
    let _ = writeln!(text, "wrote {}", args.out.display());
    print(&text)
}

/// The figures of `--plots`, from the gains the controller applied at each step.
fn figures_of(
    args: &SimulateArgs,
    r: &mut RunResult,
    snaps: &Snapshots,
    out: &mut OutputDir,
) -> Result<()> {
    let exp = r.spec.experiment.clone();
    // The estimates' figures of the controllers that estimate m.
    let adaptive = !r.trajectory.m_hat.is_empty();
    let guarded = r.guard_steps().is_some();
    let count = figure_count(adaptive, r.kernel_error.is_some(), guarded)
        + if r.canonical.is_some() { 3 } else { 0 }
        + if r.neural.is_none() && r.guard_log().is_some() {
            1
        } else {
            0
        }
        + if r.nonlinear.is_some() { 3 } else { 0 };
    let bar = Bar::new(count, "{bar:40} {pos}/{len} figures  {msg}");
    let mut done = |name: &str| {
        out.figure(name);
        bar.inc(|| name.to_string())
    };
    let tr = &r.trajectory;
    match r.neural.as_mut() {
        Some(nn) => {
            let name = if guarded { "guarded neural" } else { "neural" };
            let mut applied = |k: usize, g: &mut backstep::Gains| nn.applied(k, &tr.m_hat[k], g);
            write_plots(&args.out, &exp, tr, snaps, (name, &mut applied), &mut done)?;
            if let Some(err) = r.kernel_error.as_ref() {
                write_neural_plots(&args.out, &r.family, nn.neural_mut(), tr, err, &mut done)?;
            }
            if guarded {
                // The comparison figure needs the same run with the operator alone.
                eprintln!(
                    "guard_norm figure: running the same closed loop with the operator alone"
                );
                let bare = nn.neural_mut().clone_box();
                let sim = &r.spec.sim;
                let mut c = AdaptiveController::new(sim.setup(), exp.adaptive, bare)?;
                let (tr_bare, _) = sim.run_partial(&mut c, |_, _, _| {});
                if let Some(g) = nn.guard() {
                    let report = g.report();
                    write_guard_plots(
                        &args.out,
                        g.steps(),
                        &report,
                        tr,
                        Some(&tr_bare),
                        &mut done,
                    )?;
                }
            }
        }
        None => {
            let mut numerical = r.spec.sim.setup().known_gains()?;
            let mut applied = |k: usize, g: &mut backstep::Gains| {
                numerical.gains(&tr.m_hat[k], g).map_err(Into::into)
            };
            write_plots(
                &args.out,
                &exp,
                tr,
                snaps,
                ("numerical", &mut applied),
                &mut done,
            )?;
            if let Some(c) = r.canonical.as_ref() {
                write_canonical_plots(&args.out, tr, c, &mut done)?;
            }
            // The guarded control-kernel operator: its checks (no run without the guard).
            if let (Some(steps), Some(report)) = (r.guard_log(), r.guard_report()) {
                write_guard_plots(&args.out, steps, &report, tr, None, &mut done)?;
            }
        }
    }
    if let (Some(n), Some(model)) = (r.nonlinear.as_ref(), exp.model.as_ref()) {
        write_nonlinear_plots(&args.out, model, n, tr, &mut done)?;
    }
    crate::plots::actuator::write_actuator_plots(&args.out, &exp, tr, &mut done)?;
    bar.finish();
    Ok(())
}

/// The first time from which the deviation stays below 10⁻³.
fn settled(t: &[f64], deviation: &[f64]) -> Option<f64> {
    let n = t.len().min(deviation.len());
    let last_above = deviation[..n]
        .iter()
        .rposition(|&d| d >= 1e-3 || d.is_nan());
    match last_above {
        None => t.first().copied(),
        Some(k) if k + 1 < n => Some(t[k + 1]),
        Some(_) => None,
    }
}

/// The factor from SI of the actuation's unit.
fn actuation_factor(exp: &Experiment) -> f64 {
    exp.model.as_ref().map_or(1.0, |m| m.quantities()[2].factor)
}

/// `fields.csv`: the physical fields at each snapshot and cell centre, in the summary's units,
/// beside their equilibrium values.
fn fields_csv(model: &backstep_experiment::ModelConfig, n: &NonlinearRun) -> String {
    let q = model.quantities();
    let mut s = format!(
        "t_s,x_m,{a},{b},{a}_eq,{b}_eq\n",
        a = q[0].column(),
        b = q[1].column()
    );
    for (t, field) in n.records.field_t.iter().zip(&n.records.fields) {
        for ((x, f), e) in n.x.iter().zip(field).zip(&n.equilibrium) {
            let _ = writeln!(
                s,
                "{t},{x},{},{},{},{}",
                f[0] * q[0].factor,
                f[1] * q[1].factor,
                e[0] * q[0].factor,
                e[1] * q[1].factor
            );
        }
    }
    s
}

/// The figures `simulate --plots` writes: ψ and φ (transient, whole run, surface), norm and
/// control; m̂ and the two gains plots for adaptive runs; the kernel error and six kernel maps
/// for neural ones; the guard's discrepancies and the norm without the guard for guarded ones
/// (adaptive output feedback adds ρ̂, θ̂ and κ̂, and the prediction error).
fn figure_count(adaptive: bool, neural: bool, guarded: bool) -> u64 {
    8 + [(adaptive, 3), (neural, 7), (guarded, 2)]
        .into_iter()
        .map(|(on, count)| if on { count } else { 0 })
        .sum::<u64>()
}

/// "setup 0.015 s, run 0.683 s, kernel-error evaluation 95.2 s, files 0.012 s, figures 0.413 s,
/// total 96.3 s" (the evaluation and the figures only when done).
fn time_parts(
    setup: f64,
    run: f64,
    evaluation: Option<f64>,
    files: f64,
    figures: Option<f64>,
    total: f64,
) -> String {
    let s = |v: f64| {
        if v < 1.0 {
            format!("{v:.3} s")
        } else if v < 10.0 {
            format!("{v:.2} s")
        } else {
            format!("{v:.1} s")
        }
    };
    let mut parts = vec![format!("setup {}", s(setup)), format!("run {}", s(run))];
    if let Some(e) = evaluation {
        parts.push(format!("kernel-error evaluation {}", s(e)));
    }
    parts.push(format!("files {}", s(files)));
    if let Some(f) = figures {
        parts.push(format!("figures {}", s(f)));
    }
    parts.push(format!("total {}", s(total)));
    parts.join(", ")
}

/// `trajectory.csv`: one row per saved sample; guarded runs add `guard_discrepancy` (empty where
/// the step was not checked) and `fallback` (`none`, `check` or `domain`).
fn trajectory_csv(
    tr: &Trajectory,
    saved: &[usize],
    kernel_error: Option<&[f64]>,
    guard: Option<&[GuardStep]>,
    nonlinear: Option<(&NonlinearRun, f64)>,
) -> String {
    let mut s = String::from("t,u,psi_norm,phi_norm,norm,kernel_seconds");
    let adaptive = !tr.m_hat.is_empty();
    if adaptive {
        s.push_str(",m_hat1,m_hat2,m_hat3,m_hat4");
    }
    let observed = !tr.estimation_error.is_empty();
    if observed {
        s.push_str(",estimation_error");
    }
    let canonical = !tr.rho_hat.is_empty();
    if canonical {
        s.push_str(",rho_hat,prediction_error");
    }
    if kernel_error.is_some() {
        s.push_str(",kernel_error");
    }
    if guard.is_some() {
        s.push_str(",guard_discrepancy,fallback");
    }
    if nonlinear.is_some() {
        s.push_str(",deviation,actuation");
    }
    s.push('\n');
    for &k in saved {
        let _ = write!(
            s,
            "{},{},{},{},{},{}",
            tr.t[k],
            tr.u[k],
            tr.psi_norm[k],
            tr.phi_norm[k],
            tr.norm[k],
            tr.kernel_seconds.get(k).copied().unwrap_or(0.0)
        );
        if adaptive {
            let m = tr.m_hat[k];
            let _ = write!(s, ",{},{},{},{}", m[0], m[1], m[2], m[3]);
        }
        if observed {
            let _ = write!(s, ",{}", tr.estimation_error[k]);
        }
        if canonical {
            let _ = write!(s, ",{},{}", tr.rho_hat[k], tr.prediction_error[k]);
        }
        if let Some(e) = kernel_error {
            let _ = write!(s, ",{}", e[k]);
        }
        if let Some(g) = guard {
            let step = g.get(k);
            match step.and_then(|g| g.discrepancy) {
                Some(d) => {
                    let _ = write!(s, ",{d}");
                }
                None => s.push(','),
            }
            s.push_str(match step.and_then(|g| g.fallback) {
                None => ",none",
                Some(Fallback::Check) => ",check",
                Some(Fallback::Domain) => ",domain",
            });
        }
        if let Some((n, factor)) = nonlinear {
            let r = &n.records;
            match (r.deviation.get(k), r.actuation.get(k)) {
                (Some(d), Some(a)) => {
                    let _ = write!(s, ",{d},{}", a * factor);
                }
                _ => s.push_str(",,"),
            }
        }
        s.push('\n');
    }
    s
}
