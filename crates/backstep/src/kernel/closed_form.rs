//! Exact kernels when m2 = 0.
//!
//! With m2 = 0, β is transported unchanged along ξ = x − const, and both kernels depend on
//! x − ξ only:
//!
//! ```text
//! α(x, ξ) = −m3/(λ+μ) · exp(γ (x − ξ)),   β(x, ξ) = q (λ/μ) α(x, ξ),
//! γ = (m1 − m4 + m3 q λ/μ) / (λ + μ).
//! ```
//!
//! Derivation: put α = F(x − ξ), β = r F(x − ξ) with r = qλ/μ. Then β_x + β_ξ = 0 and
//! β(x, 0) = r α(x, 0) hold, α(x, x) = F(0) = −m3/(λ+μ), and μα_x − λα_ξ = (λ+μ)F' must equal
//! (m1 − m4)F + m3 r F, so F' = γ F.

use crate::plant::PlantParams;

/// γ = (m1 − m4 + m3 q λ/μ)/(λ + μ).
fn gamma(p: &PlantParams) -> f64 {
    let [m1, _, m3, m4] = p.m;
    (m1 - m4 + m3 * p.q * p.lambda / p.mu) / (p.lambda + p.mu)
}

/// α(x, ξ) for m2 = 0 (the m2 entry of `p` is ignored).
pub fn alpha_m2_zero(p: &PlantParams, x: f64, xi: f64) -> f64 {
    -p.m[2] / (p.lambda + p.mu) * (gamma(p) * (x - xi)).exp()
}

/// β(x, ξ) for m2 = 0 (the m2 entry of `p` is ignored).
pub fn beta_m2_zero(p: &PlantParams, x: f64, xi: f64) -> f64 {
    p.q * p.lambda / p.mu * alpha_m2_zero(p, x, xi)
}

/// β on the diagonal for any m: β(x, x) = −m3/(λ+μ) · (qλ/μ + m2 x/μ).
///
/// Along the diagonal α = −m3/(λ+μ) is constant and d/dx β(x, x) = m2 α/μ, starting from
/// β(0, 0) = q(λ/μ) α(0, 0).
pub fn beta_diagonal(p: &PlantParams, x: f64) -> f64 {
    -p.m[2] / (p.lambda + p.mu) * (p.q * p.lambda / p.mu + p.m[1] * x / p.mu)
}
