//! One closed-loop run: a checked [`RunSpec`] in, a [`RunResult`] out, and its
//! serialisable [`Summary`] (the keys of `summary.json` and of the dict `backstep.simulate`
//! returns).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Result};
use backstep::kernel::Canonical;
use backstep::plant::{Coefficient, VaryingFamily};
use backstep::sim::{ClosedLoop, PlantState, Trajectory};
use backstep::transport::Scheme;
use backstep_neural::guard::{GuardReport, GuardStep};
use backstep_neural::metrics::{kernel_errors_observed, KernelErrors, Sampling};
use serde::Serialize;

use crate::controllers::{Built, Checking, Held};
use crate::nonlinear::Quantity;
use crate::source::{control_kernel_model_dir, model_dir, ControlKernelOperator, NeuralSource};
use crate::{ControllerKind, Experiment, Overrides, PlantKind, Spelling};
use backstep::nonlinear::NonlinearRecord;
use backstep::Theta;

/// A run that can start: the controller, its validated experiment and the settings that are
/// not part of the file.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// The controller.
    pub controller: ControllerKind,
    /// The experiment with the overrides applied, validated.
    pub experiment: Experiment,
    /// Its closed loop: the setup and the true plant, compiled once.
    pub sim: ClosedLoop,
    /// `adaptive-neural`: the operator's folder (`None`: the bundled one).
    pub model: Option<PathBuf>,
    /// `adaptive-neural`: the kernel error at every step on the whole triangle.
    pub full_diagnostics: bool,
    /// Every `save_every`-th sample (and the last) is kept in the outputs.
    pub save_every: usize,
    /// Notes for the user that do not stop the run (the true m outside the adaptive bound).
    pub warnings: Vec<String>,
    /// The plant the loop closes on.
    pub plant_kind: PlantKind,
}

impl RunSpec {
    /// `base` with `overrides` applied, checked for `controller`: settings it does not read
    /// are refused (named as `spelling` names them), then the controller's own checks run
    /// ([`crate::ControllerDef::check`]: the kernel work of adaptive runs is bounded, their
    /// true couplings must be constants θ behind known shapes, …).
    pub fn new(
        controller: ControllerKind,
        base: Experiment,
        overrides: &Overrides,
        spelling: Spelling,
    ) -> Result<Self> {
        overrides.check_for(controller, spelling)?;
        let experiment = overrides.applied(base)?;
        check_reflection(controller, &experiment, spelling)?;
        // The loop checks [sim] and compiles the plant, once for the whole run.
        let sim = ClosedLoop::new(experiment.sim.clone())?.with_actuator(experiment.actuator)?;
        experiment.check_controllers()?;
        let mut warnings = Vec::new();
        let (t_final, horizon) = (experiment.sim.t_final, experiment.sim.horizon());
        if (horizon - t_final).abs() > HORIZON_ROUNDING * t_final {
            warnings.push(format!(
                "t_final = {t_final} is not a whole number of steps dt = {}: the run stops at t = {horizon} ({} steps)",
                experiment.sim.dt,
                experiment.sim.steps()
            ));
        }
        let cx = Checking {
            experiment: &experiment,
            sim: &sim,
            overrides,
        };
        controller.def().check(&cx, &mut warnings)?;
        let plant_kind = overrides.plant_kind.unwrap_or_default();
        if plant_kind == PlantKind::Nonlinear {
            let Some(model) = &experiment.model else {
                bail!("the nonlinear plant is the PDE of a [model] table, and this experiment has none: see experiments/traffic-arz.toml or experiments/channel-saint-venant.toml");
            };
            model.check_work(experiment.sim.t_final)?;
        }
        let samples = experiment.sim.steps() + 1;
        let save_every = match overrides.save_every {
            Some(0) => bail!("save_every must be at least 1 (1 keeps every sample)"),
            Some(k) => k,
            None => samples.div_ceil(MAX_SAVED),
        };
        let saved = samples.div_ceil(save_every);
        if saved > MAX_SAVED {
            warnings.push(format!(
                "saving {saved} of the {samples} samples writes about {} of summary and trajectory; keep fewer with a larger save_every",
                backstep::grid::human_bytes(BYTES_PER_SAMPLE * saved as f64)
            ));
        }
        Ok(Self {
            controller,
            experiment,
            sim,
            save_every,
            model: overrides.model.clone(),
            full_diagnostics: overrides.full_diagnostics,
            warnings,
            plant_kind,
        })
    }
}

/// Refuse a proximal reflection that `controller` does not know of, a kept reflection
/// outside the `exact` law, and a sensor delay for a controller without a sensor.
fn check_reflection(
    controller: ControllerKind,
    experiment: &Experiment,
    spelling: Spelling,
) -> Result<()> {
    let given = |keyword: &str, flag: &str, v: f64| match spelling {
        Spelling::Flag => format!("{flag} {v}"),
        Spelling::Keyword => format!("{keyword}={v}"),
    };
    let rho_tilde = experiment.design.keep_reflection;
    if rho_tilde != 0.0 && controller != ControllerKind::Exact {
        bail!(
            "{} is only read by {} (the other controllers cancel no reflection)",
            given("keep_reflection", "--keep-reflection", rho_tilde),
            spelling.setting("controller=\"exact\"", "--controller exact"),
        );
    }
    let sensor_delay = experiment.actuator.sensor_delay;
    let measures = matches!(
        controller,
        ControllerKind::OutputFeedback
            | ControllerKind::AdaptiveOutputFeedback
            | ControllerKind::AdaptiveOutputFeedbackNeural
    );
    if sensor_delay != 0.0 && !measures {
        bail!(
            "{} is only read by the output-feedback controllers ({}): {} measures the whole state",
            given("sensor_delay", "--sensor-delay", sensor_delay),
            match spelling {
                Spelling::Flag => "--controller output-feedback, adaptive-output-feedback, adaptive-output-feedback-neural",
                Spelling::Keyword => "controller=\"output-feedback\", \"adaptive-output-feedback\", \"adaptive-output-feedback-neural\"",
            },
            match spelling {
                Spelling::Flag => format!("--controller {}", controller.name()),
                Spelling::Keyword => format!("controller=\"{}\"", controller.name()),
            },
        );
    }
    let rho = experiment.sim.plant.reflection;
    let knows = matches!(
        controller,
        ControllerKind::Exact | ControllerKind::OpenLoop | ControllerKind::Proportional
    );
    if rho != 0.0 && !knows {
        bail!(
            "{}: {} does not support a plant with a proximal reflection yet; use exact, proportional or open-loop",
            given("reflection", "--reflection", rho),
            match spelling {
                Spelling::Flag => format!("--controller {}", controller.name()),
                Spelling::Keyword => format!("controller=\"{}\"", controller.name()),
            },
        );
    }
    Ok(())
}

/// Samples the outputs keep by default; longer runs keep every K-th (K the smallest stride
/// that keeps at most this many), and a stride that keeps more is warned about.
pub const MAX_SAVED: usize = 100_000;

/// About what one saved sample costs in `summary.json` and `trajectory.csv`.
const BYTES_PER_SAMPLE: f64 = 200.0;

/// Largest relative change of the horizon T by rounding T/dt to whole steps that passes
/// without a warning.
pub const HORIZON_ROUNDING: f64 = 1e-9;

/// Where a run that diverged stopped.
#[derive(Debug, Clone, Serialize)]
pub struct Diverged {
    /// The time of the failure.
    pub time: f64,
    /// What failed.
    pub reason: String,
}

/// Everything a run produced.
#[derive(Debug)]
pub struct RunResult {
    /// What was run.
    pub spec: RunSpec,
    /// The plant family of the experiment (what the gains are for).
    pub family: VaryingFamily,
    /// Where the gains came from (`numerical`, `neural`, `guarded neural`, `none`).
    pub gain_source: String,
    /// The records, up to the failure if the run stopped early.
    pub trajectory: Trajectory,
    /// The failure that stopped the run early, if any.
    pub failure: Option<backstep::Error>,
    /// `adaptive-neural`: the operator (bare or guarded), for the guard's log and the figures.
    pub neural: Option<NeuralSource>,
    /// `adaptive-output-feedback-neural`: the control-kernel operator (bare or guarded).
    pub control_kernel: Option<ControlKernelOperator>,
    /// `adaptive-neural` runs that did not fail: the kernel error along the estimates.
    pub kernel_error: Option<KernelErrors>,
    /// `adaptive-output-feedback`: the true plant's canonical form (ρ, θ, κ), for comparison.
    pub canonical: Option<Canonical>,
    /// The closed-loop run alone.
    pub run_seconds: f64,
    /// The kernel-error evaluation after the run.
    pub evaluation_seconds: Option<f64>,
    /// Run and evaluation.
    pub wall_seconds: f64,
    /// `--plant nonlinear`: the PDE's records in physical units.
    pub nonlinear: Option<NonlinearRun>,
}

/// What a run on the nonlinear plant records besides the trajectory.
#[derive(Debug, Clone)]
pub struct NonlinearRun {
    /// The cell centres (m).
    pub x: Vec<f64>,
    /// The equilibrium's physical fields at the cell centres (SI).
    pub equilibrium: Vec<[f64; 2]>,
    /// Deviation, actuation and field snapshots (SI).
    pub records: NonlinearRecord,
}

/// Run `spec`. `on_step(k, t_k, state)` sees every sample (progress bars, snapshots),
/// `on_evaluation(k, total)` the kernel-error evaluation of neural runs. Setup errors (a
/// model that does not fit, a grid the solver refuses, a first step that fails) are errors;
/// a run that fails part way returns its records up to the failure, with
/// [`RunResult::failure`] set.
pub fn run(
    spec: &RunSpec,
    on_step: &mut dyn FnMut(usize, f64, &PlantState),
    on_evaluation: &mut dyn FnMut(usize, usize),
) -> Result<RunResult> {
    let exp = &spec.experiment;
    let sim = &spec.sim;
    let plant = &exp.sim.plant;
    let family = plant.family();
    let def = spec.controller.def();
    let mut held = Held::default();
    def.prepare(spec, &mut held)?;
    let start = Instant::now();
    // The controller may borrow what it holds; the block ends the borrow for the evaluation
    // after.
    let (trajectory, outcome, gain_source, nonlinear) = {
        // Each controller builds the gain source it reads, from the loop's setup.
        let Built {
            mut controller,
            clock,
            gain_source,
        } = def.build(spec, &mut held)?;
        let sim = sim.clone().with_kernel_clock(clock);
        match (spec.plant_kind, &exp.model) {
            (PlantKind::Nonlinear, Some(model)) => {
                let steps = exp.sim.steps();
                let every = (steps / FIELD_SNAPSHOTS).max(1);
                let mut plant = model.plant(exp.sim.n, exp.sim.dt, !def.actuates(), every)?;
                let initial = plant.state()?;
                let (tr, outcome) =
                    sim.run_partial_on(plant.stepper(), initial, controller.as_mut(), |k, t, s| {
                        on_step(k, t, s)
                    });
                let x = plant.x();
                let run = NonlinearRun {
                    equilibrium: x.iter().map(|&x| model.equilibrium_fields(x)).collect(),
                    x,
                    records: plant.into_records(),
                };
                (tr, outcome, gain_source, Some(run))
            }
            // The linearisation of a model starts from the model's initial wave, in Riemann
            // variables, so that it compares with the nonlinear run.
            (PlantKind::Linear, Some(model)) => {
                let initial = model
                    .plant(exp.sim.n, exp.sim.dt, false, usize::MAX)?
                    .state()?;
                let mut plant = exp.sim.plant_sim_with(sim.plant())?;
                let (tr, outcome) =
                    sim.run_partial_on(&mut plant, initial, controller.as_mut(), |k, t, s| {
                        on_step(k, t, s)
                    });
                (tr, outcome, gain_source, None)
            }
            _ => {
                let (tr, outcome) =
                    sim.run_partial(controller.as_mut(), |k, t, state| on_step(k, t, state));
                (tr, outcome, gain_source, None)
            }
        }
    };
    let run_seconds = start.elapsed().as_secs_f64();
    let failure = outcome.err();
    if let Some(e) = failure.as_ref().filter(|_| trajectory.t.is_empty()) {
        // Nothing was recorded: the controller could not take its first step (a grid too
        // coarse for its gains, say). A setup error, not a run that failed part way.
        return Err(anyhow::Error::from(e.clone()));
    }
    let evaluation = Instant::now();
    let sampling = if spec.full_diagnostics {
        Sampling::full()
    } else {
        Sampling::thinned(exp.sim.steps(), sim.setup().n)
    };
    let kernel_error = match (held.neural.as_mut(), &failure) {
        (Some(nn), None) => Some(kernel_errors_observed(
            &family,
            nn.neural_mut(),
            &trajectory.m_hat,
            sampling,
            &mut *on_evaluation,
        )?),
        _ => None,
    };
    let evaluation_seconds = kernel_error
        .as_ref()
        .map(|_| evaluation.elapsed().as_secs_f64());
    def.finish(spec, &mut held)?;
    let Held {
        neural,
        control_kernel,
        canonical,
    } = held;
    Ok(RunResult {
        spec: spec.clone(),
        family,
        gain_source,
        trajectory,
        failure,
        neural,
        control_kernel,
        kernel_error,
        canonical,
        run_seconds,
        evaluation_seconds,
        wall_seconds: start.elapsed().as_secs_f64(),
        nonlinear,
    })
}

/// Field snapshots a nonlinear run keeps (every K-th sample, K the smallest that keeps at most
/// this many, and the last).
pub const FIELD_SNAPSHOTS: usize = 400;

/// The `diagnostics` object of a summary: how the kernel error was sampled.
#[derive(Debug, Serialize)]
pub struct Diagnostics {
    #[serde(flatten)]
    sampling: Sampling,
    /// Number of evaluated times.
    evaluations: usize,
}

/// The summary of a run; every key is documented in `docs/outputs.md`.
#[derive(Debug, Serialize)]
pub struct Summary<'a> {
    controller: &'static str,
    gain_source: &'a str,
    n: usize,
    dt: f64,
    steps: usize,
    t_final: f64,
    horizon: f64,
    scheme: Scheme,
    save_every: usize,
    t: Vec<f64>,
    norm: Vec<f64>,
    u: Vec<f64>,
    final_norm: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    growth_rate: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    growth_window: Option<[f64; 2]>,
    actuator: ActuatorSummary,
    kernel_seconds_total: f64,
    wall_seconds: f64,
    run_seconds: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    evaluation_seconds: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    diagnostics: Option<Diagnostics>,
    m_true: &'a [Coefficient; 4],
    #[serde(skip_serializing_if = "Option::is_none")]
    m_hat_final: Option<Theta>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) sensor: Option<&'static str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    estimator: Option<&'static str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rho_hat: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    prediction_error: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    theta_hat: Option<&'a [f64]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    kappa_hat: Option<&'a [f64]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rho: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    theta: Option<&'a [f64]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    kappa: Option<&'a [f64]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    estimation_error: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    kernel_error_mean: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    kernel_error_integral: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    model: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    guard: Option<GuardReport>,
    #[serde(skip_serializing_if = "Option::is_none")]
    diverged: Option<Diverged>,
    #[serde(skip_serializing_if = "Option::is_none")]
    plant: Option<&'static str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    deviation: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    actuation: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) nonlinear: Option<NonlinearSummary>,
    /// The keys a controller adds ([`crate::ControllerDef::summarize`]).
    #[serde(flatten)]
    extra: serde_json::Map<String, serde_json::Value>,
    config: &'a Experiment,
}

impl Summary<'_> {
    /// Add the key `key` (one no other summary has).
    pub fn insert(&mut self, key: &str, value: serde_json::Value) {
        self.extra.insert(key.to_string(), value);
    }
}

/// The `actuator` object of a summary: the settings that shape the input and what they did,
/// as fractions of the control steps t_k, k = 0..=steps.
#[derive(Debug, Serialize)]
pub struct ActuatorSummary {
    /// The input delay δ.
    delay: f64,
    /// The measurement's delay δ_s (output feedback).
    sensor_delay: f64,
    /// The hold period H (0: none, U updated at every step).
    hold: f64,
    /// `periodic` or `event`.
    trigger: &'static str,
    /// Steps where |U| was cut to the saturation.
    saturated_fraction: f64,
    /// Steps where the step of U was cut to R dt.
    rate_limited_fraction: f64,
    /// Updates of the held value (every step without a hold).
    events: usize,
    /// Shortest time between two updates (H with a periodic hold, dt without).
    min_event_interval: Option<f64>,
}

/// The `nonlinear` object of a summary: the model and the units of its outputs.
#[derive(Debug, Serialize)]
pub struct NonlinearSummary {
    model: &'static str,
    cells: usize,
    actuation: &'static str,
    quantities: [Quantity; 3],
    final_deviation: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) sensor: Option<&'static str>,
}

impl RunResult {
    /// The controller's name.
    pub fn name(&self) -> &'static str {
        self.spec.controller.name()
    }

    /// Where a failed run stopped.
    pub fn diverged(&self) -> Option<Diverged> {
        self.failure.as_ref().map(|e| Diverged {
            time: match e {
                backstep::Error::Diverged { time, .. } => *time,
                _ => self.trajectory.t.last().copied().unwrap_or(0.0),
            },
            reason: e.to_string(),
        })
    }

    /// The time average of the triangle mean of |α − α̂| + |β − β̂| (neural runs).
    pub fn kernel_error_mean(&self) -> Option<f64> {
        self.kernel_error
            .as_ref()
            .map(|e| e.time_average(&self.trajectory.t))
    }

    /// The guard's per-step log (guarded neural runs).
    pub fn guard_steps(&self) -> Option<&[GuardStep]> {
        self.neural
            .as_ref()
            .and_then(NeuralSource::guard)
            .map(|g| g.steps())
    }

    /// The guard's per-step log of either operator, gains or control kernel (guarded runs).
    pub fn guard_log(&self) -> Option<&[GuardStep]> {
        match &self.control_kernel {
            Some(op) => op.steps(),
            None => self.guard_steps(),
        }
    }

    /// The guard's summary (guarded neural runs).
    pub fn guard_report(&self) -> Option<GuardReport> {
        match &self.control_kernel {
            Some(op) => op.report(),
            None => self.neural.as_ref().and_then(NeuralSource::report),
        }
    }

    /// The operator's folder (neural runs).
    pub fn model_dir(&self) -> Option<PathBuf> {
        let model = self.spec.model.as_deref();
        match (&self.neural, &self.control_kernel) {
            (Some(_), _) => Some(model_dir(model)),
            (_, Some(_)) => Some(control_kernel_model_dir(model)),
            _ => None,
        }
    }

    /// The warning to print when the guard fell back to the numerical solver.
    pub fn fallback_warning(&self) -> Option<String> {
        let g = self.guard_report().filter(|g| g.fallbacks > 0)?;
        Some(format!(
            "the guard used the numerical solver at {} of {} steps ({} outside the training box; largest discrepancy {:.3e}, tolerance {:.3e}); see \"guard\" in summary.json",
            g.fallbacks,
            self.trajectory.t.len(),
            g.domain_fallbacks,
            g.max_discrepancy,
            g.tolerance
        ))
    }

    /// The indices of the saved samples: every `save_every`-th and the last.
    pub fn saved(&self) -> Vec<usize> {
        let len = self.trajectory.t.len();
        let mut k: Vec<usize> = (0..len).step_by(self.spec.save_every.max(1)).collect();
        if len > 0 && k.last() != Some(&(len - 1)) {
            k.push(len - 1);
        }
        k
    }

    /// The summary (`summary.json`).
    pub fn summary(&self) -> Summary<'_> {
        let saved = self.saved();
        let pick = |v: &[f64]| -> Vec<f64> { saved.iter().map(|&k| v[k]).collect() };
        // The plant's own records may stop one sample short of a failed run's.
        let pick_some =
            |v: &[f64]| -> Vec<f64> { saved.iter().filter_map(|&k| v.get(k).copied()).collect() };
        let exp = &self.spec.experiment;
        let tr = &self.trajectory;
        let kernel_error_mean = self.kernel_error_mean();
        let def = self.spec.controller.def();
        let canonical = self.canonical.as_ref();
        let estimated = |v: &'_ [f64]| (!tr.rho_hat.is_empty()).then(|| pick(v));
        let mut summary = Summary {
            controller: self.name(),
            gain_source: &self.gain_source,
            n: exp.sim.n,
            dt: exp.sim.dt,
            steps: exp.sim.steps(),
            t_final: exp.sim.t_final,
            horizon: exp.sim.horizon(),
            scheme: exp.sim.scheme,
            save_every: self.spec.save_every,
            t: pick(&tr.t),
            norm: pick(&tr.norm),
            u: pick(&tr.u),
            final_norm: tr.norm.last().copied().unwrap_or(f64::NAN),
            growth_rate: tr.growth_rate().map(|g| g.0),
            growth_window: tr.growth_rate().map(|g| g.1),
            actuator: ActuatorSummary {
                delay: exp.actuator.delay,
                sensor_delay: exp.actuator.sensor_delay,
                hold: exp.actuator.hold,
                trigger: exp.actuator.trigger.kind.name(),
                saturated_fraction: tr.actuator.saturated_fraction(),
                rate_limited_fraction: tr.actuator.rate_limited_fraction(),
                events: tr.actuator.events,
                min_event_interval: tr.actuator.min_event_interval,
            },
            kernel_seconds_total: tr.kernel_seconds_total(),
            wall_seconds: self.wall_seconds,
            run_seconds: self.run_seconds,
            evaluation_seconds: self.evaluation_seconds,
            diagnostics: self.kernel_error.as_ref().map(|e| Diagnostics {
                sampling: e.sampling,
                evaluations: e.index.len(),
            }),
            m_true: &exp.sim.plant.m,
            m_hat_final: tr.m_hat.last().copied(),
            sensor: None,
            estimator: canonical.map(|_| exp.adaptive_output.estimator.name()),
            rho_hat: estimated(&tr.rho_hat),
            prediction_error: estimated(&tr.prediction_error),
            theta_hat: canonical.map(|_| &tr.theta_hat[..]),
            kappa_hat: canonical.map(|_| &tr.kappa_hat[..]),
            rho: canonical.map(|c| c.rho),
            theta: canonical.map(|c| &c.theta[..]),
            kappa: canonical.map(|c| &c.kappa[..]),
            estimation_error: (!tr.estimation_error.is_empty()).then(|| pick(&tr.estimation_error)),
            kernel_error_mean,
            kernel_error_integral: kernel_error_mean.map(|e| e / 2.0),
            model: self.model_dir().map(|d| d.display().to_string()),
            guard: self.guard_report(),
            diverged: self.diverged(),
            plant: self.nonlinear.as_ref().map(|_| PlantKind::Nonlinear.name()),
            deviation: self
                .nonlinear
                .as_ref()
                .map(|n| pick_some(&n.records.deviation)),
            actuation: self.nonlinear.as_ref().and_then(|n| {
                let factor = exp.model.as_ref()?.quantities()[2].factor;
                let a: Vec<f64> = n.records.actuation.iter().map(|v| v * factor).collect();
                Some(pick_some(&a))
            }),
            nonlinear: self.nonlinear.as_ref().and_then(|n| {
                let model = exp.model.as_ref()?;
                Some(NonlinearSummary {
                    model: model.kind.name(),
                    cells: model.cells,
                    actuation: if def.actuates() {
                        model.actuation.name()
                    } else {
                        "equilibrium"
                    },
                    quantities: model.quantities(),
                    final_deviation: n.records.deviation.last().copied().unwrap_or(f64::NAN),
                    sensor: None,
                })
            }),
            extra: serde_json::Map::new(),
            config: exp,
        };
        def.summarize(self, &mut summary);
        summary
    }
}
