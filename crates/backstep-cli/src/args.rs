//! Arguments shared by several commands. Every numeric flag takes negative values in the
//! natural spelling (`--q -0.7`, `--m -3,3.5,-2,1`).

use std::path::Path;

use anyhow::Result;
use backstep::VaryingPlant;
use backstep_experiment::overrides::four;
use backstep_experiment::{ActuationOverrides, Experiment, PlantOverrides};
use clap::Args;

/// The known plant data `--lambda`, `--mu`, `--q`; each one not given keeps its base value
/// (the config file's, else the paper's 1).
#[derive(Debug, Clone, Copy, Default, Args)]
pub struct PlantArgs {
    /// Speed λ > 0 of ψ [default: the config's, else 1].
    #[arg(long, allow_hyphen_values = true)]
    pub lambda: Option<f64>,
    /// Speed μ > 0 of φ [default: the config's, else 1].
    #[arg(long, allow_hyphen_values = true)]
    pub mu: Option<f64>,
    /// Boundary reflection q [default: the config's, else 1].
    #[arg(long, allow_hyphen_values = true)]
    pub q: Option<f64>,
}

impl PlantArgs {
    /// The overrides of the plant, with `--m` if given.
    pub fn overrides(&self, m: Option<&[f64]>) -> Result<PlantOverrides> {
        Ok(PlantOverrides {
            lambda: self.lambda,
            mu: self.mu,
            q: self.q,
            m: m.map(|m| four("--m", m)).transpose()?,
        })
    }

    /// The `[sim.plant]` of `config` (default: the paper's plant) with the flags applied.
    pub fn plant(&self, config: Option<&Path>, m: Option<&[f64]>) -> Result<VaryingPlant> {
        let base = Experiment::load_or_default(config)?.sim.plant;
        self.overrides(m)?.apply(base)
    }
}

/// The plant's proximal reflection, the part of it the design keeps, and the input delay
/// (docs/actuation.md); each one given overrides the config.
#[derive(Debug, Clone, Copy, Default, Args)]
pub struct ActuationArgs {
    /// Proximal reflection ρ of the plant: φ(1) = ρ ψ(1) + U [default: the config's, else 0].
    #[arg(long, value_name = "RHO", allow_hyphen_values = true)]
    pub reflection: Option<f64>,
    /// The part ρ̃ of ρ the exact law keeps: U = −(ρ − ρ̃) ψ(1) + ∫α ψ + ∫β φ [default: the
    /// config's, else 0 = full cancellation].
    #[arg(long, value_name = "RHO_TILDE", allow_hyphen_values = true)]
    pub keep_reflection: Option<f64>,
    /// Input delay δ ≥ 0: U computed at t acts at t + δ [default: the config's, else 0].
    #[arg(long, value_name = "DELTA", allow_hyphen_values = true)]
    pub input_delay: Option<f64>,
}

impl ActuationArgs {
    /// The flags as overrides of the experiment.
    pub fn overrides(&self) -> ActuationOverrides {
        ActuationOverrides {
            reflection: self.reflection,
            keep_reflection: self.keep_reflection,
            input_delay: self.input_delay,
            ..ActuationOverrides::default()
        }
    }
}

/// The actuator between controller and plant besides its delay: zero-order hold, saturation
/// and rate limit, and the sensor's delay (docs/actuation.md); each one given overrides the config's `[actuator]`.
#[derive(Debug, Clone, Copy, Default, Args)]
pub struct ActuatorArgs {
    /// Zero-order hold of period H: U updated at the multiples of H (a whole number of steps
    /// dt, at least one) and held between [default: the config's, else none].
    #[arg(long, value_name = "H", allow_hyphen_values = true)]
    pub hold: Option<f64>,
    /// Saturation: |U| ≤ UMAX on what reaches the plant [default: the config's, else none].
    #[arg(long, value_name = "UMAX", allow_hyphen_values = true)]
    pub saturation: Option<f64>,
    /// Rate limit: |dU/dt| ≤ R on what reaches the plant, per control step [default: the
    /// config's, else none].
    #[arg(long, value_name = "R", allow_hyphen_values = true)]
    pub rate_limit: Option<f64>,
    /// Output feedback: the measurement y taken at t reaches the observer at t + DELTA_S
    /// [default: the config's, else 0].
    #[arg(long, value_name = "DELTA_S", allow_hyphen_values = true)]
    pub sensor_delay: Option<f64>,
    /// When U is updated: `periodic` (every step, or every --hold) or `event` (the dynamic
    /// trigger, parameters in `[actuator.trigger]`) [default: the config's, else periodic].
    #[arg(long, value_name = "KIND")]
    pub trigger: Option<backstep::sim::TriggerKind>,
}

impl ActuatorArgs {
    /// `overrides` with these flags added.
    pub fn overrides(&self, overrides: ActuationOverrides) -> ActuationOverrides {
        ActuationOverrides {
            hold: self.hold,
            saturation: self.saturation,
            rate_limit: self.rate_limit,
            sensor_delay: self.sensor_delay,
            trigger: self.trigger,
            ..overrides
        }
    }
}
