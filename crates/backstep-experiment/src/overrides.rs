//! What a user sets on top of an experiment file: the command line's flags and the Python
//! keywords fill the same [`Overrides`].

use std::path::PathBuf;

use anyhow::{bail, Result};
use backstep::adaptive::Estimator;
use backstep::kernel::Sensor;
use backstep::plant::Coefficient;
use backstep::transport::Scheme;
use backstep::{KnownPlant, VaryingPlant};

use crate::{ControllerKind, Experiment, PlantKind};
use backstep::Theta;

/// How a front end names its settings in error messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Spelling {
    /// Command-line flags: `--guard-every is only read by --controller adaptive-neural`.
    Flag,
    /// Python keywords: `guard_every is only read by controller="adaptive-neural"`.
    Keyword,
}

impl Spelling {
    /// `keyword` or `flag`, as this front end names the setting.
    pub fn setting(self, keyword: &'static str, flag: &'static str) -> &'static str {
        match self {
            Self::Flag => flag,
            Self::Keyword => keyword,
        }
    }

    fn controller(self, c: ControllerKind) -> String {
        match self {
            Self::Flag => format!("--controller {}", c.name()),
            Self::Keyword => format!("controller=\"{}\"", c.name()),
        }
    }
}

/// An override that only some controllers read; the others refuse it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Setting {
    /// [`Overrides::model`].
    Model,
    /// [`Overrides::guard`].
    Guard,
    /// [`Overrides::guard_every`].
    GuardEvery,
    /// [`Overrides::guard_n_coarse`].
    GuardNCoarse,
    /// [`Overrides::guard_tolerance`].
    GuardTolerance,
    /// [`Overrides::allow_extrapolation`].
    AllowExtrapolation,
    /// [`Overrides::full_diagnostics`].
    FullDiagnostics,
    /// [`Overrides::sensor`].
    Sensor,
    /// [`Overrides::sensor_noise`].
    SensorNoise,
    /// [`Overrides::seed`].
    Seed,
    /// [`Overrides::estimator`].
    Estimator,
}

impl Setting {
    /// Every setting, in the order a run checks them.
    pub const ALL: [Self; 11] = [
        Self::Model,
        Self::Guard,
        Self::GuardEvery,
        Self::GuardNCoarse,
        Self::GuardTolerance,
        Self::AllowExtrapolation,
        Self::FullDiagnostics,
        Self::Sensor,
        Self::SensorNoise,
        Self::Seed,
        Self::Estimator,
    ];

    /// The operator and its guard: what the neural controllers read.
    pub const NEURAL: &'static [Self] = &[
        Self::Model,
        Self::Guard,
        Self::GuardEvery,
        Self::GuardNCoarse,
        Self::GuardTolerance,
        Self::AllowExtrapolation,
        Self::FullDiagnostics,
    ];

    /// The measurement's noise and its seed: what the controllers behind a sensor read.
    pub const NOISE: &'static [Self] = &[Self::SensorNoise, Self::Seed];

    /// The Python keyword.
    pub fn keyword(self) -> &'static str {
        match self {
            Self::Model => "model",
            Self::Guard => "guard",
            Self::GuardEvery => "guard_every",
            Self::GuardNCoarse => "guard_n_coarse",
            Self::GuardTolerance => "guard_tolerance",
            Self::AllowExtrapolation => "allow_extrapolation",
            Self::FullDiagnostics => "full_diagnostics",
            Self::Sensor => "sensor",
            Self::SensorNoise => "sensor_noise",
            Self::Seed => "seed",
            Self::Estimator => "estimator",
        }
    }

    /// The command-line flag.
    pub fn flag(self) -> &'static str {
        match self {
            Self::Model => "--model",
            Self::Guard => "--no-guard",
            Self::GuardEvery => "--guard-every",
            Self::GuardNCoarse => "--guard-n-coarse",
            Self::GuardTolerance => "--guard-tolerance",
            Self::AllowExtrapolation => "--allow-extrapolation",
            Self::FullDiagnostics => "--full-diagnostics",
            Self::Sensor => "--sensor",
            Self::SensorNoise => "--sensor-noise",
            Self::Seed => "--seed",
            Self::Estimator => "--estimator",
        }
    }

    /// Whether `o` gives it.
    pub fn given(self, o: &Overrides) -> bool {
        match self {
            Self::Model => o.model.is_some(),
            Self::Guard => o.guard.is_some(),
            Self::GuardEvery => o.guard_every.is_some(),
            Self::GuardNCoarse => o.guard_n_coarse.is_some(),
            Self::GuardTolerance => o.guard_tolerance.is_some(),
            Self::AllowExtrapolation => o.allow_extrapolation,
            Self::FullDiagnostics => o.full_diagnostics,
            Self::Sensor => o.sensor.is_some(),
            Self::SensorNoise => o.sensor_noise.is_some(),
            Self::Seed => o.seed.is_some(),
            Self::Estimator => o.estimator.is_some(),
        }
    }
}

/// λ, μ, q and the couplings m, each replacing the base plant's when given.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PlantOverrides {
    /// Speed λ > 0 of ψ.
    pub lambda: Option<f64>,
    /// Speed μ > 0 of φ.
    pub mu: Option<f64>,
    /// Boundary reflection q.
    pub q: Option<f64>,
    /// Constant couplings m1..m4.
    pub m: Option<Theta>,
}

impl PlantOverrides {
    /// `base` with the given values applied; λ, μ, q are checked as numbers first (for the
    /// messages of [`KnownPlant::check`]), the plant as a whole by its user.
    pub fn apply(&self, mut base: VaryingPlant) -> Result<VaryingPlant> {
        KnownPlant {
            lambda: self.lambda.unwrap_or(1.0),
            mu: self.mu.unwrap_or(1.0),
            q: self.q.unwrap_or(base.q),
        }
        .check()?;
        if let Some(v) = self.lambda {
            base.lambda = v.into();
        }
        if let Some(v) = self.mu {
            base.mu = v.into();
        }
        if let Some(v) = self.q {
            base.q = v;
        }
        if let Some(m) = self.m {
            base.m = m.map(Coefficient::Constant);
        }
        Ok(base)
    }
}

/// Four couplings from a list of values, or the error that names the setting.
pub fn four(name: &str, v: &[f64]) -> Result<Theta> {
    match v {
        [a, b, c, d] => Ok([*a, *b, *c, *d]),
        _ => bail!(
            "{name} needs exactly four values m1,m2,m3,m4, got {}",
            v.len()
        ),
    }
}

/// Settings of one run on top of its experiment file; `None` (or `false`) keeps the file's.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// λ, μ, q, m of the plant.
    pub plant: PlantOverrides,
    /// Grid intervals N.
    pub n: Option<usize>,
    /// Time step.
    pub dt: Option<f64>,
    /// Final time.
    pub t_final: Option<f64>,
    /// Transport scheme.
    pub scheme: Option<Scheme>,
    /// Largest number of steps.
    pub max_steps: Option<usize>,
    /// `adaptive-neural`: the operator's folder (default: the bundled one).
    pub model: Option<PathBuf>,
    /// `adaptive-neural`: guard on (`Some(true)`) or off (`--no-guard`, `guard=False`).
    pub guard: Option<bool>,
    /// `adaptive-neural`: check every K-th step.
    pub guard_every: Option<usize>,
    /// `adaptive-neural`: intervals of the coarse check grid.
    pub guard_n_coarse: Option<usize>,
    /// `adaptive-neural`: largest accepted discrepancy.
    pub guard_tolerance: Option<f64>,
    /// `adaptive-neural`: accept an adaptive bound beyond the training box.
    pub allow_extrapolation: bool,
    /// `adaptive-neural`: evaluate the kernel error at every step on the whole triangle.
    pub full_diagnostics: bool,
    /// `output-feedback`: where the measurement is taken.
    pub sensor: Option<Sensor>,
    /// `output-feedback`, `adaptive-output-feedback`: standard deviation of the measurement
    /// noise.
    pub sensor_noise: Option<f64>,
    /// `output-feedback`, `adaptive-output-feedback`: seed of the noise.
    pub seed: Option<u64>,
    /// `adaptive-output-feedback`: the update law.
    pub estimator: Option<Estimator>,
    /// Keep every K-th sample (and the last) in the summary, the trajectory and the arrays
    /// (default: all of them up to [`crate::run::MAX_SAVED`] samples, else the stride that keeps
    /// at most that many).
    pub save_every: Option<usize>,
    /// The plant the loop closes on: the linear one (default) or the `[model]`'s nonlinear PDE.
    pub plant_kind: Option<PlantKind>,
    /// `[model]` experiments: the relative amplitude of the initial wave.
    pub amplitude: Option<f64>,
}

/// The reflection at the actuated end, the part of it the design keeps, and the actuator
/// (delay, hold, rate limit, saturation), each replacing the experiment's when given
/// (docs/actuation.md).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ActuationOverrides {
    /// The plant's proximal reflection ρ: φ(1) = ρ ψ(1) + U (`[sim.plant] reflection`).
    pub reflection: Option<f64>,
    /// `exact`: the part ρ̃ of ρ the law keeps (`[design] keep_reflection`).
    pub keep_reflection: Option<f64>,
    /// The input delay δ between controller and plant (`[actuator] delay`).
    pub input_delay: Option<f64>,
    /// The period H of the zero-order hold (`[actuator] hold`).
    pub hold: Option<f64>,
    /// The bound U_max on what reaches the plant (`[actuator] saturation`).
    pub saturation: Option<f64>,
    /// The bound R on |dU/dt| of what reaches the plant (`[actuator] rate_limit`).
    pub rate_limit: Option<f64>,
    /// Output feedback: the delay δ_s of the measurement (`[actuator] sensor_delay`).
    pub sensor_delay: Option<f64>,
    /// When the held value is updated (`[actuator.trigger] kind`).
    pub trigger: Option<backstep::sim::TriggerKind>,
}

impl ActuationOverrides {
    /// Whether none is given.
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }

    /// `exp` with the given values applied (checked with the run, see [`crate::RunSpec::new`]);
    /// a `[model]` experiment refuses a reflection.
    pub fn apply(&self, mut exp: Experiment) -> Result<Experiment> {
        if let Some(rho) = self.reflection {
            if exp.model.is_some() {
                bail!("the plant of a [model] experiment is the model's linearisation, whose actuation sets its own reflection: --reflection is for the linear plants");
            }
            exp.sim.plant.reflection = rho;
        }
        exp.design.keep_reflection = self.keep_reflection.unwrap_or(exp.design.keep_reflection);
        let a = &mut exp.actuator;
        a.delay = self.input_delay.unwrap_or(a.delay);
        a.hold = self.hold.unwrap_or(a.hold);
        a.saturation = self.saturation.or(a.saturation);
        a.rate_limit = self.rate_limit.or(a.rate_limit);
        a.sensor_delay = self.sensor_delay.unwrap_or(a.sensor_delay);
        a.trigger.kind = self.trigger.unwrap_or(a.trigger.kind);
        Ok(exp)
    }
}

impl Overrides {
    /// Refuse a setting that `controller` does not read (see [`ControllerDef::settings`]),
    /// named as `spelling` names it, with the controllers that read it.
    ///
    /// [`ControllerDef::settings`]: crate::controllers::ControllerDef::settings
    pub fn check_for(&self, controller: ControllerKind, spelling: Spelling) -> Result<()> {
        let Some(setting) = Setting::ALL
            .into_iter()
            .find(|&s| s.given(self) && !controller.reads(s))
        else {
            return Ok(());
        };
        let names: Vec<String> = ControllerKind::ALL
            .into_iter()
            .filter(|c| c.reads(setting))
            .map(|r| spelling.controller(r))
            .collect();
        let (last, rest) = names.split_last().expect("every setting has a reader");
        let readers = match rest {
            [] => last.clone(),
            _ => format!("{} and {last}", rest.join(", ")),
        };
        bail!(
            "{} is only read by {readers}",
            spelling.setting(setting.keyword(), setting.flag()),
        );
    }

    /// `exp` with these settings applied, validated.
    pub fn apply(&self, exp: Experiment) -> Result<Experiment> {
        let exp = self.applied(exp)?;
        exp.check()?;
        Ok(exp)
    }

    /// `exp` with these settings applied; only λ, μ, q given here are checked (the caller
    /// validates the rest, see [`Experiment::check`]).
    pub fn applied(&self, mut exp: Experiment) -> Result<Experiment> {
        if exp.model.is_some() && self.plant != PlantOverrides::default() {
            bail!("the plant of a [model] experiment is the model's linearisation: change the model's parameters in [model] instead of λ, μ, q or m");
        }
        exp.sim.plant = self.plant.apply(exp.sim.plant)?;
        if let Some(a) = self.amplitude {
            match exp.model.as_mut() {
                Some(model) => model.amplitude = a,
                None => bail!("the amplitude of the initial wave belongs to a [model] experiment, and this one has none"),
            }
        }
        let sim = &mut exp.sim;
        sim.n = self.n.unwrap_or(sim.n);
        sim.dt = self.dt.unwrap_or(sim.dt);
        sim.t_final = self.t_final.unwrap_or(sim.t_final);
        sim.scheme = self.scheme.unwrap_or(sim.scheme);
        sim.max_steps = self.max_steps.unwrap_or(sim.max_steps);
        let guard = &mut exp.guard;
        guard.enabled = self.guard.unwrap_or(guard.enabled);
        guard.every = self.guard_every.unwrap_or(guard.every);
        guard.n_coarse = self.guard_n_coarse.unwrap_or(guard.n_coarse);
        guard.tolerance = self.guard_tolerance.or(guard.tolerance);
        guard.allow_extrapolation |= self.allow_extrapolation;
        let observer = &mut exp.observer;
        observer.sensor = self.sensor.unwrap_or(observer.sensor);
        observer.noise = self.sensor_noise.unwrap_or(observer.noise);
        observer.seed = self.seed.unwrap_or(observer.seed);
        let adaptive_output = &mut exp.adaptive_output;
        adaptive_output.estimator = self.estimator.unwrap_or(adaptive_output.estimator);
        Ok(exp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_of_another_controller_are_named_in_the_front_ends_spelling() {
        let o = Overrides {
            guard_every: Some(2),
            ..Overrides::default()
        };
        let e = o
            .check_for(ControllerKind::Adaptive, Spelling::Flag)
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "--guard-every is only read by --controller adaptive-neural and --controller adaptive-output-feedback-neural"
        );
        let e = o
            .check_for(ControllerKind::Exact, Spelling::Keyword)
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "guard_every is only read by controller=\"adaptive-neural\" and controller=\"adaptive-output-feedback-neural\""
        );
        assert!(o
            .check_for(ControllerKind::AdaptiveNeural, Spelling::Flag)
            .is_ok());
        let o = Overrides {
            seed: Some(1),
            ..Overrides::default()
        };
        let e = o
            .check_for(ControllerKind::AdaptiveNeural, Spelling::Flag)
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "--seed is only read by --controller output-feedback, --controller adaptive-output-feedback and --controller adaptive-output-feedback-neural"
        );
    }

    #[test]
    fn reflection_settings_are_refused_by_the_controllers_without_them() {
        use crate::RunSpec;
        let a = ActuationOverrides {
            reflection: Some(0.6),
            keep_reflection: Some(0.3),
            ..ActuationOverrides::default()
        };
        let o = Overrides {
            t_final: Some(0.01),
            ..Overrides::default()
        };
        let exp = a.apply(Experiment::default()).unwrap();
        let e = RunSpec::new(ControllerKind::Adaptive, exp, &o, Spelling::Keyword).unwrap_err();
        assert_eq!(
            e.to_string(),
            "keep_reflection=0.3 is only read by controller=\"exact\" (the other controllers cancel no reflection)"
        );
        let a = ActuationOverrides {
            keep_reflection: None,
            ..a
        };
        let exp = a.apply(Experiment::default()).unwrap();
        let e =
            RunSpec::new(ControllerKind::Adaptive, exp.clone(), &o, Spelling::Flag).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("--reflection 0.6: --controller adaptive does not support"),
            "{e}"
        );
        for c in [
            ControllerKind::Exact,
            ControllerKind::OpenLoop,
            ControllerKind::Proportional,
        ] {
            assert!(RunSpec::new(c, exp.clone(), &o, Spelling::Flag).is_ok());
        }
        assert!(a.apply(Experiment::traffic().unwrap()).is_err());
    }

    #[test]
    fn overrides_replace_the_files_values_and_are_checked() {
        let o = Overrides {
            plant: PlantOverrides {
                q: Some(-0.7),
                m: Some([1.0, 2.0, 3.0, 4.0]),
                ..PlantOverrides::default()
            },
            n: Some(40),
            guard: Some(false),
            ..Overrides::default()
        };
        let exp = o.apply(Experiment::default()).unwrap();
        assert_eq!(exp.sim.n, 40);
        assert_eq!(exp.sim.plant.q, -0.7);
        assert_eq!(exp.sim.plant.theta(), Some([1.0, 2.0, 3.0, 4.0]));
        assert!(!exp.guard.enabled);
        let bad = Overrides {
            plant: PlantOverrides {
                mu: Some(-1.0),
                ..PlantOverrides::default()
            },
            ..Overrides::default()
        };
        assert!(bad.apply(Experiment::default()).is_err());
        let bad = Overrides {
            dt: Some(-1.0),
            ..Overrides::default()
        };
        assert!(bad.apply(Experiment::default()).is_err());
    }
}
