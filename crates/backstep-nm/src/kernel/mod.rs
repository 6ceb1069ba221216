//! The backstepping kernels of an n + m system.
//!
//! The transformation β = v − ∫₀ˣ K(x,ξ) u(ξ) + L(x,ξ) v(ξ) dξ with K (m×n) and L (m×m) maps
//! the plant onto the target β_t − M β_x = D β + G(x) β(0, t), β(1, t) = 0, D = diag(Σ⁻⁻),
//! when (constant speeds)
//!
//! ```text
//! M K_x − K_ξ Λ = K Σ⁺⁺(ξ) + L Σ⁻⁺(ξ) − D(x) K
//! M L_x + L_ξ M = K Σ⁺⁻(ξ) + L Σ⁻⁻(ξ) − D(x) L
//! K_iℓ(x, x) = −σ⁻⁺_iℓ(x) / (λ_ℓ + μ_i)
//! L_ij(x, x) = −σ⁻⁻_ij(x) / (μ_i − μ_j)                  (i ≠ j)
//! L_ij(x, 0) = (1/μ_j) Σ_ℓ λ_ℓ K_iℓ(x, 0) (Q0)_ℓj           (j ≥ i)
//! L_ij(1, ξ) = l_ij(ξ), free (default 0)                  (j < i)
//! ```
//!
//! Row i of (K, L) is a system of its own (the rows couple only through their own entries), so
//! the solver marches each row separately. Entry K_iℓ travels along dξ/dx = −λ_ℓ/μ_i from the
//! diagonal; L_ij along dξ/dx = μ_j/μ_i, from ξ = 0 and the diagonal for j > i (split by the
//! characteristic through the origin, across which L_ij jumps), from ξ = 0 for j = i, and from
//! the diagonal and x = 1 for j < i (split by the characteristic through (1, 1)). The entries
//! of the first two kinds are marched towards x = 1 row by row of the grid, those of the third
//! from x = 1 back to x = 0, alternately until the values settle (one pass for i = 1 or m = 1).
//!
//! Each grid point takes its value from the foot of its characteristic one grid row back,
//! quadratic interpolation on that row from points on the same side of every jump line, and
//! the trapezoidal rule along the characteristic. A step that crosses a jump line weights its
//! two ends by the fractions of the step on each side; a characteristic that leaves the
//! diagonal between two rows starts from the diagonal's data there. Each such step is exact to
//! O(h²) and is taken O(1) times along a characteristic, so the march stays second order.

mod march;

pub use march::{Design, Gains, KernelSolver, NmKernels, MAX_N};

#[cfg(test)]
mod tests;
