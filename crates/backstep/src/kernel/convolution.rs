//! The control kernel of the canonical form (docs/adaptive-output.md): g on [0, 1] from θ,
//!
//! ```text
//! μ g(x) = −θ(x) + ∫₀ˣ g(x − ξ) θ(ξ) dξ
//! ```
//!
//! a Volterra equation of convolution type, solved on the grid x_j = j/N by the trapezoidal
//! rule (second order, O(N²)). With it the boundary input ρ U = ∫₀¹ g(1 − x) β(x) dx −
//! ∫₀¹ κ(ξ) α(ξ) dξ brings the canonical state to zero.
//!
//! [`ControlKernelSource`] is the seam: [`ConvolutionSolver`] is the numerical source; an
//! operator trained on θ ↦ g is another.

use crate::error::{positive, Error, Result};
use crate::grid::{check_grid_len, check_n};

/// Where an adaptive output-feedback controller gets g from θ̂ at every step.
pub trait ControlKernelSource {
    /// Name for reports.
    fn name(&self) -> &str;
    /// Intervals N of the grid θ and g live on.
    fn n(&self) -> usize;
    /// g(x_j) from θ(x_j), j = 0..=N, into `g`.
    fn control_kernel(&mut self, theta: &[f64], g: &mut [f64]) -> Result<()>;
}

impl<S: ControlKernelSource + ?Sized> ControlKernelSource for Box<S> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn n(&self) -> usize {
        (**self).n()
    }
    fn control_kernel(&mut self, theta: &[f64], g: &mut [f64]) -> Result<()> {
        (**self).control_kernel(theta, g)
    }
}

impl<S: ControlKernelSource + ?Sized> ControlKernelSource for &mut S {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn n(&self) -> usize {
        (**self).n()
    }
    fn control_kernel(&mut self, theta: &[f64], g: &mut [f64]) -> Result<()> {
        (**self).control_kernel(theta, g)
    }
}

/// The numerical control kernel: the trapezoidal Volterra solve for one μ and grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConvolutionSolver {
    mu: f64,
    n: usize,
}

impl ConvolutionSolver {
    /// The solver for speed μ > 0 on N intervals.
    pub fn new(mu: f64, n: usize) -> Result<Self> {
        positive("mu", mu)?;
        check_n(n)?;
        Ok(Self { mu, n })
    }
}

impl ControlKernelSource for ConvolutionSolver {
    fn name(&self) -> &str {
        "numerical"
    }
    fn n(&self) -> usize {
        self.n
    }
    fn control_kernel(&mut self, theta: &[f64], g: &mut [f64]) -> Result<()> {
        check_grid_len(self.n, &[("theta", theta), ("g", g)])?;
        control_kernel(self.mu, theta, g)
    }
}

/// g(x_j) from θ(x_j) on the grid of `theta` (see the module docs). The step j solves
/// (μ − h θ_0/2) g_j = −θ_j + h (g_0 θ_j / 2 + Σ_{l=1}^{j−1} g_{j−l} θ_l); it fails for a θ
/// that is not finite and when μ − h θ_0/2 is not positive (a grid too coarse for θ(0)).
pub fn control_kernel(mu: f64, theta: &[f64], g: &mut [f64]) -> Result<()> {
    let n = theta.len() - 1;
    let h = 1.0 / n as f64;
    if let Some(j) = theta.iter().position(|v| !v.is_finite()) {
        return Err(Error::InvalidParameter {
            name: format!("theta[{j}]"),
            value: theta[j],
            reason: "the control kernel needs finite θ",
        });
    }
    let pivot = mu - 0.5 * h * theta[0];
    if pivot.is_nan() || pivot <= 0.0 {
        return Err(Error::InvalidParameter {
            name: "theta[0]".into(),
            value: theta[0],
            reason: "too large for the grid: the control kernel needs μ − θ(0)/(2N) > 0; refine the grid",
        });
    }
    g[0] = -theta[0] / mu;
    for j in 1..=n {
        let sum: f64 = (1..j).map(|l| g[j - l] * theta[l]).sum();
        g[j] = (-theta[j] + h * (0.5 * g[0] * theta[j] + sum)) / pivot;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// θ ≡ c: the Laplace transform gives μG = −c/s + G c/s, so g(x) = −(c/μ) e^{cx/μ}.
    #[test]
    fn constant_theta_matches_the_closed_form_at_second_order() {
        let (mu, c) = (0.7, 1.3);
        let err = |n: usize| {
            let theta = vec![c; n + 1];
            let mut g = vec![0.0; n + 1];
            control_kernel(mu, &theta, &mut g).unwrap();
            (0..=n)
                .map(|j| {
                    let x = j as f64 / n as f64;
                    (g[j] + c / mu * (c * x / mu).exp()).abs()
                })
                .fold(0.0, f64::max)
        };
        let (e1, e2, e3) = (err(25), err(50), err(100));
        assert!(e3 < 1e-3, "{e3:.2e}");
        for o in [(e1 / e2).log2(), (e2 / e3).log2()] {
            assert!(
                (o - 2.0).abs() < 0.15,
                "order {o:.3} ({e1:.2e}, {e2:.2e}, {e3:.2e})"
            );
        }
    }

    /// θ(x) = sin 3x + x: the residual of the equation, with the integral by Simpson's rule
    /// on a grid four times finer (g interpolated linearly), shrinks at second order.
    #[test]
    fn residual_of_a_varying_theta_shrinks_at_second_order() {
        let mu = 1.5;
        let theta_fn = |x: f64| (3.0 * x).sin() + x;
        let residual = |n: usize| {
            let theta: Vec<f64> = (0..=n).map(|j| theta_fn(j as f64 / n as f64)).collect();
            let mut g = vec![0.0; n + 1];
            control_kernel(mu, &theta, &mut g).unwrap();
            let g_at = |x: f64| {
                let p = (x * n as f64).clamp(0.0, n as f64);
                let k = (p.floor() as usize).min(n - 1);
                g[k] + (p - k as f64) * (g[k + 1] - g[k])
            };
            (0..=n)
                .map(|j| {
                    let x = j as f64 / n as f64;
                    let m = 4 * j.max(1) * 2;
                    let h = x / m as f64;
                    let integral: f64 = (0..=m)
                        .map(|k| {
                            let w = if k == 0 || k == m {
                                1.0
                            } else if k % 2 == 1 {
                                4.0
                            } else {
                                2.0
                            };
                            let s = k as f64 * h;
                            w * g_at(x - s) * theta_fn(s)
                        })
                        .sum::<f64>()
                        * h
                        / 3.0;
                    (mu * g[j] + theta[j] - integral).abs()
                })
                .fold(0.0, f64::max)
        };
        let (r1, r2) = (residual(40), residual(80));
        assert!(r2 < 1e-3 && (r1 / r2).log2() > 1.8, "{r1:.2e}, {r2:.2e}");
    }

    #[test]
    fn a_grid_too_coarse_for_theta_is_refused() {
        let mut g = vec![0.0; 3];
        let e = control_kernel(0.1, &[1.0, 1.0, 1.0], &mut g).unwrap_err();
        assert!(e.to_string().contains("refine the grid"), "{e}");
        let e = control_kernel(1.0, &[0.0, f64::NAN, 0.0], &mut g).unwrap_err();
        assert!(e.to_string().contains("finite"), "{e}");
        assert!(ConvolutionSolver::new(-1.0, 10).is_err());
    }
}
