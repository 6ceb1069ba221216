//! `backstep.simulate`: the run of `backstep simulate`, returned as numpy arrays.

use backstep::sim::ActuatorConfig;
use backstep::transport::Scheme;
use backstep_experiment::{
    run, ActuationOverrides, ControllerKind, Experiment, Overrides, PlantKind, PlantOverrides,
    RunResult, RunSpec, Spelling,
};
use backstep_neural::guard::Fallback;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

use crate::args::{
    count, count_opt, flag, flag_opt, path_opt, real_opt, seed as seed_of, text, text_opt, Flag,
    Int, PathArg, Real, Text,
};
use crate::arrays::{coefficients, four, numpy_array, rows, vec1, Floats};
use crate::config::experiment;
use crate::errors::{one_line, warn, DivergedError, IntoPy};

/// ψ and φ every `stride` steps and at the end.
#[derive(Debug, Default)]
struct Snapshots {
    t: Vec<f64>,
    psi: Vec<f64>,
    phi: Vec<f64>,
}

/// The summary's keys, then the trajectory, as a dict of numpy arrays.
fn result<'py>(py: Python<'py>, r: &RunResult, snaps: Snapshots) -> PyResult<Bound<'py, PyDict>> {
    let text = serde_json::to_string(&r.summary()).py()?;
    let d = py
        .import("json")?
        .call_method1("loads", (text,))?
        .cast_into::<PyDict>()?;
    let n = r.spec.experiment.sim.n;
    let tr = &r.trajectory;
    let saved = r.saved();
    let pick = |v: &[f64]| -> Vec<f64> { saved.iter().map(|&k| v[k]).collect() };
    d.set_item("t", vec1(py, pick(&tr.t)))?;
    d.set_item("norm", vec1(py, pick(&tr.norm)))?;
    d.set_item("u", vec1(py, pick(&tr.u)))?;
    d.set_item("m_true", coefficients(py, &r.spec.experiment.sim.plant.m)?)?;
    if let Some(m) = tr.m_hat.last() {
        d.set_item("m_hat_final", vec1(py, m.to_vec()))?;
    }
    if !tr.estimation_error.is_empty() {
        d.set_item("estimation_error", vec1(py, pick(&tr.estimation_error)))?;
    }
    if let Some(c) = &r.canonical {
        d.set_item("rho_hat", vec1(py, pick(&tr.rho_hat)))?;
        d.set_item("prediction_error", vec1(py, pick(&tr.prediction_error)))?;
        d.set_item("theta_hat", vec1(py, tr.theta_hat.clone()))?;
        d.set_item("kappa_hat", vec1(py, tr.kappa_hat.clone()))?;
        d.set_item("theta", vec1(py, c.theta.clone()))?;
        d.set_item("kappa", vec1(py, c.kappa.clone()))?;
    }
    d.set_item("x", vec1(py, backstep::grid::points(n)))?;
    if !tr.m_hat.is_empty() {
        let flat: Vec<f64> = saved.iter().flat_map(|&k| tr.m_hat[k]).collect();
        d.set_item("m_hat", rows(py, flat, 4)?)?;
    }
    if let Some(e) = &r.kernel_error {
        d.set_item("kernel_error", vec1(py, pick(&e.per_step(tr.t.len()))))?;
    }
    if let Some(steps) = r.guard_log() {
        let steps: Vec<_> = saved.iter().filter_map(|&k| steps.get(k)).collect();
        let discrepancy = steps
            .iter()
            .map(|s| s.discrepancy.unwrap_or(f64::NAN))
            .collect();
        let fallback: Vec<&str> = steps
            .iter()
            .map(|s| match s.fallback {
                None => "none",
                Some(Fallback::Check) => "check",
                Some(Fallback::Domain) => "domain",
            })
            .collect();
        d.set_item("guard_discrepancy", vec1(py, discrepancy))?;
        d.set_item("fallback", numpy_array(py, fallback)?)?;
    }
    d.set_item("snapshot_t", vec1(py, snaps.t))?;
    d.set_item("psi", rows(py, snaps.psi, n + 1)?)?;
    d.set_item("phi", rows(py, snaps.phi, n + 1)?)?;
    d.set_item("psi_norm", vec1(py, pick(&tr.psi_norm)))?;
    d.set_item("phi_norm", vec1(py, pick(&tr.phi_norm)))?;
    let kernel_seconds = saved
        .iter()
        .map(|&k| tr.kernel_seconds.get(k).copied().unwrap_or(0.0))
        .collect();
    d.set_item("kernel_seconds", vec1(py, kernel_seconds))?;
    if let (Some(nl), Some(model)) = (&r.nonlinear, &r.spec.experiment.model) {
        // The fields in the summary's units: field_t × cells.
        let q = model.quantities();
        let rec = &nl.records;
        let field = |c: usize| -> Vec<f64> {
            rec.fields
                .iter()
                .flatten()
                .map(|f| f[c] * q[c].factor)
                .collect()
        };
        d.set_item("field_t", vec1(py, rec.field_t.clone()))?;
        d.set_item("field_x", vec1(py, nl.x.clone()))?;
        d.set_item(q[0].name, rows(py, field(0), nl.x.len())?)?;
        d.set_item(q[1].name, rows(py, field(1), nl.x.len())?)?;
        let pick_some =
            |v: &[f64]| -> Vec<f64> { saved.iter().filter_map(|&k| v.get(k).copied()).collect() };
        d.set_item("deviation", vec1(py, pick_some(&rec.deviation)))?;
        let a: Vec<f64> = rec.actuation.iter().map(|v| v * q[2].factor).collect();
        d.set_item("actuation", vec1(py, pick_some(&a)))?;
    }
    Ok(d)
}

/// Run the closed loop as ``backstep simulate`` does, without writing files, and return the
/// ``summary.json`` keys and the trajectory as numpy arrays.
///
/// ``controller`` is one of ``CONTROLLERS``; ``config`` an experiment TOML path or a dict of
/// the same shape; the keyword arguments override it as the command's flags do. The GIL is
/// released during the run. Raises ``ValueError`` for bad input, ``FileNotFoundError`` for a
/// missing model and ``DivergedError`` (carrying the partial result) if the run diverges.
///
/// A ``config`` with an n + m ``[system]`` table runs that system (``controller`` ``"exact"``
/// or ``"open-loop"``; ``n``, ``dt``, ``t_final``, ``max_steps``, ``snapshots`` are read, the
/// 2×2 keywords refused) and returns its ``summary.json`` keys: ``controller``, ``n``,
/// ``states_right``, ``states_left``, ``dt``, ``steps``, ``t`` (S,), ``norm`` (S,), ``U``
/// (S, m), ``convergence_time`` (None when the run has not converged), ``t_F``,
/// ``kernel_seconds``, ``run_seconds``, ``system``; with the states ``snapshot_u``
/// (K, n, N+1), ``snapshot_v`` (K, m, N+1) at ``snapshot_t`` on the grid ``x``, and
/// ``gains``. ``gains="neural"`` (exact or minimum-time, a config with a ``[family]``) runs
/// the closed loop with the gain operator's gains in ``model`` (default the bundled
/// ``nm-deeponet``), guarded unless ``guard=False`` (``guard_n_coarse``,
/// ``guard_tolerance``), and adds ``guard``: ``model``, ``theta``, ``guarded``, ``report``,
/// ``gains_error``, ``gains_seconds``, as ``backstep simulate --gains neural`` writes.
///
/// ``reflection`` is the plant's proximal reflection ρ (φ(1) = ρ ψ(1) + U, ``--reflection``),
/// ``keep_reflection`` the part ρ̃ the ``exact`` law keeps (``--keep-reflection``), and
/// ``actuator`` a dict of the ``[actuator]`` table's keys (``delay``, ``hold``,
/// ``saturation``, ``rate_limit``, ``sensor_delay``, ``trigger``: a dict of
/// ``[actuator.trigger]``'s), each given one replacing the config's.
///
/// ``dry_run=True`` makes every check of the arguments and the config (the limits on memory
/// and work included) and returns ``None`` without running.
#[pyfunction]
#[pyo3(signature = (controller=Text::of("adaptive"), config=None, *, lam=None, mu=None, q=None, m=None, n=None, dt=None, t_final=None, scheme=None, max_steps=None, model=None, snapshots=Int::of(200), guard=None, guard_every=None, guard_n_coarse=None, guard_tolerance=None, gains=None, allow_extrapolation=Flag::of(false), full_diagnostics=Flag::of(false), sensor=None, sensor_noise=None, seed=None, save_every=None, estimator=None, plant=None, amplitude=None, reflection=None, keep_reflection=None, actuator=None, dry_run=Flag::of(false)), text_signature = "(controller='adaptive', config=None, *, lam=None, mu=None, q=None, m=None, n=None, dt=None, t_final=None, scheme=None, max_steps=None, model=None, snapshots=200, guard=None, guard_every=None, guard_n_coarse=None, guard_tolerance=None, gains=None, allow_extrapolation=False, full_diagnostics=False, sensor=None, sensor_noise=None, seed=None, save_every=None, estimator=None, plant=None, amplitude=None, reflection=None, keep_reflection=None, actuator=None, dry_run=False)")]
#[allow(clippy::too_many_arguments)]
pub fn simulate<'py>(
    py: Python<'py>,
    controller: Text,
    config: Option<&Bound<'py, PyAny>>,
    lam: Option<Real>,
    mu: Option<Real>,
    q: Option<Real>,
    m: Option<Floats>,
    n: Option<Int>,
    dt: Option<Real>,
    t_final: Option<Real>,
    scheme: Option<Text>,
    max_steps: Option<Int>,
    model: Option<PathArg>,
    snapshots: Int,
    guard: Option<Flag>,
    guard_every: Option<Int>,
    guard_n_coarse: Option<Int>,
    guard_tolerance: Option<Real>,
    gains: Option<Text>,
    allow_extrapolation: Flag,
    full_diagnostics: Flag,
    sensor: Option<Text>,
    sensor_noise: Option<Real>,
    seed: Option<Int>,
    save_every: Option<Int>,
    estimator: Option<Text>,
    plant: Option<Text>,
    amplitude: Option<Real>,
    reflection: Option<Real>,
    keep_reflection: Option<Real>,
    actuator: Option<&Bound<'py, PyAny>>,
    dry_run: Flag,
) -> PyResult<Option<Bound<'py, PyDict>>> {
    let controller = text("controller", &controller)?;
    let controller = controller.as_str();
    let (lam, mu, q) = crate::kernels::plant_numbers(&lam, &mu, &q)?;
    let (dt, t_final) = (
        real_opt("dt", dt.as_ref())?,
        real_opt("t_final", t_final.as_ref())?,
    );
    let guard_tolerance = real_opt("guard_tolerance", guard_tolerance.as_ref())?;
    let sensor_noise = real_opt("sensor_noise", sensor_noise.as_ref())?;
    let amplitude = real_opt("amplitude", amplitude.as_ref())?;
    let reflection = real_opt("reflection", reflection.as_ref())?;
    let keep_reflection = real_opt("keep_reflection", keep_reflection.as_ref())?;
    let actuator_shown = actuator.map(crate::args::shown);
    let actuator = actuator.map(actuator_table).transpose()?;
    let (scheme, sensor, estimator, plant) = (
        text_opt("scheme", scheme.as_ref())?,
        text_opt("sensor", sensor.as_ref())?,
        text_opt("estimator", estimator.as_ref())?,
        text_opt("plant", plant.as_ref())?,
    );
    let (scheme, sensor, estimator, plant) = (
        scheme.as_deref(),
        sensor.as_deref(),
        estimator.as_deref(),
        plant.as_deref(),
    );
    let guard = flag_opt("guard", guard.as_ref())?;
    let allow_extrapolation = flag("allow_extrapolation", &allow_extrapolation)?;
    let full_diagnostics = flag("full_diagnostics", &full_diagnostics)?;
    let dry_run = flag("dry_run", &dry_run)?;
    let (n, max_steps) = (
        count_opt("n", n.as_ref())?,
        count_opt("max_steps", max_steps.as_ref())?,
    );
    let (guard_every, guard_n_coarse) = (
        count_opt("guard_every", guard_every.as_ref())?,
        count_opt("guard_n_coarse", guard_n_coarse.as_ref())?,
    );
    let snapshots = count("snapshots", &snapshots)?;
    let model = path_opt("model", model.as_ref())?;
    let gains = text_opt("gains", gains.as_ref())?;
    if let Some(input) = crate::nm::system_of(py, config)? {
        let float = |v: Option<f64>| v.map(|v| format!("{v:?}"));
        let text = |v: Option<&str>| v.map(|v| format!("'{v}'"));
        let whole = |v: Option<usize>| v.map(|v| v.to_string());
        let flag = |on: bool| on.then(|| "True".to_string());
        let refused = [
            ("lam", float(lam)),
            ("mu", float(mu)),
            ("q", float(q)),
            ("m", m.map(|Floats(v)| format!("{v:?}"))),
            ("scheme", text(scheme)),
            ("guard_every", whole(guard_every)),
            ("allow_extrapolation", flag(allow_extrapolation)),
            ("full_diagnostics", flag(full_diagnostics)),
            ("sensor", text(sensor)),
            ("sensor_noise", float(sensor_noise)),
            ("seed", seed.as_ref().map(Int::shown)),
            ("save_every", save_every.as_ref().map(Int::shown)),
            ("estimator", text(estimator)),
            ("plant", text(plant)),
            ("amplitude", float(amplitude)),
            ("reflection", float(reflection)),
            ("keep_reflection", float(keep_reflection)),
            ("actuator", actuator_shown),
        ];
        let args = crate::nm::RunArgs {
            n,
            dt,
            t_final,
            max_steps,
            snapshots,
            gains: gains.unwrap_or_else(|| "numerical".into()),
            model,
            guard,
            guard_n_coarse,
            guard_tolerance,
        };
        return crate::nm::simulate(py, input, controller, args, &refused, dry_run);
    }
    match gains.as_deref() {
        None | Some("numerical") => {}
        Some("neural") => return Err(PyValueError::new_err(
            "gains=\"neural\" is for an n + m [system] config (the gain operator of its [family]); the 2×2 plant's operator runs with controller=\"adaptive-neural\"",
        )),
        Some(other) => return Err(PyValueError::new_err(format!(
            "gains must be \"numerical\" or \"neural\" (an n + m [system] config), got \"{other}\""
        ))),
    }
    let save_every = count_opt("save_every", save_every.as_ref())?;
    let seed = seed.map(|s| seed_of("seed", &s)).transpose()?;
    let kind: ControllerKind = controller.parse().map_err(PyValueError::new_err)?;
    let overrides = Overrides {
        plant: PlantOverrides {
            lambda: lam,
            mu,
            q,
            m: m.map(|m| four("m", m)).transpose()?,
        },
        n,
        dt,
        t_final,
        scheme: scheme
            .map(|s| s.parse::<Scheme>().map_err(PyValueError::new_err))
            .transpose()?,
        max_steps,
        model,
        guard,
        guard_every,
        guard_n_coarse,
        guard_tolerance,
        allow_extrapolation,
        full_diagnostics,
        sensor: sensor
            .map(|s| s.parse().map_err(PyValueError::new_err))
            .transpose()?,
        sensor_noise,
        seed,
        estimator: estimator
            .map(|s| s.parse().map_err(PyValueError::new_err))
            .transpose()?,
        save_every,
        plant_kind: plant
            .map(|p| PlantKind::parse(p).map_err(|e| PyValueError::new_err(e.to_string())))
            .transpose()?,
        amplitude,
    };
    // The checks of a varying plant take milliseconds: without the GIL, so that dry runs on
    // several threads (backstep.scale.sweep) check in parallel.
    let mut exp = experiment(py, config)?;
    if let Some(table) = &actuator {
        exp.actuator = merged_actuator(&exp, table)?;
    }
    let exp = ActuationOverrides {
        reflection,
        keep_reflection,
        ..ActuationOverrides::default()
    }
    .apply(exp)
    .map_err(|e| PyValueError::new_err(one_line(&e)))?;
    let spec = py
        .detach(|| RunSpec::new(kind, exp, &overrides, Spelling::Keyword))
        .py()?;
    if dry_run {
        return Ok(None);
    }
    for w in &spec.warnings {
        warn(py, w)?;
    }
    let steps = spec.experiment.sim.steps();
    let stride = steps.checked_div(snapshots).unwrap_or(1).max(1);
    let (r, snaps) = py
        .detach(move || -> anyhow::Result<(RunResult, Snapshots)> {
            let mut snaps = Snapshots::default();
            let r = run(
                &spec,
                &mut |k, t, state| {
                    if snapshots > 0 && (k % stride == 0 || k == steps) {
                        snaps.t.push(t);
                        snaps.psi.extend_from_slice(&state.psi);
                        snaps.phi.extend_from_slice(&state.phi);
                    }
                },
                &mut |_, _| {},
            )?;
            Ok((r, snaps))
        })
        .py()?;
    let d = result(py, &r, snaps)?;
    match r.failure {
        Some(e) => {
            let msg = format!("{} run failed: {}", kind.name(), one_line(&e.into()));
            Err(DivergedError::new_err((
                PyString::new(py, &msg).unbind(),
                d.unbind(),
            )))
        }
        None => Ok(Some(d)),
    }
}

/// The ``actuator`` keyword as the TOML table of ``[actuator]``.
fn actuator_table(value: &Bound<'_, PyAny>) -> PyResult<toml::Table> {
    let d = value.cast::<PyDict>().map_err(|_| {
        PyValueError::new_err(format!(
            "actuator must be a dict of the [actuator] table's keys, not {}",
            crate::args::shown(value)
        ))
    })?;
    // Inside a mapping of its own, so that a bad value is named as actuator.KEY.
    let wrapped = PyDict::new(value.py());
    wrapped.set_item("actuator", d)?;
    match crate::config::table(&wrapped)?.remove("actuator") {
        Some(toml::Value::Table(t)) => Ok(t),
        _ => Err(PyValueError::new_err("actuator must be a dict")),
    }
}

/// The experiment's `[actuator]` with the keys of `table` replacing its own (those of
/// `trigger` one by one; `trigger` given as a string is its `kind`).
fn merged_actuator(exp: &Experiment, table: &toml::Table) -> PyResult<ActuatorConfig> {
    let bad = |e: &dyn std::fmt::Display| PyValueError::new_err(format!("actuator: {e}"));
    let mut base = toml::Table::try_from(exp.actuator).map_err(|e| bad(&e))?;
    for (k, v) in table {
        let v = match v {
            toml::Value::String(kind) if k == "trigger" => toml::Value::Table(
                toml::Table::from_iter([("kind".to_string(), toml::Value::String(kind.clone()))]),
            ),
            _ => v.clone(),
        };
        match (base.get_mut(k), &v) {
            (Some(toml::Value::Table(old)), toml::Value::Table(new)) if k == "trigger" => {
                old.extend(new.clone());
            }
            _ => {
                base.insert(k.clone(), v);
            }
        }
    }
    toml::Value::Table(base)
        .try_into::<ActuatorConfig>()
        .map_err(|e| bad(&crate::config::plain(e.message())))
}
