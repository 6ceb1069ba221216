//! The observer canonical form of the plant (docs/adaptive-output.md): the input gain ρ and
//! the functions θ(x), κ(x) with which the input–output map U ↦ y = φ(0, ·) reads
//!
//! ```text
//! y(t) = ρ U(t − 1/μ) + (1/μ) ∫₀¹ θ(ξ) y(t − ξ/μ) dξ + q ∫₀¹ κ(ξ) y(t − 1/μ − ξ/λ) dξ
//! ```
//!
//! for every input, from zero initial state. ρ = e^{m4/μ}. θ and κ are read off the plant's
//! response to an impulse in the measurement: with y = δ, the scaled states
//! ū = e^{−m1x/λ} ψ, v̄ = e^{m4x/μ} φ are δ-waves plus regular parts Q, R, and
//! h(τ) = −R(1, τ − 1/μ) for τ ∈ [0, 1/λ + 1/μ], so that θ(ξ) = h(ξ/μ) and
//! κ(ξ) = h(1/μ + ξ/λ)/(qλ). Q and R solve, in the characteristic coordinates
//! a = t − x/λ ≤ 0, b = t + x/μ ≥ 0 (b − a ≤ t_F),
//!
//! ```text
//! ∂Q/∂b = c1(x) R / (λ t_F),   Q(a, 0) = μ c1(x) / (λ + μ),     c1 = m2 e^{−σx}
//! ∂R/∂a = c2(x) Q / (μ t_F),   R(0, b) = −λ q c2(x) / (λ + μ),  c2 = m3 e^{σx}
//! ```
//!
//! with σ = m1/λ + m4/μ, t_F = 1/λ + 1/μ and x = (b − a)/t_F; the trapezoidal rule along both
//! families of characteristics makes the solve second order and O(N²).

use serde::Serialize;

use crate::error::{Error, Result};
use crate::grid::check_n;
use crate::plant::{KnownPlant, PlantParams, Theta};

/// ρ, θ(x_j), κ(x_j) on the grid x_j = j/N of one plant.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Canonical {
    /// The input gain ρ = e^{m4/μ}.
    pub rho: f64,
    /// θ(x_j), j = 0..=N.
    pub theta: Vec<f64>,
    /// κ(x_j), j = 0..=N.
    pub kappa: Vec<f64>,
}

impl Canonical {
    /// The canonical form of `plant` on N intervals. Needs q ≠ 0 (with q = 0 the measurement
    /// does not see ψ, and κ is not defined).
    pub fn of(plant: &PlantParams, n: usize) -> Result<Self> {
        let plant = plant.check()?;
        check_n(n)?;
        let PlantParams { lambda, mu, q, m } = plant;
        if q == 0.0 {
            return Err(Error::InvalidParameter {
                name: "q".into(),
                value: q,
                reason: "adaptive output feedback needs q ≠ 0: with q = 0 the measurement φ(0) does not see ψ",
            });
        }
        let t_f = 1.0 / lambda + 1.0 / mu;
        let sigma = m[0] / lambda + m[3] / mu;
        // Nodes in b: N steps of 1/(Nμ), then N of 1/(Nλ), so that the edge x = 1 meets the
        // grid of θ (b ≤ 1/μ) and of κ (b ≥ 1/μ). a_i = b_{2N−i} − t_F.
        let nf = n as f64;
        let b: Vec<f64> = (0..=2 * n)
            .map(|j| {
                if j <= n {
                    j as f64 / (nf * mu)
                } else {
                    1.0 / mu + (j - n) as f64 / (nf * lambda)
                }
            })
            .collect();
        let a: Vec<f64> = (0..=2 * n).map(|i| b[2 * n - i] - t_f).collect();
        // The coefficients with their 1/(λ t_F), 1/(μ t_F) factors: x = (b − a)/t_F makes
        // e^{∓σx} a product of a factor in a and one in b.
        let e_b: Vec<f64> = b.iter().map(|b| (-sigma * b / t_f).exp()).collect();
        let e_a: Vec<f64> = a.iter().map(|a| (sigma * a / t_f).exp()).collect();
        let c1 = |i: usize, j: usize| m[1] * e_b[j] * e_a[i] / (lambda * t_f);
        let c2 = |i: usize, j: usize| m[2] / (e_b[j] * e_a[i]) / (mu * t_f);
        // Row i holds the nodes j = 0..=2N − i; the previous row is kept. On b = 0 and a = 0
        // the jumps read Q = c1 and R = −q c2 in these units (λμ t_F = λ + μ).
        let mut q_row = vec![0.0; 2 * n + 1];
        let mut r_row = vec![0.0; 2 * n + 1];
        let mut edge = vec![0.0; 2 * n + 1];
        for i in 0..=2 * n {
            let da = if i > 0 { a[i - 1] - a[i] } else { 0.0 };
            for j in 0..=2 * n - i {
                let (f1, f2) = (c1(i, j), c2(i, j));
                // R along a from row i − 1 (still in r_row[j]), Q along b from node j − 1.
                let r0 = r_row[j] - 0.5 * da * c2(i.saturating_sub(1), j) * q_row[j];
                let (qv, rv) = match (i, j) {
                    (0, 0) => (f1, -q * f2),
                    (_, 0) => {
                        let qv = f1;
                        (qv, r0 - 0.5 * da * f2 * qv)
                    }
                    _ => {
                        let db = b[j] - b[j - 1];
                        let q0 = q_row[j - 1] + 0.5 * db * c1(i, j - 1) * r_row[j - 1];
                        if i == 0 {
                            let rv = -q * f2;
                            (q0 + 0.5 * db * f1 * rv, rv)
                        } else {
                            // Q = q0 + p R, R = r0 − s Q.
                            let (p, s) = (0.5 * db * f1, 0.5 * da * f2);
                            let qv = (q0 + p * r0) / (1.0 + p * s);
                            (qv, r0 - s * qv)
                        }
                    }
                };
                q_row[j] = qv;
                r_row[j] = rv;
            }
            edge[2 * n - i] = -r_row[2 * n - i];
        }
        // edge[j] = h(b_j): θ on j ≤ N, κ on j ≥ N.
        let theta = edge[..=n].to_vec();
        let kappa: Vec<f64> = edge[n..].iter().map(|h| h / (q * lambda)).collect();
        let rho = (m[3] / mu).exp();
        if !(rho.is_finite() && theta.iter().chain(&kappa).all(|v| v.is_finite())) {
            return Err(Error::InvalidParameter {
                name: "m".into(),
                value: m.iter().fold(0.0, |a, v| a.max(v.abs())),
                reason: "the canonical form overflows for couplings this strong (θ, κ and ρ grow like e^{|m| t_F}): use smaller |m|",
            });
        }
        Ok(Self { rho, theta, kappa })
    }
}

/// What an adaptive output-feedback controller estimates, at the current step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CanonicalEstimate<'a> {
    /// ρ̂.
    pub rho: f64,
    /// θ̂(x_j).
    pub theta: &'a [f64],
    /// κ̂(x_j).
    pub kappa: &'a [f64],
    /// The prediction error ε = y − ŷ of the last update.
    pub prediction_error: f64,
}

/// Projection bounds of the canonical unknowns: ρ ∈ [ρ_min, ρ_max], |θ| ≤ θ̄, |κ| ≤ κ̄.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CanonicalBounds {
    /// [ρ_min, ρ_max] = [e^{−m̄4/μ}, e^{m̄4/μ}].
    pub rho: [f64; 2],
    /// θ̄.
    pub theta: f64,
    /// κ̄.
    pub kappa: f64,
}

impl CanonicalBounds {
    /// Safety factor on the largest |θ|, |κ| found on the sampled box.
    pub const MARGIN: f64 = 1.25;

    /// The bounds over the box |m_i| ≤ m̄_i for the known λ, μ, q: ρ exactly; θ̄ and κ̄ as
    /// [`CanonicalBounds::MARGIN`] × the largest |θ(x)|, |κ(x)| over the 3⁴ plants with
    /// m_i ∈ {−m̄_i, 0, m̄_i} (N = 32).
    pub fn for_box(known: &KnownPlant, m_bar: &Theta) -> Result<Self> {
        let bounds = crate::plant::ParamBounds::new(*m_bar)?;
        let mut theta: f64 = 0.0;
        let mut kappa: f64 = 0.0;
        for code in 0..81 {
            let mut m = [0.0; 4];
            let mut c = code;
            for i in 0..4 {
                m[i] = (c % 3) as f64 - 1.0;
                m[i] *= bounds.m_bar[i];
                c /= 3;
            }
            let form = Canonical::of(&known.with_m(m)?, 32)?;
            let max = |v: &[f64]| v.iter().fold(0.0_f64, |a, b| a.max(b.abs()));
            theta = theta.max(max(&form.theta));
            kappa = kappa.max(max(&form.kappa));
        }
        // m = 0 gives θ = κ = 0: keep the bounds positive.
        let floor = f64::MIN_POSITIVE.sqrt();
        let r = bounds.m_bar[3] / known.mu;
        Ok(Self {
            rho: [(-r).exp(), r.exp()],
            theta: (Self::MARGIN * theta).max(floor),
            kappa: (Self::MARGIN * kappa).max(floor),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_complex::Complex64 as C;

    /// G(s) = y/U of the plant itself: the Laplace-transformed system as an ODE in x,
    /// ψ_x = ((m1 − s)ψ + m2 φ)/λ, φ_x = ((s − m4)φ − m3 ψ)/μ from (ψ, φ)(0) = (q, 1) y,
    /// integrated by classical RK4 on 4000 steps (error far below the solver's), and φ(1) = U.
    fn transfer(p: &PlantParams, s: C) -> C {
        let [m1, m2, m3, m4] = p.m;
        let f = |v: [C; 2]| {
            [
                ((m1 - s) * v[0] + m2 * v[1]) / p.lambda,
                ((s - m4) * v[1] - m3 * v[0]) / p.mu,
            ]
        };
        let steps = 4000;
        let h = 1.0 / steps as f64;
        let mut v = [C::new(p.q, 0.0), C::new(1.0, 0.0)];
        let axpy = |v: [C; 2], k: [C; 2], a: f64| [v[0] + k[0] * a, v[1] + k[1] * a];
        for _ in 0..steps {
            let k1 = f(v);
            let k2 = f(axpy(v, k1, h / 2.0));
            let k3 = f(axpy(v, k2, h / 2.0));
            let k4 = f(axpy(v, k3, h));
            v = [0, 1].map(|i| v[i] + (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) * (h / 6.0));
        }
        1.0 / v[1]
    }

    /// G(s) of the canonical form: ρ e^{−s/μ} / (1 − (1/μ)∫θ e^{−sξ/μ} − q e^{−s/μ} ∫κ e^{−sξ/λ}),
    /// the integrals by the trapezoidal rule on the canonical grid.
    fn canonical_transfer(p: &PlantParams, c: &Canonical, s: C) -> C {
        let n = c.theta.len() - 1;
        let h = 1.0 / n as f64;
        let trap = |f: &dyn Fn(usize) -> C| {
            (0..=n)
                .map(|j| f(j) * if j == 0 || j == n { 0.5 * h } else { h })
                .sum::<C>()
        };
        let x = |j: usize| j as f64 * h;
        let th = trap(&|j| c.theta[j] * (-s * x(j) / p.mu).exp()) / p.mu;
        let ka = trap(&|j| c.kappa[j] * (-s * x(j) / p.lambda).exp());
        let delay = (-s / p.mu).exp();
        c.rho * delay / (1.0 - th - p.q * delay * ka)
    }

    fn plants() -> Vec<PlantParams> {
        vec![
            PlantParams::paper(),
            PlantParams::new(2.0, 0.5, -0.7, [-1.0, 2.0, -3.0, 0.5]).unwrap(),
            PlantParams::new(1.3, 2.1, 0.4, [0.9, -1.2, 0.7, -0.6]).unwrap(),
        ]
    }

    #[test]
    fn transfer_function_agrees_at_second_order() {
        let freqs = [C::new(0.5, 1.0), C::new(1.0, -3.0), C::new(2.0, 8.0)];
        for p in plants() {
            let err = |n: usize| {
                let c = Canonical::of(&p, n).unwrap();
                freqs
                    .iter()
                    .map(|&s| (canonical_transfer(&p, &c, s) - transfer(&p, s)).norm())
                    .fold(0.0, f64::max)
            };
            let (e1, e2, e3) = (err(40), err(80), err(160));
            let (o1, o2) = ((e1 / e2).log2(), (e2 / e3).log2());
            assert!(e3 < 1e-3, "{p:?}: error {e3:.2e} at N = 160");
            assert!(
                o1 > 1.8 && o2 > 1.8,
                "{p:?}: orders {o1:.2}, {o2:.2} ({e1:.2e}, {e2:.2e}, {e3:.2e})"
            );
        }
    }

    /// Reference values of the paper plant (λ = μ = q = 1, m = (0.4, 0.6, 1, 0.8)) computed
    /// independently through the four-kernel Volterra transformation and the convolution step
    /// of Anfinsen & Aamo (2019), to five digits.
    #[test]
    fn paper_plant_matches_the_four_kernel_construction() {
        let c = Canonical::of(&PlantParams::paper(), 400).unwrap();
        let at = |v: &[f64], x: f64| v[(x * 400.0).round() as usize];
        for (x, theta, kappa) in [
            (0.0, 0.8, 1.03277),
            (0.5, 0.88806, 1.26958),
            (1.0, 1.03277, 1.66006),
        ] {
            assert!(
                (at(&c.theta, x) - theta).abs() < 2e-5,
                "θ({x}) = {}",
                at(&c.theta, x)
            );
            assert!(
                (at(&c.kappa, x) - kappa).abs() < 2e-5,
                "κ({x}) = {}",
                at(&c.kappa, x)
            );
        }
        assert!((c.rho - 2.22554).abs() < 1e-5);
    }

    #[test]
    fn theta_at_zero_and_the_junction_are_exact() {
        for p in plants() {
            let c = Canonical::of(&p, 60).unwrap();
            let [_, m2, m3, _] = p.m;
            let theta0 = (p.lambda * p.q * m3 + m2 * m3) / (p.lambda + p.mu);
            // θ(0) integrates the product c1 c2 = m2 m3, a constant: exact up to rounding.
            assert!(
                (c.theta[0] - theta0).abs() < 1e-12,
                "{p:?}: {} vs {theta0}",
                c.theta[0]
            );
            assert_eq!(c.theta[60], p.q * p.lambda * c.kappa[0]);
        }
    }

    #[test]
    fn q_zero_is_refused() {
        let p = PlantParams::new(1.0, 1.0, 0.0, [0.4, 0.6, 1.0, 0.8]).unwrap();
        let e = Canonical::of(&p, 20).unwrap_err().to_string();
        assert!(e.contains("q ≠ 0"), "{e}");
    }

    /// Couplings whose form overflows f64 are refused by name, not passed on as NaN.
    #[test]
    fn an_overflowing_form_is_refused() {
        let p = PlantParams::new(1.0, 1.0, 1.0, [1e3, 0.0, 1e3, 0.0]).unwrap();
        let e = Canonical::of(&p, 50).unwrap_err().to_string();
        assert!(
            e.contains("invalid parameter m = 1000: the canonical form overflows"),
            "{e}"
        );
        // The paper's plant at 20× its couplings still has a finite form.
        let m = PlantParams::paper().m.map(|v| 20.0 * v);
        assert!(Canonical::of(&PlantParams::new(1.0, 1.0, 1.0, m).unwrap(), 50).is_ok());
    }
}
