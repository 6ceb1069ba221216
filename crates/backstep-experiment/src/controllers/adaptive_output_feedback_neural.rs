//! `adaptive-output-feedback-neural`: adaptive output feedback with the control kernel ĝ from
//! the trained operator θ̂ ↦ ĝ.

use anyhow::Result;
use backstep::error::shown;

use super::{adaptive_output_feedback as aof, Built, Checking, ControllerDef, Held};
use crate::overrides::Setting;
use crate::run::{RunResult, Summary};
use crate::source::{control_kernel_model_dir, ControlKernelOperator};
use crate::RunSpec;

/// Adaptive output feedback whose control kernel comes from the trained operator, bare or
/// behind its guard.
#[derive(Debug, Clone, Copy)]
pub struct AdaptiveOutputFeedbackNeural;

/// The settings of the adaptive output-feedback controllers and of the operator.
const SETTINGS: &[Setting] = &[
    Setting::Model,
    Setting::Guard,
    Setting::GuardEvery,
    Setting::GuardNCoarse,
    Setting::GuardTolerance,
    Setting::AllowExtrapolation,
    Setting::FullDiagnostics,
    Setting::SensorNoise,
    Setting::Seed,
    Setting::Estimator,
];

impl ControllerDef for AdaptiveOutputFeedbackNeural {
    fn name(&self) -> &'static str {
        "adaptive-output-feedback-neural"
    }

    fn help(&self) -> &'static str {
        "Adaptive output feedback, the control kernel ĝ from the trained operator θ̂ ↦ ĝ"
    }

    fn settings(&self) -> &'static [Setting] {
        SETTINGS
    }

    fn tables(&self) -> &'static [&'static str] {
        &["adaptive_output", "observer", "guard"]
    }

    /// Fatal errors first: the operator is loaded here (its files, μ, the guard's tolerance),
    /// so that no warning precedes a refusal. A projection bound θ̄ beyond the operator's
    /// training set is warned of only when set explicitly: the default θ̄ of the m̄ box is
    /// far wider by design, and the guard answers θ̂ beyond the operator with the solver.
    fn check(&self, cx: &Checking<'_>, warnings: &mut Vec<String>) -> Result<()> {
        let bounds = aof::check(cx, warnings)?;
        let exp = cx.experiment;
        let setup = cx.sim.setup();
        let model = cx.overrides.model.as_deref();
        let op = ControlKernelOperator::load(model, setup.plant.mu, setup.n, &exp.guard)?;
        let explicit = exp.adaptive_output.theta_bound.is_some();
        if explicit && !exp.guard.allow_extrapolation && bounds.theta > op.theta_max() {
            warnings.push(format!(
                "the projection bound θ̄ = {} of [adaptive_output] exceeds the largest |θ| = {:.3} the operator in {} was trained on: steps with max |θ̂| beyond it use the numerical solve (lower [adaptive_output] theta_bound, or pass --allow-extrapolation to silence this)",
                shown(bounds.theta),
                op.theta_max(),
                control_kernel_model_dir(model).display()
            ));
        }
        Ok(())
    }

    fn prepare(&self, spec: &RunSpec, held: &mut Held) -> Result<()> {
        let setup = spec.sim.setup();
        held.control_kernel = Some(ControlKernelOperator::load(
            spec.model.as_deref(),
            setup.plant.mu,
            setup.n,
            &spec.experiment.guard,
        )?);
        Ok(())
    }

    fn build<'a>(&self, spec: &'a RunSpec, held: &'a mut Held) -> Result<Built<'a>> {
        let op = held
            .control_kernel
            .as_mut()
            .expect("prepare loads the operator");
        aof::build(spec, Box::new(op.source()))
    }

    fn finish(&self, spec: &RunSpec, held: &mut Held) -> Result<()> {
        aof::finish(spec, held)
    }

    fn summarize(&self, result: &RunResult, summary: &mut Summary<'_>) {
        super::summarize_sensor(result, summary);
    }
}
