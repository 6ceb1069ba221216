//! Closed-loop simulation: the plant stepper, controllers, and the run loop with its records.
//!
//! * [`plant`] — time stepping of (ψ, φ) with a chosen [`crate::transport::Scheme`].
//! * [`controller`] — the [`Controller`] trait, open loop U = 0 and exact-parameter backstepping.
//! * [`run`] — [`SimConfig`] (defaults: the paper's case), [`simulate`], [`Trajectory`].

pub mod controller;
pub mod plant;
pub mod profile;
pub mod run;

pub use controller::{Controller, ExactBackstepping, OpenLoop};
pub use plant::{PlantSim, PlantState};
pub use profile::Profile;
pub use run::{simulate, SimConfig, Trajectory};
