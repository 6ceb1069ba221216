//! Error type of the core crate.

/// Everything that can go wrong in the core numerics, with the offending value.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum Error {
    /// A scalar parameter is outside its valid range.
    #[error("invalid parameter {name} = {value}: {reason}")]
    InvalidParameter {
        /// Field name, e.g. `mu` or `m[2]`.
        name: String,
        /// The rejected value.
        value: f64,
        /// What the valid range is.
        reason: &'static str,
    },
    /// A grid size is too small (or too large) for the method.
    #[error("invalid grid size {name} = {value}: {reason}")]
    InvalidGrid {
        /// Field name, e.g. `n`.
        name: &'static str,
        /// The rejected value.
        value: usize,
        /// What the valid range is.
        reason: &'static str,
    },
    /// An explicit scheme would be unstable with the chosen step.
    #[error("unstable time step: CFL number {cfl:.4} > 1 for speed {speed} with dx = {dx}, dt = {dt} (use a smaller dt or the characteristic scheme)")]
    UnstableTimeStep {
        /// |speed| dt / dx.
        cfl: f64,
        /// Transport speed.
        speed: f64,
        /// Grid spacing.
        dx: f64,
        /// Time step.
        dt: f64,
    },
    /// Buffers of mismatched length were passed in.
    #[error("length mismatch for {what}: expected {expected}, got {got}")]
    LengthMismatch {
        /// Which buffer.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// The discrete problem broke down (e.g. a singular local solve on a very coarse grid).
    #[error("numerical breakdown: {0}")]
    Breakdown(String),
    /// The simulated state stopped being finite or blew past the divergence bound.
    #[error("simulation diverged at t = {time:.4}: {what}")]
    Diverged {
        /// Simulation time of the failure.
        time: f64,
        /// What was observed.
        what: String,
    },
    /// A gain source failed (e.g. a neural model could not evaluate).
    #[error("gain source failed: {0}")]
    GainSource(String),
}

/// Result alias of the core crate.
pub type Result<T> = std::result::Result<T, Error>;

/// Reject a non-finite value, naming the field.
pub(crate) fn finite(name: &str, value: f64) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Error::InvalidParameter {
            name: name.to_string(),
            value,
            reason: "must be finite",
        })
    }
}

/// Reject a value that is not finite and strictly positive, naming the field.
pub(crate) fn positive(name: &str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(Error::InvalidParameter {
            name: name.to_string(),
            value,
            reason: "must be finite and > 0",
        })
    }
}
