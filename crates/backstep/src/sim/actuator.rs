//! The actuator between controller and plant: an input delay.
//!
//! ```text
//! U_applied(t) = U(t − δ),   U(t) = 0 for t < 0
//! ```
//!
//! The control is computed at the samples t_k = k dt and held over each step, so the delay
//! line lives on the control grid: with δ = (d + f) dt, d whole and 0 ≤ f < 1, the value
//! held over [t_k, t_{k+1}) is the linear interpolation (1 − f) U_{k−d} + f U_{k−d−1}
//! (exact when δ is a multiple of dt).

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Settings of the actuator (`[actuator]`). `Default` is the ideal actuator: U acts at once.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActuatorConfig {
    /// Input delay δ ≥ 0 (time units): U computed at t acts at t + δ. Default 0.
    pub delay: f64,
}

impl ActuatorConfig {
    /// Whether U acts at once, unchanged.
    pub fn is_ideal(&self) -> bool {
        self.delay == 0.0
    }

    /// Validate: δ finite and ≥ 0.
    pub fn check(&self) -> Result<Self> {
        if !(self.delay.is_finite() && self.delay >= 0.0) {
            return Err(Error::InvalidParameter {
                name: "delay".into(),
                value: self.delay,
                reason: "the input delay must be a finite number ≥ 0",
            });
        }
        Ok(*self)
    }
}

/// Relative distance from a whole number of steps under which δ/dt counts as whole.
const WHOLE: f64 = 1e-9;

/// The delay line U(t_k) ↦ U(t_k − δ) on the control grid of step dt.
#[derive(Debug, Clone)]
pub struct DelayLine {
    /// Whole steps d of δ.
    whole: usize,
    /// Fraction f of a step.
    fraction: f64,
    /// U_{k−d−1}, …, U_k (zeros before t = 0).
    past: VecDeque<f64>,
}

impl DelayLine {
    /// The line for delay δ ≥ 0 and step dt > 0.
    pub fn new(delay: f64, dt: f64) -> Result<Self> {
        ActuatorConfig { delay }.check()?;
        let steps = delay / dt;
        if !steps.is_finite() || steps > 1e8 {
            return Err(Error::InvalidParameter {
                name: "delay".into(),
                value: delay,
                reason: "more than 10⁸ control steps dt",
            });
        }
        let (mut whole, mut fraction) = (steps.floor(), steps - steps.floor());
        if fraction < WHOLE * steps.max(1.0) {
            fraction = 0.0;
        } else if 1.0 - fraction < WHOLE * steps.max(1.0) {
            (whole, fraction) = (whole + 1.0, 0.0);
        }
        let whole = whole as usize;
        Ok(Self {
            whole,
            fraction,
            past: std::iter::repeat_n(0.0, whole + 2).collect(),
        })
    }

    /// Push U(t_k) and return what acts over [t_k, t_{k+1}): U(t_k − δ).
    pub fn push(&mut self, u: f64) -> f64 {
        self.past.pop_front();
        self.past.push_back(u);
        let len = self.past.len();
        let now = self.past[len - 1 - self.whole];
        if self.fraction == 0.0 {
            now
        } else {
            (1.0 - self.fraction) * now + self.fraction * self.past[len - 2 - self.whole]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn whole_delays_shift_and_fractions_interpolate() {
        let mut line = DelayLine::new(0.5, 0.25).unwrap();
        let out: Vec<f64> = [1.0, 2.0, 3.0, 4.0].map(|u| line.push(u)).to_vec();
        assert_eq!(out, [0.0, 0.0, 1.0, 2.0]);
        let mut line = DelayLine::new(0.375, 0.25).unwrap();
        let out: Vec<f64> = [1.0, 2.0, 3.0, 4.0].map(|u| line.push(u)).to_vec();
        // U(t_k − 1.5 dt) between U_{k−1} and U_{k−2}.
        assert_eq!(out, [0.0, 0.5, 1.5, 2.5]);
        let mut line = DelayLine::new(0.0, 0.01).unwrap();
        assert_eq!(line.push(7.0), 7.0);
    }

    #[test]
    fn negative_and_non_finite_delays_are_refused() {
        for d in [-0.1, f64::NAN, f64::INFINITY] {
            assert!(DelayLine::new(d, 0.01).is_err());
            assert!(ActuatorConfig { delay: d }.check().is_err());
        }
    }
}
