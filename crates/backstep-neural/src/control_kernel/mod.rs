//! The control-kernel operator θ ↦ g of adaptive output feedback
//! (`docs/neural-operator.md`, "The control-kernel operator").
//!
//! At every step the adaptive output-feedback controller needs the solution g of
//! μ g(x) = −θ̂(x) + ∫₀ˣ g(x − ξ) θ̂(ξ) dξ ([`backstep::kernel::convolution`], O(N²)). This
//! module replaces that solve by a POD-DeepONet, a map between functions on [0, 1]:
//!
//! ```text
//! r = RMS of θ at the S sensors s_i = i/(S − 1),   u_i = θ(s_i)/r,
//! (c_1..c_p, ℓ) = branch(u_1..u_S, r/r_max),
//! g(x) = (r/μ) e^ℓ Σ_k c_k φ_k(x)
//! ```
//!
//! with r_max the largest r of the training set (`r_scale` in the model's `config.json`),
//! φ_k the first p POD modes of the training kernels' shapes g/‖g‖ (orthonormal in the
//! trapezoidal L² of the training grid) and the branch an MLP. The factor r/μ is exact
//! structure: g = −θ/μ + O(θ²), so the network only learns a shape of unit size and a
//! log-gain ℓ that vanishes with θ, and θ ≡ 0 gives g ≡ 0 exactly.
//!
//! * [`data`] — training pairs (θ, g): θ from the canonical map of a box of couplings, and
//!   seeded random smooth functions of the same size, g from the numerical solve.
//! * [`operator`] — [`NeuralControlKernel`], the plain-Rust forward pass behind
//!   [`backstep::kernel::ControlKernelSource`].
//! * [`guard`] — [`GuardedControlKernel`]: the operator checked against two coarse solves at
//!   every step and against its training range, with the numerical solve as fallback.
//! * `train` (feature `train`) — the POD basis and the branch, trained with burn.

pub mod data;
pub mod guard;
pub mod operator;
#[cfg(feature = "train")]
pub mod train;

pub use data::{ControlKernelConfig, ControlKernelData};
pub use guard::GuardedControlKernel;
pub use operator::{ControlKernelInfo, NeuralControlKernel};

/// Name of the bundled control-kernel operator (`models/deeponet-control-kernel`).
pub const CONTROL_KERNEL_MODEL: &str = "deeponet-control-kernel";
