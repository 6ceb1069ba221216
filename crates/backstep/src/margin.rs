//! Delay robustness of the loop's principal part (docs/actuation.md).
//!
//! With the proximal reflection φ(1) = ρ ψ(1) + U, the law U = −(ρ − ρ̃) ψ(1) + ∫… acting
//! after a delay δ, and τ = ∫₀¹ dx/λ + ∫₀¹ dx/μ, the principal part of the loop (couplings
//! left out) is the difference equation x(t) = q ρ x(t − τ) − q (ρ − ρ̃) x(t − τ − δ) for
//! x(t) = φ(1, t), with the characteristic equation
//!
//! ```text
//! f(s) = 1 − q e^{−sτ} (ρ − (ρ − ρ̃) e^{−sδ}) = 0.
//! ```
//!
//! As δ → 0⁺ the roots' abscissa tends to ln(|q| (|ρ| + |ρ − ρ̃|)) / τ, not to the δ = 0 value
//! ln|q ρ̃| / τ: the loop is delay-robust iff |q| (|ρ| + |ρ − ρ̃|) < 1 (Auriol, Aarsnes, Martin
//! & Di Meglio, IEEE TAC 2018), and then stable for every δ ≥ 0.

use num_complex::Complex64;

use crate::error::{Error, Result};

/// The loop's principal part: q at x = 0, ρ and the kept ρ̃ at x = 1, the round trip τ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrincipalPart {
    /// Reflection q at x = 0.
    pub q: f64,
    /// Proximal reflection ρ at x = 1.
    pub rho: f64,
    /// The part ρ̃ of it the design keeps (0: full cancellation).
    pub rho_tilde: f64,
    /// Round-trip time τ = ∫dx/λ + ∫dx/μ > 0.
    pub tau: f64,
}

/// A root s of f found by [`PrincipalPart::roots`].
pub type Root = Complex64;

/// Newton steps per start.
const NEWTON_STEPS: usize = 100;
/// Largest |f(s)| accepted at a root.
const RESIDUAL: f64 = 1e-9;
/// Windows of the root search around ω_k = (θ* + 2πk)/δ.
const WINDOWS: usize = 8;

impl PrincipalPart {
    /// Validate: q, ρ, ρ̃ finite, τ > 0 finite.
    pub fn new(q: f64, rho: f64, rho_tilde: f64, tau: f64) -> Result<Self> {
        for (name, v) in [
            ("q", q),
            ("reflection", rho),
            ("keep_reflection", rho_tilde),
        ] {
            if !v.is_finite() {
                return Err(Error::InvalidParameter {
                    name: name.into(),
                    value: v,
                    reason: "must be finite",
                });
            }
        }
        if !(tau.is_finite() && tau > 0.0) {
            return Err(Error::InvalidParameter {
                name: "tau".into(),
                value: tau,
                reason: "the round-trip time must be finite and > 0",
            });
        }
        Ok(Self {
            q,
            rho,
            rho_tilde,
            tau,
        })
    }

    /// a = q ρ and b = q (ρ − ρ̃): f(s) = 1 − a e^{−sτ} + b e^{−s(τ+δ)}.
    fn ab(&self) -> (f64, f64) {
        (self.q * self.rho, self.q * (self.rho - self.rho_tilde))
    }

    /// f(s) = 1 − q e^{−sτ} (ρ − (ρ − ρ̃) e^{−sδ}).
    pub fn characteristic(&self, s: Complex64, delta: f64) -> Complex64 {
        let (a, b) = self.ab();
        1.0 - a * (-s * self.tau).exp() + b * (-s * (self.tau + delta)).exp()
    }

    /// γ = |q| (|ρ| + |ρ − ρ̃|): delay-robust iff γ < 1.
    pub fn gamma(&self) -> f64 {
        let (a, b) = self.ab();
        a.abs() + b.abs()
    }

    /// Whether every small enough delay keeps the principal part stable: γ < 1.
    pub fn delay_robust(&self) -> bool {
        self.gamma() < 1.0
    }

    /// lim_{δ→0⁺} of the spectral abscissa: ln γ / τ (`None`: no roots, f ≡ 1).
    pub fn limit_abscissa(&self) -> Option<f64> {
        let g = self.gamma();
        (g > 0.0).then(|| g.ln() / self.tau)
    }

    /// The roots of f at delay δ > 0 the search finds, each refined by Newton's method and
    /// kept when |f(s)| ≤ 1e-9; Im s ≥ 0 (the others are their conjugates).
    ///
    /// Every root satisfies e^{−στ} |a − b e^{−σδ} e^{−iωδ}| = 1, so the rightmost sit where
    /// θ = ωδ mod 2π aligns a and −b e^{−iθ} (θ* = 0 for ab < 0, π for ab > 0): the search
    /// starts Newton at σ₀ = ln|a − b e^{−iωδ}| / τ every quarter of the roots' spacing 2π/τ,
    /// over ω ∈ [0, 4π/τ] and over ±2π/τ around ω_k = (θ* + 2πk)/δ, k = 1..8.
    pub fn roots(&self, delta: f64) -> Result<Vec<Root>> {
        if !(delta.is_finite() && delta > 0.0) {
            return Err(Error::InvalidParameter {
                name: "delta".into(),
                value: delta,
                reason: "the root search needs a finite delay > 0",
            });
        }
        let (a, b) = self.ab();
        let (tau, tau_d) = (self.tau, self.tau + delta);
        let spacing = 2.0 * std::f64::consts::PI / tau;
        let step = spacing / 4.0;
        let theta_star = if a * b > 0.0 {
            std::f64::consts::PI
        } else {
            0.0
        };
        let mut centres = vec![spacing];
        centres.extend(
            (1..=WINDOWS).map(|k| (theta_star + 2.0 * std::f64::consts::PI * k as f64) / delta),
        );
        let mut roots: Vec<Root> = Vec::new();
        for c in centres {
            let count = (2.0 * spacing / step).round() as i64;
            for j in -count..=count {
                let omega = c + j as f64 * step;
                if omega < 0.0 {
                    continue;
                }
                let m = (Complex64::from(a) - b * Complex64::new(0.0, -omega * delta).exp()).norm();
                if m < 1e-300 {
                    continue;
                }
                let mut s = Complex64::new(m.ln() / tau, omega);
                for _ in 0..NEWTON_STEPS {
                    let e1 = (-s * tau).exp();
                    let e2 = (-s * tau_d).exp();
                    let f = 1.0 - a * e1 + b * e2;
                    let df = a * tau * e1 - b * tau_d * e2;
                    let ds = f / df;
                    if !ds.is_finite() {
                        break;
                    }
                    s -= ds;
                    if ds.norm() < 1e-14 * (1.0 + s.norm()) {
                        break;
                    }
                }
                if s.is_finite() && self.characteristic(s, delta).norm() <= RESIDUAL {
                    let s = Complex64::new(s.re, s.im.abs());
                    if !roots
                        .iter()
                        .any(|r| (r - s).norm() < 1e-8 * (1.0 + s.norm()))
                    {
                        roots.push(s);
                    }
                }
            }
        }
        Ok(roots)
    }

    /// The largest Re s of the roots at delay δ (δ = 0: the limit δ → 0⁺,
    /// [`PrincipalPart::limit_abscissa`]); `None` where f has no roots (q = 0, or ρ = ρ̃ = 0).
    pub fn spectral_abscissa(&self, delta: f64) -> Result<Option<f64>> {
        let (a, b) = self.ab();
        if a == 0.0 && b == 0.0 {
            return Ok(None);
        }
        if delta == 0.0 {
            return Ok(self.limit_abscissa());
        }
        let roots = self.roots(delta)?;
        Ok(roots.iter().map(|r| r.re).reduce(f64::max))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn without_the_delayed_term_the_roots_are_closed_form() {
        // ρ = ρ̃: f = 1 − qρ e^{−sτ}, roots (ln|qρ| + i(arg + 2πk))/τ.
        let p = PrincipalPart::new(0.8, 0.5, 0.5, 2.0).unwrap();
        let want = (0.4_f64).ln() / 2.0;
        let got = p.spectral_abscissa(0.01).unwrap().unwrap();
        assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        assert!(p.delay_robust());
    }

    #[test]
    fn nothing_to_reflect_has_no_roots_and_bad_input_is_refused() {
        let p = PrincipalPart::new(1.0, 0.0, 0.0, 2.0).unwrap();
        assert_eq!(p.spectral_abscissa(0.01).unwrap(), None);
        assert!(PrincipalPart::new(f64::NAN, 0.0, 0.0, 2.0).is_err());
        assert!(PrincipalPart::new(1.0, 0.0, 0.0, 0.0).is_err());
        assert!(p.roots(-1.0).is_err());
    }
}
