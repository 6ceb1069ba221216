//! Boundary controllers: the input U(t) ∈ Rᵐ at x = 1 from the state.
//!
//! The backstepping state feedback of the kernels K (m×n), L (m×m) ([`crate::kernel`]) is
//!
//! ```text
//! U_i(t) = Σ_ℓ ∫₀¹ K_iℓ(1, ξ) u_ℓ(ξ, t) dξ + Σ_j ∫₀¹ L_ij(1, ξ) v_j(ξ, t) dξ
//! ```
//!
//! It maps the plant onto the target β_t − M β_x = D β + G(x) β(0, t), β(1, t) = 0, which is
//! zero after t_F = max_ℓ 1/λ_ℓ + Σ_j 1/μ_j ([`crate::System::t_f`]) whatever the initial
//! state, so the closed loop reaches zero in finite time.

use crate::error::{Error, Result};
use crate::kernel::{Gains, NmKernels};
use crate::sim::invert;
pub use crate::sim::Controller;
use crate::system::System;
use crate::KernelSolver;

/// U = 0, the open-loop plant.
#[derive(Debug, Clone, Copy, Default)]
pub struct OpenLoop;

impl Controller for OpenLoop {
    fn name(&self) -> &str {
        "open-loop"
    }
    fn control(&mut self, _t: f64, _u: &[Vec<f64>], v: &[Vec<f64>]) -> Result<Vec<f64>> {
        Ok(vec![0.0; v.len()])
    }
}

/// The exact backstepping state feedback with the kernels' gains K(1, ξ_k), L(1, ξ_k).
///
/// The integrals are taken by the trapezoidal rule on the kernels' grid. Its last node needs
/// v(1, t) = U(t), the value being computed, so the law is solved for it:
/// (I − (h/2) L(1, 1)) U = h Σ' (K(1, ξ_k) u(ξ_k) + L(1, ξ_k) v(ξ_k)), the sum with the weight
/// ½ at ξ = 0 and without the v term at ξ = 1. The state's own v(1) is not read.
#[derive(Debug, Clone)]
pub struct ExactBackstepping {
    n: usize,
    m: usize,
    intervals: usize,
    /// K_iℓ(1, ξ_0..ξ_N) at index i·n + ℓ.
    k: Vec<Vec<f64>>,
    /// L_ij(1, ξ_0..ξ_N) at index i·m + j.
    l: Vec<Vec<f64>>,
    /// (I − (h/2) L(1, 1))⁻¹, m×m row-major.
    end_inverse: Vec<f64>,
}

impl ExactBackstepping {
    /// The feedback of solved kernels; it runs on their grid. Errors: gains that are not
    /// finite, or I − (h/2) L(1, 1) singular.
    pub fn new(kernels: &NmKernels) -> Result<Self> {
        Self::from_gains(&kernels.gains())
    }

    /// The feedback of gains K(1, ·), L(1, ·) from any source (the solver, an operator); it
    /// runs on their grid. Errors as [`Self::new`].
    pub fn from_gains(gains: &Gains) -> Result<Self> {
        let (n, m, nn) = (gains.n, gains.m, gains.intervals);
        gains.check_finite()?;
        let (k, l) = (gains.k.clone(), gains.l.clone());
        let h = 1.0 / nn as f64;
        let mut end = vec![0.0; m * m];
        for i in 0..m {
            for j in 0..m {
                end[i * m + j] = f64::from(u8::from(i == j)) - 0.5 * h * l[i * m + j][nn];
            }
        }
        let end_inverse = invert(&end, m).ok_or_else(|| {
            Error::Unsupported(format!(
                "the control law's trapezoid at ξ = 1 is singular on N = {nn} (I − (h/2) L(1, 1)); refine the grid"
            ))
        })?;
        Ok(ExactBackstepping {
            n,
            m,
            intervals: nn,
            k,
            l,
            end_inverse,
        })
    }

    /// Solve the kernels of `system` on N = `intervals` and build the feedback from them.
    pub fn for_system(system: &System, intervals: usize) -> Result<Self> {
        Self::new(&KernelSolver::new(system, intervals)?.solve()?)
    }

    /// N, the grid the feedback reads.
    pub fn intervals(&self) -> usize {
        self.intervals
    }

    /// The gain K_iℓ(1, ξ_0..ξ_N) (indices from 0).
    pub fn k_gain(&self, i: usize, l: usize) -> &[f64] {
        &self.k[i * self.n + l]
    }

    /// The gain L_ij(1, ξ_0..ξ_N) (indices from 0).
    pub fn l_gain(&self, i: usize, j: usize) -> &[f64] {
        &self.l[i * self.m + j]
    }
}

impl Controller for ExactBackstepping {
    fn name(&self) -> &str {
        "exact"
    }

    fn control(&mut self, _t: f64, u: &[Vec<f64>], v: &[Vec<f64>]) -> Result<Vec<f64>> {
        let (n, m, nn) = (self.n, self.m, self.intervals);
        if u.len() != n || v.len() != m || u.iter().chain(v).any(|s| s.len() != nn + 1) {
            return Err(Error::Shape {
                name: "state read by the exact controller".into(),
                expected: format!("{n} + {m} profiles of {} values (N = {nn})", nn + 1),
                got: format!(
                    "{} + {} profiles of lengths {:?}",
                    u.len(),
                    v.len(),
                    u.iter().chain(v).map(Vec::len).collect::<Vec<_>>()
                ),
            });
        }
        let h = 1.0 / nn as f64;
        let mut rhs = vec![0.0; m];
        for i in 0..m {
            let mut acc = 0.0;
            for l in 0..n {
                acc += trapezoid(&self.k[i * n + l], &u[l], nn + 1);
            }
            for j in 0..m {
                // Without the node ξ = 1, which the solve below accounts for.
                acc += trapezoid(&self.l[i * m + j], &v[j], nn);
            }
            rhs[i] = h * acc;
        }
        let out = (0..m)
            .map(|i| (0..m).map(|j| self.end_inverse[i * m + j] * rhs[j]).sum())
            .collect();
        Ok(out)
    }
}

/// Σ' g_k s_k over the first `nodes` nodes with weight ½ at k = 0 and, when `nodes` is the
/// whole grid, at k = N (the sum of the trapezoidal rule without its factor h).
fn trapezoid(g: &[f64], s: &[f64], nodes: usize) -> f64 {
    let full = nodes == g.len();
    let mut acc = 0.5 * g[0] * s[0];
    let last = if full { nodes - 1 } else { nodes };
    for k in 1..last {
        acc += g[k] * s[k];
    }
    if full {
        acc += 0.5 * g[last] * s[last];
    }
    acc
}
