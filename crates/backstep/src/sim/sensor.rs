//! The measurement channel: what a controller that measures only a boundary value is given.
//!
//! A state-feedback [`Controller`] reads the whole plant state. An [`OutputController`] is
//! given the measurement y (one boundary value, with seeded noise) and its own input U, and
//! nothing else: its methods have no parameter through which the state could reach it. The
//! [`Measured`] adapter owns the sensor and is what the closed loop runs.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::controller::Controller;
use super::plant::PlantState;
use super::setup::Setup;
use crate::error::Result;
use crate::kernel::canonical::CanonicalEstimate;
use crate::kernel::Sensor;
use crate::plant::Theta;

/// A boundary sensor: y = `sensor.measure(state)` + σ w, w standard normal, seeded.
#[derive(Debug, Clone)]
pub struct NoisySensor {
    sensor: Sensor,
    sigma: f64,
    rng: ChaCha8Rng,
}

impl NoisySensor {
    /// The sensor at `sensor` with noise of standard deviation `sigma` (checked by the
    /// caller's configuration) drawn from the seed `seed`.
    pub fn new(sensor: Sensor, sigma: f64, seed: u64) -> Self {
        Self {
            sensor,
            sigma,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// Where the measurement is taken.
    pub fn sensor(&self) -> Sensor {
        self.sensor
    }

    /// y + σ w (Box–Muller).
    pub fn read(&mut self, state: &PlantState) -> f64 {
        let y = self.sensor.measure(&state.psi, &state.phi);
        if self.sigma == 0.0 {
            return y;
        }
        let u1: f64 = 1.0 - self.rng.gen::<f64>();
        let u2: f64 = self.rng.gen::<f64>();
        y + self.sigma * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// A controller that sees the plant through one boundary measurement only.
pub trait OutputController {
    /// Name for reports.
    fn name(&self) -> &str;
    /// The setup the controller was built for.
    fn setup(&self) -> Option<&Setup>;
    /// U(t_k), from the controller's own state (its estimate of the plant).
    fn control(&mut self, t: f64) -> Result<f64>;
    /// Update over [t_k, t_k + dt] from the measurements before (`y_old`) and after (`y_new`)
    /// the step, with U held at `u`.
    fn observe(&mut self, t: f64, y_old: f64, y_new: f64, u: f64) -> Result<()>;
    /// Current parameter estimate, if the controller has one.
    fn m_hat(&self) -> Option<Theta> {
        None
    }
    /// Current state estimate (ψ̂, φ̂), if the controller runs an observer.
    fn estimate(&self) -> Option<&PlantState> {
        None
    }
    /// The canonical-form estimate (ρ̂, θ̂, κ̂, ε), if the controller estimates one.
    fn canonical_estimate(&self) -> Option<CanonicalEstimate<'_>> {
        None
    }
}

/// An [`OutputController`] behind its sensor: the loop's [`Controller`] that turns each plant
/// state into the measurement and hands the controller y and U only.
#[derive(Debug, Clone)]
pub struct Measured<C> {
    controller: C,
    sensor: NoisySensor,
    /// The measurement at the current time, once read.
    y: Option<f64>,
}

impl<C: OutputController> Measured<C> {
    /// `controller` reading `sensor`.
    pub fn new(controller: C, sensor: NoisySensor) -> Self {
        Self {
            controller,
            sensor,
            y: None,
        }
    }

    /// The controller.
    pub fn controller(&self) -> &C {
        &self.controller
    }

    /// The sensor.
    pub fn sensor(&self) -> &NoisySensor {
        &self.sensor
    }
}

impl<C: OutputController> Controller for Measured<C> {
    fn name(&self) -> &str {
        self.controller.name()
    }
    fn setup(&self) -> Option<&Setup> {
        self.controller.setup()
    }
    fn control(&mut self, t: f64, _state: &PlantState) -> Result<f64> {
        self.controller.control(t)
    }
    fn observe(&mut self, t: f64, old: &PlantState, new: &PlantState, u: f64) -> Result<()> {
        let y_old = match self.y.take() {
            Some(y) => y,
            None => self.sensor.read(old),
        };
        let y_new = self.sensor.read(new);
        self.y = Some(y_new);
        self.controller.observe(t, y_old, y_new, u)
    }
    fn m_hat(&self) -> Option<Theta> {
        self.controller.m_hat()
    }
    fn estimate(&self) -> Option<&PlantState> {
        self.controller.estimate()
    }
    fn canonical_estimate(&self) -> Option<CanonicalEstimate<'_>> {
        self.controller.canonical_estimate()
    }
}
