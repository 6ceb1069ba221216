//! Training the DeepONet (`docs/neural-operator.md`, "Training"; feature `train`): MSE on
//! normalised kernels (`loss.rs`), Adam, step learning rate, seeded train/test split
//! ([`split_indices`]), in two phases.
//!
//! **Phase 1** (`epochs`) trains branch and trunk together. The trunk is evaluated once per
//! step on the grid's P points and shared by the batch, so a step costs a [B, p] × [p, P]
//! product.
//!
//! **Phase 2** (`branch_epochs`) freezes the trunk and trains the branch alone (two-step
//! DeepONet training) on the trunk's QR basis (`projection.rs`): the same loss from p + 1
//! numbers per sample instead of P, so a phase-2 epoch costs little more than the branch
//! pass, which makes long training of the branch (where nearly all of the error sits) cheap.
//!
//! Files: `targets.rs` (normalised targets), `batch.rs` (tensors), `loss.rs`,
//! `projection.rs`, [`split`], `phase.rs` (one phase's epochs), [`curve`] (the loss curve).

use std::path::Path;
use std::time::Instant;

use burn::prelude::*;
use indicatif::ProgressBar;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

pub(crate) mod batch;
pub mod curve;
pub mod head;
mod loss;
pub(crate) mod mlp;
pub(crate) mod phase;
mod projection;
pub mod split;
mod targets;

pub use crate::config::TrainConfig;
use crate::config::{InputScaling, ModelInfo, TrainSummary, MODEL_FORMAT};
use crate::dataset::KernelDataset;
use crate::error::{Error, Result};
use crate::io;
use crate::model::DeepOnet;
use crate::store::save_model;
pub use curve::{loss_curve_csv, EpochRecord};
pub use head::{fit_head, save_head, FittedHead};
use phase::{LoopState, Phase};
use projection::Projected;
pub use split::split_indices;
use targets::Prepared;

/// A trained network with its configuration and loss curve.
#[derive(Debug)]
pub struct TrainedModel {
    /// The burn module (on the autodiff flex device).
    pub model: DeepOnet,
    /// What `config.json` will hold.
    pub info: ModelInfo,
    /// Losses per epoch.
    pub curve: Vec<EpochRecord>,
}

impl TrainedModel {
    /// Write `model.safetensors`, `config.json` and `loss_curve.csv` into `dir`.
    pub fn save(&self, dir: &Path) -> Result<()> {
        save_model(dir, &self.model, &self.info)?;
        io::write_atomic(
            &dir.join("loss_curve.csv"),
            loss_curve_csv(&self.curve).as_bytes(),
        )
    }
}

/// Train a DeepONet on `data`, advancing `progress` once per epoch.
///
/// Fails on an invalid configuration, a data set whose buffers disagree with its
/// configuration or with fewer than 2 samples, or a non-finite loss.
pub fn train(
    data: &KernelDataset,
    config: &TrainConfig,
    progress: &ProgressBar,
) -> Result<TrainedModel> {
    config.check()?;
    data.check()?;
    let (train_idx, test_idx) = split_indices(data.len(), config.test_fraction, config.seed)?;
    let prepared = Prepared::new(data, &train_idx, config.model.scale_head);
    let (alpha_scale, beta_scale) = prepared.scales;
    let scaling = InputScaling {
        m_bar: data.config.m_bar,
    };

    let plain = Device::flex();
    plain.seed(config.seed);
    let device = plain.clone().autodiff();
    device.seed(config.seed);
    let mut model = DeepOnet::new(&config.model, &device);
    let parameters = model.num_params();
    let coords = batch::coords_tensor(&scaling, data.config.n, &device);
    let coords_plain = batch::coords_tensor(&scaling, data.config.n, &plain);

    let mut state = LoopState {
        order: train_idx.clone(),
        rng: ChaCha8Rng::seed_from_u64(config.seed ^ 0xba7c_0002),
        batch_size: config.batch_size,
        curve: Vec::with_capacity(config.epochs + config.branch_epochs),
        start: Instant::now(),
        progress,
    };
    progress.set_length((config.epochs + config.branch_epochs) as u64);

    model = Phase::branch_and_trunk(config).run(
        &mut state,
        model,
        |model, idx| prepared.batch(idx, &device).loss(model, coords.clone()),
        |model| {
            loss::mean_over_chunks(&test_idx, |idx| {
                prepared
                    .batch(idx, &plain)
                    .loss(model, coords_plain.clone())
            })
        },
    )?;
    let mut trunk_residual = None;
    if config.branch_epochs > 0 {
        let t = model
            .valid()
            .trunk_forward(coords_plain.clone())
            .into_data()
            .try_to_vec::<f32>()
            .map_err(|e| Error::burn("trunk features", format!("{e:?}")))?;
        let projected = Projected::new(&prepared, &t, config.model.basis);
        trunk_residual = Some(projected.mean_residual(&train_idx));
        model = Phase::branch_alone(config).run(
            &mut state,
            model,
            |model, idx| projected.loss(&prepared, model, idx, &device),
            |model| {
                loss::mean_over_chunks(&test_idx, |idx| {
                    projected.loss(&prepared, model, idx, &plain)
                })
            },
        )?;
    }
    progress.finish();
    let curve = state.curve;
    let last = *curve.last().expect("config.check: at least one epoch");
    let info = ModelInfo {
        format: MODEL_FORMAT.to_string(),
        model: config.model.clone(),
        lambda: data.config.lambda,
        mu: data.config.mu,
        q: data.config.q,
        m_bar: data.config.m_bar,
        alpha_scale,
        beta_scale,
        dataset: data.config.clone(),
        train: config.clone(),
        summary: TrainSummary {
            epochs: config.epochs,
            branch_epochs: config.branch_epochs,
            trunk_residual,
            seconds: last.seconds,
            final_train_loss: last.train_loss,
            final_test_loss: last.test_loss,
            train_samples: train_idx.len(),
            test_samples: test_idx.len(),
            parameters,
        },
        head: None,
    };
    Ok(TrainedModel { model, info, curve })
}

/// Write a trained POD operator's `model.safetensors` (`weights`), `config.json` (`info`)
/// and `loss_curve.csv` (`curve`) into `dir` (created if needed), each atomically.
pub(crate) fn save_model_files(
    dir: &std::path::Path,
    weights: &[u8],
    info: &impl serde::Serialize,
    curve: &[EpochRecord],
) -> crate::error::Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| crate::error::Error::io(dir, e))?;
    crate::io::write_atomic(&crate::store::weights_path(dir), weights)?;
    let json = serde_json::to_vec_pretty(info).expect("model info serialises");
    crate::io::write_atomic(&dir.join(crate::store::CONFIG_FILE), &json)?;
    crate::io::write_atomic(
        &dir.join("loss_curve.csv"),
        loss_curve_csv(curve).as_bytes(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{DatasetConfig, DeepOnetConfig};

    /// The phase-2 loss from p + 1 projections per sample equals the phase-1 loss over all P
    /// points for the same network (non-zero biases, trunk span smaller than the data).
    #[test]
    fn projected_loss_equals_the_field_loss() {
        let data = KernelDataset::generate(&DatasetConfig {
            samples: 16,
            n: 8,
            seed: 3,
            ..Default::default()
        })
        .unwrap();
        let config = TrainConfig {
            model: DeepOnetConfig {
                branch_width: 16,
                trunk_width: 16,
                basis: 6,
                ..Default::default()
            },
            epochs: 4,
            batch_size: 4,
            learning_rate: 1e-2,
            branch_epochs: 0,
            ..Default::default()
        };
        let trained = train(&data, &config, &ProgressBar::hidden()).unwrap();
        let model = trained.model.valid();
        for b in model.bias_parts() {
            let b = b.into_scalar::<f32>();
            assert!(b.abs() > 1e-6, "bias {b}");
        }

        let idx: Vec<usize> = (0..data.len()).collect();
        let prepared = Prepared::new(&data, &idx, true);
        let device = Device::flex();
        let scaling = InputScaling {
            m_bar: data.config.m_bar,
        };
        let coords = batch::coords_tensor(&scaling, data.config.n, &device);
        let t = model
            .trunk_forward(coords.clone())
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        let projected = Projected::new(&prepared, &t, config.model.basis);
        assert!(projected
            .residual
            .iter()
            .all(|r| r[0] > 1e-6 && r[1] > 1e-6));
        for chunk in idx.chunks(5) {
            let field = prepared
                .batch(chunk, &device)
                .loss(&model, coords.clone())
                .into_scalar::<f32>() as f64;
            let compressed = projected
                .loss(&prepared, &model, chunk, &device)
                .into_scalar::<f32>() as f64;
            assert!(
                (field - compressed).abs() <= 1e-4 * field,
                "field loss {field:e} vs projected loss {compressed:e}"
            );
        }
    }

    /// Empty, one-sample and inconsistent data sets are errors, not panics.
    #[test]
    fn too_small_or_inconsistent_data_is_an_error() {
        let config = TrainConfig {
            epochs: 1,
            branch_epochs: 0,
            ..Default::default()
        };
        let one = KernelDataset::generate(&DatasetConfig {
            samples: 1,
            n: 4,
            ..Default::default()
        })
        .unwrap();
        let err = train(&one, &config, &ProgressBar::hidden()).unwrap_err();
        assert!(err.to_string().contains("at least 2 samples"), "{err}");

        let empty = KernelDataset {
            config: DatasetConfig {
                samples: 4,
                n: 4,
                ..Default::default()
            },
            shard: None,
            m: vec![],
            alpha: vec![],
            beta: vec![],
        };
        assert!(train(&empty, &config, &ProgressBar::hidden()).is_err());

        // Buffers shorter than the configuration says: an error, not an out-of-bounds panic.
        let mut short = KernelDataset::generate(&DatasetConfig {
            samples: 4,
            n: 4,
            ..Default::default()
        })
        .unwrap();
        short.alpha.truncate(10);
        assert!(train(&short, &config, &ProgressBar::hidden()).is_err());
    }
}
