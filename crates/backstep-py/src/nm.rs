//! n + m systems (n right-going, m left-going states, `backstep-nm`): `backstep.kernels` and
//! `backstep.simulate` on a config with a `[system]` table, returning the keys that
//! `backstep kernel` and `backstep simulate` write for one.

use std::path::{Path, PathBuf};
use std::time::Instant;

use backstep::grid::{human_bytes, MAX_TRIANGLE_BYTES};
use backstep_neural::nm::{
    design_name, model_dir, neural_gains, operator_for, FamilyConfig, NeuralGainsRequest, NmFamily,
    NmTrainConfig,
};
use backstep_neural::GuardConfig;
use backstep_nm::sim::{self, SimConfig};
use backstep_nm::{Design, KernelSolver, NmKernels, System, SystemConfig};
use numpy::ndarray::{Array2, Array3, Array4};
use numpy::IntoPyArray;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::vec1;
use crate::config::malformed;
use crate::errors::IntoPy;

/// An n + m config: its `[system]`, and its `[family]` when it has one (the system is then
/// the family's member `[family] theta`, default all multipliers 1).
pub struct NmInput {
    /// The system a run or a kernel report uses.
    pub system: System,
    /// The family, if the config has a `[family]` table.
    pub family: Option<NmFamily>,
}

impl NmInput {
    /// The system and its family from the `[system]` and `[family]` tables; `at` prefixes a
    /// family error (the file's path, or nothing for a mapping).
    fn new(config: SystemConfig, family: Option<FamilyConfig>, at: &str) -> PyResult<Self> {
        let Some(family) = family else {
            return Ok(NmInput {
                system: System::new(&config).py()?,
                family: None,
            });
        };
        let family =
            NmFamily::new(config, family).map_err(|e| PyValueError::new_err(format!("{at}{e}")))?;
        Ok(NmInput {
            system: family.member(&family.theta()).py()?,
            family: Some(family),
        })
    }

    /// The base `[system]` (the family's, or the config's own) and the member θ.
    fn request(&self) -> (&SystemConfig, Option<Vec<f64>>) {
        match &self.family {
            Some(f) => (f.system_config(), Some(f.theta())),
            None => (self.system.config(), None),
        }
    }

    /// The family's design (classical without a family).
    fn design(&self) -> Design {
        self.family
            .as_ref()
            .map_or(Design::Classical, NmFamily::design)
    }
}

/// The n + m system of `config` when it has a `[system]` table (a TOML file holding it, with
/// `[family]` and `[train]` if any, or a mapping with the key `"system"`, and `"family"` if
/// any); `None` for every other config, which the 2×2 loader reads (and reports errors of,
/// unreadable files included).
pub fn system_of(py: Python<'_>, config: Option<&Bound<'_, PyAny>>) -> PyResult<Option<NmInput>> {
    let Some(config) = config else {
        return Ok(None);
    };
    if let Ok(d) = config.cast::<PyDict>() {
        if !d.contains("system")? {
            return Ok(None);
        }
        let table = crate::config::table(d)?;
        if let Some(other) = table.keys().find(|k| *k != "system" && *k != "family") {
            return Err(malformed(&format!(
                "an n + m config holds only the \"system\" and \"family\" tables, not \"{other}\""
            )));
        }
        if let Some(system) = table.get("system").filter(|s| !s.is_table()) {
            return Err(malformed(&format!(
                "system must be a table (a dict of lambda, mu, sigma_pp, …), got {system}"
            )));
        }
        if let Some(family) = table.get("family").filter(|f| !f.is_table()) {
            return Err(malformed(&format!(
                "family must be a table (a dict of low, high, design, theta), got {family}"
            )));
        }
        let config = crate::config::from_table::<NmConfig>(&table)?;
        return NmInput::new(config.system, config.family, "").map(Some);
    }
    // A path: read here only when it holds a [system] table.
    let Ok(path) = py
        .import("os")?
        .call_method1("fspath", (config,))
        .and_then(|p| p.extract::<PathBuf>())
    else {
        return Ok(None);
    };
    let Some(text) = std::fs::read_to_string(&path).ok() else {
        return Ok(None);
    };
    let Ok(mut table) = text.parse::<toml::Table>() else {
        return Ok(None);
    };
    let Some(system) = table.remove("system") else {
        return Ok(None);
    };
    let family = table.remove("family");
    let train = table.remove("train");
    if let Some(other) = table.keys().next() {
        return Err(PyValueError::new_err(format!(
            "{}: an n + m experiment file holds only the [system], [family] and [train] tables, not [{other}]",
            path.display()
        )));
    }
    let read = |name: &str, e: toml::de::Error| {
        PyValueError::new_err(format!("{}: [{name}]: {}", path.display(), e.message()))
    };
    let config: SystemConfig = system.try_into().map_err(|e| read("system", e))?;
    if let Some(train) = train {
        if family.is_none() {
            return Err(PyValueError::new_err(format!(
                "{}: [train] needs a [family] table (the plants the operator is trained for)",
                path.display()
            )));
        }
        let _: NmTrainConfig = train.try_into().map_err(|e| read("train", e))?;
    }
    let family: Option<FamilyConfig> = family
        .map(|f| f.try_into().map_err(|e| read("family", e)))
        .transpose()?;
    NmInput::new(config, family, &format!("{}: ", path.display())).map(Some)
}

/// Whether the file at `path` is TOML with a `[system]` table.
pub fn file_has_system(path: &Path) -> bool {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|text| text.parse::<toml::Table>().ok())
        .is_some_and(|t| t.contains_key("system"))
}

/// Whether `config` is a mapping with an n + m `"system"` table (no file is read).
pub fn is_system_dict(config: Option<&Bound<'_, PyAny>>) -> PyResult<bool> {
    match config.and_then(|c| c.cast::<PyDict>().ok()) {
        Some(d) => d.contains("system"),
        None => Ok(false),
    }
}

/// A config mapping of an n + m system.
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct NmConfig {
    system: SystemConfig,
    #[serde(default)]
    family: Option<FamilyConfig>,
}

/// The 2×2-plant arguments that an n + m system does not read, as (name, the value given,
/// as Python writes it): the first one given is refused.
pub fn refuse(refused: &[(&str, Option<String>)]) -> PyResult<()> {
    match refused.iter().find(|(_, given)| given.is_some()) {
        Some((name, Some(v))) => Err(PyValueError::new_err(format!(
            "{name} is not read for an n + m [system] (a setting of the 2×2 plant; the system's speeds, couplings and initial state are set in its config); leave it out, got {name}={v}"
        ))),
        _ => Ok(()),
    }
}

/// `backstep.kernels(config=…)` for an n + m system: the JSON keys of `backstep kernel`, with
/// `k_row` (m, n, N+1), `l_row` (m, m, N+1) and with `full` `k` (m, n, N+1, N+1), `l`
/// (m, m, N+1, N+1), NaN above the diagonal. `source` `"numerical"` solves the kernels of
/// the family's design (classical without a `[family]`); `"neural"` evaluates the gain
/// operator in `model` (default the bundled `nm-deeponet`) at the member θ, with `source`,
/// `model` and `theta` added. `refused` as for [`refuse`].
pub fn kernels<'py>(
    py: Python<'py>,
    input: NmInput,
    intervals: usize,
    full: bool,
    source: &str,
    model: Option<PathBuf>,
    refused: &[(&str, Option<String>)],
) -> PyResult<Bound<'py, PyDict>> {
    refuse(refused)?;
    let design = input.design();
    match source {
        "numerical" => {
            if let Some(p) = model {
                return Err(PyValueError::new_err(format!(
                    "model is read with source=\"neural\" (the gain operator); leave it out for source=\"numerical\", got model='{}'",
                    p.display()
                )));
            }
        }
        "neural" => {
            if full {
                return Err(PyValueError::new_err(
                    "source=\"neural\" gives the gains K(1, ·), L(1, ·) of the control law: leave out full=True",
                ));
            }
            return neural_kernels(py, &input, intervals, design, model);
        }
        other => {
            return Err(PyValueError::new_err(format!(
                "source must be \"numerical\" (the marching solver) or \"neural\" (the gain operator of a [family]) for an n + m [system], got \"{other}\""
            )))
        }
    }
    let system = input.system;
    let (n, m) = (system.n(), system.m());
    let solver = KernelSolver::new(&system, intervals)
        .py()?
        .with_design(design);
    if full {
        check_full(n, m, intervals)?;
    }
    let (kernels, solve_seconds) = py
        .detach(move || {
            let start = Instant::now();
            let kernels = solver.solve()?;
            Ok::<_, backstep_nm::Error>((kernels, start.elapsed().as_secs_f64()))
        })
        .py()?;
    let nn = intervals;
    let d = PyDict::new(py);
    d.set_item("design", design_name(design))?;
    d.set_item("n", nn)?;
    d.set_item("states_right", n)?;
    d.set_item("states_left", m)?;
    let xi: Vec<f64> = (0..=nn).map(|k| k as f64 / nn as f64).collect();
    d.set_item("xi", vec1(py, xi))?;
    let pairs = |cols: usize| (0..m).flat_map(move |i| (0..cols).map(move |c| (i, c)));
    let k_row: Vec<f64> = pairs(n)
        .flat_map(|(i, l)| kernels.k_row(i, l).iter().copied())
        .collect();
    let l_row: Vec<f64> = pairs(m)
        .flat_map(|(i, j)| kernels.l_row(i, j).iter().copied())
        .collect();
    d.set_item("k_row", array3(py, (m, n, nn + 1), k_row)?)?;
    d.set_item("l_row", array3(py, (m, m, nn + 1), l_row)?)?;
    if full {
        d.set_item("k", squares(py, &kernels, n, |i, l| kernels.k(i, l)))?;
        d.set_item("l", squares(py, &kernels, m, |i, j| kernels.l(i, j)))?;
    }
    d.set_item("solve_seconds", solve_seconds)?;
    Ok(d)
}

/// The gains of `input`'s member from the operator in `model` (default the bundled one):
/// the keys of the numerical report with `source`, `model` and `theta`.
fn neural_kernels<'py>(
    py: Python<'py>,
    input: &NmInput,
    nn: usize,
    design: Design,
    model: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let (config, theta) = input.request();
    let dir = model_dir(model.as_deref());
    let (gains, theta, solve_seconds) = py
        .detach(|| -> backstep_neural::Result<_> {
            let (mut op, theta) = operator_for(config, theta, &dir, design)?;
            let start = Instant::now();
            let gains = op.gains(&theta, nn)?;
            Ok((gains, theta, start.elapsed().as_secs_f64()))
        })
        .py()?;
    let (n, m) = (gains.n, gains.m);
    let d = PyDict::new(py);
    d.set_item("design", design_name(design))?;
    d.set_item("source", "neural")?;
    d.set_item("model", dir.display().to_string())?;
    d.set_item("n", nn)?;
    d.set_item("states_right", n)?;
    d.set_item("states_left", m)?;
    d.set_item("theta", vec1(py, theta))?;
    let xi: Vec<f64> = (0..=nn).map(|k| k as f64 / nn as f64).collect();
    d.set_item("xi", vec1(py, xi))?;
    let flat = |rows: &[Vec<f64>]| -> Vec<f64> { rows.iter().flatten().copied().collect() };
    d.set_item("k_row", array3(py, (m, n, nn + 1), flat(&gains.k))?)?;
    d.set_item("l_row", array3(py, (m, m, nn + 1), flat(&gains.l))?)?;
    d.set_item("solve_seconds", solve_seconds)?;
    Ok(d)
}

/// `full=True` holds K and L as (N+1)² arrays each: refused above [`MAX_TRIANGLE_BYTES`].
fn check_full(n: usize, m: usize, intervals: usize) -> PyResult<()> {
    let side = (intervals + 1) as f64;
    let bytes = ((n + m) * m) as f64 * side * side * 8.0;
    if bytes > MAX_TRIANGLE_BYTES as f64 {
        return Err(PyValueError::new_err(format!(
            "n = {intervals} is too large: K and L of the {n} + {m} system on the full (N+1) × (N+1) arrays (full=True) would need {}; the limit is {}: ask for the gains only (full=False) or use a coarser grid",
            human_bytes(bytes),
            human_bytes(MAX_TRIANGLE_BYTES as f64)
        )));
    }
    Ok(())
}

/// A flat row-major vector as a 3-D array.
fn array3<'py>(
    py: Python<'py>,
    shape: (usize, usize, usize),
    flat: Vec<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let a =
        Array3::from_shape_vec(shape, flat).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py).into_any())
}

/// The entries (i, c), i < m, c < `cols`, of a kernel as one (m, cols, N+1, N+1) array
/// `a[i, c, k, j]` = entry(x_k, ξ_j), NaN above the diagonal (ξ > x, outside the triangle).
fn squares<'py, 'k>(
    py: Python<'py>,
    kernels: &'k NmKernels,
    cols: usize,
    entry: impl Fn(usize, usize) -> &'k [f64],
) -> Bound<'py, PyAny> {
    let (m, nn) = (kernels.m(), kernels.intervals());
    let mut a = Array4::from_elem((m, cols, nn + 1, nn + 1), f64::NAN);
    for i in 0..m {
        for c in 0..cols {
            let packed = entry(i, c);
            for k in 0..=nn {
                for (j, &v) in NmKernels::triangle_row(packed, k).iter().enumerate() {
                    a[[i, c, k, j]] = v;
                }
            }
        }
    }
    a.into_pyarray(py).into_any()
}

/// The settings of `simulate` an n + m run reads.
pub struct RunArgs {
    /// Intervals N of the grid (default 100).
    pub n: Option<usize>,
    /// The time step (default: the simulator's half cell).
    pub dt: Option<f64>,
    /// The horizon (default 1.5 t_F, rounded up to 0.01).
    pub t_final: Option<f64>,
    /// Largest number of steps (default the simulator's).
    pub max_steps: Option<usize>,
    /// States recorded every steps/snapshots steps and at the end (0: none).
    pub snapshots: usize,
    /// Where the gains of exact and minimum-time come from: `"numerical"` or `"neural"`.
    pub gains: String,
    /// `gains="neural"`: the operator folder (default the bundled one).
    pub model: Option<PathBuf>,
    /// `gains="neural"`: `False` runs the operator unchecked (default guarded).
    pub guard: Option<bool>,
    /// `gains="neural"`: N_c of the guard's coarse solve.
    pub guard_n_coarse: Option<usize>,
    /// `gains="neural"`: the guard's tolerance (default the model's claim).
    pub guard_tolerance: Option<f64>,
}

impl RunArgs {
    /// The guard of `gains="neural"` (`None`: unchecked), after refusing the operator's
    /// settings with `gains="numerical"`.
    fn guard(&self) -> PyResult<Option<GuardConfig>> {
        let neural = match self.gains.as_str() {
            "numerical" => false,
            "neural" => true,
            other => {
                return Err(PyValueError::new_err(format!(
                    "gains must be \"numerical\" (the solver) or \"neural\" (the gain operator of a [family]), got \"{other}\""
                )))
            }
        };
        if !neural {
            let given = [
                (
                    "model",
                    self.model.as_ref().map(|p| format!("'{}'", p.display())),
                ),
                (
                    "guard",
                    self.guard.map(|g| if g { "True" } else { "False" }.into()),
                ),
                ("guard_n_coarse", self.guard_n_coarse.map(|v| v.to_string())),
                (
                    "guard_tolerance",
                    self.guard_tolerance.map(|v| format!("{v:?}")),
                ),
            ];
            if let Some((name, Some(v))) = given.iter().find(|(_, v)| v.is_some()) {
                return Err(PyValueError::new_err(format!(
                    "{name} is read with gains=\"neural\" (the gain operator) for an n + m [system]; leave it out, got {name}={v}"
                )));
            }
            return Ok(None);
        }
        if self.guard == Some(false) {
            return Ok(None);
        }
        Ok(Some(GuardConfig {
            n_coarse: self
                .guard_n_coarse
                .unwrap_or(backstep_neural::guard::DEFAULT_N_COARSE),
            tolerance: self.guard_tolerance,
            ..Default::default()
        }))
    }
}

/// `backstep.simulate(controller, config=…)` for an n + m system: the keys of
/// `summary.json` (`t`, `norm` (S,), `U` (S, m), `convergence_time`, `t_F`, …) and
/// `snapshots` states: `snapshot_t` (K,), `x` (N+1,), `snapshot_u` (K, n, N+1),
/// `snapshot_v` (K, m, N+1); `gains` (`"numerical"` or `"neural"`) and with `"neural"` the
/// `guard` dict of `summary.json`. `refused` lists the 2×2 keywords given, as (name, value).
pub fn simulate<'py>(
    py: Python<'py>,
    input: NmInput,
    controller: &str,
    args: RunArgs,
    refused: &[(&str, Option<String>)],
    dry_run: bool,
) -> PyResult<Option<Bound<'py, PyDict>>> {
    refuse(refused)?;
    if !backstep_nm::controllers::CONTROLLERS.contains(&controller) {
        let names: Vec<String> = backstep_nm::controllers::CONTROLLERS
            .iter()
            .map(|c| format!("\"{c}\""))
            .collect();
        return Err(PyValueError::new_err(format!(
            "controller must be one of {} for an n + m [system], got \"{controller}\"",
            names.join(", ")
        )));
    }
    let guard = args.guard()?;
    let neural = args.gains == "neural";
    let design = match controller {
        "exact" => Design::Classical,
        "minimum-time" => Design::MinimumTime,
        other if neural => {
            return Err(PyValueError::new_err(format!(
                "gains=\"neural\" is read by the exact and minimum-time controllers, not by \"{other}\""
            )))
        }
        _ => Design::Classical,
    };
    let (base, theta) = input.request();
    let (base, theta) = (base.clone(), theta);
    let system = input.system;
    let mut config = SimConfig::for_run(&system, args.n, args.t_final, args.dt, args.max_steps);
    let nn = config.intervals;
    let (steps, _) = config.steps(&system).py()?;
    if dry_run {
        return Ok(None);
    }
    let stride = steps.checked_div(args.snapshots).unwrap_or(1).max(1);
    if args.snapshots > 0 {
        config = config.with_snapshots(stride);
    }
    let name = controller;
    let model = args.model.as_deref();
    let run = py
        .detach(|| -> anyhow::Result<_> {
            let start = Instant::now();
            let (mut controller, report): (Box<dyn backstep_nm::control::Controller>, _) = if neural
            {
                let (gains, report) = neural_gains(NeuralGainsRequest {
                    system: &base,
                    theta,
                    model,
                    design,
                    n: nn,
                    guard,
                })?;
                let c = backstep_nm::ExactBackstepping::from_gains(&gains)?;
                (Box::new(c), Some(report))
            } else {
                (backstep_nm::controllers::by_name(&system, name, nn)?, None)
            };
            let kernel_seconds = start.elapsed().as_secs_f64();
            let run_start = Instant::now();
            let trajectory = sim::run(&system, &config, controller.as_mut())?;
            Ok((
                trajectory,
                report,
                kernel_seconds,
                run_start.elapsed().as_secs_f64(),
            ))
        })
        .py()?;
    let (mut trajectory, report, kernel_seconds, run_seconds) = run;
    let t_last = trajectory.t.last().copied().unwrap_or(0.0);
    let summary = sim::RunSummary::new(&system, &trajectory, name, kernel_seconds, run_seconds);
    let text = serde_json::to_string(&summary).py()?;
    let loads = py.import("json")?.getattr("loads")?;
    let d = loads.call1((text,))?.cast_into::<PyDict>()?;
    d.set_item("gains", if neural { "neural" } else { "numerical" })?;
    if let Some(report) = report {
        let text = serde_json::to_string(&report).py()?;
        d.set_item("guard", loads.call1((text,))?)?;
    }
    let (n, m) = (system.n(), system.m());
    let samples = trajectory.t.len();
    let control: Vec<f64> = trajectory.control.iter().flatten().copied().collect();
    let control = Array2::from_shape_vec((samples, m), control)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    d.set_item("t", vec1(py, std::mem::take(&mut trajectory.t)))?;
    d.set_item("norm", vec1(py, std::mem::take(&mut trajectory.norm)))?;
    d.set_item("U", control.into_pyarray(py))?;
    if let Some(errors) = trajectory.estimation_error.take() {
        d.set_item("estimation_error", vec1(py, errors))?;
    }
    // The snapshots every `stride` steps, and the last state.
    let mut snaps = std::mem::take(&mut trajectory.snapshots);
    if args.snapshots > 0 && snaps.last().is_some_and(|s| s.step != steps) {
        snaps.push(sim::Snapshot {
            step: steps,
            t: t_last,
            state: std::mem::take(&mut trajectory.final_state),
        });
    }
    let snapshot_t: Vec<f64> = snaps.iter().map(|s| s.t).collect();
    let flat = |pick: &dyn Fn(&sim::State) -> &Vec<Vec<f64>>| -> Vec<f64> {
        snaps
            .iter()
            .flat_map(|s| pick(&s.state).iter().flatten().copied())
            .collect()
    };
    let (u, v) = (flat(&|s| &s.u), flat(&|s| &s.v));
    let k = snaps.len();
    d.set_item(
        "x",
        vec1(py, (0..=nn).map(|j| j as f64 / nn as f64).collect()),
    )?;
    d.set_item("snapshot_t", vec1(py, snapshot_t))?;
    d.set_item("snapshot_u", array3(py, (k, n, nn + 1), u)?)?;
    d.set_item("snapshot_v", array3(py, (k, m, nn + 1), v)?)?;
    Ok(Some(d))
}
