//! Training the n + m gain operator (feature `train`): the POD basis of the training gains,
//! then the branch by Adam on their coefficients; and, for comparison on the same data, a
//! DeepONet whose trunk is an MLP of ξ.
//!
//! With w_j the trapezoidal weights, a sample's gains G (every row) about the training mean Ḡ
//! are the vector X = √w ∘ (G − Ḡ). The modes are the leading eigenvectors v_k of Σ_s X_s X_sᵀ
//! (from the samples' Gram matrix, the smaller one), φ_k = v_k/√w, and the targets
//! c_k = ⟨v_k, X⟩/s are orthonormal coordinates: the loss Σ_k (ĉ_k − c_k)² is the squared
//! L² error of the gains over s², plus the modes left out.

use std::collections::HashMap;
use std::path::Path;
use std::time::Instant;

use burn::module::Module;
use burn::prelude::*;
use indicatif::ProgressBar;
use nalgebra::{DMatrix, SymmetricEigen};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use safetensors::tensor::TensorView;
use safetensors::Dtype;
use serde::Serialize;

use super::data::NmDataset;
use super::guard::NmAccuracy;
use super::operator::{
    gains_error, NmGainOperator, NmOperatorInfo, NmTrainConfig, NmTrainSummary, NM_OPERATOR_FORMAT,
};
use crate::error::{Error, Result};
use crate::train::batch::gather_rows as rows;
use crate::train::curve::EpochRecord;
use crate::train::mlp::Mlp;
use crate::train::phase::{LoopState, Phase};
use crate::train::{save_model_files, split_indices};

/// Fresh samples per grid of `accuracy.json`.
pub const ACCURACY_SAMPLES: usize = 200;

/// A trained operator: its files' contents.
#[derive(Debug, Clone)]
pub struct TrainedNmOperator {
    /// `config.json`.
    pub info: NmOperatorInfo,
    /// `model.safetensors`.
    pub weights: Vec<u8>,
    /// Losses per epoch (`loss_curve.csv`).
    pub curve: Vec<EpochRecord>,
    /// `accuracy.json`.
    pub accuracy: NmAccuracy,
}

impl TrainedNmOperator {
    /// Write `config.json`, `model.safetensors`, `loss_curve.csv` and `accuracy.json` into
    /// `dir` (created if needed), each atomically.
    pub fn save(&self, dir: &Path) -> Result<()> {
        save_model_files(dir, &self.weights, &self.info, &self.curve)?;
        self.accuracy.save(dir)
    }

    /// The operator, loaded from the trained parts.
    pub fn operator(&self) -> Result<NmGainOperator> {
        NmGainOperator::from_parts(self.info.clone(), &self.weights)
    }
}

/// Inputs, targets and the POD basis of a data set.
struct Prepared {
    /// `[samples][p_in]`, θ mapped to [−1, 1].
    input: Vec<f32>,
    /// `[samples][modes]`, c/s.
    target: Vec<f32>,
    /// `[D][modes]`, φ_k.
    basis: Vec<f64>,
    /// Ḡ, `[D]`.
    mean: Vec<f64>,
    scale: f64,
    pod_residual: f64,
}

/// √w_j repeated for every row of a sample's D values.
fn sqrt_weights(rows: usize, n: usize) -> Vec<f64> {
    let w = backstep::grid::trapezoid_weights(n);
    (0..rows).flat_map(|_| w.iter().map(|v| v.sqrt())).collect()
}

fn inputs(data: &NmDataset) -> Vec<f32> {
    let c = &data.config.family;
    data.theta
        .iter()
        .map(|t| ((2.0 * t - c.low - c.high) / (c.high - c.low)) as f32)
        .collect()
}

fn prepare(data: &NmDataset, train: &[usize], modes: usize) -> Result<Prepared> {
    let d = data.width();
    let rows = d / (data.config.n + 1);
    let sqrt_w = sqrt_weights(rows, data.config.n);
    let mut mean = vec![0.0; d];
    for &s in train {
        mean.iter_mut()
            .zip(data.gains_of(s))
            .for_each(|(m, g)| *m += g / train.len() as f64);
    }
    let x = |s: usize| -> Vec<f64> {
        data.gains_of(s)
            .iter()
            .zip(&mean)
            .zip(&sqrt_w)
            .map(|((g, m), w)| w * (g - m))
            .collect()
    };
    let t = train.len();
    let mut snap = DMatrix::<f64>::zeros(d, t);
    for (c, &s) in train.iter().enumerate() {
        snap.column_mut(c).copy_from_slice(&x(s));
    }
    let gram = snap.transpose() * &snap;
    let eig = SymmetricEigen::new(gram);
    let mut order: Vec<usize> = (0..t).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let total: f64 = eig.eigenvalues.iter().map(|v| v.max(0.0)).sum();
    let modes = modes.min(t);
    let kept: f64 = order[..modes]
        .iter()
        .map(|&i| eig.eigenvalues[i].max(0.0))
        .sum();
    // v_k = X a_k / √λ_k, unit in the weighted space.
    let mut v = DMatrix::<f64>::zeros(d, modes);
    for (k, &i) in order[..modes].iter().enumerate() {
        let lam = eig.eigenvalues[i];
        if lam <= 0.0 {
            return Err(Error::Family(format!(
                "the training gains span only {k} modes, fewer than modes = {modes}: lower [train] modes"
            )));
        }
        let col = &snap * eig.eigenvectors.column(i) / lam.sqrt();
        v.column_mut(k).copy_from(&col);
    }
    let samples = data.len();
    let mut coef = vec![0.0; samples * modes];
    for s in 0..samples {
        let xs = nalgebra::DVector::from_vec(x(s));
        let c = v.transpose() * xs;
        coef[s * modes..(s + 1) * modes].copy_from_slice(c.as_slice());
    }
    let scale = (train
        .iter()
        .map(|&s| {
            coef[s * modes..(s + 1) * modes]
                .iter()
                .map(|c| c * c)
                .sum::<f64>()
        })
        .sum::<f64>()
        / (t * modes) as f64)
        .sqrt();
    if scale.is_nan() || scale <= 0.0 {
        return Err(Error::Family(
            "every training sample has the same gains".into(),
        ));
    }
    let mut basis = vec![0.0; d * modes];
    for j in 0..d {
        for k in 0..modes {
            basis[j * modes + k] = v[(j, k)] / sqrt_w[j];
        }
    }
    Ok(Prepared {
        input: inputs(data),
        target: coef.iter().map(|c| (c / scale) as f32).collect(),
        basis,
        mean,
        scale,
        pod_residual: if total > 0.0 { 1.0 - kept / total } else { 0.0 },
    })
}

fn loop_state<'a>(
    train: &[usize],
    config: &NmTrainConfig,
    progress: &'a ProgressBar,
) -> LoopState<'a> {
    LoopState {
        order: train.to_vec(),
        rng: ChaCha8Rng::seed_from_u64(config.seed ^ 0x4e_2b),
        batch_size: config.batch_size,
        curve: Vec::with_capacity(config.epochs),
        start: Instant::now(),
        progress,
    }
}

fn phase(config: &NmTrainConfig) -> Phase {
    Phase {
        number: 1,
        epochs: config.epochs,
        learning_rate: config.learning_rate,
        lr_step_epochs: config.lr_step_epochs,
        gamma: config.lr_gamma,
    }
}

/// Train the POD-DeepONet on `data` with `config`, advancing `progress` once per epoch;
/// then measure `accuracy.json` on fresh samples at the grids `accuracy_grids` (the training
/// grid first).
pub fn train(
    data: &NmDataset,
    config: &NmTrainConfig,
    accuracy_grids: &[usize],
    progress: &ProgressBar,
) -> Result<TrainedNmOperator> {
    config.check()?;
    if data.shard.is_some() {
        return Err(Error::Family(
            "training needs the whole data set: merge the shards first (backstep dataset merge)"
                .into(),
        ));
    }
    let family = data.config.family()?;
    let (train_idx, test_idx) = split_indices(
        data.len(),
        config.test_fraction,
        data.config.seed ^ config.seed,
    )?;
    let prep = prepare(data, &train_idx, config.modes)?;
    let (p_in, w) = (family.len(), config.width);
    let modes = prep.target.len() / data.len();

    let plain = Device::flex();
    plain.seed(config.seed);
    let device = plain.clone().autodiff();
    device.seed(config.seed);
    let branch = Mlp::new(&[p_in, w, w, modes], &device);
    let parameters = branch.num_params();
    let act = config.activation;
    let loss = |b: &Mlp, idx: &[usize], device: &Device| -> Tensor<1> {
        let x = rows(&prep.input, p_in, idx, device);
        let y = rows(&prep.target, modes, idx, device);
        let d = b.forward(x, act) - y;
        (d.clone() * d).sum_dim(1).mean()
    };
    let mut state = loop_state(&train_idx, config, progress);
    progress.set_length(config.epochs as u64);
    let branch = phase(config).run(
        &mut state,
        branch,
        |b, idx| loss(b, idx, &device),
        |b| loss(b, &test_idx, &plain).into_scalar::<f32>() as f64,
    )?;
    let curve = state.curve;
    progress.finish();

    let weights = safetensors_bytes(&branch.valid(), &prep, modes)?;
    let last = *curve.last().expect("config.check: at least one epoch");
    let info = NmOperatorInfo {
        format: NM_OPERATOR_FORMAT.into(),
        system: data.config.system.clone(),
        family: data.config.family.clone(),
        n: data.config.n,
        train: NmTrainConfig {
            modes,
            ..config.clone()
        },
        coef_scale: prep.scale,
        summary: NmTrainSummary {
            seconds: last.seconds,
            final_train_loss: last.train_loss,
            final_test_loss: last.test_loss,
            pod_residual: prep.pod_residual,
            train_samples: train_idx.len(),
            test_samples: test_idx.len(),
            parameters,
        },
    };
    let op = NmGainOperator::from_parts(info.clone(), &weights)?;
    let accuracy = NmAccuracy::measure(
        &op,
        ACCURACY_SAMPLES,
        accuracy_grids,
        &ProgressBar::hidden(),
    )?;
    Ok(TrainedNmOperator {
        info,
        weights,
        curve,
        accuracy,
    })
}

/// The branch's layers `[out, in]` as F32 (as trained), the mean and the basis as F64.
fn safetensors_bytes(branch: &Mlp, prep: &Prepared, modes: usize) -> Result<Vec<u8>> {
    let mut tensors: Vec<(String, Dtype, Vec<usize>, Vec<u8>)> = Vec::new();
    for (k, layer) in branch.layers.iter().enumerate() {
        let data = |t: Tensor<2>| t.into_data().try_to_vec::<f32>();
        // burn stores Linear weights as [in, out].
        let w_in_out = data(layer.weight.val())
            .map_err(|e| Error::burn("branch weights", format!("{e:?}")))?;
        let [n_in, n_out] = layer.weight.val().dims();
        let mut w = Vec::with_capacity(n_in * n_out * 4);
        for o in 0..n_out {
            for i in 0..n_in {
                w.extend(w_in_out[i * n_out + o].to_le_bytes());
            }
        }
        tensors.push((format!("layer{k}.weight"), Dtype::F32, vec![n_out, n_in], w));
        let b = layer
            .bias
            .as_ref()
            .expect("Linear layers have a bias")
            .val()
            .into_data()
            .try_to_vec::<f32>()
            .map_err(|e| Error::burn("branch biases", format!("{e:?}")))?;
        tensors.push((
            format!("layer{k}.bias"),
            Dtype::F32,
            vec![n_out],
            b.iter().flat_map(|v| v.to_le_bytes()).collect(),
        ));
    }
    let f64_bytes = |v: &[f64]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    let d = prep.mean.len();
    tensors.push(("mean".into(), Dtype::F64, vec![d], f64_bytes(&prep.mean)));
    tensors.push((
        "basis".into(),
        Dtype::F64,
        vec![d, modes],
        f64_bytes(&prep.basis),
    ));
    let views = tensors
        .iter()
        .map(|(name, dtype, shape, bytes)| {
            TensorView::new(*dtype, shape.clone(), bytes).map(|v| (name.as_str(), v))
        })
        .collect::<std::result::Result<Vec<_>, _>>()
        .map_err(|e| Error::burn("safetensors views", e))?;
    safetensors::serialize(views, Some(HashMap::new())).map_err(|e| Error::burn("safetensors", e))
}

/// One architecture's row of the comparison (`architectures.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ArchitectureRow {
    /// `pod-deeponet` or `mlp-trunk-deeponet`.
    pub architecture: &'static str,
    /// Trainable parameters.
    pub parameters: usize,
    /// Training wall time, seconds.
    pub seconds: f64,
    /// Relative L² gains error on the held-out test samples: median, 95th percentile, largest.
    pub median: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Largest.
    pub max: f64,
}

fn quantiles(mut e: Vec<f64>) -> (f64, f64, f64) {
    e.sort_by(f64::total_cmp);
    let q = |f: f64| e[((e.len() - 1) as f64 * f).round() as usize];
    (q(0.5), q(0.95), *e.last().expect("a test sample"))
}

/// The test-set errors of a trained POD-DeepONet (the same split as [`train`]).
pub fn pod_row(data: &NmDataset, trained: &TrainedNmOperator) -> Result<ArchitectureRow> {
    let config = &trained.info.train;
    let (_, test_idx) = split_indices(
        data.len(),
        config.test_fraction,
        data.config.seed ^ config.seed,
    )?;
    let mut op = trained.operator()?;
    let family = op.family().clone();
    let n = data.config.n;
    let mut errors = Vec::with_capacity(test_idx.len());
    for &s in &test_idx {
        let g = op.gains(data.theta_of(s), n)?;
        let mut exact = backstep_nm::Gains::zeros(family.n(), family.m(), n);
        for (r, row) in exact.rows_mut().enumerate() {
            row.copy_from_slice(&data.gains_of(s)[r * (n + 1)..(r + 1) * (n + 1)]);
        }
        errors.push(gains_error(&g, &exact));
    }
    let (median, p95, max) = quantiles(errors);
    Ok(ArchitectureRow {
        architecture: "pod-deeponet",
        parameters: trained.info.summary.parameters,
        seconds: trained.info.summary.seconds,
        median,
        p95,
        max,
    })
}

/// Train the DeepONet with an MLP trunk on the same data, split and epochs: branch θ ↦
/// b ∈ R^{rows × p}, trunk ξ ↦ t ∈ R^p (an MLP of the same width), gains
/// G_r(ξ) = Ḡ_r(ξ) + s Σ_k b_rk t_k(ξ); the loss is the trapezoidal L² error of the gains,
/// as the POD-DeepONet's. Returns its row of the comparison.
pub fn train_mlp_trunk(
    data: &NmDataset,
    config: &NmTrainConfig,
    progress: &ProgressBar,
) -> Result<ArchitectureRow> {
    config.check()?;
    let family = data.config.family()?;
    let (train_idx, test_idx) = split_indices(
        data.len(),
        config.test_fraction,
        data.config.seed ^ config.seed,
    )?;
    let n = data.config.n;
    let (rows_per, points) = (family.rows(), n + 1);
    let d = rows_per * points;
    let sqrt_w = sqrt_weights(rows_per, n);
    let mut mean = vec![0.0; d];
    for &s in &train_idx {
        mean.iter_mut()
            .zip(data.gains_of(s))
            .for_each(|(m, g)| *m += g / train_idx.len() as f64);
    }
    let scale = (train_idx
        .iter()
        .map(|&s| {
            data.gains_of(s)
                .iter()
                .zip(&mean)
                .zip(&sqrt_w)
                .map(|((g, m), w)| (w * (g - m)).powi(2))
                .sum::<f64>()
        })
        .sum::<f64>()
        / train_idx.len() as f64)
        .sqrt()
        .max(f64::MIN_POSITIVE);
    // Targets √w ∘ (G − Ḡ)/s, so the squared sum is the L² error over s².
    let (sqrt_w_ref, mean_ref) = (&sqrt_w, &mean);
    let target: Vec<f32> = (0..data.len())
        .flat_map(|s| {
            let g = data.gains_of(s);
            (0..d).map(move |j| (sqrt_w_ref[j] * (g[j] - mean_ref[j]) / scale) as f32)
        })
        .collect();
    let input = inputs(data);
    let (p_in, w, p) = (family.len(), config.width, config.modes);
    let plain = Device::flex();
    plain.seed(config.seed);
    let device = plain.clone().autodiff();
    device.seed(config.seed);
    #[derive(Module, Debug)]
    struct TrunkNet {
        branch: Mlp,
        trunk: Mlp,
    }
    let net = TrunkNet {
        branch: Mlp::new(&[p_in, w, w, rows_per * p], &device),
        trunk: Mlp::new(&[1, w, w, p], &device),
    };
    let parameters = net.num_params();
    let act = config.activation;
    let xi: Vec<f32> = (0..points).map(|j| j as f32 / n as f32).collect();
    let sw: Vec<f32> = sqrt_w[..points].iter().map(|&v| v as f32).collect();
    let predict = |net: &TrunkNet, idx: &[usize], device: &Device| -> Tensor<2> {
        let b = net.branch.forward(rows(&input, p_in, idx, device), act);
        let b = b.reshape([idx.len() * rows_per, p]);
        let xi_t = Tensor::<2>::from_data(TensorData::new(xi.clone(), [points, 1]), device);
        let t = net.trunk.forward(xi_t, act);
        let sw_t = Tensor::<2>::from_data(TensorData::new(sw.clone(), [1, points]), device);
        (b.matmul(t.transpose()) * sw_t).reshape([idx.len(), d])
    };
    let loss = |net: &TrunkNet, idx: &[usize], device: &Device| -> Tensor<1> {
        let e = predict(net, idx, device) - rows(&target, d, idx, device);
        (e.clone() * e).sum_dim(1).mean()
    };
    let mut state = loop_state(&train_idx, config, progress);
    progress.set_length(config.epochs as u64);
    let start = Instant::now();
    let net = phase(config).run(
        &mut state,
        net,
        |m, idx| loss(m, idx, &device),
        |m| loss(m, &test_idx, &plain).into_scalar::<f32>() as f64,
    )?;
    let seconds = start.elapsed().as_secs_f64();
    progress.finish();
    let net = net.valid();
    let pred = predict(&net, &test_idx, &plain)
        .into_data()
        .try_to_vec::<f32>()
        .map_err(|e| Error::burn("trunk predictions", format!("{e:?}")))?;
    let w_trap = backstep::grid::trapezoid_weights(n);
    let errors = test_idx
        .iter()
        .enumerate()
        .map(|(t, &s)| {
            let g = data.gains_of(s);
            let (mut num, mut den) = (0.0, 0.0);
            for j in 0..d {
                let hat = mean[j] + scale * pred[t * d + j] as f64 / sqrt_w[j];
                let wj = w_trap[j % points];
                num += wj * (hat - g[j]).powi(2);
                den += wj * g[j] * g[j];
            }
            (num / den).sqrt()
        })
        .collect();
    let (median, p95, max) = quantiles(errors);
    Ok(ArchitectureRow {
        architecture: "mlp-trunk-deeponet",
        parameters,
        seconds,
        median,
        p95,
        max,
    })
}
