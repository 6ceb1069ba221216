//! One training phase: Adam with a step learning-rate schedule over a number of epochs.

use std::time::Instant;

use burn::lr_scheduler::step::StepLrSchedulerConfig;
use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use indicatif::ProgressBar;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use super::curve::EpochRecord;
use crate::config::TrainConfig;
use crate::error::{Error, Result};

/// A phase of the schedule: which one, how long and at what learning rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Phase {
    /// 1: branch and trunk; 2: branch alone on the frozen trunk.
    pub number: usize,
    /// Epochs (passes over the training set).
    pub epochs: usize,
    /// Initial Adam learning rate.
    pub learning_rate: f64,
    /// The learning rate is multiplied by `gamma` every `lr_step_epochs` epochs.
    pub lr_step_epochs: usize,
    /// Step factor of the learning rate.
    pub gamma: f64,
}

impl Phase {
    /// Phase 1 of `config`: branch and trunk together.
    pub fn branch_and_trunk(config: &TrainConfig) -> Self {
        Self {
            number: 1,
            epochs: config.epochs,
            learning_rate: config.learning_rate,
            lr_step_epochs: config.lr_step_epochs,
            gamma: config.lr_gamma,
        }
    }

    /// Phase 2 of `config`: the branch alone on the frozen trunk.
    pub fn branch_alone(config: &TrainConfig) -> Self {
        Self {
            number: 2,
            epochs: config.branch_epochs,
            learning_rate: config.branch_learning_rate,
            lr_step_epochs: config.branch_lr_step_epochs,
            gamma: config.lr_gamma,
        }
    }

    /// Run the phase's epochs on `model` (the DeepONet, or any burn module): each epoch
    /// shuffles the training order, takes one Adam step per batch of `step_loss`, then records
    /// the mean training loss and `test_loss` of the model without autodiff.
    pub(crate) fn run<M: Module>(
        &self,
        state: &mut LoopState<'_>,
        mut model: M,
        step_loss: impl Fn(&M, &[usize]) -> Tensor<1>,
        test_loss: impl Fn(&M) -> f64,
    ) -> Result<M> {
        let batch_size = state.batch_size;
        let steps_per_epoch = state.order.len().div_ceil(batch_size);
        let mut optim = AdamConfig::new().init();
        let mut scheduler = StepLrSchedulerConfig::new(
            self.learning_rate,
            self.lr_step_epochs.saturating_mul(steps_per_epoch),
        )
        .with_gamma(self.gamma)
        .init()
        .map_err(|e| Error::burn("step learning-rate scheduler", e))?;
        for _ in 0..self.epochs {
            let epoch = state.curve.len() + 1;
            state.order.shuffle(&mut state.rng);
            let mut sum = 0.0;
            let mut lr_used = self.learning_rate;
            for batch in state.order.chunks(batch_size) {
                let loss = step_loss(&model, batch);
                let value = loss.clone().into_scalar::<f32>() as f64;
                if !value.is_finite() {
                    return Err(Error::Diverged { epoch, loss: value });
                }
                sum += value * batch.len() as f64;
                let grads = GradientsParams::from_grads(loss.backward(), &model);
                let lr = scheduler.step();
                lr_used = lr.base();
                model = optim.step(lr, model, grads);
            }
            let train_loss = sum / state.order.len() as f64;
            let test_loss = test_loss(&model.valid());
            if !test_loss.is_finite() {
                return Err(Error::Diverged {
                    epoch,
                    loss: test_loss,
                });
            }
            state.curve.push(EpochRecord {
                epoch,
                phase: self.number,
                learning_rate: lr_used,
                train_loss,
                test_loss,
                seconds: state.start.elapsed().as_secs_f64(),
            });
            state.progress.set_message(format!(
                "phase {}  train {train_loss:.3e}  test {test_loss:.3e}",
                self.number
            ));
            state.progress.inc(1);
        }
        Ok(model)
    }
}

/// What the phases share: the batch order and its generator, the loss curve, the clock and
/// the progress bar.
pub(crate) struct LoopState<'a> {
    /// The training indices, shuffled in place every epoch.
    pub order: Vec<usize>,
    pub rng: ChaCha8Rng,
    pub batch_size: usize,
    pub curve: Vec<EpochRecord>,
    pub start: Instant,
    pub progress: &'a ProgressBar,
}
