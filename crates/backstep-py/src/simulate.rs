//! `backstep.simulate`: the closed loop of `backstep simulate`, returned as numpy arrays.

use std::ffi::CString;
use std::path::PathBuf;
use std::time::Instant;

use backstep::adaptive::AdaptiveController;
use backstep::kernel::Sensor;
use backstep::sim::{
    ClosedLoop, Controller, ExactBackstepping, OpenLoop, OutputFeedback, Trajectory,
};
use backstep::transport::Scheme;
use backstep::{Coefficient, GainSource, GeneralGains, ParamBounds, Timed};
use backstep_neural::guard::{Fallback, GuardReport};
use backstep_neural::metrics::{kernel_errors, KernelErrors, Sampling};
use pyo3::exceptions::{PyUserWarning, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

use crate::arrays::{four, rows, vec1};
use crate::errors::{one_line, DivergedError, IntoPy};
use crate::experiment::Experiment;
use crate::operator::model_dir;
use crate::source::NeuralSource;

/// The controllers, by their command-line names.
pub const CONTROLLERS: [&str; 5] = [
    "adaptive",
    "adaptive-neural",
    "exact",
    "open-loop",
    "output-feedback",
];

/// Keyword overrides of the experiment, as `backstep simulate`'s flags.
#[derive(Debug, Default)]
struct Overrides {
    lam: Option<f64>,
    mu: Option<f64>,
    q: Option<f64>,
    m: Option<[f64; 4]>,
    n: Option<usize>,
    dt: Option<f64>,
    t_final: Option<f64>,
    scheme: Option<Scheme>,
    max_steps: Option<usize>,
    guard: Option<bool>,
    guard_every: Option<usize>,
    guard_n_coarse: Option<usize>,
    guard_tolerance: Option<f64>,
    allow_extrapolation: bool,
    sensor: Option<Sensor>,
    sensor_noise: Option<f64>,
    seed: Option<u64>,
}

impl Overrides {
    /// Apply to `exp` and validate it, as the command line does.
    fn apply(&self, mut exp: Experiment) -> anyhow::Result<Experiment> {
        let plant = &mut exp.sim.plant;
        backstep::KnownPlant {
            lambda: self.lam.unwrap_or(1.0),
            mu: self.mu.unwrap_or(1.0),
            q: self.q.unwrap_or(plant.q),
        }
        .check()?;
        if let Some(v) = self.lam {
            plant.lambda = v.into();
        }
        if let Some(v) = self.mu {
            plant.mu = v.into();
        }
        if let Some(v) = self.q {
            plant.q = v;
        }
        if let Some(m) = self.m {
            plant.m = m.map(Coefficient::Constant);
        }
        if let Some(n) = self.n {
            exp.sim.n = n;
        }
        if let Some(dt) = self.dt {
            exp.sim.dt = dt;
        }
        if let Some(t) = self.t_final {
            exp.sim.t_final = t;
        }
        if let Some(s) = self.scheme {
            exp.sim.scheme = s;
        }
        if let Some(s) = self.max_steps {
            exp.sim.max_steps = s;
        }
        let guard = &mut exp.guard;
        guard.enabled = self.guard.unwrap_or(guard.enabled);
        guard.every = self.guard_every.unwrap_or(guard.every);
        guard.n_coarse = self.guard_n_coarse.unwrap_or(guard.n_coarse);
        guard.tolerance = self.guard_tolerance.or(guard.tolerance);
        guard.allow_extrapolation |= self.allow_extrapolation;
        let observer = &mut exp.observer;
        observer.sensor = self.sensor.unwrap_or(observer.sensor);
        observer.noise = self.sensor_noise.unwrap_or(observer.noise);
        observer.seed = self.seed.unwrap_or(observer.seed);
        exp.check()?;
        Ok(exp)
    }
}

/// ψ and φ every `stride` steps and at the end.
#[derive(Debug, Default)]
struct Snapshots {
    t: Vec<f64>,
    psi: Vec<f64>,
    phi: Vec<f64>,
}

/// Everything a run produced.
struct Run {
    exp: Experiment,
    controller: &'static str,
    gain_source: String,
    tr: Trajectory,
    snaps: Snapshots,
    failure: Option<anyhow::Error>,
    run_seconds: f64,
    wall_seconds: f64,
    evaluation_seconds: Option<f64>,
    kernel_error: Option<KernelErrors>,
    guard: Option<GuardReport>,
    /// Per step: the guard's discrepancy (NaN if not checked) and fallback (`none`, `check`,
    /// `domain`).
    guard_steps: Option<(Vec<f64>, Vec<&'static str>)>,
    model: Option<PathBuf>,
}

fn controller_name(name: &str) -> anyhow::Result<&'static str> {
    CONTROLLERS
        .iter()
        .copied()
        .find(|c| *c == name)
        .ok_or_else(|| {
            anyhow::anyhow!(
                "unknown controller {name:?}: use one of {}",
                CONTROLLERS.join(", ")
            )
        })
}

/// The closed loop of `backstep simulate --controller NAME`, without files.
fn run(
    name: &'static str,
    exp: Experiment,
    model: Option<PathBuf>,
    snapshots: usize,
    full_diagnostics: bool,
) -> anyhow::Result<Run> {
    if model.is_some() && name != "adaptive-neural" {
        anyhow::bail!("model is only read by controller=\"adaptive-neural\"");
    }
    let sim = ClosedLoop::new(exp.sim.clone())?;
    let setup = sim.setup().clone();
    let plant = &exp.sim.plant;
    let family = plant.family();
    let mut neural = match name {
        "adaptive-neural" => Some(NeuralSource::load(
            model.as_deref(),
            &family,
            setup.n,
            &exp.guard,
            &exp.adaptive.m_bar,
        )?),
        _ => None,
    };
    let steps = exp.sim.steps();
    let stride = steps.checked_div(snapshots).unwrap_or(1).max(1);
    let mut snaps = Snapshots::default();
    let start = Instant::now();
    let (tr, outcome, gain_source) = {
        let source: Timed<Box<dyn GainSource + '_>> = Timed::new(match neural.as_mut() {
            Some(nn) => nn.source(),
            None if matches!(name, "exact" | "output-feedback") => {
                Box::new(GeneralGains::actual(plant, setup.n)?)
            }
            None => Box::new(GeneralGains::known(plant, setup.n)?),
        });
        let gain_source = match name {
            "open-loop" => "none".to_string(),
            _ => source.name().to_string(),
        };
        let clock = source.clock();
        let mut controller: Box<dyn Controller + '_> = match name {
            "open-loop" => Box::new(OpenLoop),
            // The true couplings are the exact source's shapes (θ = 1).
            "exact" => Box::new(ExactBackstepping::new(&setup, &[1.0; 4], source)?),
            "output-feedback" => Box::new(OutputFeedback::new(
                &setup,
                plant,
                &[1.0; 4],
                source,
                &exp.observer,
            )?),
            _ => Box::new(AdaptiveController::new(&setup, exp.adaptive, source)?),
        };
        let (tr, outcome) =
            sim.with_kernel_clock(clock)
                .run_partial(controller.as_mut(), |k, t, state| {
                    if snapshots > 0 && (k % stride == 0 || k == steps) {
                        snaps.t.push(t);
                        snaps.psi.extend_from_slice(&state.psi);
                        snaps.phi.extend_from_slice(&state.phi);
                    }
                });
        (tr, outcome, gain_source)
    };
    let run_seconds = start.elapsed().as_secs_f64();
    let failure = outcome.err().map(anyhow::Error::from);
    let evaluation = Instant::now();
    let sampling = if full_diagnostics {
        Sampling::full()
    } else {
        Sampling::thinned(steps, setup.n)
    };
    let kernel_error = match (neural.as_mut(), &failure) {
        (Some(nn), None) => Some(kernel_errors(
            &family,
            nn.neural_mut(),
            &tr.m_hat,
            sampling,
        )?),
        _ => None,
    };
    let guard = neural.as_ref().and_then(NeuralSource::report);
    let guard_steps = neural.as_ref().and_then(NeuralSource::guard).map(|g| {
        let steps = g.steps();
        (
            steps
                .iter()
                .map(|s| s.discrepancy.unwrap_or(f64::NAN))
                .collect(),
            steps
                .iter()
                .map(|s| match s.fallback {
                    None => "none",
                    Some(Fallback::Check) => "check",
                    Some(Fallback::Domain) => "domain",
                })
                .collect(),
        )
    });
    let evaluation_seconds = kernel_error
        .as_ref()
        .map(|_| evaluation.elapsed().as_secs_f64());
    Ok(Run {
        controller: name,
        gain_source,
        tr,
        snaps,
        failure,
        run_seconds,
        wall_seconds: start.elapsed().as_secs_f64(),
        evaluation_seconds,
        kernel_error,
        guard,
        guard_steps,
        model: neural.map(|_| model_dir(model.as_deref())),
        exp,
    })
}

/// The experiment from a path, a dict or nothing (the paper's case).
fn experiment(py: Python<'_>, config: Option<&Bound<'_, PyAny>>) -> PyResult<Experiment> {
    let Some(config) = config else {
        return Ok(Experiment::default());
    };
    if config.is_instance_of::<PyDict>() {
        let text: String = py
            .import("json")?
            .call_method1("dumps", (config,))?
            .extract()?;
        return serde_json::from_str(&text)
            .map_err(|e| PyValueError::new_err(format!("malformed config dict: {e}")));
    }
    let path: PathBuf = py
        .import("os")?
        .call_method1("fspath", (config,))?
        .extract()?;
    Experiment::load(&path).py()
}

fn json_value<'py>(py: Python<'py>, value: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value).py()?;
    py.import("json")?.call_method1("loads", (text,))
}

/// The summary keys of `summary.json` and the trajectory, as a dict of numpy arrays.
fn result<'py>(py: Python<'py>, r: Run) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let cfg = &r.exp.sim;
    let n = cfg.n;
    let tr = r.tr;
    d.set_item("controller", r.controller)?;
    d.set_item("gain_source", &r.gain_source)?;
    d.set_item("n", n)?;
    d.set_item("dt", cfg.dt)?;
    d.set_item("steps", cfg.steps())?;
    d.set_item("t_final", cfg.t_final)?;
    d.set_item("scheme", json_value(py, &cfg.scheme)?)?;
    d.set_item("final_norm", tr.norm.last().copied().unwrap_or(f64::NAN))?;
    d.set_item("kernel_seconds_total", tr.kernel_seconds_total())?;
    d.set_item("wall_seconds", r.wall_seconds)?;
    d.set_item("run_seconds", r.run_seconds)?;
    if let Some(e) = r.evaluation_seconds {
        d.set_item("evaluation_seconds", e)?;
    }
    d.set_item("m_true", json_value(py, &cfg.plant.m)?)?;
    if let Some(m) = tr.m_hat.last() {
        d.set_item("m_hat_final", vec1(py, m.to_vec()))?;
    }
    if let Some(e) = &r.kernel_error {
        let mean = e.time_average(&tr.t);
        d.set_item("kernel_error_mean", mean)?;
        d.set_item("kernel_error_integral", mean / 2.0)?;
        let diagnostics = json_value(py, &e.sampling)?;
        diagnostics.set_item("evaluations", e.index.len())?;
        d.set_item("diagnostics", diagnostics)?;
    }
    if let Some(g) = &r.guard {
        d.set_item("guard", json_value(py, g)?)?;
    }
    if let Some(m) = &r.model {
        d.set_item("model", m.display().to_string())?;
    }
    if let Some(e) = &r.failure {
        let diverged = PyDict::new(py);
        let time = match e.downcast_ref::<backstep::Error>() {
            Some(backstep::Error::Diverged { time, .. }) => *time,
            _ => tr.t.last().copied().unwrap_or(0.0),
        };
        diverged.set_item("time", time)?;
        diverged.set_item("reason", e.to_string())?;
        d.set_item("diverged", diverged)?;
    }
    if r.controller == "output-feedback" {
        d.set_item("sensor", r.exp.observer.sensor.name())?;
        d.set_item("estimation_error", vec1(py, tr.estimation_error.clone()))?;
    }
    d.set_item("config", json_value(py, &r.exp)?)?;
    d.set_item("x", vec1(py, backstep::grid::points(n)))?;
    if !tr.m_hat.is_empty() {
        let flat: Vec<f64> = tr.m_hat.iter().flatten().copied().collect();
        d.set_item("m_hat", rows(py, flat, 4)?)?;
    }
    if let Some(e) = r.kernel_error {
        d.set_item("kernel_error", vec1(py, e.per_step(tr.t.len())))?;
    }
    if let Some((discrepancy, fallback)) = r.guard_steps {
        d.set_item("guard_discrepancy", vec1(py, discrepancy))?;
        d.set_item("fallback", fallback)?;
    }
    d.set_item("snapshot_t", vec1(py, r.snaps.t))?;
    d.set_item("psi", rows(py, r.snaps.psi, n + 1)?)?;
    d.set_item("phi", rows(py, r.snaps.phi, n + 1)?)?;
    d.set_item("t", vec1(py, tr.t))?;
    d.set_item("norm", vec1(py, tr.norm))?;
    d.set_item("u", vec1(py, tr.u))?;
    d.set_item("psi_norm", vec1(py, tr.psi_norm))?;
    d.set_item("phi_norm", vec1(py, tr.phi_norm))?;
    d.set_item("kernel_seconds", vec1(py, tr.kernel_seconds))?;
    Ok(d)
}

/// Run the closed loop as `backstep simulate` does and return its summary and trajectory;
/// see the stub file for the keys. The GIL is released for the run.
#[pyfunction]
#[pyo3(signature = (controller="adaptive", config=None, *, lam=None, mu=None, q=None, m=None, n=None, dt=None, t_final=None, scheme=None, max_steps=None, model=None, snapshots=200, guard=None, guard_every=None, guard_n_coarse=None, guard_tolerance=None, allow_extrapolation=false, full_diagnostics=false, sensor=None, sensor_noise=None, seed=None))]
#[allow(clippy::too_many_arguments)]
pub fn simulate<'py>(
    py: Python<'py>,
    controller: &str,
    config: Option<&Bound<'py, PyAny>>,
    lam: Option<f64>,
    mu: Option<f64>,
    q: Option<f64>,
    m: Option<Vec<f64>>,
    n: Option<usize>,
    dt: Option<f64>,
    t_final: Option<f64>,
    scheme: Option<&str>,
    max_steps: Option<usize>,
    model: Option<PathBuf>,
    snapshots: usize,
    guard: Option<bool>,
    guard_every: Option<usize>,
    guard_n_coarse: Option<usize>,
    guard_tolerance: Option<f64>,
    allow_extrapolation: bool,
    full_diagnostics: bool,
    sensor: Option<&str>,
    sensor_noise: Option<f64>,
    seed: Option<u64>,
) -> PyResult<Bound<'py, PyDict>> {
    let name = controller_name(controller).py()?;
    let overrides = Overrides {
        lam,
        mu,
        q,
        m: m.map(|m| four("m", m)).transpose()?,
        n,
        dt,
        t_final,
        scheme: scheme
            .map(|s| s.parse::<Scheme>().map_err(PyValueError::new_err))
            .transpose()?,
        max_steps,
        guard,
        guard_every,
        guard_n_coarse,
        guard_tolerance,
        allow_extrapolation,
        sensor: sensor
            .map(|s| s.parse::<Sensor>().map_err(PyValueError::new_err))
            .transpose()?,
        sensor_noise,
        seed,
    };
    let neural_only = [
        ("guard", guard.is_some()),
        ("guard_every", guard_every.is_some()),
        ("guard_n_coarse", guard_n_coarse.is_some()),
        ("guard_tolerance", guard_tolerance.is_some()),
        ("allow_extrapolation", allow_extrapolation),
        ("full_diagnostics", full_diagnostics),
    ];
    if let Some((key, _)) = neural_only.iter().find(|(_, given)| *given) {
        if name != "adaptive-neural" {
            return Err(PyValueError::new_err(format!(
                "{key} is only read by controller=\"adaptive-neural\""
            )));
        }
    }
    let observer_only = [
        ("sensor", sensor.is_some()),
        ("sensor_noise", sensor_noise.is_some()),
        ("seed", seed.is_some()),
    ];
    if let Some((key, _)) = observer_only.iter().find(|(_, given)| *given) {
        if name != "output-feedback" {
            return Err(PyValueError::new_err(format!(
                "{key} is only read by controller=\"output-feedback\""
            )));
        }
    }
    let exp = overrides.apply(experiment(py, config)?).py()?;
    if name.starts_with("adaptive") {
        crate::limits::check_kernel_work(exp.sim.steps(), exp.sim.n).py()?;
        let Some(theta) = exp.sim.plant.theta() else {
            return Err(PyValueError::new_err("the adaptive controller estimates constants θ_i in m_i(x) = θ_i g_i(x): write [sim.plant] m as four numbers and put the x-dependence in the shapes g"));
        };
        if !ParamBounds::new(exp.adaptive.m_bar).py()?.contains(&theta) {
            let msg = format!(
                "the true m = {:?} lies outside the adaptive bound m̄ = {:?}; the estimates cannot reach it",
                theta, exp.adaptive.m_bar
            );
            let msg = CString::new(msg).expect("no NUL in the message");
            PyErr::warn(py, &py.get_type::<PyUserWarning>(), &msg, 1)?;
        }
    }
    let r = py
        .detach(move || run(name, exp, model, snapshots, full_diagnostics))
        .py()?;
    let failure = r
        .failure
        .as_ref()
        .map(|e| format!("{name} run failed: {}", one_line(e)));
    let d = result(py, r)?;
    match failure {
        Some(msg) => Err(DivergedError::new_err((
            PyString::new(py, &msg).unbind(),
            d.unbind(),
        ))),
        None => Ok(d),
    }
}
