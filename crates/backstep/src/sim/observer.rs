//! The state observer: a copy of the plant with output injection (docs/observers.md).
//!
//! ```text
//! ψ̂_t + λ ψ̂_x = m1 ψ̂ + m2 φ̂ + p1(x) (y − ŷ)
//! φ̂_t − μ φ̂_x = m3 ψ̂ + m4 φ̂ + p2(x) (y − ŷ),      φ̂(1) = U
//! anti-collocated: y = φ(0), ŷ = φ̂(0), ψ̂(0) = q y
//! collocated:      y = ψ(1), ŷ = ψ̂(1), ψ̂(0) = q φ̂(0)
//! ```
//!
//! With the gains of [`crate::kernel::observer_gains`] the error ψ − ψ̂, φ − φ̂ vanishes after
//! t_F = ∫₀¹ dx/λ + ∫₀¹ dx/μ. The observer is stepped by the plant's own scheme
//! ([`PlantSim`]), with the measurement linear in time over a control step.

use super::plant::{estimation_error, Injection, PlantSim, PlantState};
use super::setup::Setup;
use crate::error::{Error, Result};
use crate::kernel::{ObserverGains, Sensor};
use crate::plant::{CheckedPlant, VaryingPlant};

/// A boundary observer of a known plant: its estimate (ψ̂, φ̂) and its stepper.
#[derive(Debug, Clone)]
pub struct Observer {
    sensor: Sensor,
    sim: PlantSim,
    estimate: PlantState,
}

impl Observer {
    /// Observer of the true `plant` on the grid, step and scheme of `setup` (which must be the
    /// setup of a loop on this plant), with injection gains `gains` (on the setup's grid),
    /// starting from `initial`.
    pub fn new(
        plant: &VaryingPlant,
        setup: &Setup,
        gains: ObserverGains,
        initial: PlantState,
    ) -> Result<Self> {
        Self::for_checked(&plant.checked()?, setup, gains, initial)
    }

    /// [`Observer::new`] of a plant compiled once.
    pub fn for_checked(
        plant: &CheckedPlant,
        setup: &Setup,
        gains: ObserverGains,
        initial: PlantState,
    ) -> Result<Self> {
        let setup = setup.check()?;
        // One source of truth: the setup must be the one this plant gives on its grid.
        let own = Setup::for_plant(plant, setup.n, setup.dt, setup.scheme)?;
        own.ensure_same(&setup)?;
        let n = gains.n()?;
        if n != setup.n {
            return Err(Error::LengthMismatch {
                what: "observer gains grid",
                expected: setup.n,
                got: n,
            });
        }
        initial.check_len(n)?;
        if !initial.is_finite() {
            return Err(Error::InvalidParameter {
                name: "observer initial state".into(),
                value: f64::NAN,
                reason: "must be finite",
            });
        }
        let sensor = gains.sensor;
        let sim =
            PlantSim::for_checked(plant, n, setup.dt, setup.scheme)?.with_injection(Injection {
                sensor,
                p1: gains.p1,
                p2: gains.p2,
            });
        Ok(Self {
            sensor,
            sim,
            estimate: initial,
        })
    }

    /// The sensor.
    pub fn sensor(&self) -> Sensor {
        self.sensor
    }

    /// The estimate (ψ̂, φ̂) at the current time.
    pub fn estimate(&self) -> &PlantState {
        &self.estimate
    }

    /// Set φ̂(1) = U, the input applied at the current time.
    pub fn apply_input(&mut self, u: f64) {
        let n = self.estimate.phi.len() - 1;
        self.estimate.phi[n] = u;
    }

    /// Advance by one control step with U held at `u` and the measurement going from
    /// `y_old` to `y_new`; φ̂(1) = U after the step. No allocation.
    pub fn step(&mut self, u: f64, y_old: f64, y_new: f64) {
        self.sim
            .step_measured(&mut self.estimate, u, (y_old, y_new));
        self.apply_input(u);
    }

    /// ‖ψ − ψ̂‖ + ‖φ − φ̂‖ against the plant state (L² norms, trapezoidal rule).
    pub fn error_norm(&self, state: &PlantState) -> f64 {
        estimation_error(state, &self.estimate)
    }
}
