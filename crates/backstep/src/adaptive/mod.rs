//! Adaptive backstepping by the swapping design (docs/model.md#adaptive-design).
//!
//! * [`filters`] — the six swapping filters n1..n3, z1..z3 and the estimates ψ̂, φ̂.
//! * [`laws`] — normalised gradient update laws with projection onto |m̂_i| ≤ m̄_i.
//! * [`controller`] — [`AdaptiveController`]: certainty-equivalence backstepping with the gains
//!   recomputed from m̂ at every control step by a [`crate::GainSource`].
//! * [`output_feedback`] — [`AdaptiveOutputFeedback`]: the couplings unknown and y = φ(0, t)
//!   the only measurement; estimates of the canonical form (ρ, θ, κ) from delay lines of y and
//!   U, and the control kernel ĝ of θ̂ at every step from a [`crate::kernel::ControlKernelSource`].
//!   Its filter double integrals are correlations with the delay line of y, taken by FFT
//!   (`filter_integrals`, on the delay lines of `delay_line`); its least-squares covariance is
//!   `least_squares`.

pub mod controller;
mod delay_line;
mod filter_integrals;
pub mod filters;
pub mod laws;
mod least_squares;
pub mod output_feedback;

pub use controller::{AdaptiveConfig, AdaptiveController};
pub use filters::Filters;
pub use output_feedback::{AdaptiveOutputConfig, AdaptiveOutputFeedback, Estimator};
