//! `table`: the rows of `backstep table`'s table.json.

use backstep_experiment::table::table as table_rows;
use pyo3::prelude::*;
use pyo3::types::PyList;

use crate::args::{path_opt, reals, PathArg, Reals};
use crate::config::experiment;
use crate::errors::IntoPy;

/// The paper's Table 1 on this machine, as ``backstep table`` computes it, without writing
/// files: for each grid spacing in ``dx`` (each 1/N), the adaptive run with numerical and with
/// neural gains side by side. Returns the rows of ``table.json``, a list of dicts with its
/// keys. ``config`` is an experiment TOML path or a dict of the same shape (as ``--config``),
/// ``model`` the operator folder (as ``--model``; default the bundled one). The GIL is
/// released during the runs. Raises ``ValueError`` for bad input and ``FileNotFoundError``
/// for a missing model.
#[pyfunction]
#[pyo3(signature = (dx=Reals::of(&[0.02, 0.01]), config=None, model=None), text_signature = "(dx=(0.02, 0.01), config=None, model=None)")]
pub fn table<'py>(
    py: Python<'py>,
    dx: Reals,
    config: Option<&Bound<'py, PyAny>>,
    model: Option<PathArg>,
) -> PyResult<Bound<'py, PyList>> {
    let dx = reals("dx", &dx)?;
    let model = path_opt("model", model.as_ref())?;
    let base = experiment(py, config)?;
    let rows = py
        .detach(move || table_rows(&base, &dx, model.as_deref(), &mut |_, _| {}))
        .py()?;
    let text = serde_json::to_string(&rows).py()?;
    Ok(py
        .import("json")?
        .call_method1("loads", (text,))?
        .cast_into::<PyList>()?)
}
