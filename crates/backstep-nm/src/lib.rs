//! # backstep-nm — backstepping boundary control of n + m linear hyperbolic systems
//!
//! ```text
//! u_t + Λ u_x = Σ⁺⁺(x) u + Σ⁺⁻(x) v,    u(0, t) = Q0 v(0, t)
//! v_t − M v_x = Σ⁻⁺(x) u + Σ⁻⁻(x) v,    v(1, t) = U(t)
//! ```
//!
//! n states u travel right, m states v travel left, and the m controls act at x = 1. This
//! crate is the sibling of the 2×2 crate `backstep`, with its own types; it shares the 2×2
//! crate's coefficient expressions.
//!
//! * [`system`] — [`SystemConfig`] (the `[system]` table) and the checked [`System`].
//! * [`kernel`] — the backstepping kernels K (m×n) and L (m×m) on 0 ≤ ξ ≤ x ≤ 1, each entry
//!   marched along its own characteristic, second order up to the lines where they jump.
//! * [`observer`] — the anti-collocated observer (y = v(0, t)): its gains P⁺, P⁻ from the
//!   kernels of a dual system, and its stepper.
//! * [`output_feedback`] — [`OutputFeedback`], the backstepping law on the observer's estimate.

pub mod control;
pub mod controllers;
pub mod error;
pub mod kernel;
pub mod observer;
pub mod output_feedback;
pub mod sim;
pub mod system;

pub use control::{Controller, ExactBackstepping, OpenLoop};
pub use error::{Error, Result};
pub use kernel::{Design, Gains, KernelSolver, NmKernels};
pub use observer::{dual_config, dual_system, ObserverGains, ObserverStepper};
pub use output_feedback::OutputFeedback;
pub use sim::{run, run_from, SimConfig, Simulator, State, Trajectory};
pub use system::{System, SystemConfig};
