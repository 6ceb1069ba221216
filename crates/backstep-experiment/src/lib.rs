//! What a backstep run *is*, in one place for every front end (the `backstep` command line
//! and the Python package): the experiment file ([`Experiment`]), the controller kinds
//! ([`ControllerKind`], each defined by a [`ControllerDef`] in [`controllers`]), the overrides a user gives on top of a file ([`Overrides`]), where
//! the gains come from ([`source`]), the closed-loop run and its summary ([`run()`],
//! [`RunResult`], [`Summary`]), the kernel and observer-kernel reports ([`report`]) and the
//! data sets of a plant family ([`dataset`]).
//!
//! A front end turns its arguments into [`Overrides`], checks them into a [`RunSpec`], runs
//! it, and writes the result its own way (files and figures, or a dict of numpy arrays).
//!
//! ```no_run
//! use backstep_experiment::{run, ControllerKind, Experiment, Overrides, RunSpec, Spelling};
//!
//! let overrides = Overrides { t_final: Some(1.0), ..Overrides::default() };
//! let spec = RunSpec::new(ControllerKind::Adaptive, Experiment::default(), &overrides, Spelling::Flag)?;
//! let result = run(&spec, &mut |_, _, _| {}, &mut |_, _| {})?;
//! println!("{}", serde_json::to_string(&result.summary())?);
//! # Ok::<(), anyhow::Error>(())
//! ```

pub mod controllers;
pub mod dataset;
pub mod experiment;
pub mod limits;
pub mod nonlinear;
pub mod overrides;
pub mod report;
pub mod run;
pub mod source;
pub mod table;

pub use controllers::{ControllerDef, ControllerKind};
pub use experiment::Experiment;
pub use nonlinear::{ModelConfig, ModelKind, PlantKind};
pub use overrides::{ActuationOverrides, Overrides, PlantOverrides, Setting, Spelling};
pub use run::{run, Diverged, NonlinearRun, RunResult, RunSpec, Summary};
