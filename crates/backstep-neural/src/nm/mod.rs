//! A neural operator for the gains of n + m systems (the `backstep-nm` crate's kernels).
//!
//! * [`family`] — [`NmFamily`]: a `[system]` whose couplings are multipliers θ of fixed
//!   shapes, in a box, and its members.
//! * [`data`] — [`NmDataset`]: seeded θ and the solver's gains, whole or sharded.
//! * [`operator`] — [`NmGainOperator`]: the POD-DeepONet θ ↦ K(1, ·), L(1, ·) in plain Rust.
//! * [`guard`] — [`GuardedNmGains`]: the operator checked against its box and a coarse solve
//!   at every call, with the solver as fallback.
//! * [`source`] — the operator folder a front end names (or the bundled one), checked against
//!   the system and design asked for, and the gains of a closed loop with their report.
//! * `train` (feature `train`) — the POD basis and the branch, trained with burn, and the
//!   DeepONet with an MLP trunk it is compared with.

pub mod data;
pub mod family;
pub mod guard;
pub mod operator;
pub mod source;
#[cfg(feature = "train")]
pub mod train;

pub use data::{solve_gains, NmDataConfig, NmDataset};
pub use family::{FamilyConfig, NmFamily};
pub use guard::{GuardedNmGains, NmAccuracy};
pub use operator::{gains_error, NmGainOperator, NmOperatorInfo, NmTrainConfig};
pub use source::{
    design_name, model_dir, neural_gains, operator_for, NeuralGainsReport, NeuralGainsRequest,
};

/// Name of the bundled 2 + 2 operator (`models/nm-deeponet`).
pub const NM_MODEL: &str = "nm-deeponet";
