//! The Python module `backstep._backstep`, re-exported by the `backstep` package
//! (`python/backstep/__init__.py`): kernels, closed-loop runs, the plant stepper and the
//! trained operator and the operator's data sets, with numpy arrays in and out.
//!
//! The module is a front end of the `backstep-experiment` crate, as the `backstep` command
//! line is: keyword arguments become its overrides, its results become dicts of numpy
//! arrays, so that a config file, a refusal, an error and a number read the same from both.
//! Long calls release the GIL.

mod args;
mod arrays;
mod batch;
mod config;
mod dataset;
mod errors;
mod kernels;
mod nm;
mod nonlinear;
mod operator;
mod plant;
mod simulate;
mod table;

use backstep_experiment::ControllerKind;
use pyo3::prelude::*;

/// backstep: backstepping boundary control of 2×2 hyperbolic PDEs (the Rust core).
#[pymodule]
fn _backstep(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(kernels::kernels, m)?)?;
    m.add_function(wrap_pyfunction!(kernels::observer_gains, m)?)?;
    m.add_function(wrap_pyfunction!(kernels::canonical_form, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(table::table, m)?)?;
    m.add_function(wrap_pyfunction!(plant::backstepping_u, m)?)?;
    m.add_function(wrap_pyfunction!(dataset::dataset, m)?)?;
    m.add_function(wrap_pyfunction!(dataset::merge_datasets, m)?)?;
    m.add_class::<kernels::KernelSolver>()?;
    m.add_class::<operator::NeuralOperator>()?;
    m.add_class::<plant::Plant>()?;
    m.add_class::<nonlinear::NonlinearEpisode>()?;
    m.add_class::<batch::EpisodeBatch>()?;
    m.add_class::<batch::PlantBatch>()?;
    m.add("DivergedError", m.py().get_type::<errors::DivergedError>())?;
    let controllers: Vec<&str> = ControllerKind::ALL.iter().map(|c| c.name()).collect();
    m.add("CONTROLLERS", controllers)?;
    m.add(
        "DEFAULT_MODEL_DIR",
        backstep_neural::default_model_dir().display().to_string(),
    )?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
