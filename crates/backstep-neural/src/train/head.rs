//! The least-squares head (`docs/neural-operator.md`, "Least-squares head"): after training,
//! the branch's last layer is replaced by the f64 least-squares fit of the kernel coefficients
//! on the branch's hidden features, in an orthonormal basis of the trunk's span.
//!
//! For each kernel, with [T 1] = Q R the thin QR factorisation of the trunk features on the
//! data grid and c_s = Qᵀ y_s the coefficients of the normalised targets
//! (`targets.rs`: y_s = α_s / (m̃3 r_s), r_s its RMS size):
//!
//! ```text
//! V_r   top r right singular vectors of C = [c_s]_s      (principal directions of the data)
//! B     = R⁻¹ V_r                                         f_k(x, ξ) = Σ_j [t(x, ξ), 1]_j B_jk
//! W     = argmin Σ_s ‖W φ_s − (V_rᵀ c_s, ln(r_s/s))‖²      φ_s = (h1, h2, m/m̄, 1)
//! ```
//!
//! where h1, h2 are the branch's hidden activations. B and W stay in f64: R has a condition
//! number of ~10⁶, which f32 weights could not carry.

use std::collections::HashMap;
use std::path::Path;
use std::time::Instant;

use nalgebra::DMatrix;
use safetensors::tensor::TensorView;
use safetensors::Dtype;

use crate::config::{HeadInfo, ModelInfo};
use crate::dataset::{triangle_coordinates, KernelDataset};
use crate::error::{Error, Result};
use crate::inference::{PlainDeepOnet, HEAD_FILE};
use crate::io;
use crate::linalg::{dot, rms, thin_qr};
use crate::store::CONFIG_FILE;

/// Default modes r per kernel: the data's coefficients beyond the 24th principal direction
/// carry less than 10⁻⁵ of their RMS for the bundled model.
pub const DEFAULT_MODES: usize = 24;

/// A fitted head: its description for `config.json` and the bytes of `head.safetensors`.
#[derive(Debug, Clone)]
pub struct FittedHead {
    /// What `config.json` records.
    pub info: HeadInfo,
    /// `head.safetensors`.
    pub bytes: Vec<u8>,
}

/// Fit a head with `modes` modes per kernel to `data` for the network `net` (an MLP branch,
/// the data set on the model's plant and box).
pub fn fit_head(net: &PlainDeepOnet, data: &KernelDataset, modes: usize) -> Result<FittedHead> {
    let start = Instant::now();
    data.check()?;
    let info = net.info();
    let cfg = &data.config;
    info.check_plant(&backstep::KnownPlant::new(cfg.lambda, cfg.mu, cfg.q)?)?;
    if cfg.m_bar != info.m_bar {
        return Err(Error::InvalidConfig {
            name: "head data m_bar",
            value: format!("{:?}", cfg.m_bar),
            reason: "must equal the model's training box",
        });
    }
    if info.model.branch != crate::config::BranchKind::Mlp {
        return Err(Error::InvalidConfig {
            name: "branch",
            value: format!("{:?}", info.model.branch),
            reason: "a least-squares head needs an MLP branch",
        });
    }
    let p = info.model.basis;
    if modes == 0 || modes > p + 1 {
        return Err(Error::InvalidConfig {
            name: "head modes",
            value: modes.to_string(),
            reason: "must be between 1 and the trunk's basis size + 1",
        });
    }
    let samples = data.len();
    let bw = info.model.branch_width;
    if samples < 2 * bw + 5 {
        return Err(Error::InvalidConfig {
            name: "head data samples",
            value: samples.to_string(),
            reason: "must be at least the head's feature count (2 × branch width + 5)",
        });
    }

    // [T 1] = Q R on the data grid.
    let (x, xi) = triangle_coordinates(cfg.n);
    let points = x.len();
    let mut scratch = net.scratch();
    let mut t = vec![0.0; p];
    let mut cols = vec![vec![0.0; points]; p + 1];
    for (i, (&xv, &xiv)) in x.iter().zip(&xi).enumerate() {
        net.trunk(xv, xiv, &mut scratch, &mut t);
        for (j, &tj) in t.iter().enumerate() {
            cols[j][i] = tj;
        }
        cols[p][i] = 1.0;
    }
    let (q, r) = thin_qr(cols);
    let r = DMatrix::from_fn(p + 1, p + 1, |i, j| r[i][j]);
    let diag_max = r.diagonal().amax();
    if r.diagonal().iter().any(|d| d.abs() <= 1e-12 * diag_max) {
        return Err(Error::InvalidConfig {
            name: "trunk features",
            value: format!("{p} features"),
            reason: "are linearly dependent on the data grid; the head needs them independent",
        });
    }

    // Coefficients of the normalised targets, log-sizes, and the branch features.
    let (sa, sb) = (info.alpha_scale, info.beta_scale);
    let scaling = info.scaling();
    let features = 2 * bw + 5;
    let mut c_alpha = DMatrix::zeros(samples, p + 1);
    let mut c_beta = DMatrix::zeros(samples, p + 1);
    let mut log_size = DMatrix::zeros(samples, 2);
    let mut phi = DMatrix::zeros(samples, features);
    let mut row = vec![0.0; features];
    for s in 0..samples {
        let m = data.m[s];
        let m3 = scaling.m3_factor(&m);
        let m3 = if m3 == 0.0 { 1.0 } else { m3 };
        for (kernel, (target, scale)) in [(data.alpha_of(s), sa), (data.beta_of(s), sb)]
            .into_iter()
            .enumerate()
        {
            let reduced: Vec<f64> = target.iter().map(|v| v / m3).collect();
            let size = rms(&reduced).max(1e-6 * scale);
            let c = if kernel == 0 {
                &mut c_alpha
            } else {
                &mut c_beta
            };
            for (j, qj) in q.iter().enumerate() {
                c[(s, j)] = dot(qj, &reduced) / size;
            }
            log_size[(s, kernel)] = (size / scale).ln();
        }
        net.head_features_into(&m, &mut scratch, &mut row[..features - 1]);
        row[features - 1] = 1.0;
        for (j, &v) in row.iter().enumerate() {
            phi[(s, j)] = v;
        }
    }

    // Principal directions V_r and the bases B = R⁻¹ V_r.
    let top = |c: &DMatrix<f64>| -> Result<DMatrix<f64>> {
        let svd = c.clone().svd(false, true);
        let v_t = svd.v_t.ok_or_else(|| svd_failed("principal directions"))?;
        // nalgebra sorts singular values in decreasing order.
        Ok(v_t.rows(0, modes).transpose())
    };
    let (v_alpha, v_beta) = (top(&c_alpha)?, top(&c_beta)?);
    let basis = |v: &DMatrix<f64>| {
        r.solve_upper_triangular(v)
            .ok_or_else(|| svd_failed("the trunk's R factor"))
    };
    let (b_alpha, b_beta) = (basis(&v_alpha)?, basis(&v_beta)?);

    // W = argmin ‖Φ W − Y‖ by the SVD, dropping singular values below rcond σ_max.
    let mut y = DMatrix::zeros(samples, 2 * modes + 2);
    y.columns_mut(0, modes).copy_from(&(&c_alpha * &v_alpha));
    y.columns_mut(modes, modes).copy_from(&(&c_beta * &v_beta));
    y.columns_mut(2 * modes, 2).copy_from(&log_size);
    let rcond = f64::EPSILON * samples.max(features) as f64;
    let svd = phi.svd(true, true);
    let sigma_max = svd.singular_values.max();
    let dropped = svd
        .singular_values
        .iter()
        .filter(|&&v| v <= rcond * sigma_max)
        .count();
    let w = svd.solve(&y, rcond * sigma_max).map_err(svd_failed)?;

    let row_major = |m: &DMatrix<f64>| -> Vec<u8> {
        (0..m.nrows())
            .flat_map(|i| (0..m.ncols()).map(move |j| (i, j)))
            .flat_map(|(i, j)| m[(i, j)].to_le_bytes())
            .collect()
    };
    let tensors = [
        ("weight", row_major(&w), vec![features, 2 * modes + 2]),
        ("alpha_basis", row_major(&b_alpha), vec![p + 1, modes]),
        ("beta_basis", row_major(&b_beta), vec![p + 1, modes]),
    ];
    let views = tensors
        .iter()
        .map(|(name, bytes, shape)| {
            TensorView::new(Dtype::F64, shape.clone(), bytes).map(|v| (*name, v))
        })
        .collect::<std::result::Result<Vec<_>, _>>()
        .map_err(svd_failed)?;
    let bytes = safetensors::serialize(views, Some(HashMap::new())).map_err(svd_failed)?;
    Ok(FittedHead {
        info: HeadInfo {
            modes,
            dataset: cfg.clone(),
            rcond,
            dropped,
            seconds: start.elapsed().as_secs_f64(),
        },
        bytes,
    })
}

/// Write `head.safetensors` into the model folder `dir` and record the head in its
/// `config.json` (both atomically; the weights file is untouched).
pub fn save_head(dir: &Path, head: &FittedHead) -> Result<()> {
    let mut info = ModelInfo::load(dir)?;
    io::write_atomic(&dir.join(HEAD_FILE), &head.bytes)?;
    info.head = Some(head.info.clone());
    let json = serde_json::to_vec_pretty(&info).expect("model info serialises");
    io::write_atomic(&dir.join(CONFIG_FILE), &json)
}

fn svd_failed(what: impl std::fmt::Display) -> Error {
    Error::InvalidConfig {
        name: "head fit",
        value: what.to_string(),
        reason: "the least-squares fit failed",
    }
}
