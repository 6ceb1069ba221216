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

    fn check(&self, cx: &Checking<'_>, warnings: &mut Vec<String>) -> Result<()> {
        check(cx, warnings).map(|_| ())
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
/// the estimates (which checks q ≠ 0 and the initial estimates against them), with a warning
/// when the true plant's ρ, θ or κ lies outside them (the estimates cannot reach it).
pub(crate) fn check(cx: &Checking<'_>, warnings: &mut Vec<String>) -> Result<CanonicalBounds> {
    let exp = cx.experiment;
    check_kernel_work(exp.sim.steps(), exp.sim.n)?;
    let Some(plant) = exp.sim.plant.as_constant() else {
        if exp.model.is_some() {
            bail!("adaptive output feedback is built for constant coefficients, and the linearisation of this [model] varies in x: use output-feedback (known coefficients) or a state-feedback controller with it");
        }
        bail!("adaptive output feedback is built for constant coefficients: write λ, μ and m as numbers and leave the shapes g at 1");
    };
    if exp.observer.sensor != Sensor::AntiCollocated {
        bail!("adaptive output feedback measures y = φ(0): set [observer] sensor = \"anti-collocated\" (or leave it out)");
    }
    let bounds = exp.adaptive_output.bounds(cx.sim.setup())?;
    // On at most 200 intervals: the bounds have a margin of 25 %, the grid's error is far less.
    let truth = Canonical::of(&plant, exp.sim.n.min(200))?;
    let max_abs = |v: &[f64]| v.iter().fold(0.0_f64, |a, x| a.max(x.abs()));
    let (theta, kappa) = (max_abs(&truth.theta), max_abs(&truth.kappa));
    let inside = (bounds.rho[0]..=bounds.rho[1]).contains(&truth.rho)
        && theta <= bounds.theta
        && kappa <= bounds.kappa;
    if !inside {
        warnings.push(format!(
            "the true plant's ρ = {:.4}, max |θ| = {theta:.4}, max |κ| = {kappa:.4} lie outside the bounds of the estimates (ρ in [{:.4}, {:.4}], θ̄ = {:.4}, κ̄ = {:.4}, from m̄ = {:?} unless set in [adaptive_output]); the estimates cannot reach them",
            truth.rho, bounds.rho[0], bounds.rho[1], bounds.theta, bounds.kappa, exp.adaptive_output.m_bar
        ));
    }
    Ok(bounds)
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
        controller: Box::new(
            Measured::new(controller, sensor)
                .with_sensor_delay(exp.actuator.sensor_delay, exp.sim.dt)?,
        ),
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
