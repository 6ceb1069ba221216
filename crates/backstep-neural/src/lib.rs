//! # backstep-neural — a DeepONet for the backstepping kernels
//!
//! A DeepONet Φ_N maps the coupling vector m to the kernels α, β on the triangle
//! 0 ≤ ξ ≤ x ≤ 1 (`docs/neural-operator.md`; Zhang et al.), replacing the numerical Goursat
//! solver in the adaptive controller. Modules, in dependency order:
//!
//! * [`config`] — the serde configuration types: [`DatasetConfig`], [`DeepOnetConfig`],
//!   [`TrainConfig`], the saved model's [`ModelInfo`] and the input scaling ([`InputScaling`]).
//! * [`dataset`] — seeded parameter vectors and their kernels from [`backstep::solve_kernels`],
//!   stored as safetensors ([`KernelDataset`]).
//! * `model` (feature `train`) — the network as a burn module (`DeepOnet`) with MLP, Conv1d
//!   or Conv2d branch.
//! * [`store`] — the saved model folder: `model.safetensors` + `config.json`; with `train`
//!   also saving and loading the burn module.
//! * [`inference`] — the plain-Rust forward pass ([`PlainDeepOnet`]), no burn.
//! * [`gains`] — [`NeuralGains`], the operator behind the [`backstep::GainSource`] seam.
//! * [`guard`] — [`GuardedGains`]: the operator checked against a coarse numerical solve and
//!   its training box, with the numerical solver as fallback.
//! * [`observer_gains`] — [`NeuralObserverGains`]: observer gains p1, p2 from the operator of the
//!   plant's dual.
//! * [`control_kernel`] — the operator θ ↦ g of adaptive output feedback
//!   ([`NeuralControlKernel`], guarded: [`GuardedControlKernel`]).
//! * [`metrics`] — relative L² errors and kernel errors against the numerical solver.
//! * `train` (feature `train`) — MSE, Adam, step learning rate, two phases.
//!
//! Without the `train` feature the crate does not depend on burn: data sets, model loading,
//! inference and metrics need only the `safetensors` crate.
//!
//! ```no_run
//! use backstep::plant::KnownPlant;
//! use backstep::{GainSource, Gains};
//! use backstep_neural::{default_model_dir, NeuralGains};
//!
//! let mut neural = NeuralGains::load(&default_model_dir(), &KnownPlant::paper(), 50)?;
//! let mut gains = Gains::zeros(50);
//! neural.gains(&[0.4, 0.6, 1.0, 0.8], &mut gains)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::path::{Path, PathBuf};

pub mod accuracy;
pub mod config;
pub mod control_kernel;
pub mod dataset;
pub mod error;
pub mod gains;
pub mod guard;
pub mod inference;
mod io;
#[cfg_attr(not(feature = "train"), allow(dead_code))]
mod linalg;
pub mod metrics;
#[cfg(feature = "train")]
pub mod model;
pub mod nm;
pub mod observer_gains;
pub mod operator;
mod silu;
pub mod store;
#[cfg(feature = "train")]
pub mod train;

pub use config::{
    Activation, BranchKind, DatasetConfig, DeepOnetConfig, InputScaling, ModelInfo, TrainConfig,
};
pub use control_kernel::{GuardedControlKernel, NeuralControlKernel};
pub use dataset::{KernelDataset, Shard};
pub use error::{Error, Result};
pub use gains::NeuralGains;
pub use guard::{GuardConfig, GuardReport, GuardedGains};
pub use inference::PlainDeepOnet;
#[cfg(feature = "train")]
pub use model::DeepOnet;
pub use observer_gains::{NeuralObserverAt, NeuralObserverGains};
pub use operator::KernelOperator;
#[cfg(feature = "train")]
pub use train::TrainedModel;

/// Folder of the bundled operator, relative to the workspace root.
pub const DEFAULT_MODEL_DIR: &str = "models/deeponet";

/// The bundled model folder: [`DEFAULT_MODEL_DIR`] under the current directory if it exists
/// there, else the copy embedded in the library ([`bundled_model_dir`]).
pub fn default_model_dir() -> PathBuf {
    bundled_model_dir("deeponet")
}

/// The folder of the bundled model `name` (`deeponet`, `deeponet-varying`, …): `models/name`
/// under the current directory (a clone, or a folder of retrained models), else the copy
/// embedded in the library, extracted on first use under [`backstep_models::cache_root`]
/// (`$BACKSTEP_MODEL_CACHE` chooses the folder). If extracting fails, `models/name` (whose
/// loading then reports the missing folder).
pub fn bundled_model_dir(name: &str) -> PathBuf {
    let local = Path::new("models").join(name);
    if local.is_dir() {
        return local;
    }
    backstep_models::extract(name, &backstep_models::cache_root()).unwrap_or(local)
}
