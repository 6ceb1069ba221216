//! `output-feedback`: backstepping with the true parameters on the state of a boundary
//! observer.

use anyhow::Result;
use backstep::kernel::ObserverSolver;
use backstep::sim::OutputFeedback as Loop;

use super::{plant_gains, summarize_sensor, Built, ControllerDef, Held};
use crate::overrides::Setting;
use crate::run::{RunResult, Summary};
use crate::RunSpec;

/// The true plant's gains applied to the estimate of an observer fed by the sensor of
/// `[observer]` (anti-collocated y0 = φ(0) or collocated y1 = ψ(1)), with its noise.
#[derive(Debug, Clone, Copy)]
pub struct OutputFeedback;

impl ControllerDef for OutputFeedback {
    fn name(&self) -> &'static str {
        "output-feedback"
    }

    fn help(&self) -> &'static str {
        "Backstepping with the true parameters on the state of a boundary observer"
    }

    fn settings(&self) -> &'static [Setting] {
        &[Setting::Sensor, Setting::SensorNoise, Setting::Seed]
    }

    fn tables(&self) -> &'static [&'static str] {
        &["observer"]
    }

    fn build<'a>(&self, spec: &'a RunSpec, _held: &'a mut Held) -> Result<Built<'a>> {
        let (exp, sim) = (&spec.experiment, &spec.sim);
        let (source, clock, gain_source) = plant_gains(sim)?;
        let observer = ObserverSolver::for_checked(sim.plant(), exp.observer.sensor, exp.sim.n)?;
        let controller =
            Loop::with_observer_gains(sim.setup(), sim.plant(), source, observer, &exp.observer)?
                .with_sensor_delay(exp.actuator.sensor_delay, exp.sim.dt)?;
        Ok(Built {
            controller: Box::new(controller),
            clock,
            gain_source,
        })
    }

    fn summarize(&self, result: &RunResult, summary: &mut Summary<'_>) {
        summarize_sensor(result, summary);
    }
}
