//! Initial profiles ψ(x, 0), φ(x, 0).

use serde::{Deserialize, Serialize};

use crate::error::{finite, Result};

/// A closed-form initial profile, written in TOML as e.g.
/// `phi0 = { kind = "sine", amplitude = 2.0, frequency = 10.0, offset = 3.0 }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Profile {
    /// u(x) = value.
    Constant {
        /// The constant.
        value: f64,
    },
    /// u(x) = amplitude · sin(frequency · x) + offset.
    Sine {
        /// Amplitude.
        amplitude: f64,
        /// Angular frequency in x.
        frequency: f64,
        /// Offset.
        offset: f64,
    },
}

impl Profile {
    /// Value at x.
    pub fn eval(&self, x: f64) -> f64 {
        match *self {
            Profile::Constant { value } => value,
            Profile::Sine {
                amplitude,
                frequency,
                offset,
            } => amplitude * (frequency * x).sin() + offset,
        }
    }

    /// Samples on x_j = j/N.
    pub fn sample(&self, n: usize) -> Vec<f64> {
        (0..=n).map(|j| self.eval(j as f64 / n as f64)).collect()
    }

    /// Reject non-finite coefficients; `name` is the config field.
    pub fn check(self, name: &str) -> Result<Self> {
        match self {
            Profile::Constant { value } => {
                finite(&format!("{name}.value"), value)?;
            }
            Profile::Sine {
                amplitude,
                frequency,
                offset,
            } => {
                finite(&format!("{name}.amplitude"), amplitude)?;
                finite(&format!("{name}.frequency"), frequency)?;
                finite(&format!("{name}.offset"), offset)?;
            }
        }
        Ok(self)
    }
}
