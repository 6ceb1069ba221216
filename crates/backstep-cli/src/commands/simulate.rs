//! `backstep simulate`: run the closed loop and write `summary.json`, `trajectory.csv`, plots.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use backstep::adaptive::AdaptiveController;
use backstep::kernel::Sensor;
use backstep::plant::{Coefficient, PlantFamily};
use backstep::sim::{
    ClosedLoop, Controller, ExactBackstepping, OpenLoop, OutputFeedback, Trajectory,
};
use backstep::transport::Scheme;
use backstep::{GainSource, GeneralGains, ParamBounds, Timed};
use backstep_neural::guard::{Fallback, GuardReport, GuardStep};
use backstep_neural::metrics::{kernel_errors_observed, KernelErrors, Sampling};
use backstep_neural::NeuralGains;
use clap::{Args, ValueEnum};
use serde::Serialize;

use crate::args::{check_kernel_work, parse_m, PlantArgs};
use crate::experiment::Experiment;
use crate::output::{print, write_atomic, write_json};
use crate::plots::simulate::{
    write_guard_plots, write_neural_plots, write_plots, Snapshots, SNAPSHOTS,
};
use crate::progress::Bar;
use crate::source::{model_dir, NeuralSource};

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
    /// Backstepping with the true parameters on the state of a boundary observer.
    OutputFeedback,
}

impl ControllerKind {
    /// The name used in reports (`exact`, `open-loop`, `adaptive`, `adaptive-neural`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Exact => "exact",
            Self::OpenLoop => "open-loop",
            Self::Adaptive => "adaptive",
            Self::AdaptiveNeural => "adaptive-neural",
            Self::OutputFeedback => "output-feedback",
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
    /// λ, μ, q of the plant; each overrides the config.
    #[command(flatten)]
    pub plant: PlantArgs,
    /// True couplings m1,m2,m3,m4 of the plant; overrides the config.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub m: Option<Vec<f64>>,
    /// Grid intervals N (dx = 1/N, 2 ≤ N ≤ 100000); overrides the config.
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
    /// output-feedback: standard deviation σ ≥ 0 of Gaussian noise on each sample of the
    /// measurement; overrides [observer] noise.
    #[arg(long, value_name = "SIGMA", allow_hyphen_values = true)]
    pub sensor_noise: Option<f64>,
    /// output-feedback: seed of the sensor noise; overrides [observer] seed.
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
}

impl SimulateArgs {
    /// The first flag given that only `adaptive-neural` reads.
    fn neural_flag(&self) -> Option<&'static str> {
        [
            ("--model", self.model.is_some()),
            ("--no-guard", self.no_guard),
            ("--guard-every", self.guard_every.is_some()),
            ("--guard-n-coarse", self.guard_n_coarse.is_some()),
            ("--guard-tolerance", self.guard_tolerance.is_some()),
            ("--allow-extrapolation", self.allow_extrapolation),
            ("--full-diagnostics", self.full_diagnostics),
        ]
        .into_iter()
        .find_map(|(flag, given)| given.then_some(flag))
    }

    /// The first flag given that only `output-feedback` reads.
    fn observer_flag(&self) -> Option<&'static str> {
        [
            ("--sensor", self.sensor.is_some()),
            ("--sensor-noise", self.sensor_noise.is_some()),
            ("--seed", self.seed.is_some()),
        ]
        .into_iter()
        .find_map(|(flag, given)| given.then_some(flag))
    }
}

/// Where a run that diverged stopped.
#[derive(Serialize)]
struct Diverged {
    time: f64,
    reason: String,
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
    /// Run and (neural runs) kernel-error evaluation: from the first step to this summary.
    wall_seconds: f64,
    /// The closed-loop run alone.
    run_seconds: f64,
    /// Neural runs: the after-the-run kernel-error evaluation.
    #[serde(skip_serializing_if = "Option::is_none")]
    evaluation_seconds: Option<f64>,
    /// Neural runs: where the kernel error was evaluated.
    #[serde(skip_serializing_if = "Option::is_none")]
    diagnostics: Option<Diagnostics>,
    m_true: &'a [Coefficient; 4],
    #[serde(skip_serializing_if = "Option::is_none")]
    m_hat_final: Option<[f64; 4]>,
    /// Output-feedback runs: where the observer's measurement is taken.
    #[serde(skip_serializing_if = "Option::is_none")]
    sensor: Option<&'a str>,
    /// Output-feedback runs: ‖ψ − ψ̂‖ + ‖φ − φ̂‖ at each time of `t`.
    #[serde(skip_serializing_if = "Option::is_none")]
    estimation_error: Option<&'a [f64]>,
    /// Neural runs: time average of the triangle mean of |α − α̂| + |β − β̂|.
    #[serde(skip_serializing_if = "Option::is_none")]
    kernel_error_mean: Option<f64>,
    /// Neural runs: (1/T)∫∫∫ (|α̃| + |β̃|) dξ dx dt (docs/metrics.md; = mean / 2).
    #[serde(skip_serializing_if = "Option::is_none")]
    kernel_error_integral: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    model: Option<String>,
    /// Guarded neural runs: checks, fallbacks and discrepancies.
    #[serde(skip_serializing_if = "Option::is_none")]
    guard: Option<GuardReport>,
    /// Present when the run stopped early; the trajectory ends at the last good sample.
    #[serde(skip_serializing_if = "Option::is_none")]
    diverged: Option<Diverged>,
    config: &'a Experiment,
}

/// The `diagnostics` object of `summary.json`.
#[derive(Serialize)]
struct Diagnostics {
    #[serde(flatten)]
    sampling: Sampling,
    /// Number of evaluated times.
    evaluations: usize,
}

/// Apply command-line overrides to the experiment and validate it.
pub fn experiment(args: &SimulateArgs) -> Result<Experiment> {
    let mut exp = match &args.config {
        Some(p) => Experiment::load(p)?,
        None => Experiment::default(),
    };
    exp.sim.plant = args.plant.apply_general(exp.sim.plant)?;
    if let Some(m) = &args.m {
        exp.sim.plant.m = parse_m(m)?.map(Coefficient::Constant);
    }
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
    if let Some(s) = args.max_steps {
        exp.sim.max_steps = s;
    }
    let guard = &mut exp.guard;
    guard.enabled &= !args.no_guard;
    guard.every = args.guard_every.unwrap_or(guard.every);
    guard.n_coarse = args.guard_n_coarse.unwrap_or(guard.n_coarse);
    guard.tolerance = args.guard_tolerance.or(guard.tolerance);
    guard.allow_extrapolation |= args.allow_extrapolation;
    let observer = &mut exp.observer;
    observer.sensor = args.sensor.unwrap_or(observer.sensor);
    observer.noise = args.sensor_noise.unwrap_or(observer.noise);
    observer.seed = args.seed.unwrap_or(observer.seed);
    exp.check()?;
    Ok(exp)
}

/// Run `backstep simulate`.
pub fn run(args: &SimulateArgs) -> Result<()> {
    let process = Instant::now();
    let exp = experiment(args)?;
    if let Some(flag) = args.neural_flag() {
        if args.controller != ControllerKind::AdaptiveNeural {
            bail!("{flag} is only read by --controller adaptive-neural");
        }
    }
    if let Some(flag) = args.observer_flag() {
        if args.controller != ControllerKind::OutputFeedback {
            bail!("{flag} is only read by --controller output-feedback");
        }
    }
    let sim = ClosedLoop::new(exp.sim.clone())?;
    let setup = sim.setup().clone();
    let plant = &exp.sim.plant;
    let family = plant.family();
    let adaptive = matches!(
        args.controller,
        ControllerKind::Adaptive | ControllerKind::AdaptiveNeural
    );
    if adaptive {
        check_kernel_work(exp.sim.steps(), exp.sim.n)?;
        let Some(theta) = plant.theta() else {
            bail!("the adaptive controller estimates constants θ_i in m_i(x) = θ_i g_i(x): write [sim.plant] m as four numbers and put the x-dependence in the shapes g");
        };
        if !ParamBounds::new(exp.adaptive.m_bar)?.contains(&theta) {
            eprintln!(
                "warning: the true m = {:?} lies outside the adaptive bound m̄ = {:?}; the estimates cannot reach it",
                theta, exp.adaptive.m_bar
            );
        }
    }
    let mut neural = match args.controller {
        ControllerKind::AdaptiveNeural => Some(NeuralSource::load(
            args.model.as_deref(),
            &family,
            setup.n,
            &exp.guard,
            &exp.adaptive.m_bar,
        )?),
        _ => None,
    };
    let name = args.controller.name();
    let steps = exp.sim.steps();
    let stride = (steps / SNAPSHOTS).max(1);
    let mut snaps = Snapshots::new(setup.n);
    let bar = Bar::new(
        steps as u64 + 1,
        "{bar:40} {pos}/{len} steps  t = {msg}  eta {eta}",
    );
    let start = Instant::now();

    // The controller borrows the operator; the block ends the borrow for the evaluation after.
    let (tr, outcome, gain_source) = {
        let source: Timed<Box<dyn GainSource + '_>> = Timed::new(match neural.as_mut() {
            Some(nn) => nn.source(),
            None if matches!(
                args.controller,
                ControllerKind::Exact | ControllerKind::OutputFeedback
            ) =>
            {
                Box::new(GeneralGains::actual(plant, setup.n)?)
            }
            None => Box::new(GeneralGains::known(plant, setup.n)?),
        });
        let gain_source = match args.controller {
            ControllerKind::OpenLoop => "none".to_string(),
            _ => source.name().to_string(),
        };
        let clock = source.clock();
        let mut controller: Box<dyn Controller + '_> = match args.controller {
            ControllerKind::OpenLoop => Box::new(OpenLoop),
            ControllerKind::Exact => {
                // The true couplings are the exact source's shapes (θ = 1).
                Box::new(ExactBackstepping::new(&setup, &[1.0; 4], source)?)
            }
            ControllerKind::Adaptive | ControllerKind::AdaptiveNeural => {
                Box::new(AdaptiveController::new(&setup, exp.adaptive, source)?)
            }
            ControllerKind::OutputFeedback => Box::new(OutputFeedback::new(
                &setup,
                plant,
                &[1.0; 4],
                source,
                &exp.observer,
            )?),
        };
        let (tr, outcome) =
            sim.clone()
                .with_kernel_clock(clock)
                .run_partial(controller.as_mut(), |k, t, state| {
                    if args.plots && (k % stride == 0 || k == steps) {
                        snaps.record(t, &state.psi, &state.phi);
                    }
                    if k % 20 == 0 {
                        bar.tick(k as u64, || format!("{t:.2}"));
                    }
                });
        (tr, outcome, gain_source)
    };
    bar.finish();
    let run_seconds = start.elapsed().as_secs_f64();
    let diverged = outcome.as_ref().err().map(|e| Diverged {
        time: match e {
            backstep::Error::Diverged { time, .. } => *time,
            _ => tr.t.last().copied().unwrap_or(0.0),
        },
        reason: e.to_string(),
    });

    let guard = neural.as_ref().and_then(NeuralSource::report);
    if let Some(g) = guard.as_ref().filter(|g| g.fallbacks > 0) {
        eprintln!(
            "warning: the guard used the numerical solver at {} of {} steps ({} outside the training box; largest discrepancy {:.3e}, tolerance {:.3e}); see \"guard\" in summary.json",
            g.fallbacks,
            tr.t.len(),
            g.domain_fallbacks,
            g.max_discrepancy,
            g.tolerance
        );
    }
    let evaluation = Instant::now();
    let sampling = if args.full_diagnostics {
        Sampling::full()
    } else {
        Sampling::thinned(steps, setup.n)
    };
    let kernel_error = match (neural.as_mut(), &diverged) {
        (Some(nn), None) => Some(kernel_errors_shown(
            &family,
            nn.neural_mut(),
            &tr.m_hat,
            sampling,
        )?),
        _ => None,
    };
    let evaluation_seconds = kernel_error
        .as_ref()
        .map(|_| evaluation.elapsed().as_secs_f64());
    let kernel_error_mean = kernel_error.as_ref().map(|e| e.time_average(&tr.t));

    let summary = Summary {
        controller: name,
        gain_source: &gain_source,
        n: setup.n,
        dt: setup.dt,
        steps,
        t_final: exp.sim.t_final,
        scheme: setup.scheme,
        t: &tr.t,
        norm: &tr.norm,
        u: &tr.u,
        final_norm: tr.norm.last().copied().unwrap_or(f64::NAN),
        kernel_seconds_total: tr.kernel_seconds_total(),
        wall_seconds: start.elapsed().as_secs_f64(),
        run_seconds,
        evaluation_seconds,
        diagnostics: kernel_error.as_ref().map(|e| Diagnostics {
            sampling: e.sampling,
            evaluations: e.index.len(),
        }),
        m_true: &plant.m,
        m_hat_final: tr.m_hat.last().copied(),
        sensor: (args.controller == ControllerKind::OutputFeedback)
            .then(|| exp.observer.sensor.name()),
        estimation_error: (!tr.estimation_error.is_empty()).then_some(&tr.estimation_error[..]),
        kernel_error_mean,
        kernel_error_integral: kernel_error_mean.map(|e| e / 2.0),
        model: neural
            .as_ref()
            .map(|_| model_dir(args.model.as_deref()).display().to_string()),
        guard,
        diverged,
        config: &exp,
    };
    let files = Instant::now();
    write_json(&args.out.join("summary.json"), &summary)?;
    let per_step = kernel_error.as_ref().map(|e| e.per_step(tr.t.len()));
    let guard_steps = neural
        .as_ref()
        .and_then(NeuralSource::guard)
        .map(|g| g.steps());
    write_atomic(
        &args.out.join("trajectory.csv"),
        trajectory_csv(&tr, per_step.as_deref(), guard_steps).as_bytes(),
    )?;
    if let Err(e) = outcome {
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
        let guarded = neural.as_ref().and_then(NeuralSource::guard).is_some();
        let count = figure_count(adaptive, kernel_error.is_some(), guarded);
        let bar = Bar::new(count, "{bar:40} {pos}/{len} figures  {msg}");
        let mut done = |name: &str| bar.inc(|| name.to_string());
        match neural.as_mut() {
            Some(nn) => {
                let name = if guarded { "guarded neural" } else { "neural" };
                let mut applied =
                    |k: usize, g: &mut backstep::Gains| nn.applied(k, &tr.m_hat[k], g);
                write_plots(
                    &args.out,
                    &exp,
                    &tr,
                    &snaps,
                    (name, &mut applied),
                    &mut done,
                )?;
                if let Some(err) = kernel_error.as_ref() {
                    write_neural_plots(&args.out, &family, nn.neural_mut(), &tr, err, &mut done)?;
                }
                if guarded {
                    // The same run with the operator alone, for the comparison figure.
                    let bare = nn.neural_mut().clone();
                    let mut c = AdaptiveController::new(&setup, exp.adaptive, bare)?;
                    let (tr_bare, _) = sim.run_partial(&mut c, |_, _, _| {});
                    if let Some(g) = nn.guard() {
                        write_guard_plots(&args.out, g, &tr, &tr_bare, &mut done)?;
                    }
                }
            }
            None => {
                let mut numerical = GeneralGains::known(plant, setup.n)?;
                let mut applied = |k: usize, g: &mut backstep::Gains| {
                    numerical.gains(&tr.m_hat[k], g).map_err(Into::into)
                };
                write_plots(
                    &args.out,
                    &exp,
                    &tr,
                    &snaps,
                    ("numerical", &mut applied),
                    &mut done,
                )?;
            }
        }
        bar.finish();
    }
    let figures_seconds = args.plots.then(|| figures.elapsed().as_secs_f64());

    // The printed wall time is the whole command's, the same as the total of the time line.
    let total = process.elapsed().as_secs_f64();
    let mut text = format!(
        "{name}: N = {}, dt = {}, {} steps, ‖ψ‖+‖φ‖: {:.3e} → {:.3e}, kernel time {:.3} s, wall {:.2} s\n",
        setup.n,
        setup.dt,
        steps,
        tr.norm[0],
        summary.final_norm,
        summary.kernel_seconds_total,
        total
    );
    if let Some(m) = summary.m_hat_final {
        let truth = plant
            .theta()
            .map_or_else(|| format!("{:?}", plant.m), |t| format!("{t:?}"));
        let _ = writeln!(text, "m̂(T) = {:.4?}  (true m = {truth})", m);
    }
    if let Some(e) = kernel_error_mean {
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
            run_seconds,
            evaluation_seconds,
            files_seconds,
            figures_seconds,
            total
        )
    );
    let _ = writeln!(text, "wrote {}", args.out.display());
    print(&text)
}

/// [`kernel_errors_observed`] with a progress bar (shown once the work takes a second).
fn kernel_errors_shown(
    family: &PlantFamily,
    neural: &NeuralGains,
    m_hat: &[[f64; 4]],
    sampling: Sampling,
) -> Result<KernelErrors> {
    let bar = Bar::new(
        m_hat.len() as u64,
        "{bar:40} {pos}/{len} kernel-error evaluations  eta {eta}",
    );
    let values = kernel_errors_observed(family, neural, m_hat, sampling, |k, _| {
        if k % 20 == 0 {
            bar.tick(k as u64 + 1, String::new);
        }
    })?;
    bar.finish();
    Ok(values)
}

/// The figures `simulate --plots` writes: ψ and φ (transient, whole run, surface), norm and
/// control; m̂ and the two gains plots for adaptive runs; the kernel error and six kernel maps
/// for neural ones; the guard's discrepancies and the norm without the guard for guarded ones.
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

/// `trajectory.csv`: one row per sample; guarded runs add `guard_discrepancy` (empty where
/// the step was not checked) and `fallback` (`none`, `check` or `domain`).
fn trajectory_csv(
    tr: &Trajectory,
    kernel_error: Option<&[f64]>,
    guard: Option<&[GuardStep]>,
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
    if kernel_error.is_some() {
        s.push_str(",kernel_error");
    }
    if guard.is_some() {
        s.push_str(",guard_discrepancy,fallback");
    }
    s.push('\n');
    for k in 0..tr.t.len() {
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
        s.push('\n');
    }
    s
}
