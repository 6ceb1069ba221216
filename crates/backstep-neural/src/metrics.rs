//! Accuracy of the operator against the numerical solver (`docs/metrics.md`).
//!
//! ```text
//! e_α = ‖α̂ − α‖ / ‖α‖   (discrete L² over the grid points of the triangle, or of the row x = 1)
//! E(m) = mean of |α̂ − α| + |β̂ − β| over the triangle     (Kernels::mean_abs_diff)
//! ```

use backstep::plant::{KnownPlant, PlantFamily};
use backstep::{GainSource, KernelSolver, Kernels};
use serde::{Deserialize, Serialize};

use crate::config::DatasetConfig;
use crate::error::Result;
use crate::gains::NeuralGains;

/// Median, 95th percentile and maximum of a sample of errors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quantiles {
    /// 50th percentile.
    pub median: f64,
    /// 95th percentile (nearest rank).
    pub p95: f64,
    /// Largest value.
    pub max: f64,
}

impl Quantiles {
    /// Quantiles of `values` (which must not be empty).
    pub fn of(values: &[f64]) -> Self {
        assert!(!values.is_empty(), "quantiles of an empty sample");
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let rank = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
        Self {
            median: rank(0.5),
            p95: rank(0.95),
            max: v[v.len() - 1],
        }
    }
}

/// Relative errors of α̂, β̂ over a test set.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Accuracy {
    /// Number of parameter vectors.
    pub samples: usize,
    /// Grid intervals N.
    pub n: usize,
    /// ‖α̂ − α‖/‖α‖ on the whole triangle.
    pub alpha_triangle: Quantiles,
    /// ‖β̂ − β‖/‖β‖ on the whole triangle.
    pub beta_triangle: Quantiles,
    /// ‖α̂ − α‖/‖α‖ on the row x = 1 (the gains).
    pub alpha_gains: Quantiles,
    /// ‖β̂ − β‖/‖β‖ on the row x = 1.
    pub beta_gains: Quantiles,
    /// Mean |α̃| + |β̃| over the triangle ([`Kernels::mean_abs_diff`]).
    pub mean_abs_error: Quantiles,
}

/// ‖approx − exact‖₂ / ‖exact‖₂ (the absolute error if `exact` is zero).
pub fn relative_l2(approx: &[f64], exact: &[f64]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for (a, e) in approx.iter().zip(exact) {
        num += (a - e) * (a - e);
        den += e * e;
    }
    if den > 0.0 {
        (num / den).sqrt()
    } else {
        num.sqrt()
    }
}

/// Compare `neural` with [`backstep::solve_kernels`] on `samples` vectors m drawn uniformly
/// from [−m̄, m̄]⁴ with `seed` (the data set's generator, so pick a seed not used in training).
pub fn evaluate(
    neural: &mut NeuralGains,
    plant: &KnownPlant,
    m_bar: [f64; 4],
    samples: usize,
    seed: u64,
) -> Result<Accuracy> {
    let n = neural.n();
    let draw = DatasetConfig {
        samples,
        n,
        seed,
        m_bar,
        lambda: plant.lambda,
        mu: plant.mu,
        q: plant.q,
        family: None,
    };
    evaluate_against(neural, &draw, |m| {
        backstep::solve_kernels(&plant.with_m(*m)?, n)
    })
}

/// [`evaluate`] for a model of a plant family (λ(x), μ(x), q, shapes g): the exact kernels of
/// m_i(x) = θ_i g_i(x) come from [`backstep::VaryingSolver`], θ drawn from [−m̄, m̄]⁴.
pub fn evaluate_family(
    neural: &mut NeuralGains,
    family: &PlantFamily,
    m_bar: [f64; 4],
    samples: usize,
    seed: u64,
) -> Result<Accuracy> {
    let n = neural.n();
    let grid = family.grid(n)?;
    let draw = DatasetConfig {
        samples,
        n,
        seed,
        m_bar,
        lambda: grid.lambda[0],
        mu: grid.mu[0],
        q: family.q,
        family: Some(family.clone()),
    };
    let mut solver = backstep::VaryingSolver::new(grid)?;
    evaluate_against(neural, &draw, |theta| {
        let mut k = Kernels::zeros(n);
        solver.kernels(theta, &mut k).map(|()| k)
    })
}

/// Relative errors of `neural` against `exact` on the draws of `draw`.
fn evaluate_against(
    neural: &mut NeuralGains,
    draw: &DatasetConfig,
    mut exact_of: impl FnMut(&[f64; 4]) -> backstep::Result<Kernels>,
) -> Result<Accuracy> {
    let (n, samples) = (draw.n, draw.samples);
    draw.check()?;
    let mut approx = Kernels::zeros(n);
    let mut errs: [Vec<f64>; 5] = Default::default();
    for m in draw.draw_m() {
        let exact = exact_of(&m)?;
        neural.kernels(&m, &mut approx)?;
        errs[0].push(relative_l2(&approx.alpha, &exact.alpha));
        errs[1].push(relative_l2(&approx.beta, &exact.beta));
        errs[2].push(relative_l2(approx.alpha_row(n), exact.alpha_row(n)));
        errs[3].push(relative_l2(approx.beta_row(n), exact.beta_row(n)));
        errs[4].push(approx.mean_abs_diff(&exact)?);
    }
    Ok(Accuracy {
        samples,
        n,
        alpha_triangle: Quantiles::of(&errs[0]),
        beta_triangle: Quantiles::of(&errs[1]),
        alpha_gains: Quantiles::of(&errs[2]),
        beta_gains: Quantiles::of(&errs[3]),
        mean_abs_error: Quantiles::of(&errs[4]),
    })
}

/// The kernel error E(m̂_k) = mean |α − α̂| + |β − β̂| over the triangle
/// ([`Kernels::mean_abs_diff`]) along an estimate trajectory `m_hat`, on the operator's grid.
///
/// E is evaluated at every `stride`-th entry and at the last one, and repeated in between
/// (`docs/metrics.md`, "Kernel error mean"); a `stride` of 0 counts as 1. The result has one
/// value per entry of `m_hat`.
pub fn kernel_errors(
    known: &KnownPlant,
    neural: &mut NeuralGains,
    m_hat: &[[f64; 4]],
    stride: usize,
) -> Result<Vec<f64>> {
    kernel_errors_observed(known, neural, m_hat, stride, |_, _| {})
}

/// [`kernel_errors`], calling `progress(k, len)` after entry k of `m_hat` (e.g. for a
/// progress bar: each evaluated entry costs two kernel solves on the triangle).
pub fn kernel_errors_observed(
    known: &KnownPlant,
    neural: &mut NeuralGains,
    m_hat: &[[f64; 4]],
    stride: usize,
    mut progress: impl FnMut(usize, usize),
) -> Result<Vec<f64>> {
    let stride = stride.max(1);
    let n = backstep::grid::check_triangle(neural.n())?;
    let mut solver = KernelSolver::new(n)?;
    let (mut exact, mut approx) = (Kernels::zeros(n), Kernels::zeros(n));
    let mut out = Vec::with_capacity(m_hat.len());
    let mut last = 0.0;
    for (k, m) in m_hat.iter().enumerate() {
        if k % stride == 0 || k + 1 == m_hat.len() {
            solver.kernels(&known.with_m(*m)?, &mut exact)?;
            neural.kernels(m, &mut approx)?;
            last = exact.mean_abs_diff(&approx)?;
        }
        out.push(last);
        progress(k, m_hat.len());
    }
    Ok(out)
}

/// (1/T) ∫ e dt by the trapezoidal rule on the sample times `t` (T = t_last − t_first;
/// `docs/metrics.md`, "Kernel error integral").
///
/// Only the common length of `t` and `e` is used. Without samples the average is 0; with one
/// sample, or a span T that is not > 0, it is the first value.
pub fn time_average(t: &[f64], e: &[f64]) -> f64 {
    let len = t.len().min(e.len());
    let (t, e) = (&t[..len], &e[..len]);
    let Some((&first, &last)) = t.first().zip(t.last()) else {
        return 0.0;
    };
    let span = last - first;
    // Also the case of a NaN span.
    if span.is_nan() || span <= 0.0 {
        return e[0];
    }
    let integral: f64 = t
        .windows(2)
        .zip(e.windows(2))
        .map(|(t, e)| 0.5 * (t[1] - t[0]) * (e[0] + e[1]))
        .sum();
    integral / span
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_average_is_the_trapezoid_mean_and_safe_on_short_input() {
        assert_eq!(time_average(&[], &[]), 0.0);
        assert_eq!(time_average(&[0.0], &[3.0]), 3.0);
        assert_eq!(time_average(&[1.0, 1.0], &[2.0, 4.0]), 2.0);
        assert_eq!(time_average(&[0.0, 1.0, 2.0], &[0.0, 2.0]), 1.0);
        // e = t on [0, 2]: mean 1.
        assert!((time_average(&[0.0, 0.5, 2.0], &[0.0, 0.5, 2.0]) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn quantiles_use_the_nearest_rank() {
        let q = Quantiles::of(&[3.0, 1.0, 2.0, 4.0]);
        assert_eq!((q.median, q.p95, q.max), (2.0, 4.0, 4.0));
    }
}
