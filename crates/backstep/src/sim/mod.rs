//! Closed-loop simulation: the plant stepper, controllers, and the run loop with its records.
//!
//! * [`plant`] — time stepping of (ψ, φ) with a chosen [`crate::transport::Scheme`].
//! * [`actuator`] — [`ActuatorConfig`] and [`Actuator`]: delay, zero-order hold, rate limit and
//!   saturation between controller and plant.
//! * [`controller`] — the [`Controller`] trait, open loop U = 0 and exact-parameter backstepping.
//! * [`setup`] — [`Setup`]: the known plant, grid, step and scheme a controller is built for.
//! * [`observer`] — [`Observer`]: the plant copy with output injection from one boundary
//!   measurement; [`output_feedback`] — [`OutputFeedback`], backstepping on its estimate.
//! * [`sensor`] — the measurement channel: [`OutputController`] (given y and U only) behind
//!   [`Measured`], which owns the [`NoisySensor`].
//! * [`run`] — [`SimConfig`] (defaults: the paper's case), [`ClosedLoop`], [`Trajectory`].

pub mod actuator;
pub mod controller;
pub mod observer;
pub mod output_feedback;
pub mod plant;
pub mod profile;
pub mod run;
pub mod sensor;
pub mod setup;

pub use actuator::{
    Actuator, ActuatorConfig, ActuatorStats, DelayLine, TriggerConfig, TriggerKind,
};
pub use controller::{Controller, ExactBackstepping, OpenLoop};
pub use observer::Observer;
pub use output_feedback::{ObserverConfig, OutputFeedback};
pub use plant::{estimation_error, PlantSim, PlantState, Stepper};
pub use profile::Profile;
pub use run::{ClosedLoop, SimConfig, Trajectory};
pub use sensor::{Measured, NoisySensor, OutputController};
pub use setup::Setup;
