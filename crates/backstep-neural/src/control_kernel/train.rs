//! Training the control-kernel operator (feature `train`): the POD basis of the training
//! shapes, then the branch by Adam on their coefficients and log-gains.
//!
//! With the trapezoidal weights w_j of the training grid, a sample's shape is
//! u = g/‖g‖_w and its log-gain ℓ = ln(‖g‖_w μ/r). The modes are the leading eigenvectors
//! v_k of Σ_s (√w ∘ u_s)(√w ∘ u_s)ᵀ over the training samples, φ_k = v_k/√w, so the
//! targets c_k = ⟨φ_k, u⟩_w are orthonormal coordinates: the loss
//!
//! ```text
//! Σ_k (ĉ_k − c_k)² + (ℓ̂ − ℓ)²
//! ```
//!
//! is the squared relative L² error of the shape plus that of the size, to first order.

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

use super::data::{ControlKernelConfig, ControlKernelData};
use super::guard::ControlKernelAccuracy;
use super::operator::{
    branch_input, sensor_values, ControlKernelInfo, ControlKernelSummary, NeuralControlKernel,
    CONTROL_KERNEL_FORMAT,
};
use crate::error::{Error, Result};
use crate::train::batch::gather_rows as rows;
use crate::train::curve::EpochRecord;
use crate::train::mlp::Mlp;
use crate::train::phase::{LoopState, Phase};
use crate::train::{save_model_files, split_indices};

/// Samples of the fresh set `accuracy.json` is measured on.
pub const ACCURACY_SAMPLES: usize = 1000;

/// A trained control-kernel operator: its files' contents.
#[derive(Debug, Clone)]
pub struct TrainedControlKernel {
    /// `config.json`.
    pub info: ControlKernelInfo,
    /// `model.safetensors`.
    pub weights: Vec<u8>,
    /// Losses per epoch (`loss_curve.csv`).
    pub curve: Vec<EpochRecord>,
    /// `accuracy.json`.
    pub accuracy: ControlKernelAccuracy,
}

impl TrainedControlKernel {
    /// Write `config.json`, `model.safetensors`, `loss_curve.csv` and `accuracy.json` into
    /// `dir` (created if needed), each atomically.
    pub fn save(&self, dir: &Path) -> Result<()> {
        save_model_files(dir, &self.weights, &self.info, &self.curve)?;
        self.accuracy.save(dir)
    }
}

/// Mlp inputs, targets and the POD basis of a data set.
struct Prepared {
    /// `[samples][S + 1]`.
    input: Vec<f32>,
    /// `[samples][p + 1]`: c_1..c_p, ℓ.
    target: Vec<f32>,
    /// `[p][n + 1]`.
    basis: Vec<f64>,
    r_scale: f64,
    theta_max: f64,
    pod_residual: f64,
}

fn prepare(data: &ControlKernelData, train: &[usize]) -> Result<Prepared> {
    let c = &data.config;
    let (n, s, p) = (c.n, c.sensors, c.modes);
    let w = backstep::grid::trapezoid_weights(n);
    let sqrt_w: Vec<f64> = w.iter().map(|v| v.sqrt()).collect();
    let mut inputs = vec![0.0; data.len() * (s + 1)];
    let mut r = vec![0.0; data.len()];
    let mut theta_max: f64 = 0.0;
    for k in 0..data.len() {
        let row = &mut inputs[k * (s + 1)..(k + 1) * (s + 1)];
        sensor_values(data.theta(k), s, row);
        r[k] = branch_input(row, s, 1.0);
    }
    for &k in train {
        theta_max = data.theta(k).iter().fold(theta_max, |m, v| m.max(v.abs()));
    }
    let r_scale = train.iter().map(|&k| r[k]).fold(0.0, f64::max);
    if r_scale <= 0.0 {
        return Err(Error::InvalidConfig {
            name: "samples",
            value: data.len().to_string(),
            reason: "every training θ is zero",
        });
    }
    for k in 0..data.len() {
        inputs[k * (s + 1) + s] = r[k] / r_scale;
    }
    // Weighted shapes √w ∘ g/‖g‖_w and log-gains.
    let mut shapes = vec![0.0; data.len() * (n + 1)];
    let mut log_gain = vec![0.0; data.len()];
    for k in 0..data.len() {
        let g = data.g(k);
        let norm = g.iter().zip(&w).map(|(g, w)| w * g * g).sum::<f64>().sqrt();
        if norm > 0.0 && r[k] > 0.0 {
            for j in 0..=n {
                shapes[k * (n + 1) + j] = sqrt_w[j] * g[j] / norm;
            }
            log_gain[k] = (norm * c.mu / r[k]).ln();
        }
    }
    let mut gram = DMatrix::<f64>::zeros(n + 1, n + 1);
    for &k in train {
        let v = nalgebra::DVectorView::from_slice(&shapes[k * (n + 1)..(k + 1) * (n + 1)], n + 1);
        gram.ger(1.0, &v, &v, 1.0);
    }
    let eig = SymmetricEigen::new(gram);
    let mut order: Vec<usize> = (0..=n).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let total: f64 = eig.eigenvalues.iter().map(|v| v.max(0.0)).sum();
    let kept: f64 = order[..p]
        .iter()
        .map(|&i| eig.eigenvalues[i].max(0.0))
        .sum();
    let mut basis = vec![0.0; p * (n + 1)];
    let mut target = vec![0.0f32; data.len() * (p + 1)];
    for (m, &i) in order[..p].iter().enumerate() {
        let v = eig.eigenvectors.column(i);
        for j in 0..=n {
            basis[m * (n + 1) + j] = v[j] / sqrt_w[j];
        }
        for k in 0..data.len() {
            let u = &shapes[k * (n + 1)..(k + 1) * (n + 1)];
            target[k * (p + 1) + m] = v.iter().zip(u).map(|(a, b)| a * b).sum::<f64>() as f32;
        }
    }
    for k in 0..data.len() {
        target[k * (p + 1) + p] = log_gain[k] as f32;
    }
    Ok(Prepared {
        input: inputs.iter().map(|&v| v as f32).collect(),
        target,
        basis,
        r_scale,
        theta_max,
        pod_residual: if total > 0.0 { 1.0 - kept / total } else { 0.0 },
    })
}

/// Train the operator of `config`, advancing `progress` once per epoch.
pub fn train(config: &ControlKernelConfig, progress: &ProgressBar) -> Result<TrainedControlKernel> {
    let data = ControlKernelData::generate(config)?;
    let (train_idx, test_idx) = split_indices(data.len(), config.test_fraction, config.seed)?;
    let prep = prepare(&data, &train_idx)?;
    let (s, w, p) = (config.sensors, config.width, config.modes);

    let plain = Device::flex();
    plain.seed(config.seed);
    let device = plain.clone().autodiff();
    device.seed(config.seed);
    let branch = Mlp::new(&[s + 1, w, w, p + 1], &device);
    let parameters = branch.num_params();
    let act = config.activation;
    let loss = |b: &Mlp, idx: &[usize], device: &Device| -> Tensor<1> {
        let x = rows(&prep.input, s + 1, idx, device);
        let y = rows(&prep.target, p + 1, idx, device);
        let d = b.forward(x, act) - y;
        (d.clone() * d).sum_dim(1).mean()
    };

    let mut state = LoopState {
        order: train_idx.clone(),
        rng: ChaCha8Rng::seed_from_u64(config.seed ^ 0xc0_4e1),
        batch_size: config.batch_size,
        curve: Vec::with_capacity(config.epochs),
        start: Instant::now(),
        progress,
    };
    progress.set_length(config.epochs as u64);
    let phase = Phase {
        number: 1,
        epochs: config.epochs,
        learning_rate: config.learning_rate,
        lr_step_epochs: config.lr_step_epochs,
        gamma: config.lr_gamma,
    };
    let branch = phase.run(
        &mut state,
        branch,
        |b, idx| loss(b, idx, &device),
        |b| loss(b, &test_idx, &plain).into_scalar::<f32>() as f64,
    )?;
    let curve = state.curve;
    progress.finish();

    let weights = safetensors_bytes(&branch.valid(), &prep.basis, config)?;
    let last = *curve.last().expect("config.check: at least one epoch");
    let info = ControlKernelInfo {
        format: CONTROL_KERNEL_FORMAT.to_string(),
        config: config.clone(),
        theta_max: prep.theta_max,
        r_scale: prep.r_scale,
        summary: ControlKernelSummary {
            seconds: last.seconds,
            final_train_loss: last.train_loss,
            final_test_loss: last.test_loss,
            pod_residual: prep.pod_residual,
            train_samples: train_idx.len(),
            test_samples: test_idx.len(),
            parameters,
        },
    };
    let mut op =
        NeuralControlKernel::from_parts(info.clone(), &weights, config.n).map_err(|reason| {
            Error::InvalidConfig {
                name: "trained weights",
                value: reason,
                reason: "do not load back",
            }
        })?;
    let accuracy = ControlKernelAccuracy::measure(&mut op, ACCURACY_SAMPLES)?;
    Ok(TrainedControlKernel {
        info,
        weights,
        curve,
        accuracy,
    })
}

/// The branch's layers `[out, in]` as F32 (as trained) and the basis as F64.
fn safetensors_bytes(branch: &Mlp, basis: &[f64], config: &ControlKernelConfig) -> Result<Vec<u8>> {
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
    tensors.push((
        "basis".into(),
        Dtype::F64,
        vec![config.modes, config.n + 1],
        basis.iter().flat_map(|v| v.to_le_bytes()).collect(),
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
