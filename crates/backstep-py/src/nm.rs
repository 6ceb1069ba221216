//! n + m systems (n right-going, m left-going states, `backstep-nm`): `backstep.kernels` and
//! `backstep.simulate` on a config with a `[system]` table, returning the keys that
//! `backstep kernel` and `backstep simulate` write for one.

use std::path::{Path, PathBuf};
use std::time::Instant;

use backstep::grid::{human_bytes, MAX_TRIANGLE_BYTES};
use backstep_nm::sim::{self, SimConfig};
use backstep_nm::{KernelSolver, NmKernels, System, SystemConfig};
use numpy::ndarray::{Array2, Array3, Array4};
use numpy::IntoPyArray;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::vec1;
use crate::config::malformed;
use crate::errors::IntoPy;

/// The n + m system of `config` when it has a `[system]` table (a TOML file holding it, or a
/// mapping with the key `"system"`); `None` for every other config, which the 2×2 loader
/// reads (and reports errors of, unreadable files included).
pub fn system_of(py: Python<'_>, config: Option<&Bound<'_, PyAny>>) -> PyResult<Option<System>> {
    let Some(config) = config else {
        return Ok(None);
    };
    if let Ok(d) = config.cast::<PyDict>() {
        if !d.contains("system")? {
            return Ok(None);
        }
        let mut table = crate::config::table(d)?;
        let system = table
            .remove("system")
            .unwrap_or(toml::Value::Boolean(false));
        if let Some(other) = table.keys().next() {
            return Err(malformed(&format!(
                "an n + m config holds only the \"system\" table, not \"{other}\""
            )));
        }
        let config = system_config(system)?;
        return System::new(&config).py().map(Some);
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
    if let Some(other) = table.keys().next() {
        return Err(PyValueError::new_err(format!(
            "{}: an n + m experiment file holds only the [system] table, not [{other}]",
            path.display()
        )));
    }
    let config: SystemConfig = system.try_into().map_err(|e: toml::de::Error| {
        PyValueError::new_err(format!("{}: [system]: {}", path.display(), e.message()))
    })?;
    System::new(&config).py().map(Some)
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

/// The `"system"` value of a config mapping as a [`SystemConfig`]; a field that does not
/// read is named (`system.sigma_pm: invalid type: …`).
fn system_config(system: toml::Value) -> PyResult<SystemConfig> {
    let toml::Value::Table(fields) = system else {
        return Err(malformed(&format!(
            "system must be a table (a dict of lambda, mu, sigma_pp, …), got {system}"
        )));
    };
    let mut wrapped = toml::Table::new();
    wrapped.insert("system".into(), toml::Value::Table(fields));
    Ok(crate::config::from_table::<NmConfig>(&wrapped)?.system)
}

/// A config mapping of an n + m system.
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct NmConfig {
    system: SystemConfig,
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
/// (m, m, N+1, N+1), NaN above the diagonal. `source` must be `"numerical"`; `refused` as
/// for [`refuse`].
pub fn kernels<'py>(
    py: Python<'py>,
    system: System,
    intervals: usize,
    full: bool,
    source: &str,
    refused: &[(&str, Option<String>)],
) -> PyResult<Bound<'py, PyDict>> {
    refuse(refused)?;
    if source != "numerical" {
        return Err(PyValueError::new_err(format!(
            "source must be \"numerical\" for an n + m [system] (the marching solver; no operator is trained for one), got \"{source}\""
        )));
    }
    let (n, m) = (system.n(), system.m());
    let solver = KernelSolver::new(&system, intervals).py()?;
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
    // The classical target (`backstep kernel --design minimum-time` has no keyword here yet).
    d.set_item("design", "classical")?;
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
}

/// `backstep.simulate(controller, config=…)` for an n + m system: the keys of
/// `summary.json` (`t`, `norm` (S,), `U` (S, m), `convergence_time`, `t_F`, …) and
/// `snapshots` states: `snapshot_t` (K,), `x` (N+1,), `snapshot_u` (K, n, N+1),
/// `snapshot_v` (K, m, N+1). `refused` lists the 2×2 keywords given, as (name, value).
pub fn simulate<'py>(
    py: Python<'py>,
    system: System,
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
    let run = py
        .detach(|| -> backstep_nm::Result<_> {
            let start = Instant::now();
            let mut controller = backstep_nm::controllers::by_name(&system, name, nn)?;
            let kernel_seconds = start.elapsed().as_secs_f64();
            let run_start = Instant::now();
            let trajectory = sim::run(&system, &config, controller.as_mut())?;
            Ok((
                trajectory,
                kernel_seconds,
                run_start.elapsed().as_secs_f64(),
            ))
        })
        .py()?;
    let (mut trajectory, kernel_seconds, run_seconds) = run;
    let t_last = trajectory.t.last().copied().unwrap_or(0.0);
    let summary = sim::RunSummary::new(&system, &trajectory, name, kernel_seconds, run_seconds);
    let text = serde_json::to_string(&summary).py()?;
    let d = py
        .import("json")?
        .call_method1("loads", (text,))?
        .cast_into::<PyDict>()?;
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
