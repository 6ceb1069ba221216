//! The measurement channel: what a controller that measures only a boundary value is given.
//!
//! A state-feedback [`Controller`] reads the whole plant state. An [`OutputController`] is
//! given the measurement y (one boundary value, with seeded noise) and its own input U, and
//! nothing else: its methods have no parameter through which the state could reach it. The
//! [`Measured`] adapter owns the sensor and is what the closed loop runs.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::actuator::DelayLine;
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
/// state into the measurement and hands the controller y and U only, δ_s late when the
/// measurement is delayed ([`Measured::with_sensor_delay`]).
#[derive(Debug, Clone)]
pub struct Measured<C> {
    controller: C,
    sensor: NoisySensor,
    /// The measurement at the current time, once read.
    y: Option<f64>,
    /// The delay line of the measurement: y(t_k − δ_s) reaches the controller at t_k.
    delay: Option<DelayLine>,
}

impl<C: OutputController> Measured<C> {
    /// `controller` reading `sensor`.
    pub fn new(controller: C, sensor: NoisySensor) -> Self {
        Self {
            controller,
            sensor,
            y: None,
            delay: None,
        }
    }

    /// The measurement reaches the controller δ_s ≥ 0 late: y(t_k − δ_s) at t_k, on the
    /// control grid of step dt (linear between samples, y = 0 before t = 0, as the input's
    /// delay line; see [`DelayLine`]). δ_s = 0 is the undelayed sensor.
    pub fn with_sensor_delay(mut self, delay: f64, dt: f64) -> Result<Self> {
        self.delay = if delay == 0.0 {
            None
        } else {
            Some(
                DelayLine::new(delay, dt).map_err(|_| crate::Error::InvalidParameter {
                    name: "sensor_delay".into(),
                    value: delay,
                    reason: "the sensor delay must be a finite number ≥ 0 of at most 10⁸ steps dt",
                })?,
            )
        };
        Ok(self)
    }

    /// The measurement of `state` as it reaches the controller.
    fn read(&mut self, state: &PlantState) -> f64 {
        let y = self.sensor.read(state);
        self.delay.as_mut().map_or(y, |line| line.push(y))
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
            None => self.read(old),
        };
        let y_new = self.read(new);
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Records the measurements it is given.
    struct Recorder(Vec<f64>);

    impl OutputController for Recorder {
        fn name(&self) -> &str {
            "recorder"
        }
        fn setup(&self) -> Option<&Setup> {
            None
        }
        fn control(&mut self, _t: f64) -> Result<f64> {
            Ok(0.0)
        }
        fn observe(&mut self, _t: f64, y_old: f64, y_new: f64, _u: f64) -> Result<()> {
            if self.0.is_empty() {
                self.0.push(y_old);
            }
            self.0.push(y_new);
            Ok(())
        }
    }

    fn measured(delay: f64) -> Vec<f64> {
        let sensor = NoisySensor::new(Sensor::AntiCollocated, 0.0, 0);
        let mut c = Measured::new(Recorder(Vec::new()), sensor)
            .with_sensor_delay(delay, 0.25)
            .unwrap();
        // φ(0, t_k) = k + 1 at t_k = k/4.
        let state = |k: usize| PlantState {
            psi: vec![0.0; 5],
            phi: vec![k as f64 + 1.0; 5],
        };
        for k in 0..4 {
            c.observe(k as f64 * 0.25, &state(k), &state(k + 1), 0.0)
                .unwrap();
        }
        c.controller.0
    }

    #[test]
    fn a_delayed_sensor_hands_over_the_measurement_of_delta_s_ago() {
        assert_eq!(measured(0.0), [1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(measured(0.5), [0.0, 0.0, 1.0, 2.0, 3.0]);
        assert_eq!(measured(0.125), [0.5, 1.5, 2.5, 3.5, 4.5]);
        let sensor = NoisySensor::new(Sensor::AntiCollocated, 0.0, 0);
        assert!(Measured::new(Recorder(Vec::new()), sensor)
            .with_sensor_delay(-0.1, 0.25)
            .is_err());
    }
}
