//! Gains for the general plant: couplings m_i(x) = θ_i g_i(x) with known speeds λ(x), μ(x)
//! and shapes g_i, and θ from the controller (θ̂) or θ = 1 for the true couplings.

use super::GainSource;
use crate::error::Result;
use crate::kernel::{Gains, KernelSolver, VaryingSolver};
use crate::plant::Theta;
use crate::plant::{CheckedPlant, GeneralPlant, KnownPlant, PlantFamily, PlantGrid};

/// θ of the true plant for a source built by [`GeneralGains::actual`], whose shapes are the
/// plant's couplings m_i(x) g_i(x): the true plant's gains are asked for as `TRUE_PLANT`.
pub const TRUE_PLANT: Theta = [1.0; 4];

/// A [`GainSource`] for a general plant: θ̂ ↦ gains of m_i = θ̂_i g_i.
///
/// When λ, μ and the shapes are constants it runs the constant solver with m = θ̂ ∘ g (the
/// paper's case costs what [`super::NumericalGains`] costs); otherwise [`VaryingSolver`].
#[derive(Debug, Clone)]
pub struct GeneralGains {
    solver: Solver,
}

#[derive(Debug, Clone)]
enum Solver {
    Constant {
        plant: KnownPlant,
        g: Theta,
        solver: KernelSolver,
    },
    Varying(Box<VaryingSolver>),
}

impl GeneralGains {
    /// Gains from θ̂ for the known part of `plant` (λ, μ, q, g; its m is not read).
    pub fn known(plant: &GeneralPlant, n: usize) -> Result<Self> {
        Self::known_checked(&plant.checked()?, n)
    }

    /// [`GeneralGains::known`] of a plant compiled once.
    pub fn known_checked(plant: &CheckedPlant, n: usize) -> Result<Self> {
        let f = plant.fns();
        let g = [0, 1, 2, 3].map(|i| f.g[i].constant());
        if let (Some(lambda), Some(mu), [Some(g1), Some(g2), Some(g3), Some(g4)]) =
            (f.lambda.constant(), f.mu.constant(), g)
        {
            let plant = KnownPlant::new(lambda, mu, f.q)?;
            return Ok(Self {
                solver: Solver::Constant {
                    plant,
                    g: [g1, g2, g3, g4],
                    solver: KernelSolver::new(n)?,
                },
            });
        }
        Self::varying(PlantGrid::known(f, n)?)
    }

    /// Gains from θ̂ for a plant family (λ, μ, q, g).
    pub fn family(family: &PlantFamily, n: usize) -> Result<Self> {
        Self::known(&family.with_theta([0.0; 4]), n)
    }

    /// Gains of the true plant at θ = [`TRUE_PLANT`]: its couplings m_i(x) g_i(x) are the shapes.
    pub fn actual(plant: &GeneralPlant, n: usize) -> Result<Self> {
        Self::actual_checked(&plant.checked()?, n)
    }

    /// [`GeneralGains::actual`] of a plant compiled once.
    pub fn actual_checked(plant: &CheckedPlant, n: usize) -> Result<Self> {
        let f = plant.fns();
        if let Some(p) = plant.plant().as_constant() {
            return Ok(Self {
                solver: Solver::Constant {
                    plant: p.known(),
                    g: p.m,
                    solver: KernelSolver::new(n)?,
                },
            });
        }
        Self::varying(PlantGrid::actual(f, n)?)
    }

    /// The varying-coefficient solver on a sampled plant, whatever its coefficients.
    pub fn varying(grid: PlantGrid) -> Result<Self> {
        Ok(Self {
            solver: Solver::Varying(Box::new(VaryingSolver::new(grid)?)),
        })
    }

    /// Whether the constant-coefficient solver is in use.
    pub fn is_constant(&self) -> bool {
        matches!(self.solver, Solver::Constant { .. })
    }

    /// The gains and max |α|, max |β| over the triangle, in O(N) memory.
    pub fn gains_and_max_abs(&mut self, theta: &Theta, out: &mut Gains) -> Result<(f64, f64)> {
        match &mut self.solver {
            Solver::Constant { plant, g, solver } => {
                let p = plant.with_m(std::array::from_fn(|i| theta[i] * g[i]))?;
                solver.gains_and_max_abs(&p, out)
            }
            Solver::Varying(s) => s.gains_and_max_abs(theta, out),
        }
    }

    /// Both kernels on the whole triangle (`out.n` must be N).
    pub fn kernels(&mut self, theta: &Theta, out: &mut crate::Kernels) -> Result<()> {
        match &mut self.solver {
            Solver::Constant { plant, g, solver } => {
                let p = plant.with_m(std::array::from_fn(|i| theta[i] * g[i]))?;
                solver.kernels(&p, out)
            }
            Solver::Varying(s) => s.kernels(theta, out),
        }
    }
}

impl GainSource for GeneralGains {
    fn n(&self) -> usize {
        match &self.solver {
            Solver::Constant { solver, .. } => solver.n(),
            Solver::Varying(s) => s.n(),
        }
    }

    fn gains(&mut self, theta: &Theta, out: &mut Gains) -> Result<()> {
        match &mut self.solver {
            Solver::Constant { plant, g, solver } => {
                let p = plant.with_m(std::array::from_fn(|i| theta[i] * g[i]))?;
                solver.gains(&p, out)
            }
            Solver::Varying(s) => s.gains(theta, out),
        }
    }

    fn name(&self) -> &str {
        "numerical"
    }
}
