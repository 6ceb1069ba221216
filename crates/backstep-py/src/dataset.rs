//! `backstep.dataset` and `backstep.merge_datasets`: the data sets of `backstep dataset`
//! (whole or one shard) and `backstep dataset merge`, as numpy arrays and files.

use anyhow::Context;
use backstep_experiment::dataset::{check_out_is_new, family_dataset, merge_files};
use backstep_experiment::PlantOverrides;
use backstep_neural::dataset::triangle_coordinates;
use backstep_neural::{KernelDataset, Shard};
use indicatif::ProgressBar;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::args::{
    count, flag, path_opt, paths, real, seed as seed_of, shard as shard_of, Flag, Int, PathArg,
    PathsArg, Real, ShardArg,
};
use crate::arrays::{rows, vec1};
use crate::errors::IntoPy;
use pyo3::exceptions::PyValueError;

fn to_dict<'py>(py: Python<'py>, data: KernelDataset) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let p = data.points();
    let (x, xi) = triangle_coordinates(data.config.n);
    let r = data.range();
    d.set_item("first", r.start)?;
    d.set_item("shard", data.shard.map(|sh| sh.to_string()))?;
    let config = serde_json::to_string(&data.config).py()?;
    d.set_item(
        "config",
        py.import("json")?.call_method1("loads", (config,))?,
    )?;
    d.set_item(
        "m",
        rows(py, data.m.iter().flatten().copied().collect(), 4)?,
    )?;
    d.set_item("alpha", rows(py, data.alpha, p)?)?;
    d.set_item("beta", rows(py, data.beta, p)?)?;
    d.set_item("x", vec1(py, x))?;
    d.set_item("xi", vec1(py, xi))?;
    Ok(d)
}

/// Kernels for seeded couplings m uniform in [-m_bar, m_bar]^4, as ``backstep dataset`` makes
/// them (in parallel, GIL released): all ``samples``, or ``shard="I/N"`` of them; written to
/// ``out`` (safetensors) when given. ``config`` (an experiment file or mapping, or a plant
/// mapping) gives the plant family: its lambda(x), mu(x), q and shapes g are kept, its m is
/// replaced by the draws theta. Returns ``m``, ``alpha``, ``beta`` (packed by rows), ``x``,
/// ``xi``, ``config``, ``shard`` and ``first``. ``dry_run=True`` makes every check of the
/// arguments (the memory one included) and returns ``None`` without solving a kernel.
#[pyfunction]
#[pyo3(signature = (samples=Int::of(2000), n=Int::of(50), seed=Int::of(0), m_bar=Real::of(4.0), lam=None, mu=None, q=None, shard=None, out=None, config=None, *, dry_run=Flag::of(false)), text_signature = "(samples=2000, n=50, seed=0, m_bar=4.0, lam=None, mu=None, q=None, shard=None, out=None, config=None, *, dry_run=False)")]
#[allow(clippy::too_many_arguments)]
pub fn dataset<'py>(
    py: Python<'py>,
    samples: Int,
    n: Int,
    seed: Int,
    m_bar: Real,
    lam: Option<Real>,
    mu: Option<Real>,
    q: Option<Real>,
    shard: Option<ShardArg>,
    out: Option<PathArg>,
    config: Option<&Bound<'py, PyAny>>,
    dry_run: Flag,
) -> PyResult<Option<Bound<'py, PyDict>>> {
    let out = path_opt("out", out.as_ref())?;
    let (samples, n) = (count("samples", &samples)?, count("n", &n)?);
    let seed = seed_of("seed", &seed)?;
    let m_bar = real("m_bar", &m_bar)?;
    let (lam, mu, q) = crate::kernels::plant_numbers(&lam, &mu, &q)?;
    let overrides = PlantOverrides {
        lambda: lam,
        mu,
        q,
        m: None,
    };
    let plant = overrides.apply(crate::config::plant(py, config)?).py()?;
    let shard: Option<Shard> = shard
        .map(|s| {
            shard_of("shard", &s)?
                .parse()
                .map_err(|e| PyValueError::new_err(format!("shard: {e}")))
        })
        .transpose()?;
    let config = family_dataset(&plant, samples, n, seed, m_bar, shard).py()?;
    if flag("dry_run", &dry_run)? {
        return Ok(None);
    }
    let data = py
        .detach(|| -> anyhow::Result<KernelDataset> {
            let data = KernelDataset::generate_part(&config, shard, &ProgressBar::hidden())?;
            if let Some(out) = &out {
                data.save(out)
                    .with_context(|| format!("writing {}", out.display()))?;
            }
            Ok(data)
        })
        .py()?;
    to_dict(py, data).map(Some)
}

/// Join data-set files (every shard of one data set once, in any order) as
/// `backstep dataset merge` does; written to `out` when given.
#[pyfunction]
#[pyo3(signature = (files, out=None))]
pub fn merge_datasets<'py>(
    py: Python<'py>,
    files: PathsArg,
    out: Option<PathArg>,
) -> PyResult<Bound<'py, PyDict>> {
    let (files, out) = (paths("files", &files)?, path_opt("out", out.as_ref())?);
    let data = py
        .detach(|| -> anyhow::Result<KernelDataset> {
            if let Some(out) = &out {
                check_out_is_new(&files, out)?;
            }
            let data = merge_files(&files)?;
            if let Some(out) = &out {
                data.save(out)
                    .with_context(|| format!("writing {}", out.display()))?;
            }
            Ok(data)
        })
        .py()?;
    to_dict(py, data)
}
