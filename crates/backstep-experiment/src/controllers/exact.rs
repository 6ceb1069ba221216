//! `exact`: backstepping with the true parameters.

use anyhow::Result;
use backstep::sim::ExactBackstepping;

use super::{plant_gains, Built, ControllerDef, Held};
use crate::RunSpec;

/// Backstepping with the true plant's own gains (a source asked for no θ); for a plant with
/// the proximal reflection ρ, U = −(ρ − ρ̃) ψ(1) + ∫α ψ + ∫β φ with `[design] keep_reflection`
/// = ρ̃.
#[derive(Debug, Clone, Copy)]
pub struct Exact;

impl ControllerDef for Exact {
    fn name(&self) -> &'static str {
        "exact"
    }

    fn help(&self) -> &'static str {
        "Backstepping with the true parameters"
    }

    fn build<'a>(&self, spec: &'a RunSpec, _held: &'a mut Held) -> Result<Built<'a>> {
        let (source, clock, gain_source) = plant_gains(&spec.sim)?;
        let rho = spec.experiment.sim.plant.reflection;
        let rho_tilde = spec.experiment.design.keep_reflection;
        let controller =
            ExactBackstepping::new(spec.sim.setup(), source)?.with_reflection(rho, rho_tilde)?;
        Ok(Built {
            controller: Box::new(controller),
            clock,
            gain_source,
        })
    }
}
