//! Swapping filters (docs/model.md#swapping-filters), all transport equations with the plant's speeds:
//!
//! ```text
//! n1_t + λ n1_x = ψ,  n1(0) = 0        z1_t − μ z1_x = ψ,  z1(1) = 0
//! n2_t + λ n2_x = φ,  n2(0) = 0        z2_t − μ z2_x = φ,  z2(1) = 0
//! n3_t + λ n3_x = 0,  n3(0) = φ(0)     z3_t − μ z3_x = 0,  z3(1) = U
//! ```
//!
//! so that ψ = m1 n1 + m2 n2 + q n3 after 1/λ and φ = m3 z1 + m4 z2 + z3 after 1/μ. When the
//! setup's coefficients vary (speeds λ(x), μ(x), couplings m_i = θ_i g_i(x)), the filters transport
//! with the varying speeds and their sources carry the shapes: n1 takes g1 ψ, n2 g2 φ, z1 g3 ψ,
//! z2 g4 φ (docs/model.md#spatially-varying-coefficients).

use crate::error::Result;
use crate::plant::Theta;
use crate::sim::{PlantState, Setup};
use crate::transport::{substeps, substeps_varying, Advection, Forced, Unforced};

/// The six filter states on the grid, with their transport operators.
#[derive(Debug, Clone)]
pub struct Filters {
    /// n1 (source ψ).
    pub n1: Vec<f64>,
    /// n2 (source φ).
    pub n2: Vec<f64>,
    /// n3 (inflow φ(0)).
    pub n3: Vec<f64>,
    /// z1 (source ψ).
    pub z1: Vec<f64>,
    /// z2 (source φ).
    pub z2: Vec<f64>,
    /// z3 (inflow U).
    pub z3: Vec<f64>,
    right: Advection,
    left: Advection,
    substeps: usize,
    /// Shapes g1..g4 on the nodes, when not all 1, with scratch for the shaped sources.
    shapes: Option<Box<Shaped>>,
    /// Where a step writes the three filters of one direction.
    scratch: [Vec<f64>; 3],
    /// Plant state interpolated to the start and end of an internal step.
    sub_old: PlantState,
    sub_new: PlantState,
}

/// The shapes and the shaped sources g1 ψ, g2 φ, g3 ψ, g4 φ at both ends of a step.
#[derive(Debug, Clone)]
struct Shaped {
    g: [Vec<f64>; 4],
    old: [Vec<f64>; 4],
    new: [Vec<f64>; 4],
}

impl Filters {
    /// Filters for the setup's λ, μ, N, dt and scheme, all starting at `initial`.
    pub fn new(setup: &Setup, initial: f64) -> Result<Self> {
        let setup = setup.check()?;
        let (n, dt, scheme, grid) = (setup.n, setup.dt, setup.scheme, &setup.grid);
        let v = vec![initial; n + 1];
        let constant = setup.as_constant();
        let substeps = match constant {
            Some((plant, _)) => substeps(&[plant.lambda, plant.mu], n, dt, scheme),
            None => substeps_varying(grid.max_speed(), n, dt, scheme),
        };
        let h = dt / substeps as f64;
        let (right, left) = match constant {
            Some((plant, _)) => (
                Advection::new(plant.lambda, n, h, scheme)?,
                Advection::new(-plant.mu, n, h, scheme)?,
            ),
            None => (
                Advection::varying(&grid.lambda, &grid.t_lambda, true, h, scheme)?,
                Advection::varying(&grid.mu, &grid.t_mu, false, h, scheme)?,
            ),
        };
        let shapes = grid.shape.iter().flatten().any(|&g| g != 1.0).then(|| {
            Box::new(Shaped {
                g: grid.shape.clone(),
                old: std::array::from_fn(|_| vec![0.0; n + 1]),
                new: std::array::from_fn(|_| vec![0.0; n + 1]),
            })
        });
        let z = PlantState {
            psi: vec![0.0; n + 1],
            phi: vec![0.0; n + 1],
        };
        Ok(Self {
            n1: v.clone(),
            n2: v.clone(),
            n3: v.clone(),
            z1: v.clone(),
            z2: v.clone(),
            z3: v,
            right,
            left,
            substeps,
            shapes,
            scratch: std::array::from_fn(|_| vec![0.0; n + 1]),
            sub_old: z.clone(),
            sub_new: z,
        })
    }

    /// Advance all six filters over one control step, driven by the plant before and after it
    /// and by U held at `u`. With several internal steps (as the plant takes, see
    /// [`substeps`]) the plant is interpolated linearly in time between `old` and `new`.
    /// No allocation.
    pub fn step(&mut self, old: &PlantState, new: &PlantState, u: f64) {
        if self.substeps == 1 {
            return self.substep(old, new, u);
        }
        let mut a = std::mem::take(&mut self.sub_old);
        let mut b = std::mem::take(&mut self.sub_new);
        let s = self.substeps as f64;
        let between = |w: f64, to: &mut PlantState| {
            let len = old.psi.len();
            let (o, n) = (
                (&old.psi[..len], &old.phi[..len]),
                (&new.psi[..len], &new.phi[..len]),
            );
            let (psi, phi) = (&mut to.psi[..len], &mut to.phi[..len]);
            for j in 0..len {
                psi[j] = (1.0 - w) * o.0[j] + w * n.0[j];
                phi[j] = (1.0 - w) * o.1[j] + w * n.1[j];
            }
        };
        between(0.0, &mut b);
        for k in 0..self.substeps {
            // The end of internal step k − 1 is the start of step k.
            std::mem::swap(&mut a, &mut b);
            between((k + 1) as f64 / s, &mut b);
            self.substep(&a, &b, u);
        }
        self.sub_old = a;
        self.sub_new = b;
    }

    fn substep(&mut self, old: &PlantState, new: &PlantState, u: f64) {
        if let Some(sh) = self.shapes.as_deref_mut() {
            for (i, (so, sn)) in sh.old.iter_mut().zip(sh.new.iter_mut()).enumerate() {
                let (uo, un) = if i % 2 == 0 {
                    (&old.psi, &new.psi)
                } else {
                    (&old.phi, &new.phi)
                };
                for j in 0..so.len() {
                    so[j] = sh.g[i][j] * uo[j];
                    sn[j] = sh.g[i][j] * un[j];
                }
            }
        }
        // Sources of n1, n2, z1, z2: ψ, φ, ψ, φ, times the shapes when there are any.
        let sources: [(&[f64], &[f64]); 4] = match self.shapes.as_deref() {
            Some(sh) => std::array::from_fn(|i| (&sh.old[i][..], &sh.new[i][..])),
            None => [
                (&old.psi, &new.psi),
                (&old.phi, &new.phi),
                (&old.psi, &new.psi),
                (&old.phi, &new.phi),
            ],
        };
        // The three filters of each direction in one pass, into the scratch buffers, which
        // then become the filters.
        let [a, b, c] = &mut self.scratch;
        fn forced<'a>(
            u_old: &'a [f64],
            s: (&'a [f64], &'a [f64]),
            out: &'a mut [f64],
        ) -> Forced<'a> {
            let (s_old, s_new) = s;
            let g = (0.0, 0.0);
            Forced {
                u_old,
                s_old,
                s_new,
                g,
                out,
            }
        }
        self.right.step_fused(
            [
                forced(&self.n1, sources[0], a),
                forced(&self.n2, sources[1], b),
            ],
            Unforced {
                u_old: &self.n3,
                g: (old.phi[0], new.phi[0]),
                out: c,
            },
        );
        std::mem::swap(&mut self.n1, a);
        std::mem::swap(&mut self.n2, b);
        std::mem::swap(&mut self.n3, c);
        self.left.step_fused(
            [
                forced(&self.z1, sources[2], a),
                forced(&self.z2, sources[3], b),
            ],
            Unforced {
                u_old: &self.z3,
                g: (u, u),
                out: c,
            },
        );
        std::mem::swap(&mut self.z1, a);
        std::mem::swap(&mut self.z2, b);
        std::mem::swap(&mut self.z3, c);
    }

    /// ψ̂ = m̂1 n1 + m̂2 n2 + q n3 and φ̂ = m̂3 z1 + m̂4 z2 + z3 into the given buffers.
    pub fn estimates(&self, m_hat: &Theta, q: f64, psi_hat: &mut [f64], phi_hat: &mut [f64]) {
        for j in 0..psi_hat.len() {
            psi_hat[j] = m_hat[0] * self.n1[j] + m_hat[1] * self.n2[j] + q * self.n3[j];
            phi_hat[j] = m_hat[2] * self.z1[j] + m_hat[3] * self.z2[j] + self.z3[j];
        }
    }
}
