//! Controllers: the boundary input U(t) from what the controller sees.

use super::plant::PlantState;
use super::setup::Setup;
use crate::control::{backstepping_u, backstepping_u_reflected, PlantGainSource};
use crate::error::{Error, Result};
use crate::kernel::canonical::CanonicalEstimate;
use crate::kernel::Gains;
use crate::plant::Theta;

/// A sampled boundary controller. At each step the loop calls [`Controller::control`] at t_k,
/// holds U over [t_k, t_{k+1}), advances the plant, then calls [`Controller::observe`].
pub trait Controller {
    /// Name for reports (`open-loop`, `exact`, `adaptive`, …).
    fn name(&self) -> &str;
    /// The setup the controller was built for; `None` if it works with any (U = 0).
    fn setup(&self) -> Option<&Setup>;
    /// U(t_k) from the plant state at t_k. φ(1) = U, so `state.phi[N]` is not to be read.
    fn control(&mut self, t: f64, state: &PlantState) -> Result<f64>;
    /// Update internal states (filters, estimates) over [t_k, t_k + dt] from the plant
    /// before (`old`) and after (`new`) the step, with U held at `u`.
    fn observe(&mut self, _t: f64, _old: &PlantState, _new: &PlantState, _u: f64) -> Result<()> {
        Ok(())
    }
    /// Current parameter estimate m̂, if the controller has one.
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

impl<C: Controller + ?Sized> Controller for Box<C> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn setup(&self) -> Option<&Setup> {
        (**self).setup()
    }
    fn control(&mut self, t: f64, state: &PlantState) -> Result<f64> {
        (**self).control(t, state)
    }
    fn observe(&mut self, t: f64, old: &PlantState, new: &PlantState, u: f64) -> Result<()> {
        (**self).observe(t, old, new, u)
    }
    fn m_hat(&self) -> Option<Theta> {
        (**self).m_hat()
    }
    fn estimate(&self) -> Option<&PlantState> {
        (**self).estimate()
    }
    fn canonical_estimate(&self) -> Option<CanonicalEstimate<'_>> {
        (**self).canonical_estimate()
    }
}

/// U = 0, the open-loop baseline.
#[derive(Debug, Clone, Copy, Default)]
pub struct OpenLoop;

impl Controller for OpenLoop {
    fn name(&self) -> &str {
        "open-loop"
    }
    fn setup(&self) -> Option<&Setup> {
        None
    }
    fn control(&mut self, _t: f64, _state: &PlantState) -> Result<f64> {
        Ok(0.0)
    }
}

/// Backstepping with the true m: U = ∫α(1,ξ)ψ dξ + ∫β(1,ξ)φ dξ, gains computed once; for a
/// plant with the proximal reflection φ(1) = ρ ψ(1) + U, U = −(ρ − ρ̃) ψ(1) + ∫α ψ + ∫β φ
/// ([`ExactBackstepping::with_reflection`]), which keeps ρ̃ of it in the target system.
#[derive(Debug, Clone)]
pub struct ExactBackstepping {
    setup: Setup,
    gains: Gains,
    /// The plant's reflection ρ and the kept part ρ̃.
    reflection: (f64, f64),
}

impl ExactBackstepping {
    /// The true plant's gains from `source`, which must live on the setup's grid: the
    /// numerical [`crate::Setup::actual_gains`], or a source of estimates asked at the true
    /// couplings with [`GainSource::at`](crate::GainSource::at).
    pub fn new(setup: &Setup, mut source: impl PlantGainSource) -> Result<Self> {
        let setup = setup.check()?;
        check_source_grid(&setup, source.n())?;
        let mut gains = Gains::zeros(setup.n);
        source.plant_gains(&mut gains)?;
        Ok(Self {
            setup,
            gains,
            reflection: (0.0, 0.0),
        })
    }

    /// The law for the plant's proximal reflection ρ that keeps ρ̃ of it: the target system's
    /// φ(1) = ρ̃ ψ(1) (ρ̃ = 0 cancels it, and then the loop is unstable for the smallest
    /// input delay once 2|qρ| > 1; see docs/actuation.md). Both finite.
    pub fn with_reflection(mut self, rho: f64, rho_tilde: f64) -> Result<Self> {
        for (name, v) in [("reflection", rho), ("keep_reflection", rho_tilde)] {
            if !v.is_finite() {
                return Err(Error::InvalidParameter {
                    name: name.into(),
                    value: v,
                    reason: "must be finite",
                });
            }
        }
        self.reflection = (rho, rho_tilde);
        Ok(self)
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
    fn setup(&self) -> Option<&Setup> {
        Some(&self.setup)
    }
    fn control(&mut self, _t: f64, state: &PlantState) -> Result<f64> {
        let (rho, rho_tilde) = self.reflection;
        if rho == 0.0 && rho_tilde == 0.0 {
            backstepping_u(&self.gains, &state.psi, &state.phi, 0.0)
        } else {
            backstepping_u_reflected(&self.gains, &state.psi, &state.phi, rho, rho_tilde)
        }
    }
}

/// Fail unless the gain source produces gains on the setup's grid.
pub(crate) fn check_source_grid(setup: &Setup, n: usize) -> Result<()> {
    if n != setup.n {
        return Err(Error::LengthMismatch {
            what: "gain source grid",
            expected: setup.n,
            got: n,
        });
    }
    Ok(())
}
