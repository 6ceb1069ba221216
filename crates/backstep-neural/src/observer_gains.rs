//! Observer gains p1, p2 from a trained operator (`docs/observers.md`, "Observer gains from
//! the operator").
//!
//! The observer kernels of a constant plant (λ, μ, q, m) are the controller kernels of its dual
//! plant (λ*, μ*, q*, m*) ([`backstep::kernel::observer_gains`]): the anti-collocated sensor's dual is
//! (λ, μ, 0, (m1, m3, m2, m4)), the collocated one's (μ, λ, qλ/μ, (m4, m2, m3, m1)). So an
//! operator trained for the dual's λ*, μ*, q* gives the observer gains of every m in its box:
//!
//! ```text
//! anti-collocated:  p1(x) = −μ α̂*(1, 1 − x),   p2(x) = −μ β̂*(1, 1 − x)
//! collocated:       p1(x) = −λ β̂*(1, x),       p2(x) = −λ α̂*(1, x)
//! ```
//!
//! For the paper's plant (λ = μ = q = 1) the collocated dual is the paper's plant again, so the
//! bundled operator serves it; the anti-collocated dual has q* = 0 (`models/deeponet-observer`).
//!
//! The operator takes m itself, where the observer solver is built for one plant; so it meets
//! output feedback's [`ObserverGainSource`] only pinned at one plant's m
//! ([`NeuralObserverGains::at`]), never asked with a θ of another meaning.

use std::path::Path;

use backstep::kernel::observer_gains::{dual_known, dual_m};
use backstep::kernel::{ObserverGainSource, ObserverGains, Sensor};
use backstep::plant::KnownPlant;
use backstep::{GainSource, Gains};

use crate::error::Result;
use crate::gains::NeuralGains;
use backstep::Theta;

/// The operator of a dual plant, read as observer gains for one sensor.
#[derive(Debug, Clone)]
pub struct NeuralObserverGains {
    neural: NeuralGains,
    sensor: Sensor,
    plant: KnownPlant,
    dual: Gains,
}

impl NeuralObserverGains {
    /// Load the operator in `model_dir` for the dual of `plant` for `sensor`, on N intervals.
    ///
    /// Fails with [`crate::Error::PlantMismatch`] when the model was trained for another λ, μ
    /// or q than the dual's.
    pub fn load(model_dir: &Path, plant: &KnownPlant, sensor: Sensor, n: usize) -> Result<Self> {
        let plant = plant.check()?;
        let dual = dual_known(&plant, sensor)?;
        let neural = NeuralGains::load(model_dir, &dual, n)?;
        crate::accuracy::check_recorded_accuracy(&neural, &dual.into(), model_dir)?;
        Ok(Self {
            neural,
            sensor,
            plant,
            dual: Gains::zeros(n),
        })
    }

    /// The sensor the gains are for.
    pub fn sensor(&self) -> Sensor {
        self.sensor
    }

    /// The dual plant's operator.
    pub fn neural(&self) -> &NeuralGains {
        &self.neural
    }

    /// p1, p2 for the couplings m (allocates the two output rows).
    pub fn gains(&mut self, m: &Theta) -> Result<ObserverGains> {
        self.neural
            .gains_into(&dual_m(m, self.sensor), &mut self.dual)?;
        Ok(ObserverGains::from_dual(
            self.sensor,
            &self.dual,
            self.plant.lambda,
            self.plant.mu,
        )?)
    }
}

impl NeuralObserverGains {
    /// The operator pinned at the constant couplings `m` of one plant (λ, μ, q, m): the
    /// [`ObserverGainSource`] of that plant, for output feedback. As [`NeuralObserverGains::gains`],
    /// an m outside the training box is extrapolated, not refused.
    pub fn at(self, m: Theta) -> NeuralObserverAt {
        NeuralObserverAt { operator: self, m }
    }
}

/// [`NeuralObserverGains`] pinned at one plant's couplings m ([`NeuralObserverGains::at`]).
#[derive(Debug, Clone)]
pub struct NeuralObserverAt {
    operator: NeuralObserverGains,
    m: Theta,
}

impl NeuralObserverAt {
    /// The couplings m the operator is asked at.
    pub fn m(&self) -> &Theta {
        &self.m
    }

    /// The operator.
    pub fn operator(&self) -> &NeuralObserverGains {
        &self.operator
    }
}

impl ObserverGainSource for NeuralObserverAt {
    fn n(&self) -> usize {
        self.operator.neural.n()
    }
    fn sensor(&self) -> Sensor {
        self.operator.sensor
    }
    fn observer_gains(&mut self) -> backstep::Result<ObserverGains> {
        let m = self.m;
        self.operator.gains(&m).map_err(Into::into)
    }
    fn name(&self) -> &str {
        "neural"
    }
}
