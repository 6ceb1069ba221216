//! The n + m gain operator as the front ends use it (`backstep kernel --source neural`,
//! `backstep simulate --gains neural` and their Python counterparts): the operator folder
//! (the one named, else the bundled [`NM_MODEL`]), checked against the system and the design
//! asked for, and the gains of a closed loop, guarded or not, with what the guard did.

use std::path::{Path, PathBuf};
use std::time::Instant;

use backstep_nm::{Design, Gains, SystemConfig};
use serde::Serialize;

use super::guard::{load_checked, GuardedNmGains, NmAccuracy};
use super::{gains_error, solve_gains, NmGainOperator, NM_MODEL};
use crate::error::{Error, Result};
use crate::guard::{GuardConfig, GuardReport};

/// The operator folder: `model`, else the bundled 2 + 2 operator ([`NM_MODEL`]).
pub fn model_dir(model: Option<&Path>) -> PathBuf {
    model.map_or_else(|| crate::bundled_model_dir(NM_MODEL), Path::to_path_buf)
}

/// `classical` or `minimum-time`.
pub fn design_name(d: Design) -> &'static str {
    match d {
        Design::Classical => "classical",
        Design::MinimumTime => "minimum-time",
    }
}

/// The operator in `dir`, checked against its own accuracy and against the request: the
/// same base `system` (initial state aside) and `design`; with the member `theta` (default
/// all multipliers 1), which must lie in the operator's box.
pub fn operator_for(
    system: &SystemConfig,
    theta: Option<Vec<f64>>,
    dir: &Path,
    design: Design,
) -> Result<(NmGainOperator, Vec<f64>)> {
    let op = load_checked(dir).map_err(|e| Error::Step {
        what: format!("loading the operator in {}", dir.display()),
        source: Box::new(e),
    })?;
    let base = |c: &SystemConfig| SystemConfig {
        initial: None,
        ..c.clone()
    };
    if base(system) != base(op.family().system_config()) {
        return Err(Error::Family(format!(
            "{} was trained for another [system]; train an operator for this file: backstep dataset --config FILE --out DATA && backstep train --config FILE --data DATA --out DIR",
            dir.display()
        )));
    }
    let trained = op.family().design();
    if trained != design {
        return Err(Error::Family(format!(
            "{} gives the {} design's gains, and this needs the {} design's: give an operator trained with [family] design = \"{}\"",
            dir.display(),
            design_name(trained),
            design_name(design),
            design_name(design)
        )));
    }
    let theta = theta.unwrap_or_else(|| vec![1.0; op.family().len()]);
    op.family().check_theta(&theta)?;
    Ok((op, theta))
}

/// What the gains of a closed loop from the operator were (`guard` in `summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct NeuralGainsReport {
    /// The operator folder.
    pub model: String,
    /// The member θ.
    pub theta: Vec<f64>,
    /// Whether the gains were checked against a coarse solve.
    pub guarded: bool,
    /// The guard's report (checks, fallbacks, discrepancy, tolerance), when guarded.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub report: Option<GuardReport>,
    /// Relative L² error of the gains used against the solver's on the run's grid.
    pub gains_error: f64,
    /// Seconds to produce the gains (operator, and guard when guarded).
    pub gains_seconds: f64,
}

/// What [`neural_gains`] is asked for.
#[derive(Debug, Clone)]
pub struct NeuralGainsRequest<'a> {
    /// The base `[system]` of the file (the family's, or the file's own).
    pub system: &'a SystemConfig,
    /// The member θ (default all multipliers 1).
    pub theta: Option<Vec<f64>>,
    /// The operator folder (default: the bundled one, [`model_dir`]).
    pub model: Option<&'a Path>,
    /// The design whose gains the controller applies.
    pub design: Design,
    /// Intervals N of the run's grid.
    pub n: usize,
    /// The guard's settings (its tolerance, when `None`, the model's claim); `None`: the
    /// operator unchecked.
    pub guard: Option<GuardConfig>,
}

/// The operator's gains for a closed loop on `n` intervals (guarded unless `guard` is
/// `None`), and their report, with the error against the solver's gains on the same grid.
pub fn neural_gains(request: NeuralGainsRequest<'_>) -> Result<(Gains, NeuralGainsReport)> {
    let dir = model_dir(request.model);
    let (op, theta) = operator_for(request.system, request.theta, &dir, request.design)?;
    let family = op.family().clone();
    let nn = request.n;
    let start = Instant::now();
    let (gains, report) = match request.guard {
        None => {
            let mut op = op;
            (op.gains(&theta, nn)?, None)
        }
        Some(config) => {
            config.check()?;
            let claim = NmAccuracy::load(&dir)?.claim();
            let tolerance = config.tolerance.unwrap_or(claim);
            let mut guarded = GuardedNmGains::new(op, config, tolerance)?;
            let g = guarded.gains(&theta, nn)?;
            (g, Some(guarded.report()))
        }
    };
    let gains_seconds = start.elapsed().as_secs_f64();
    let exact = solve_gains(&family, &theta, nn)?;
    let report = NeuralGainsReport {
        model: dir.display().to_string(),
        gains_error: gains_error(&gains, &exact),
        theta,
        guarded: report.is_some(),
        report,
        gains_seconds,
    };
    Ok((gains, report))
}
