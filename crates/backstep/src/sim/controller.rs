//! Controllers: the boundary input U(t) from what the controller sees.

use std::time::Instant;

use super::plant::PlantState;
use crate::control::{backstepping_u, GainSource};
use crate::error::Result;
use crate::kernel::Gains;

/// A sampled boundary controller. At each step the loop calls [`Controller::control`] at t_k,
/// holds U over [t_k, t_{k+1}), advances the plant, then calls [`Controller::observe`].
pub trait Controller {
    /// Name for reports (`open-loop`, `exact`, `adaptive`, …).
    fn name(&self) -> &str;
    /// U(t_k) from the plant state at t_k. φ(1) = U, so `state.phi[N]` is not to be read.
    fn control(&mut self, t: f64, state: &PlantState) -> Result<f64>;
    /// Update internal states (filters, estimates) over [t_k, t_k + dt] from the plant
    /// before (`old`) and after (`new`) the step, with U held at `u`.
    fn observe(&mut self, _t: f64, _old: &PlantState, _new: &PlantState, _u: f64) -> Result<()> {
        Ok(())
    }
    /// Current parameter estimate m̂, if the controller has one.
    fn m_hat(&self) -> Option<[f64; 4]> {
        None
    }
    /// Seconds spent producing gains during the last [`Controller::control`] call.
    fn kernel_seconds(&self) -> f64 {
        0.0
    }
}

/// U = 0, the open-loop baseline.
#[derive(Debug, Clone, Copy, Default)]
pub struct OpenLoop;

impl Controller for OpenLoop {
    fn name(&self) -> &str {
        "open-loop"
    }
    fn control(&mut self, _t: f64, _state: &PlantState) -> Result<f64> {
        Ok(0.0)
    }
}

/// Backstepping with the true m: U = ∫α(1,ξ)ψ dξ + ∫β(1,ξ)φ dξ, gains computed once.
#[derive(Debug, Clone)]
pub struct ExactBackstepping {
    gains: Gains,
    first_call_seconds: f64,
    calls: usize,
}

impl ExactBackstepping {
    /// Gains for the true couplings `m` from `source` (timed; reported on the first step).
    pub fn new(source: &mut dyn GainSource, m: &[f64; 4]) -> Result<Self> {
        let mut gains = Gains::zeros(source.n());
        let t0 = Instant::now();
        source.gains(m, &mut gains)?;
        Ok(Self {
            gains,
            first_call_seconds: t0.elapsed().as_secs_f64(),
            calls: 0,
        })
    }

    /// The gains in use.
    pub fn gains(&self) -> &Gains {
        &self.gains
    }
}

impl Controller for ExactBackstepping {
    fn name(&self) -> &str {
        "exact"
    }
    fn control(&mut self, _t: f64, state: &PlantState) -> Result<f64> {
        self.calls += 1;
        backstepping_u(&self.gains, &state.psi, &state.phi, 0.0)
    }
    fn kernel_seconds(&self) -> f64 {
        if self.calls == 1 {
            self.first_call_seconds
        } else {
            0.0
        }
    }
}
