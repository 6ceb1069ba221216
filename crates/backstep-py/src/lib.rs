//! The Python module `backstep._backstep`, re-exported by the `backstep` package
//! (`python/backstep/__init__.py`): kernels, closed-loop runs, the plant stepper and the
//! trained operator and the operator's data sets, with numpy arrays in and out.
//!
//! The module calls the same library functions as the `backstep` command line; the
//! experiment files and the limit on kernel work are the command line's own code
//! (`crates/backstep-cli/src/{experiment,limits}.rs`), compiled into the module, so that a
//! config file, a refusal and an error read the same from both. Long calls release the GIL.

mod arrays;
mod dataset;
mod errors;
#[path = "../../backstep-cli/src/experiment.rs"]
mod experiment;
mod kernels;
#[path = "../../backstep-cli/src/limits.rs"]
mod limits;
// The command line's operator loading; `applied` (for its figures) is not used here.
mod operator;
mod plant;
mod simulate;
#[allow(dead_code)]
#[path = "../../backstep-cli/src/source.rs"]
mod source;

use pyo3::prelude::*;

/// backstep: backstepping boundary control of 2×2 hyperbolic PDEs (the Rust core).
#[pymodule]
fn _backstep(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(kernels::kernels, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(plant::backstepping_u, m)?)?;
    m.add_function(wrap_pyfunction!(dataset::dataset, m)?)?;
    m.add_function(wrap_pyfunction!(dataset::merge_datasets, m)?)?;
    m.add_class::<kernels::KernelSolver>()?;
    m.add_class::<operator::NeuralOperator>()?;
    m.add_class::<plant::Plant>()?;
    m.add("DivergedError", m.py().get_type::<errors::DivergedError>())?;
    m.add("CONTROLLERS", simulate::CONTROLLERS.to_vec())?;
    m.add(
        "DEFAULT_MODEL_DIR",
        backstep_neural::default_model_dir().display().to_string(),
    )?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
