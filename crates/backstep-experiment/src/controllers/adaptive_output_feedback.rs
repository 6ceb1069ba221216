//! `adaptive-output-feedback`: couplings unknown, the measurement y = φ(0) alone; the checks
//! and the build it shares with `adaptive-output-feedback-neural`.

use anyhow::{bail, Result};
use backstep::adaptive::AdaptiveOutputFeedback as Loop;
use backstep::kernel::canonical::CanonicalBounds;
use backstep::kernel::{Canonical, ControlKernelSource, ConvolutionSolver, Sensor};
use backstep::sim::{Measured, NoisySensor};
use backstep::Timed;

use super::{summarize_sensor, Built, Checking, ControllerDef, Held};
use crate::limits::check_kernel_work;
use crate::overrides::Setting;
use crate::run::{RunResult, Summary};
use crate::RunSpec;

/// Adaptive output feedback: the observer canonical form (ρ, θ, κ) estimated from y = φ(0)
/// and U, the control kernel from the numerical Volterra solve.
#[derive(Debug, Clone, Copy)]
pub struct AdaptiveOutputFeedback;

/// The settings of both adaptive output-feedback controllers besides the operator's.
pub(crate) const SETTINGS: &[Setting] = &[Setting::SensorNoise, Setting::Seed, Setting::Estimator];

impl ControllerDef for AdaptiveOutputFeedback {
    fn name(&self) -> &'static str {
        "adaptive-output-feedback"
    }

    fn help(&self) -> &'static str {
        "Adaptive output feedback: couplings unknown, the measurement y = φ(0) alone"
    }

    fn settings(&self) -> &'static [Setting] {
        SETTINGS
    }

    fn tables(&self) -> &'static [&'static str] {
        &["adaptive_output", "observer"]
    }

    fn check(&self, cx: &Checking<'_>, _warnings: &mut Vec<String>) -> Result<()> {
        check(cx).map(|_| ())
    }

    fn build<'a>(&self, spec: &'a RunSpec, _held: &'a mut Held) -> Result<Built<'a>> {
        let setup = spec.sim.setup();
        build(spec, Box::new(ConvolutionSolver::new(setup.plant.mu, setup.n)?))
    }

    fn finish(&self, spec: &RunSpec, held: &mut Held) -> Result<()> {
        finish(spec, held)
    }

    fn summarize(&self, result: &RunResult, summary: &mut Summary<'_>) {
        summarize_sensor(result, summary);
    }
}

/// The kernel work is bounded, the plant constant, the sensor anti-collocated; the bounds of
/// the estimates (which checks q ≠ 0 and the initial estimates against them).
pub(crate) fn check(cx: &Checking<'_>) -> Result<CanonicalBounds> {
    let exp = cx.experiment;
    check_kernel_work(exp.sim.steps(), exp.sim.n)?;
    if exp.sim.plant.as_constant().is_none() {
        if exp.model.is_some() {
            bail!("adaptive output feedback is built for constant coefficients, and the linearisation of this [model] varies in x: use output-feedback (known coefficients) or a state-feedback controller with it");
        }
        bail!("adaptive output feedback is built for constant coefficients: write λ, μ and m as numbers and leave the shapes g at 1");
    }
    if exp.observer.sensor != Sensor::AntiCollocated {
        bail!("adaptive output feedback measures y = φ(0): set [observer] sensor = \"anti-collocated\" (or leave it out)");
    }
    Ok(exp.adaptive_output.bounds(cx.sim.setup())?)
}

/// The controller on the control-kernel `source`, timed, behind the noisy sensor of φ(0).
pub(crate) fn build<'a>(
    spec: &'a RunSpec,
    source: Box<dyn ControlKernelSource + 'a>,
) -> Result<Built<'a>> {
    let exp = &spec.experiment;
    let kernel = Timed::new(source);
    let (clock, gain_source) = (kernel.clock(), kernel.inner().name().to_string());
    let controller = Loop::new(spec.sim.setup(), exp.adaptive_output, kernel)?;
    let sensor = NoisySensor::new(Sensor::AntiCollocated, exp.observer.noise, exp.observer.seed);
    Ok(Built {
        controller: Box::new(Measured::new(controller, sensor)),
        clock,
        gain_source,
    })
}

/// The true plant's canonical form, for comparison with the estimates.
pub(crate) fn finish(spec: &RunSpec, held: &mut Held) -> Result<()> {
    if let Some(p) = spec.experiment.sim.plant.as_constant() {
        held.canonical = Some(Canonical::of(&p, spec.sim.setup().n)?);
    }
    Ok(())
}
