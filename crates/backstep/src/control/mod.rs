//! The control law and the seam where gain sources meet.
//!
//! The closed loop asks a [`GainSource`] for α(1,·), β(1,·) from the current parameter
//! estimate and applies [`backstepping_u`]. It does not know whether the gains come from the
//! numerical solver ([`NumericalGains`], [`VaryingGains`] for coefficients that vary in x) or a
//! trained operator.

mod batch;
mod timed;
mod varying;

pub use batch::{gains_batch, GainsBatch};
pub use timed::{KernelClock, Timed};
pub use varying::{PlantGains, VaryingGains};

use crate::error::{Error, Result};
use crate::grid::check_grid_len;
use crate::kernel::{Gains, KernelSolver};
use crate::plant::KnownPlant;
use crate::plant::Theta;

/// Anything that maps a coupling estimate m̂ to the gains α(1,·), β(1,·) on an N-interval grid.
pub trait GainSource {
    /// Intervals N of the grid the gains are produced on.
    fn n(&self) -> usize;
    /// Write the gains for m̂ into `out` (length N+1 each). Must not allocate in steady state.
    fn gains(&mut self, m_hat: &Theta, out: &mut Gains) -> Result<()>;
    /// Short name for reports (`numerical`, `neural`, …).
    fn name(&self) -> &str;

    /// This source asked at one `theta`, always: the gains of the one plant with couplings
    /// θ_i g_i(x) of the source's shapes (m itself for a constant plant's source), as a
    /// [`PlantGainSource`].
    fn at(self, theta: Theta) -> At<Self>
    where
        Self: Sized,
    {
        At {
            source: self,
            theta,
        }
    }
}

/// The gains of the one plant a source was built for, asked for with no parameter: what the
/// controllers of a known plant take ([`crate::sim::ExactBackstepping`],
/// [`crate::sim::OutputFeedback`]). A source of estimates m̂ becomes one with
/// [`GainSource::at`]; the numerical gains of a true plant whatever its couplings are
/// [`PlantGains`].
pub trait PlantGainSource {
    /// Intervals N of the grid the gains are produced on.
    fn n(&self) -> usize;
    /// Write the plant's gains into `out` (length N+1 each).
    fn plant_gains(&mut self, out: &mut Gains) -> Result<()>;
    /// Short name for reports (`numerical`, `neural`, …).
    fn name(&self) -> &str;
}

/// A [`GainSource`] pinned at one θ ([`GainSource::at`]).
#[derive(Debug, Clone)]
pub struct At<S> {
    source: S,
    theta: Theta,
}

impl<S> At<S> {
    /// The θ the source is asked at.
    pub fn theta(&self) -> &Theta {
        &self.theta
    }

    /// The source.
    pub fn into_inner(self) -> S {
        self.source
    }
}

impl<S: GainSource> PlantGainSource for At<S> {
    fn n(&self) -> usize {
        self.source.n()
    }
    fn plant_gains(&mut self, out: &mut Gains) -> Result<()> {
        self.source.gains(&self.theta, out)
    }
    fn name(&self) -> &str {
        self.source.name()
    }
}

impl<S: PlantGainSource + ?Sized> PlantGainSource for Box<S> {
    fn n(&self) -> usize {
        (**self).n()
    }
    fn plant_gains(&mut self, out: &mut Gains) -> Result<()> {
        (**self).plant_gains(out)
    }
    fn name(&self) -> &str {
        (**self).name()
    }
}

impl<S: GainSource + ?Sized> GainSource for Box<S> {
    fn n(&self) -> usize {
        (**self).n()
    }
    fn gains(&mut self, m_hat: &Theta, out: &mut Gains) -> Result<()> {
        (**self).gains(m_hat, out)
    }
    fn name(&self) -> &str {
        (**self).name()
    }
}

impl<S: GainSource + ?Sized> GainSource for &mut S {
    fn n(&self) -> usize {
        (**self).n()
    }
    fn gains(&mut self, m_hat: &Theta, out: &mut Gains) -> Result<()> {
        (**self).gains(m_hat, out)
    }
    fn name(&self) -> &str {
        (**self).name()
    }
}

/// Gains from the marching kernel solver, for the known λ, μ, q.
#[derive(Debug, Clone)]
pub struct NumericalGains {
    plant: KnownPlant,
    solver: KernelSolver,
}

impl NumericalGains {
    /// Solver for the known λ, μ, q on N intervals.
    pub fn new(plant: &KnownPlant, n: usize) -> Result<Self> {
        Ok(Self {
            plant: plant.check()?,
            solver: KernelSolver::new(n)?,
        })
    }
}

impl GainSource for NumericalGains {
    fn n(&self) -> usize {
        self.solver.n()
    }

    fn gains(&mut self, m_hat: &Theta, out: &mut Gains) -> Result<()> {
        let p = self.plant.with_m(*m_hat)?;
        self.solver.gains(&p, out)
    }

    fn name(&self) -> &str {
        "numerical"
    }
}

/// U = ∫₀¹ α(1,ξ) ψ(ξ) dξ + ∫₀¹ β(1,ξ) φ(ξ) dξ with φ(1) = `phi_end` + U (docs/model.md#control-law).
///
/// The trapezoidal rule on the state grid includes the endpoint ξ = 1, where the boundary
/// condition ties φ(1) to U, so the law is implicit in U; it is solved exactly:
/// `U = [Σ_j w_j α_j ψ_j + Σ_{j<N} w_j β_j φ_j + w_N β_N phi_end] / (1 − w_N β_N)`, w_N = h/2.
/// For the plant φ(1) = U (`phi_end = 0`); for the estimate φ̂(1) = m̂3 z1(1) + m̂4 z2(1) + U.
/// `phi[N]` is not read.
pub fn backstepping_u(g: &Gains, psi: &[f64], phi: &[f64], phi_end: f64) -> Result<f64> {
    let n = g.n()?;
    check_grid_len(n, &[("psi", psi), ("phi", phi)])?;
    let h = 1.0 / n as f64;
    let mut acc = 0.5 * (g.alpha[0] * psi[0] + g.beta[0] * phi[0])
        + 0.5 * (g.alpha[n] * psi[n] + g.beta[n] * phi_end);
    for j in 1..n {
        acc += g.alpha[j] * psi[j] + g.beta[j] * phi[j];
    }
    let den = 1.0 - 0.5 * h * g.beta[n];
    if den.abs() < 1e-9 {
        return Err(Error::SingularTrapezoid {
            what: "control law at ξ = 1".into(),
            value: den,
            n,
        });
    }
    Ok(h * acc / den)
}

/// U = −(ρ − ρ̃) ψ(1) + ∫₀¹ α(1,ξ) ψ(ξ) dξ + ∫₀¹ β(1,ξ) φ(ξ) dξ for the plant φ(1) = ρ ψ(1) + U:
/// the target system keeps z(1) = ρ̃ ψ(1) (docs/actuation.md). The trapezoid's end term
/// β(1,1) φ(1) holds U, solved exactly as in [`backstepping_u`]:
/// `U = [−(ρ − ρ̃) ψ_N + h (Σ_j w_j α_j ψ_j + Σ_{j<N} w_j β_j φ_j + w_N β_N ρ ψ_N)] / (1 − w_N β_N)`.
pub fn backstepping_u_reflected(
    g: &Gains,
    psi: &[f64],
    phi: &[f64],
    rho: f64,
    rho_tilde: f64,
) -> Result<f64> {
    let n = g.n()?;
    check_grid_len(n, &[("psi", psi), ("phi", phi)])?;
    let integral = backstepping_u(g, psi, phi, rho * psi[n])?;
    let den = 1.0 - 0.5 / n as f64 * g.beta[n];
    Ok(integral - (rho - rho_tilde) * psi[n] / den)
}
