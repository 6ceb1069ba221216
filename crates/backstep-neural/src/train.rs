//! Training the DeepONet (SPEC §4): MSE on normalised kernels, Adam, step learning rate,
//! seeded 90/10 train/test split.
//!
//! With the scale head (see [`crate::model`]) each sample's kernels are split into a size
//! r_α,s = RMS_k α_s,k and a shape α_s / r_α,s, and
//!
//! ```text
//! loss = ½ [ mean (Σ b t + b₀^α − α_s/r_α,s)² + mean (Σ b t + b₀^β − β_s/r_β,s)² ]
//!      + ½ mean [ (ℓ_α − ln(r_α,s/s_α))² + (ℓ_β − ln(r_β,s/s_β))² ]
//! ```
//!
//! (an MSE of shapes of unit size, i.e. of the relative error, plus an MSE of log-sizes).
//! Without it, loss = ½ [ mean (α̂/s_α − α/s_α)² + mean (β̂/s_β − β/s_β)² ].
//! Means run over all triangle points of the batch's samples. The trunk is evaluated once per step on
//! the grid's P points and shared by the batch, so a step costs a [B, p] × [p, P] product.

use std::path::Path;
use std::time::Instant;

use burn::lr_scheduler::step::StepLrSchedulerConfig;
use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use indicatif::ProgressBar;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::dataset::{triangle_coordinates, KernelDataset};
use crate::error::{Error, Result};
use crate::io;
use crate::model::{DeepOnet, DeepOnetConfig};
use crate::store::{save_model, ModelInfo, TrainSummary, MODEL_FORMAT};

/// Training hyper-parameters, read from `experiments/train.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Network sizes (`[model]` table).
    pub model: DeepOnetConfig,
    /// Passes over the training set. Default 400, at least 1.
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
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            model: DeepOnetConfig::default(),
            epochs: 400,
            batch_size: 32,
            learning_rate: 1e-3,
            lr_step_epochs: 100,
            lr_gamma: 0.5,
            test_fraction: 0.1,
            seed: 0,
        }
    }
}

impl TrainConfig {
    /// Read a TOML file.
    pub fn from_toml_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let config: TrainConfig =
            toml::from_str(&text).map_err(|e| Error::corrupt(path, e.to_string()))?;
        config.check()?;
        Ok(config)
    }

    /// Validate the configuration.
    pub fn check(&self) -> Result<()> {
        self.model.check()?;
        let bad = |name: &'static str, value: String, reason: &'static str| {
            Err(Error::InvalidConfig {
                name,
                value,
                reason,
            })
        };
        if self.epochs == 0 {
            return bad("epochs", "0".into(), "must be at least 1");
        }
        if self.batch_size == 0 {
            return bad("batch_size", "0".into(), "must be at least 1");
        }
        if self.lr_step_epochs == 0 {
            return bad("lr_step_epochs", "0".into(), "must be at least 1");
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return bad(
                "learning_rate",
                self.learning_rate.to_string(),
                "must be > 0",
            );
        }
        if !(self.lr_gamma > 0.0 && self.lr_gamma <= 1.0) {
            return bad("lr_gamma", self.lr_gamma.to_string(), "must be in (0, 1]");
        }
        if !(self.test_fraction > 0.0 && self.test_fraction < 1.0) {
            return bad(
                "test_fraction",
                self.test_fraction.to_string(),
                "must be in (0, 1)",
            );
        }
        Ok(())
    }
}

/// Losses after one epoch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpochRecord {
    /// Epoch, 1-based.
    pub epoch: usize,
    /// Learning rate used in this epoch.
    pub learning_rate: f64,
    /// Mean training loss over the epoch's steps.
    pub train_loss: f64,
    /// Test loss after the epoch.
    pub test_loss: f64,
    /// Seconds since training started.
    pub seconds: f64,
}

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

/// The loss curve as CSV: `epoch,learning_rate,train_loss,test_loss,seconds`.
pub fn loss_curve_csv(curve: &[EpochRecord]) -> String {
    let mut s = String::from("epoch,learning_rate,train_loss,test_loss,seconds\n");
    for r in curve {
        s.push_str(&format!(
            "{},{:e},{:e},{:e},{:.3}\n",
            r.epoch, r.learning_rate, r.train_loss, r.test_loss, r.seconds
        ));
    }
    s
}

/// Normalised host-side copy of the data, in f32.
struct Prepared {
    m_scaled: Vec<f32>,
    alpha: Vec<f32>,
    beta: Vec<f32>,
    /// Per-sample log-size targets (ln(r_α,s/s_α), ln(r_β,s/s_β)); empty without the scale head.
    log_size: Vec<[f32; 2]>,
    points: usize,
}

impl Prepared {
    fn new(data: &KernelDataset, alpha_scale: f64, beta_scale: f64, scale_head: bool) -> Self {
        let mb = data.config.m_bar;
        let p = data.points();
        let mut alpha = Vec::with_capacity(data.alpha.len());
        let mut beta = Vec::with_capacity(data.beta.len());
        let mut log_size = Vec::new();
        for s in 0..data.len() {
            let (a, b) = (data.alpha_of(s), data.beta_of(s));
            // The size of a sample's kernels, floored so that ln stays finite.
            let (ra, rb) = if scale_head {
                (
                    rms(a).max(1e-6 * alpha_scale),
                    rms(b).max(1e-6 * beta_scale),
                )
            } else {
                (alpha_scale, beta_scale)
            };
            if scale_head {
                log_size.push([
                    (ra / alpha_scale).ln() as f32,
                    (rb / beta_scale).ln() as f32,
                ]);
            }
            alpha.extend(a.iter().map(|&v| (v / ra) as f32));
            beta.extend(b.iter().map(|&v| (v / rb) as f32));
        }
        Self {
            m_scaled: data
                .m
                .iter()
                .flat_map(|m| (0..4).map(move |i| (m[i] / mb[i]) as f32))
                .collect(),
            alpha,
            beta,
            log_size,
            points: p,
        }
    }

    /// Tensors (m/m̄ [B,4], α and β targets [B,P], log-size targets [B,2]) for the samples.
    fn batch(&self, idx: &[usize], device: &Device) -> Batch {
        let p = self.points;
        let b = idx.len();
        let mut m = Vec::with_capacity(b * 4);
        let mut alpha = Vec::with_capacity(b * p);
        let mut beta = Vec::with_capacity(b * p);
        let mut l = Vec::with_capacity(b * 2);
        for &s in idx {
            if let Some(ls) = self.log_size.get(s) {
                l.extend_from_slice(ls);
            }
            m.extend_from_slice(&self.m_scaled[s * 4..(s + 1) * 4]);
            alpha.extend_from_slice(&self.alpha[s * p..(s + 1) * p]);
            beta.extend_from_slice(&self.beta[s * p..(s + 1) * p]);
        }
        Batch {
            m_scaled: Tensor::from_data(TensorData::new(m, [b, 4]), device),
            alpha: Tensor::from_data(TensorData::new(alpha, [b, p]), device),
            beta: Tensor::from_data(TensorData::new(beta, [b, p]), device),
            log_size: (!l.is_empty())
                .then(|| Tensor::from_data(TensorData::new(l, [b, 2]), device)),
        }
    }
}

/// One batch of training tensors.
struct Batch {
    m_scaled: Tensor<2>,
    alpha: Tensor<2>,
    beta: Tensor<2>,
    log_size: Option<Tensor<2>>,
}

impl Batch {
    /// The loss of the model on this batch (module docs).
    fn loss(self, model: &DeepOnet, coords: Tensor<2>) -> Tensor<1> {
        let (a, b, l) = model.forward_parts(self.m_scaled, coords);
        let da = a - self.alpha;
        let db = b - self.beta;
        let shape = ((da.clone() * da).mean() + (db.clone() * db).mean()) * 0.5;
        match (l, self.log_size) {
            (Some(l), Some(target)) => {
                let dl = l - target;
                shape + (dl.clone() * dl).mean()
            }
            _ => shape,
        }
    }
}

/// Scaled trunk coordinates (2x − 1, 2ξ − 1) [P, 2] of an N-interval triangle.
pub(crate) fn coords_tensor(n: usize, device: &Device) -> Tensor<2> {
    let (x, xi) = triangle_coordinates(n);
    let c: Vec<f32> = x
        .iter()
        .zip(&xi)
        .flat_map(|(&a, &b)| [(2.0 * a - 1.0) as f32, (2.0 * b - 1.0) as f32])
        .collect();
    Tensor::from_data(TensorData::new(c, [x.len(), 2]), device)
}

fn rms(v: &[f64]) -> f64 {
    let s = (v.iter().map(|a| a * a).sum::<f64>() / v.len().max(1) as f64).sqrt();
    if s > 0.0 && s.is_finite() {
        s
    } else {
        1.0
    }
}

/// The seeded train/test split: (train indices, test indices).
pub fn split_indices(samples: usize, test_fraction: f64, seed: u64) -> (Vec<usize>, Vec<usize>) {
    let mut idx: Vec<usize> = (0..samples).collect();
    idx.shuffle(&mut ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_0001));
    let n_test = ((samples as f64 * test_fraction).round() as usize).clamp(1, samples - 1);
    let test = idx.split_off(samples - n_test);
    (idx, test)
}

/// Train a DeepONet on `data`, advancing `progress` once per epoch.
pub fn train(
    data: &KernelDataset,
    config: &TrainConfig,
    progress: &ProgressBar,
) -> Result<TrainedModel> {
    config.check()?;
    data.config.check()?;
    if data.len() < 2 {
        return Err(Error::InvalidConfig {
            name: "samples",
            value: data.len().to_string(),
            reason: "need at least 2 samples to split into train and test sets",
        });
    }
    let (train_idx, test_idx) = split_indices(data.len(), config.test_fraction, config.seed);
    let alpha_train: Vec<f64> = train_idx
        .iter()
        .flat_map(|&s| data.alpha_of(s).to_vec())
        .collect();
    let beta_train: Vec<f64> = train_idx
        .iter()
        .flat_map(|&s| data.beta_of(s).to_vec())
        .collect();
    let (alpha_scale, beta_scale) = (rms(&alpha_train), rms(&beta_train));
    drop((alpha_train, beta_train));
    let prepared = Prepared::new(data, alpha_scale, beta_scale, config.model.scale_head);

    let plain = Device::flex();
    plain.seed(config.seed);
    let device = plain.clone().autodiff();
    device.seed(config.seed);
    let mut model = DeepOnet::new(&config.model, &device);
    let parameters = model.num_params();
    let coords = coords_tensor(data.config.n, &device);
    let coords_plain = coords_tensor(data.config.n, &plain);

    let steps_per_epoch = train_idx.len().div_ceil(config.batch_size);
    let mut optim = AdamConfig::new().init();
    let mut scheduler = StepLrSchedulerConfig::new(
        config.learning_rate,
        config.lr_step_epochs * steps_per_epoch,
    )
    .with_gamma(config.lr_gamma)
    .init()
    .map_err(Error::Burn)?;

    let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ 0xba7c_0002);
    let mut order = train_idx.clone();
    let mut curve = Vec::with_capacity(config.epochs);
    let start = Instant::now();
    progress.set_length(config.epochs as u64);
    for epoch in 1..=config.epochs {
        order.shuffle(&mut rng);
        let mut sum = 0.0;
        let mut lr_used = config.learning_rate;
        for batch in order.chunks(config.batch_size) {
            let loss = prepared.batch(batch, &device).loss(&model, coords.clone());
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
        let train_loss = sum / train_idx.len() as f64;
        let test_loss = evaluate_loss(&model.valid(), &prepared, &test_idx, &coords_plain, &plain);
        if !test_loss.is_finite() {
            return Err(Error::Diverged {
                epoch,
                loss: test_loss,
            });
        }
        curve.push(EpochRecord {
            epoch,
            learning_rate: lr_used,
            train_loss,
            test_loss,
            seconds: start.elapsed().as_secs_f64(),
        });
        progress.set_message(format!("train {train_loss:.3e}  test {test_loss:.3e}"));
        progress.inc(1);
    }
    progress.finish();
    let last = curve.last().copied().expect("at least one epoch");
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
            seconds: last.seconds,
            final_train_loss: last.train_loss,
            final_test_loss: last.test_loss,
            train_samples: train_idx.len(),
            test_samples: test_idx.len(),
            parameters,
        },
    };
    Ok(TrainedModel { model, info, curve })
}

/// Mean normalised loss of `model` over the samples `idx` (in chunks, without autodiff).
fn evaluate_loss(
    model: &DeepOnet,
    data: &Prepared,
    idx: &[usize],
    coords: &Tensor<2>,
    device: &Device,
) -> f64 {
    let mut sum = 0.0;
    for chunk in idx.chunks(64) {
        let loss = data.batch(chunk, device).loss(model, coords.clone());
        sum += loss.into_scalar::<f32>() as f64 * chunk.len() as f64;
    }
    sum / idx.len() as f64
}
