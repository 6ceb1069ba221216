//! The n + m gain operator guarded: its box, a coarse solve at every checked call, and the
//! solver as fallback; and its recorded accuracy (`accuracy.json`).
//!
//! As for the 2×2 operator (`crate::guard`), with ĝ the operator's gains and g_c, g_{c/2}
//! the solver's on N_c and N_c/2 intervals, every row of K and L stacked:
//!
//! ```text
//! discrepancy = max(0, ‖ĝ − g_c‖/‖g_c‖ − ‖g_c − g_{c/2}‖/(3‖g_c‖))
//! ```
//!
//! A call falls back to the solver on the full grid when θ lies outside the training box or
//! the discrepancy exceeds the tolerance (default: the largest error of `accuracy.json`,
//! capped at [`crate::guard::TOLERANCE_CAP`]).

use std::path::Path;

use backstep_nm::Gains;
use indicatif::ProgressBar;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::data::{solve_gains, NmDataConfig};
use super::family::NmFamily;
use super::operator::{gains_error, NmGainOperator};
use crate::error::{Error, Result};
use crate::guard::{discrepancy, GuardConfig, GuardLog, GuardReport, GuardStep, TOLERANCE_CAP};
use crate::io;

/// File of the recorded accuracy in a model folder.
pub const ACCURACY_FILE: &str = "accuracy.json";

/// The operator's relative L² gains error on fresh samples at one grid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GridAccuracy {
    /// Intervals N.
    pub n: usize,
    /// Median over the samples.
    pub median: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Largest.
    pub max: f64,
}

/// `accuracy.json` of an n + m gain operator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NmAccuracy {
    /// Fresh samples per grid (drawn from the box with `seed`, not the training seed).
    pub samples: usize,
    /// Seed of the fresh draw.
    pub seed: u64,
    /// The error at each grid; the first is the training grid.
    pub grids: Vec<GridAccuracy>,
}

/// Seed of the fresh samples `accuracy.json` is measured on (not a training seed).
pub const ACCURACY_SEED: u64 = 0xacc;

impl NmAccuracy {
    /// Measure `op` against the solver on `samples` fresh members at each grid of `grids`.
    pub fn measure(
        op: &NmGainOperator,
        samples: usize,
        grids: &[usize],
        progress: &ProgressBar,
    ) -> Result<Self> {
        let family = op.family();
        let fresh = NmDataConfig {
            system: family.system_config().clone(),
            family: family.config().clone(),
            n: op.info().n,
            samples,
            seed: ACCURACY_SEED,
        };
        progress.set_length((samples * grids.len()) as u64);
        let mut out = Vec::with_capacity(grids.len());
        for &n in grids {
            let errors: Vec<Result<f64>> = (0..samples)
                .into_par_iter()
                .map_init(
                    || op.clone(),
                    |op, s| {
                        let theta = fresh.theta_at(s, family.len());
                        let exact = solve_gains(family, &theta, n)?;
                        let e = gains_error(&op.gains(&theta, n)?, &exact);
                        progress.inc(1);
                        Ok(e)
                    },
                )
                .collect();
            let mut e = errors.into_iter().collect::<Result<Vec<f64>>>()?;
            e.sort_by(f64::total_cmp);
            let q = |f: f64| e[((e.len() - 1) as f64 * f).round() as usize];
            out.push(GridAccuracy {
                n,
                median: q(0.5),
                p95: q(0.95),
                max: *e.last().expect("samples ≥ 1"),
            });
        }
        progress.finish();
        Ok(NmAccuracy {
            samples,
            seed: ACCURACY_SEED,
            grids: out,
        })
    }

    /// Read `accuracy.json` of `dir`.
    pub fn load(dir: &Path) -> Result<Self> {
        let path = dir.join(ACCURACY_FILE);
        let bytes = io::read_model_file(&path)?;
        let acc: Self =
            serde_json::from_slice(&bytes).map_err(|e| Error::corrupt(&path, e.to_string()))?;
        if acc.grids.is_empty() {
            return Err(Error::corrupt(&path, "no grid measured"));
        }
        Ok(acc)
    }

    /// Write `accuracy.json` into `dir`, atomically.
    pub fn save(&self, dir: &Path) -> Result<()> {
        let json = serde_json::to_vec_pretty(self).expect("accuracy serialises");
        io::write_atomic(&dir.join(ACCURACY_FILE), &json)
    }

    /// The largest error at the training grid: the guard's default tolerance (capped).
    pub fn claim(&self) -> f64 {
        self.grids[0].max.min(TOLERANCE_CAP)
    }
}

/// Load the operator in `dir` and check it against its own `accuracy.json`: at the centre
/// of the box, on the training grid, its gains must be within 3·p95 + 0.01 of the solver's,
/// else [`Error::Family`] says the folder does not match its record (an edited or mixed
/// folder).
pub fn load_checked(dir: &Path) -> Result<NmGainOperator> {
    let mut op = NmGainOperator::load(dir)?;
    let acc = NmAccuracy::load(dir)?;
    let family = op.family().clone();
    let c = family.config();
    let centre = vec![0.5 * (c.low + c.high); family.len()];
    let n = op.info().n;
    let error = gains_error(&op.gains(&centre, n)?, &solve_gains(&family, &centre, n)?);
    let allowed = 3.0 * acc.grids[0].p95 + 0.01;
    if error.is_nan() || error > allowed {
        return Err(Error::Family(format!(
            "{}: its gains are {:.1} % off the solver's at the centre of its box, where its accuracy.json allows at most {:.1} %: restore the folder or retrain the model",
            dir.display(),
            100.0 * error,
            100.0 * allowed
        )));
    }
    Ok(op)
}

/// The rows of `g` as slices, in the order of [`Gains::rows`].
fn rows(g: &Gains) -> Vec<&[f64]> {
    g.rows().map(Vec::as_slice).collect()
}

/// The operator with its box and the on-line check, the solver as fallback.
#[derive(Debug, Clone)]
pub struct GuardedNmGains {
    op: NmGainOperator,
    family: NmFamily,
    n_coarse: usize,
    log: GuardLog,
}

impl GuardedNmGains {
    /// Guard `op` with `config` (its `n_coarse`, `every`) and `tolerance`.
    pub fn new(op: NmGainOperator, config: GuardConfig, tolerance: f64) -> Result<Self> {
        Ok(GuardedNmGains {
            family: op.family().clone(),
            n_coarse: config.n_coarse,
            log: GuardLog::new(config, tolerance)?,
            op,
        })
    }

    /// The guarded operator.
    pub fn operator(&self) -> &NmGainOperator {
        &self.op
    }

    /// What each call did.
    pub fn steps(&self) -> &[GuardStep] {
        self.log.steps()
    }

    /// The tolerance in force.
    pub fn tolerance(&self) -> f64 {
        self.log.tolerance()
    }

    /// The `guard` object of a report.
    pub fn report(&self) -> GuardReport {
        self.log.report()
    }

    /// The gains of member θ on N intervals: the operator's, or the solver's where θ lies
    /// outside the box or the check fails.
    pub fn gains(&mut self, theta: &[f64], n: usize) -> Result<Gains> {
        let inside = self.family.contains(theta);
        let d = if inside && self.log.checks_next() {
            let nc = self.n_coarse;
            let hat = self.op.gains(theta, nc)?;
            let coarse = solve_gains(&self.family, theta, nc)?;
            let half = solve_gains(&self.family, theta, nc / 2)?;
            Some(discrepancy(&rows(&hat), &rows(&coarse), &rows(&half)))
        } else {
            None
        };
        if self.log.record(inside, d) {
            solve_gains(&self.family, theta, n)
        } else {
            self.op.gains(theta, n)
        }
    }
}
