//! [`GuardedGains`]: the operator with a domain check and an on-line check against a coarse
//! numerical solve, falling back to the numerical solver when either fails
//! (`docs/neural-operator.md`, "The guard").
//!
//! At a checked step, with ĝ the operator's gains and g_c, g_{c/2} numerical gains on grids of
//! N_c and N_c/2 intervals, all on the row x = 1 at the coarse points ξ_j = j/N_c:
//!
//! ```text
//! d   = ‖ĝ − g_c‖ / ‖g_c‖                       (α and β stacked, discrete L² over the points)
//! e_c = ‖g_c − g_{c/2}‖ / (3 ‖g_c‖)             (on the common points: the coarse solve's own
//!                                                 error, by Richardson's estimate for order 2)
//! discrepancy = max(0, d − e_c)                 (a lower bound on ‖ĝ − g‖/‖g_c‖)
//! ```
//!
//! A step falls back to the numerical gains on the full grid when the discrepancy exceeds the
//! tolerance, or when m̂ lies outside the box the operator was trained on. The cost of a check
//! does not grow with N.

use std::path::Path;

use backstep::grid::check_n;
use backstep::plant::{VaryingFamily, VaryingGrid};
use backstep::{GainSource, Gains, ParamBounds, VaryingGains};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::metrics::Accuracy;
use crate::operator::KernelOperator;
use backstep::Theta;

/// Default coarse grid N_c of the on-line check.
pub const DEFAULT_N_COARSE: usize = 32;

/// Settings of the guard (`[guard]` in an experiment file).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GuardConfig {
    /// Check and fall back at all. Default true; false gives the bare operator.
    pub enabled: bool,
    /// Intervals N_c of the coarse check grid: even, 4 ≤ N_c ≤ 1000. Default 32.
    pub n_coarse: usize,
    /// Check every `every`-th control step (≥ 1); a failed check keeps the numerical gains
    /// until the next check passes. Default 1.
    pub every: usize,
    /// Largest discrepancy accepted. Default: the largest relative gains error the model
    /// showed on its fresh test set (`accuracy.json`, the max of `alpha_gains` and
    /// `beta_gains`).
    pub tolerance: Option<f64>,
    /// Accept an adaptive bound m̄ larger than the training box (estimates outside the box
    /// then fall back to the numerical solver). Default false: such a bound is an error.
    pub allow_extrapolation: bool,
}

impl Default for GuardConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            n_coarse: DEFAULT_N_COARSE,
            every: 1,
            tolerance: None,
            allow_extrapolation: false,
        }
    }
}

impl GuardConfig {
    /// Validate the fields.
    pub fn check(&self) -> Result<()> {
        let bad = |name: &'static str, value: f64, reason: &'static str| {
            Err(Error::InvalidConfig {
                name,
                value: value.to_string(),
                reason,
            })
        };
        if self.n_coarse < 4 || self.n_coarse > 1000 || !self.n_coarse.is_multiple_of(2) {
            return bad(
                "guard.n_coarse",
                self.n_coarse as f64,
                "must be even and between 4 and 1000",
            );
        }
        if self.every == 0 {
            return bad("guard.every", 0.0, "must be at least 1");
        }
        if let Some(t) = self.tolerance {
            if !(t.is_finite() && t > 0.0) {
                return bad("guard.tolerance", t, "must be a finite number > 0");
            }
        }
        Ok(())
    }

    /// The tolerance: the configured one, else the model's own largest gains error (its
    /// `accuracy.json`) held to at most [`TOLERANCE_CAP`], whatever the model claims.
    pub fn tolerance_for(&self, model_dir: &Path) -> Result<f64> {
        self.tolerance_or(|| model_claim(model_dir))
    }

    /// The configured tolerance, else `claim` (a model's own largest error) held to at most
    /// [`TOLERANCE_CAP`].
    pub fn tolerance_or(&self, claim: impl FnOnce() -> Result<f64>) -> Result<f64> {
        match self.tolerance {
            Some(t) => Ok(t),
            None => Ok(claim()?.min(TOLERANCE_CAP)),
        }
    }
}

/// The largest default tolerance of the guard: a relative discrepancy of 10 % between the
/// operator's gains and the coarse solve. The paper's adaptive run with every gain 10 % off
/// still converges by four decades (`tests/operator.rs`: final norm 3.6e-4 from 4.7, exact
/// gains 1.7e-9, 30 % off 2.6e-2); a model that claims more in its `accuracy.json` is held to
/// this bound instead of being trusted.
pub const TOLERANCE_CAP: f64 = 0.1;

/// What the model in `model_dir` claims of itself: the largest relative L² error of its gains
/// α̂(1, ·), β̂(1, ·) in its `accuracy.json`.
pub fn model_claim(model_dir: &Path) -> Result<f64> {
    let acc = Accuracy::load(model_dir)?;
    Ok(acc.alpha_gains.max.max(acc.beta_gains.max))
}

/// Why a step used the numerical gains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Fallback {
    /// m̂ outside the training box.
    Domain,
    /// The on-line check found a discrepancy above the tolerance (now or at the last check).
    Check,
}

/// What the guard did at one control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuardStep {
    /// The discrepancy, if this step was checked.
    pub discrepancy: Option<f64>,
    /// Set when the step used the numerical gains.
    pub fallback: Option<Fallback>,
}

/// The `guard` object of a run's summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GuardReport {
    /// Steps checked against the coarse solve.
    pub checks: usize,
    /// Steps that used the numerical gains.
    pub fallbacks: usize,
    /// Of these, the steps with m̂ outside the training box.
    pub domain_fallbacks: usize,
    /// Largest discrepancy over the checks (0 without checks).
    pub max_discrepancy: f64,
    /// Median discrepancy over the checks (0 without checks).
    pub median_discrepancy: f64,
    /// N_c.
    pub n_coarse: usize,
    /// The tolerance in force.
    pub tolerance: f64,
    /// Steps between checks.
    pub every: usize,
}

impl GuardReport {
    /// The report of `steps` under `config` and `tolerance`.
    pub fn of(steps: &[GuardStep], config: &GuardConfig, tolerance: f64) -> Self {
        let mut d: Vec<f64> = steps.iter().filter_map(|s| s.discrepancy).collect();
        d.sort_by(f64::total_cmp);
        let fallbacks = |pred: fn(Fallback) -> bool| {
            steps
                .iter()
                .filter(|s| s.fallback.is_some_and(pred))
                .count()
        };
        Self {
            checks: d.len(),
            fallbacks: fallbacks(|_| true),
            domain_fallbacks: fallbacks(|f| f == Fallback::Domain),
            max_discrepancy: d.last().copied().unwrap_or(0.0),
            median_discrepancy: if d.is_empty() { 0.0 } else { d[d.len() / 2] },
            n_coarse: config.n_coarse,
            tolerance,
            every: config.every,
        }
    }
}

/// What a guard keeps across steps: its settings and tolerance, whether the last check
/// failed, and what each step did. The gains guard and the control-kernel guard share it.
#[derive(Debug, Clone)]
pub(crate) struct GuardLog {
    config: GuardConfig,
    tolerance: f64,
    /// The last check failed: keep the numerical solve until the next check.
    failed: bool,
    steps: Vec<GuardStep>,
}

impl GuardLog {
    /// A log for `config` with `tolerance`, both checked (`config.enabled` is not read).
    pub(crate) fn new(config: GuardConfig, tolerance: f64) -> Result<Self> {
        GuardConfig {
            tolerance: Some(tolerance),
            ..config
        }
        .check()?;
        Ok(Self {
            config,
            tolerance,
            failed: false,
            steps: Vec::new(),
        })
    }

    pub(crate) fn tolerance(&self) -> f64 {
        self.tolerance
    }

    pub(crate) fn steps(&self) -> &[GuardStep] {
        &self.steps
    }

    pub(crate) fn report(&self) -> GuardReport {
        GuardReport::of(&self.steps, &self.config, self.tolerance)
    }

    /// Whether the next step is checked (every `every`-th).
    pub(crate) fn checks_next(&self) -> bool {
        self.steps.len().is_multiple_of(self.config.every)
    }

    /// Log the next step: outside the operator's domain it falls back; inside, a checked
    /// step (`discrepancy` given) passes or fails by the tolerance, and an unchecked one
    /// keeps the last check's verdict. Returns whether the step falls back to the solver.
    pub(crate) fn record(&mut self, inside: bool, discrepancy: Option<f64>) -> bool {
        let mut step = GuardStep {
            discrepancy,
            fallback: None,
        };
        if !inside {
            step.fallback = Some(Fallback::Domain);
        } else {
            if let Some(d) = discrepancy {
                self.failed = d > self.tolerance;
            }
            if self.failed {
                step.fallback = Some(Fallback::Check);
            }
        }
        self.steps.push(step);
        step.fallback.is_some()
    }
}

/// The discrepancy max(0, d − e_c) of the module docs from the operator's values `hat`, the
/// coarse solve `coarse` (N_c + 1 points) and the half-grid solve `half` (N_c/2 + 1 points),
/// each as the same list of components (α and β, or g alone) stacked point by point.
pub(crate) fn discrepancy(hat: &[&[f64]], coarse: &[&[f64]], half: &[&[f64]]) -> f64 {
    let (mut diff, mut own, mut size) = (0.0, 0.0, 0.0);
    for j in 0..coarse[0].len() {
        // Per point, each sum over the components from 0, then added to its total.
        let (mut diff_j, mut size_j, mut own_j) = (0.0, 0.0, 0.0);
        for c in 0..coarse.len() {
            let e = hat[c][j] - coarse[c][j];
            diff_j += e * e;
            size_j += coarse[c][j] * coarse[c][j];
            if j % 2 == 0 {
                let e = coarse[c][j] - half[c][j / 2];
                own_j += e * e;
            }
        }
        diff += diff_j;
        size += size_j;
        if j % 2 == 0 {
            own += own_j;
        }
    }
    // Common points: every second coarse point; scale their sum to the full count.
    let own = (own * coarse[0].len() as f64 / half[0].len() as f64).sqrt() / 3.0;
    let (diff, size) = (diff.sqrt(), size.sqrt());
    let d = if size > 0.0 {
        (diff - own) / size
    } else {
        diff - own
    };
    d.max(0.0)
}

/// Operator gains checked on line, with the numerical solver as fallback.
#[derive(Debug, Clone)]
pub struct GuardedGains {
    neural: Box<dyn KernelOperator>,
    fine: VaryingGains,
    coarse: VaryingGains,
    half: VaryingGains,
    /// Operator gains at the coarse points, and the two coarse solves.
    g_hat: Gains,
    g_coarse: Gains,
    g_half: Gains,
    log: GuardLog,
}

impl GuardedGains {
    /// Guard `neural` for the plants of `family` with `config` and the given tolerance (see
    /// [`GuardConfig::tolerance_for`]); `config.enabled` is not read here. The numerical gains
    /// come from [`VaryingGains::family`]: the constant solver for constant coefficients.
    pub fn new(
        mut neural: Box<dyn KernelOperator>,
        family: &VaryingFamily,
        config: GuardConfig,
        tolerance: f64,
    ) -> Result<Self> {
        let log = GuardLog::new(config, tolerance)?;
        let n = check_n(neural.n())?;
        let n_c = config.n_coarse;
        neural.prepare_coarse(n_c)?;
        // The family's known part, compiled once for the three solvers.
        let known = family.with_theta([0.0; 4]).checked()?;
        let solver = |n| VaryingGains::new(VaryingGrid::known(known.fns(), n)?);
        Ok(Self {
            fine: solver(n)?,
            coarse: solver(n_c)?,
            half: solver(n_c / 2)?,
            g_hat: Gains::zeros(n_c),
            g_coarse: Gains::zeros(n_c),
            g_half: Gains::zeros(n_c / 2),
            neural,
            log,
        })
    }

    /// The guarded operator.
    pub fn neural(&self) -> &dyn KernelOperator {
        self.neural.as_ref()
    }

    /// The guarded operator, mutably (calls through it are not checked or logged).
    pub fn neural_mut(&mut self) -> &mut dyn KernelOperator {
        self.neural.as_mut()
    }

    /// What the guard did at each call of [`GainSource::gains`] so far.
    pub fn steps(&self) -> &[GuardStep] {
        self.log.steps()
    }

    /// The tolerance in force.
    pub fn tolerance(&self) -> f64 {
        self.log.tolerance()
    }

    /// Counts and discrepancy statistics of the steps so far.
    pub fn report(&self) -> GuardReport {
        self.log.report()
    }

    /// The gains a past step applied: the numerical gains for m̂ if step `k` fell back, else
    /// the operator's. Not logged (for figures after a run).
    pub fn applied(&mut self, k: usize, m_hat: &Theta, out: &mut Gains) -> Result<()> {
        match self.log.steps().get(k).and_then(|s| s.fallback) {
            Some(_) => self.fine.gains(m_hat, out)?,
            None => self.neural.gains(m_hat, out)?,
        }
        Ok(())
    }

    /// The discrepancy of the operator's last gains at m̂ (module docs).
    fn discrepancy(&mut self, m_hat: &Theta) -> Result<f64> {
        let Self {
            neural,
            coarse,
            half,
            g_hat,
            g_coarse,
            g_half,
            ..
        } = self;
        neural.coarse_gains(g_hat);
        coarse.gains(m_hat, g_coarse)?;
        half.gains(m_hat, g_half)?;
        Ok(discrepancy(
            &[&g_hat.alpha, &g_hat.beta],
            &[&g_coarse.alpha, &g_coarse.beta],
            &[&g_half.alpha, &g_half.beta],
        ))
    }
}

impl GainSource for GuardedGains {
    fn n(&self) -> usize {
        self.neural.n()
    }

    fn gains(&mut self, m_hat: &Theta, out: &mut Gains) -> backstep::Result<()> {
        let trained = self.neural.info().m_bar;
        let inside = ParamBounds { m_bar: trained }.contains(m_hat);
        let mut discrepancy = None;
        if inside {
            self.neural.gains(m_hat, out)?;
            if self.log.checks_next() {
                discrepancy = Some(self.discrepancy(m_hat)?);
            }
        }
        if self.log.record(inside, discrepancy) {
            self.fine.gains(m_hat, out)?;
        }
        Ok(())
    }

    fn name(&self) -> &str {
        "neural"
    }
}

#[cfg(test)]
mod tests {
    use super::discrepancy;

    /// The discrepancy against its closed form: operator values 10 % off the coarse solve give
    /// d = 0.1; a half-grid solve that differs from the coarse one at a common point by δ
    /// lowers it by e_c = (δ² · 5/3)^{1/2} / 3 / ‖g_c‖ (five coarse points, three common).
    #[test]
    fn discrepancy_matches_its_closed_form() {
        let alpha = [1.0, 2.0, 3.0, 4.0, 5.0];
        let beta = [0.5, -1.0, 0.25, 2.0, -3.0];
        let hat_a = alpha.map(|v| 1.1 * v);
        let hat_b = beta.map(|v| 1.1 * v);
        let half_a = [alpha[0], alpha[2], alpha[4]];
        let half_b = [beta[0], beta[2], beta[4]];
        let size = alpha.iter().chain(&beta).map(|v| v * v).sum::<f64>().sqrt();
        let d = discrepancy(&[&hat_a, &hat_b], &[&alpha, &beta], &[&half_a, &half_b]);
        assert!((d - 0.1).abs() < 1e-14, "{d}");
        let delta = 0.3;
        let half_a = [alpha[0], alpha[2] + delta, alpha[4]];
        let d = discrepancy(&[&hat_a, &hat_b], &[&alpha, &beta], &[&half_a, &half_b]);
        let own = (delta * delta * 5.0 / 3.0).sqrt() / 3.0;
        assert!((d - (0.1 - own / size)).abs() < 1e-14, "{d}");
        // An operator closer than the coarse solve's own error: no discrepancy.
        let d = discrepancy(&[&alpha, &beta], &[&alpha, &beta], &[&half_a, &half_b]);
        assert_eq!(d, 0.0);
    }
}
