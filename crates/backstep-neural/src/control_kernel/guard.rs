//! [`GuardedControlKernel`]: the control-kernel operator checked at every step against two
//! coarse numerical solves and against its training range, with the numerical solve on the
//! full grid as fallback (`docs/neural-operator.md`, "The control-kernel operator").
//!
//! With θ̂ read at the coarse points x_j = j/N_c, ĝ the operator's kernel there and g_c,
//! g_{c/2} the trapezoidal solves on N_c and N_c/2 intervals (as for the gains):
//!
//! ```text
//! d = ‖ĝ − g_c‖/‖g_c‖,   e_c = ‖g_c − g_{c/2}‖/(3‖g_c‖) (common points),
//! discrepancy = max(0, d − e_c)
//! ```
//!
//! A step falls back when the discrepancy exceeds the tolerance or max |θ̂| exceeds the
//! largest max |θ| of the training set. A check costs O(N_c²), whatever N.

use std::path::Path;

use backstep::kernel::convolution::control_kernel;
use backstep::kernel::{ControlKernelSource, ConvolutionSolver};
use serde::{Deserialize, Serialize};

use super::data::{ControlKernelConfig, ControlKernelData};
use super::operator::{sensor_values, NeuralControlKernel};
use crate::error::{Error, Result};
use crate::guard::{discrepancy, GuardConfig, GuardLog, GuardReport, GuardStep};
use crate::io;
use crate::metrics::{relative_l2, Quantiles};

/// File of the operator's accuracy on a fresh test set, beside its `config.json`.
pub const ACCURACY_FILE: &str = "accuracy.json";

/// `accuracy.json` of a control-kernel model: relative L² errors ‖ĝ − g‖/‖g‖ on a fresh
/// seeded set (seed + 1 of the training set's), canonical and random θ apart.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControlKernelAccuracy {
    /// Samples of the fresh set.
    pub samples: usize,
    /// Grid intervals of the evaluation.
    pub n: usize,
    /// θ of canonical forms of the box.
    pub canonical: Quantiles,
    /// Random smooth θ.
    pub random: Quantiles,
}

impl ControlKernelAccuracy {
    /// Read `accuracy.json` in `dir`.
    pub fn load(dir: &Path) -> Result<Self> {
        let path = dir.join(ACCURACY_FILE);
        let bytes = io::read_model_file(&path)?;
        serde_json::from_slice(&bytes).map_err(|e| Error::corrupt(&path, e.to_string()))
    }

    /// Measure `op`, loaded for the training grid, on a fresh set like its training set
    /// (seed + 1, `samples` samples).
    pub fn measure(op: &mut NeuralControlKernel, samples: usize) -> Result<Self> {
        let config = op.info().config.clone();
        let fresh = ControlKernelData::generate(&ControlKernelConfig {
            samples,
            seed: config.seed.wrapping_add(1),
            ..config
        })?;
        Self::on(op, &fresh)
    }

    /// The errors of `op` on `data`, whose grid `op` must be loaded for.
    pub fn on(op: &mut NeuralControlKernel, data: &ControlKernelData) -> Result<Self> {
        let n = data.config.n;
        if op.n() != n {
            return Err(Error::GridMismatch {
                expected: n,
                got: op.n(),
            });
        }
        let mut g_hat = vec![0.0; n + 1];
        let (mut canonical, mut random) = (Vec::new(), Vec::new());
        for s in 0..data.len() {
            op.control_kernel(data.theta(s), &mut g_hat)?;
            let e = relative_l2(&g_hat, data.g(s));
            if data.random[s] {
                &mut random
            } else {
                &mut canonical
            }
            .push(e);
        }
        let q = |v: &[f64]| {
            if v.is_empty() {
                Quantiles {
                    median: 0.0,
                    p95: 0.0,
                    max: 0.0,
                }
            } else {
                Quantiles::of(v)
            }
        };
        Ok(Self {
            samples: data.len(),
            n,
            canonical: q(&canonical),
            random: q(&random),
        })
    }

    /// Write `accuracy.json` into `dir` atomically.
    pub fn save(&self, dir: &Path) -> Result<()> {
        let json = serde_json::to_vec_pretty(self).expect("accuracy serialises");
        io::write_atomic(&dir.join(ACCURACY_FILE), &json)
    }

    /// The largest error, canonical or random: the guard's default tolerance (at most
    /// [`TOLERANCE_CAP`](crate::guard::TOLERANCE_CAP)).
    pub fn claim(&self) -> f64 {
        self.canonical.max.max(self.random.max)
    }
}

/// The guard's tolerance: the configured one, else the model's own largest error held to at
/// most [`TOLERANCE_CAP`](crate::guard::TOLERANCE_CAP).
pub fn tolerance_for(config: &GuardConfig, model_dir: &Path) -> Result<f64> {
    config.tolerance_or(|| Ok(ControlKernelAccuracy::load(model_dir)?.claim()))
}

/// The operator's control kernel checked on line, with the numerical solve as fallback.
#[derive(Debug, Clone)]
pub struct GuardedControlKernel {
    neural: NeuralControlKernel,
    fine: ConvolutionSolver,
    /// θ̂ at the coarse points of N_c and N_c/2 intervals, the operator's ĝ and the two solves.
    theta_c: Vec<f64>,
    theta_h: Vec<f64>,
    g_hat: Vec<f64>,
    g_c: Vec<f64>,
    g_h: Vec<f64>,
    log: GuardLog,
}

impl GuardedControlKernel {
    /// Guard `neural` with `config` and `tolerance` (see [`tolerance_for`]).
    pub fn new(
        mut neural: NeuralControlKernel,
        config: GuardConfig,
        tolerance: f64,
    ) -> Result<Self> {
        let log = GuardLog::new(config, tolerance)?;
        let n_c = config.n_coarse;
        neural.prepare_coarse(n_c)?;
        let fine = ConvolutionSolver::new(neural.info().config.mu, neural.n())?;
        Ok(Self {
            neural,
            fine,
            theta_c: vec![0.0; n_c + 1],
            theta_h: vec![0.0; n_c / 2 + 1],
            g_hat: vec![0.0; n_c + 1],
            g_c: vec![0.0; n_c + 1],
            g_h: vec![0.0; n_c / 2 + 1],
            log,
        })
    }

    /// The guarded operator.
    pub fn neural(&self) -> &NeuralControlKernel {
        &self.neural
    }

    /// What the guard did at each call so far.
    pub fn steps(&self) -> &[GuardStep] {
        self.log.steps()
    }

    /// Counts and discrepancy statistics of the steps so far (the `guard` object of a run).
    pub fn report(&self) -> GuardReport {
        self.log.report()
    }

    /// The discrepancy of the operator's last kernel at θ̂ (module docs).
    fn discrepancy(&mut self, theta: &[f64]) -> backstep::Result<f64> {
        let mu = self.neural.info().config.mu;
        sensor_values(theta, self.theta_c.len(), &mut self.theta_c);
        sensor_values(theta, self.theta_h.len(), &mut self.theta_h);
        self.neural.coarse_kernel(&mut self.g_hat);
        control_kernel(mu, &self.theta_c, &mut self.g_c)?;
        control_kernel(mu, &self.theta_h, &mut self.g_h)?;
        Ok(discrepancy(&[&self.g_hat], &[&self.g_c], &[&self.g_h]))
    }
}

impl ControlKernelSource for GuardedControlKernel {
    fn name(&self) -> &str {
        "neural"
    }

    fn n(&self) -> usize {
        self.neural.n()
    }

    fn control_kernel(&mut self, theta: &[f64], g: &mut [f64]) -> backstep::Result<()> {
        let max = theta.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        let inside = max <= self.neural.info().theta_max;
        let mut discrepancy = None;
        if inside {
            self.neural.control_kernel(theta, g)?;
            if self.log.checks_next() {
                discrepancy = Some(self.discrepancy(theta)?);
            }
        }
        if self.log.record(inside, discrepancy) {
            self.fine.control_kernel(theta, g)?;
        }
        Ok(())
    }
}
