//! A model folder's `accuracy.json` (the errors of its operator on a fresh test set,
//! `docs/metrics.md`) and the check that the operator still answers as the file records.
//!
//! ```text
//! e_α = ‖α̂ − α‖ / ‖α‖   (discrete L² over the grid points of the triangle, or of the row x = 1)
//! ```

use std::path::Path;

use backstep::plant::{KnownPlant, VaryingFamily};
use backstep::{GainSource, Gains, Theta, VaryingGains};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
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
    /// Mean |α̃| + |β̃| over the triangle ([`backstep::Kernels::mean_abs_diff`]).
    pub mean_abs_error: Quantiles,
}

/// File name of the accuracy report inside a model folder (written by `backstep train`).
pub const ACCURACY_FILE: &str = "accuracy.json";

impl Accuracy {
    /// Read `accuracy.json` from a model folder.
    pub fn load(dir: &Path) -> Result<Self> {
        let path = dir.join(ACCURACY_FILE);
        let bytes = crate::io::read_model_file(&path)?;
        let acc: Accuracy =
            serde_json::from_slice(&bytes).map_err(|e| Error::corrupt(&path, e.to_string()))?;
        let all = [
            acc.alpha_triangle,
            acc.beta_triangle,
            acc.alpha_gains,
            acc.beta_gains,
            acc.mean_abs_error,
        ];
        if all.iter().any(|q| {
            [q.median, q.p95, q.max]
                .iter()
                .any(|v| !(v.is_finite() && *v >= 0.0))
        }) {
            return Err(Error::corrupt(&path, "errors must be finite and ≥ 0"));
        }
        Ok(acc)
    }
}

/// The sign patterns s of the probes θ = m̄ ⊙ s / 2 of [`check_recorded_accuracy`].
const PROBES: [Theta; 3] = [
    [1.0, 1.0, 1.0, 1.0],
    [1.0, -1.0, 1.0, -1.0],
    [-1.0, 1.0, -1.0, -1.0],
];

/// Check that `neural` still answers as its folder `dir` records: at three fixed points
/// θ = m̄ ⊙ s / 2 inside its training box, on the N of its `accuracy.json`,
///
/// ```text
/// max(e_α, e_β) ≤ 3 · (recorded 95th percentile of the gains errors) + 0.01     (row x = 1)
/// ```
///
/// against the numerical solver of `family`. A `config.json` edited after training (another
/// box m̄ rescales the inputs; another λ, μ or q changes the plant) fails here with
/// [`Error::Unfaithful`] instead of giving wrong gains; a folder without `accuracy.json`
/// (nothing to check against) fails with [`Error::ModelNotFound`].
pub fn check_recorded_accuracy(
    neural: &NeuralGains,
    family: &VaryingFamily,
    dir: &Path,
) -> Result<()> {
    let acc = Accuracy::load(dir)?;
    // The p95, not the max: one hard draw of the test set (the observer operator's 71 %) must
    // not widen the check for every point; the probes lie well inside the box.
    let allowed = 3.0 * acc.alpha_gains.p95.max(acc.beta_gains.p95) + 0.01;
    let mut probe = neural.resized(acc.n)?;
    // The constant solver where the family is constant (nothing to compile).
    enum Reference {
        Constant(KnownPlant),
        Varying(Box<VaryingGains>),
    }
    let mut reference = match family.as_constant() {
        Some(p) => Reference::Constant(p),
        None => Reference::Varying(Box::new(VaryingGains::family(family, acc.n)?)),
    };
    let (mut hat, mut exact) = (Gains::zeros(acc.n), Gains::zeros(acc.n));
    let m_bar = neural.info().m_bar;
    for s in PROBES {
        let theta: Theta = std::array::from_fn(|i| 0.5 * m_bar[i] * s[i]);
        probe.gains_into(&theta, &mut hat)?;
        match &mut reference {
            Reference::Constant(p) => exact = backstep::solve_gains(&p.with_m(theta)?, acc.n)?,
            Reference::Varying(v) => v.gains(&theta, &mut exact)?,
        }
        let error = relative_l2(&hat.alpha, &exact.alpha).max(relative_l2(&hat.beta, &exact.beta));
        // A NaN error is refused too.
        if error.is_nan() || error > allowed {
            return Err(Error::Unfaithful {
                path: dir.to_path_buf(),
                theta,
                error_percent: 100.0 * error,
                allowed_percent: 100.0 * allowed,
            });
        }
    }
    Ok(())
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
