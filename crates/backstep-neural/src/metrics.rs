//! Accuracy of the operator against the numerical solver (`docs/metrics.md`).
//!
//! ```text
//! e_α = ‖α̂ − α‖ / ‖α‖   (discrete L² over the grid points of the triangle, or of the row x = 1)
//! E(m) = mean of |α̂ − α| + |β̂ − β| over the triangle     (Kernels::mean_abs_diff)
//! ```

use backstep::grid::Triangle;
use backstep::plant::{KnownPlant, VaryingFamily};
use backstep::{GainSource, Kernels, VaryingGains};
use serde::{Deserialize, Serialize};

pub use crate::accuracy::{
    check_recorded_accuracy, relative_l2, Accuracy, Quantiles, ACCURACY_FILE,
};
use crate::config::DatasetConfig;
use crate::error::{Error, Result};
use crate::gains::NeuralGains;
use crate::operator::KernelOperator;
use backstep::Theta;

/// Compare `neural` with [`backstep::solve_kernels`] on `samples` vectors m drawn uniformly
/// from [−m̄, m̄]⁴ with `seed` (the data set's generator, so pick a seed not used in training).
pub fn evaluate(
    neural: &mut NeuralGains,
    plant: &KnownPlant,
    m_bar: Theta,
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
    family: &VaryingFamily,
    m_bar: Theta,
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
    mut exact_of: impl FnMut(&Theta) -> backstep::Result<Kernels>,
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

/// Where along a run the kernel error E(m̂_k) is evaluated (`docs/metrics.md`, "Kernel error
/// mean").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Sampling {
    /// Every step on the whole triangle.
    pub full: bool,
    /// Every `time_stride`-th entry of the trajectory, and the last one.
    pub time_stride: usize,
    /// The triangle's points (i s, j s) with s = `space_stride`: the N/s-interval sub-grid.
    pub space_stride: usize,
}

impl Sampling {
    /// Largest number of evaluated times of [`Sampling::thinned`].
    pub const MAX_TIMES: usize = 200;
    /// Largest sub-grid of [`Sampling::thinned`], in intervals.
    pub const MAX_INTERVALS: usize = 100;

    /// Every step, the whole triangle.
    pub fn full() -> Self {
        Self {
            full: true,
            time_stride: 1,
            space_stride: 1,
        }
    }

    /// The default for a run of `steps` control steps on N intervals, whose cost stays
    /// below the run's own: one evaluation solves the triangle (O(N²)) where a control step
    /// costs O(N), so at most min(200, max(2, 10·steps/N)) times are evaluated, on the
    /// sub-grid of the smallest stride s dividing N with N/s ≤ 100 (s = 1 if there is none).
    pub fn thinned(steps: usize, n: usize) -> Self {
        let n = n.max(1);
        let times = (10 * steps / n).clamp(2, Self::MAX_TIMES);
        let space_stride = (1..=n)
            .find(|&s| n.is_multiple_of(s) && n / s <= Self::MAX_INTERVALS)
            .filter(|&s| n / s >= 2)
            .unwrap_or(1);
        Self {
            full: false,
            time_stride: steps.div_ceil(times).max(1),
            space_stride,
        }
    }
}

/// The kernel error E(m̂_k) = mean |α − α̂| + |β − β̂| over the triangle
/// ([`Kernels::mean_abs_diff`]) at the sampled entries of an estimate trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct KernelErrors {
    /// How the entries and points were chosen.
    pub sampling: Sampling,
    /// The evaluated entries k of the trajectory, increasing, always with the last one.
    pub index: Vec<usize>,
    /// E(m̂_k) at those entries.
    pub value: Vec<f64>,
}

impl KernelErrors {
    /// One value per entry of a trajectory of `len` entries: each evaluated value repeated
    /// until the next evaluation (for per-step tables).
    pub fn per_step(&self, len: usize) -> Vec<f64> {
        let mut out = Vec::with_capacity(len);
        let mut next = 0;
        let mut last = self.value.first().copied().unwrap_or(0.0);
        for k in 0..len {
            if self.index.get(next) == Some(&k) {
                last = self.value[next];
                next += 1;
            }
            out.push(last);
        }
        out
    }

    /// (1/T) ∫ E dt by the trapezoidal rule on the evaluated sample times `t[k]`.
    pub fn time_average(&self, t: &[f64]) -> f64 {
        let times: Vec<f64> = self
            .index
            .iter()
            .filter_map(|&k| t.get(k).copied())
            .collect();
        time_average(&times, &self.value)
    }
}

/// E(m̂_k) along the estimate trajectory `m_hat` for a plant of `family`, on the operator's
/// grid, sampled as `sampling` says: the numerical kernels on the operator's full grid,
/// compared with the operator at the points of the sub-grid. `progress(k, len)` is called
/// after each entry.
pub fn kernel_errors_observed(
    family: &VaryingFamily,
    neural: &dyn KernelOperator,
    m_hat: &[Theta],
    sampling: Sampling,
    mut progress: impl FnMut(usize, usize),
) -> Result<KernelErrors> {
    let n = backstep::grid::check_triangle(neural.n())?;
    let s = sampling.space_stride.max(1);
    let stride = sampling.time_stride.max(1);
    if !n.is_multiple_of(s) || n / s < 2 {
        return Err(Error::InvalidConfig {
            name: "space_stride",
            value: s.to_string(),
            reason: "must divide N and leave at least 2 intervals",
        });
    }
    let n_e = n / s;
    let mut sub = neural.resized(n_e)?;
    let mut solver = VaryingGains::family(family, n)?;
    let mut exact = Kernels::zeros(n);
    let (mut exact_sub, mut approx) = (Kernels::zeros(n_e), Kernels::zeros(n_e));
    let mut out = KernelErrors {
        sampling,
        index: Vec::new(),
        value: Vec::new(),
    };
    for (k, m) in m_hat.iter().enumerate() {
        if k % stride == 0 || k + 1 == m_hat.len() {
            solver.kernels(m, &mut exact)?;
            for i in 0..=n_e {
                for j in 0..=i {
                    let (fine, coarse) = (Triangle::index(i * s, j * s), Triangle::index(i, j));
                    exact_sub.alpha[coarse] = exact.alpha[fine];
                    exact_sub.beta[coarse] = exact.beta[fine];
                }
            }
            sub.kernels(m, &mut approx)?;
            out.index.push(k);
            out.value.push(exact_sub.mean_abs_diff(&approx)?);
        }
        progress(k, m_hat.len());
    }
    Ok(out)
}

/// [`kernel_errors_observed`] without progress reports.
pub fn kernel_errors(
    family: &VaryingFamily,
    neural: &dyn KernelOperator,
    m_hat: &[Theta],
    sampling: Sampling,
) -> Result<KernelErrors> {
    kernel_errors_observed(family, neural, m_hat, sampling, |_, _| {})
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
    fn thinned_sampling_bounds_times_and_points() {
        // The paper's run: 2000 steps on N = 50: 200 times (stride 10), the whole triangle.
        let s = Sampling::thinned(2000, 50);
        assert_eq!((s.full, s.time_stride, s.space_stride), (false, 10, 1));
        // dx = 0.001: 20 times, the 100-interval sub-grid.
        let s = Sampling::thinned(2000, 1000);
        assert_eq!((s.time_stride, s.space_stride), (100, 10));
        // A prime N has no sub-grid; short runs still get their two ends.
        assert_eq!(Sampling::thinned(2000, 997).space_stride, 1);
        assert_eq!(Sampling::thinned(1, 400).time_stride, 1);
        assert_eq!(Sampling::thinned(0, 50).time_stride, 1);
    }

    #[test]
    fn per_step_values_repeat_the_last_evaluation() {
        let e = KernelErrors {
            sampling: Sampling::full(),
            index: vec![0, 2, 4],
            value: vec![1.0, 3.0, 5.0],
        };
        assert_eq!(e.per_step(5), vec![1.0, 1.0, 3.0, 3.0, 5.0]);
        // The average uses the evaluated times only: E = 1, 3, 5 at t = 0, 2, 4 → mean 3.
        assert_eq!(e.time_average(&[0.0, 1.0, 2.0, 3.0, 4.0]), 3.0);
    }

    #[test]
    fn quantiles_use_the_nearest_rank() {
        let q = Quantiles::of(&[3.0, 1.0, 2.0, 4.0]);
        assert_eq!((q.median, q.p95, q.max), (2.0, 4.0, 4.0));
    }
}
