//! Error type of the core crate.

use std::sync::Arc;

/// A number as a message shows it: `1e-300`, not its 302 digits (plain decimals in
/// 1e-4 ≤ |v| < 1e15, and for 0).
pub fn shown(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e15).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

/// Everything that can go wrong in the core numerics, with the offending value.
#[derive(Debug, thiserror::Error, Clone)]
#[non_exhaustive]
pub enum Error {
    /// A scalar parameter is outside its valid range.
    #[error("invalid parameter {name} = {}: {reason}", shown(*value))]
    InvalidParameter {
        /// Field name, e.g. `mu` or `m[2]`.
        name: String,
        /// The rejected value.
        value: f64,
        /// What the valid range is.
        reason: &'static str,
    },
    /// A coefficient of x that does not parse, is not finite, or leaves its range.
    #[error("invalid coefficient {name} = {text}: {reason}")]
    InvalidCoefficient {
        /// Field name, e.g. `mu` or `m3`.
        name: String,
        /// The coefficient as written.
        text: String,
        /// What is wrong, with the offending point when there is one.
        reason: String,
    },
    /// A grid size is too small for the method.
    #[error("invalid grid size {name} = {value}: {reason}")]
    InvalidGrid {
        /// Field name, e.g. `n`.
        name: &'static str,
        /// The rejected value.
        value: usize,
        /// What the valid range is.
        reason: &'static str,
    },
    /// A grid or run so large that it would exhaust memory or run for days.
    #[error(
        "{name} = {} is too large: {what} would need {need}; the limit is {limit}: {hint}",
        count(*.value)
    )]
    TooLarge {
        /// Field name, e.g. `n` or `steps`.
        name: &'static str,
        /// The rejected value.
        value: f64,
        /// What would be allocated or run.
        what: &'static str,
        /// The estimated need, e.g. `320.0 GB`.
        need: String,
        /// The limit in force.
        limit: String,
        /// How to stay within it or raise it.
        hint: &'static str,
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
    /// The grid is too coarse for the couplings: a local trapezoid system of the kernel march
    /// is not safely invertible (its pivot must be ≥ 1e-3).
    #[error("grid too coarse for these coefficients: the kernel march's local pivot {pivot} = {value:.4e} at N = {n} must be ≥ 1e-3; {remedy}")]
    GridTooCoarse {
        /// Which pivot, as its formula in the plant's coefficients.
        pivot: &'static str,
        /// Its value at this N.
        value: f64,
        /// Intervals of the grid.
        n: usize,
        /// What to do: the smallest N that passes, or which coefficient is out of reach.
        remedy: String,
    },
    /// The kernel values overflowed: the coefficients are far too large for this grid.
    #[error("kernel values overflowed at N = {n}: the plant's coefficients are far too large")]
    KernelOverflow {
        /// Intervals of the grid.
        n: usize,
    },
    /// An implicit trapezoid equation whose coefficient 1 − h β/2 vanishes.
    #[error("{what}: 1 − h β/2 = {value:.3e} vanishes at N = {n}; refine the grid")]
    SingularTrapezoid {
        /// Where (`control law` or `inverse kernel at x = …`).
        what: String,
        /// The coefficient.
        value: f64,
        /// Intervals of the grid.
        n: usize,
    },
    /// A controller was built for another plant, grid, time step or scheme than the loop's.
    #[error("controller and loop disagree on {what}: controller has {controller}, loop has {closed_loop}")]
    SetupMismatch {
        /// `plant`, `n`, `dt` or `scheme`.
        what: &'static str,
        /// The controller's value.
        controller: String,
        /// The loop's value.
        closed_loop: String,
    },
    /// The simulated state stopped being finite or blew past the divergence bound.
    #[error("simulation diverged at t = {time:.4}: {what}")]
    Diverged {
        /// Simulation time of the failure.
        time: f64,
        /// What was observed.
        what: String,
    },
    /// A nonlinear model's initial state outside its physical domain, or outside the regime
    /// its boundary conditions need (one wave each way).
    #[error("the initial state {what}")]
    InitialState {
        /// Where and what, e.g. `at x = 412 m is supercritical: …`.
        what: String,
    },
    /// One row of a batch of gains failed ([`crate::control::gains_batch`]).
    #[error("row {row}: {source}")]
    BatchRow {
        /// Index of the row in the batch.
        row: usize,
        /// Why it failed.
        source: Box<Error>,
    },
    /// A gain source failed (e.g. a neural model could not evaluate); the cause is kept.
    #[error(transparent)]
    GainSource(Arc<dyn std::error::Error + Send + Sync>),
}

impl Error {
    /// Wrap the error of a gain source (e.g. the neural crate's) without flattening it.
    pub fn gain_source(e: impl std::error::Error + Send + Sync + 'static) -> Self {
        Error::GainSource(Arc::new(e))
    }
}

/// A count as an integer while it is one of a readable size, else in exponent form.
fn count(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e12 {
        format!("{v}")
    } else {
        format!("{v:.3e}")
    }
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
