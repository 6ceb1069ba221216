//! The training schedule and its results: [`TrainConfig`], [`TrainSummary`].

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::*;
use crate::error::{Error, Result};

/// Training hyper-parameters, read from `experiments/train.toml`
/// (`docs/neural-operator.md`, "Training").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Network sizes (`[model]` table).
    pub model: DeepOnetConfig,
    /// Phase-1 passes over the training set (branch and trunk). Default 100, at least 1.
    pub epochs: usize,
    /// Samples per Adam step. Default 32, at least 1.
    pub batch_size: usize,
    /// Initial Adam learning rate. Default 1e-3, > 0.
    pub learning_rate: f64,
    /// The learning rate is multiplied by `lr_gamma` every `lr_step_epochs` epochs. Default 100.
    pub lr_step_epochs: usize,
    /// Step factor of the learning rate. Default 0.5, in (0, 1].
    pub lr_gamma: f64,
    /// Fraction of samples held out for testing. Default 0.1, in (0, 1).
    pub test_fraction: f64,
    /// Seed of the split, the batch order and the weight initialisation. Default 0.
    pub seed: u64,
    /// Phase-2 epochs: the branch alone on the frozen trunk. Default 8000; 0 skips phase 2.
    pub branch_epochs: usize,
    /// Initial Adam learning rate of phase 2. Default 2e-3, > 0.
    pub branch_learning_rate: f64,
    /// Phase-2 step schedule: lr *= lr_gamma every `branch_lr_step_epochs`. Default 1600.
    pub branch_lr_step_epochs: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            model: DeepOnetConfig::default(),
            epochs: 100,
            batch_size: 32,
            learning_rate: 1e-3,
            lr_step_epochs: 100,
            lr_gamma: 0.5,
            test_fraction: 0.1,
            seed: 0,
            branch_epochs: 8000,
            branch_learning_rate: 2e-3,
            branch_lr_step_epochs: 1600,
        }
    }
}

impl TrainConfig {
    /// Read a TOML file.
    pub fn from_toml_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let config: TrainConfig =
            toml::from_str(&text).map_err(|e| Error::corrupt(path, toml_error(&text, &e)))?;
        config.check()?;
        Ok(config)
    }

    /// Validate the configuration.
    pub fn check(&self) -> Result<()> {
        self.model.check()?;
        for (name, v) in [
            ("epochs", self.epochs),
            ("batch_size", self.batch_size),
            ("lr_step_epochs", self.lr_step_epochs),
            ("branch_lr_step_epochs", self.branch_lr_step_epochs),
        ] {
            if v == 0 {
                return Err(invalid(name, v, "must be at least 1"));
            }
        }
        for (name, lr) in [
            ("learning_rate", self.learning_rate),
            ("branch_learning_rate", self.branch_learning_rate),
        ] {
            if !(lr.is_finite() && lr > 0.0) {
                return Err(invalid(name, lr, "must be > 0"));
            }
        }
        if !(self.lr_gamma > 0.0 && self.lr_gamma <= 1.0) {
            return Err(invalid("lr_gamma", self.lr_gamma, "must be in (0, 1]"));
        }
        if !(self.test_fraction > 0.0 && self.test_fraction < 1.0) {
            return Err(invalid(
                "test_fraction",
                self.test_fraction,
                "must be in (0, 1)",
            ));
        }
        Ok(())
    }
}

/// What a training run reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct TrainSummary {
    /// Phase-1 epochs run (branch and trunk).
    pub epochs: usize,
    /// Phase-2 epochs run (branch alone on the frozen trunk).
    pub branch_epochs: usize,
    /// Mean ½ (‖y_α − Q c_α‖² + ‖y_β − Q c_β‖²)/P over the training samples: the part of the
    /// loss outside the trunk's span, which phase 2 cannot lower (`None` without phase 2).
    pub trunk_residual: Option<f64>,
    /// Wall-clock seconds of the training loop.
    pub seconds: f64,
    /// Mean training loss (normalised MSE) of the last epoch.
    pub final_train_loss: f64,
    /// Test loss (normalised MSE) after the last epoch.
    pub final_test_loss: f64,
    /// Number of training samples.
    pub train_samples: usize,
    /// Number of test samples.
    pub test_samples: usize,
    /// Number of trainable scalars.
    pub parameters: usize,
}
