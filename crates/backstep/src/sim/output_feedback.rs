//! Output feedback: the backstepping law on the state of a boundary observer.
//!
//! ```text
//! U(t) = ∫₀¹ α(1,ξ) ψ̂(ξ,t) dξ + ∫₀¹ β(1,ξ) φ̂(ξ,t) dξ
//! ```
//!
//! with (ψ̂, φ̂) from the [`Observer`] driven by one measurement, y0 = φ(0) or y1 = ψ(1), to
//! which seeded Gaussian noise of standard deviation σ may be added. With exact parameters and
//! no noise the loop reaches zero in the observer's t_F plus the controller's t_F.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::controller::{check_source_grid, Controller};
use super::observer::Observer;
use super::plant::PlantState;
use super::profile::Profile;
use super::setup::Setup;
use crate::control::{backstepping_u, GainSource};
use crate::error::{finite, Error, Result};
use crate::kernel::{Gains, ObserverSolver, Sensor};
use crate::plant::GeneralPlant;

/// The observer of an output-feedback run (`[observer]` in an experiment file).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ObserverConfig {
    /// Where the measurement is taken. Default anti-collocated, y0 = φ(0).
    pub sensor: Sensor,
    /// Standard deviation σ ≥ 0 of the Gaussian noise added to each sample of y. Default 0.
    pub noise: f64,
    /// Seed of the noise. Default 0.
    pub seed: u64,
    /// ψ̂(x, 0). Default 0.
    pub psi0: Profile,
    /// φ̂(x, 0). Default 0.
    pub phi0: Profile,
}

impl Default for ObserverConfig {
    fn default() -> Self {
        Self {
            sensor: Sensor::AntiCollocated,
            noise: 0.0,
            seed: 0,
            psi0: Profile::Constant { value: 0.0 },
            phi0: Profile::Constant { value: 0.0 },
        }
    }
}

impl ObserverConfig {
    /// Validate: σ finite and ≥ 0, profiles finite.
    pub fn check(&self) -> Result<()> {
        finite("observer.noise", self.noise)?;
        if self.noise < 0.0 {
            return Err(Error::InvalidParameter {
                name: "observer.noise".into(),
                value: self.noise,
                reason: "the noise standard deviation must be ≥ 0",
            });
        }
        self.psi0.check("observer.psi0")?;
        self.phi0.check("observer.phi0")?;
        Ok(())
    }

    /// The observer's initial state on N intervals.
    pub fn initial_state(&self, n: usize) -> PlantState {
        PlantState {
            psi: self.psi0.sample(n),
            phi: self.phi0.sample(n),
        }
    }
}

/// A sensor: the measurement y of the plant state plus seeded Gaussian noise.
#[derive(Debug, Clone)]
struct NoisySensor {
    sensor: Sensor,
    sigma: f64,
    rng: ChaCha8Rng,
}

impl NoisySensor {
    /// y + σ w, w standard normal (Box–Muller).
    fn read(&mut self, state: &PlantState) -> f64 {
        let y = self.sensor.measure(&state.psi, &state.phi);
        if self.sigma == 0.0 {
            return y;
        }
        let u1: f64 = 1.0 - self.rng.gen::<f64>();
        let u2: f64 = self.rng.gen::<f64>();
        y + self.sigma * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// Backstepping on the observer's estimate, for a plant whose parameters are known.
#[derive(Debug, Clone)]
pub struct OutputFeedback {
    setup: Setup,
    gains: Gains,
    observer: Observer,
    sensor: NoisySensor,
    /// The measurement at the current time, once read.
    y: Option<f64>,
}

impl OutputFeedback {
    /// Controller gains for the couplings `m` from `source` (on the setup's grid; for
    /// [`crate::GeneralGains::actual`] pass m = (1, 1, 1, 1)), observer gains for the true
    /// `plant` and `config.sensor` from [`ObserverSolver`].
    pub fn new(
        setup: &Setup,
        plant: &GeneralPlant,
        m: &[f64; 4],
        mut source: impl GainSource,
        config: &ObserverConfig,
    ) -> Result<Self> {
        let setup = setup.check()?;
        config.check()?;
        check_source_grid(&setup, &source)?;
        let mut gains = Gains::zeros(setup.n);
        source.gains(m, &mut gains)?;
        let p = ObserverSolver::new(plant, config.sensor, setup.n)?.gains()?;
        let observer = Observer::new(plant, &setup, p, config.initial_state(setup.n))?;
        Ok(Self {
            setup,
            gains,
            observer,
            sensor: NoisySensor {
                sensor: config.sensor,
                sigma: config.noise,
                rng: ChaCha8Rng::seed_from_u64(config.seed),
            },
            y: None,
        })
    }

    /// The observer.
    pub fn observer(&self) -> &Observer {
        &self.observer
    }

    /// The controller gains in use.
    pub fn gains(&self) -> &Gains {
        &self.gains
    }
}

impl Controller for OutputFeedback {
    fn name(&self) -> &str {
        "output-feedback"
    }
    fn setup(&self) -> Option<&Setup> {
        Some(&self.setup)
    }
    fn control(&mut self, _t: f64, _state: &PlantState) -> Result<f64> {
        let est = self.observer.estimate();
        let u = backstepping_u(&self.gains, &est.psi, &est.phi, 0.0)?;
        self.observer.apply_input(u);
        Ok(u)
    }
    fn observe(&mut self, t: f64, old: &PlantState, new: &PlantState, u: f64) -> Result<()> {
        let y_old = match self.y.take() {
            Some(y) => y,
            None => self.sensor.read(old),
        };
        let y_new = self.sensor.read(new);
        self.y = Some(y_new);
        self.observer.step(u, y_old, y_new);
        if self.observer.estimate().is_finite() {
            Ok(())
        } else {
            Err(Error::Diverged {
                time: t,
                what: "observer estimate is not finite".into(),
            })
        }
    }
    fn estimate(&self) -> Option<&PlantState> {
        Some(self.observer.estimate())
    }
}
