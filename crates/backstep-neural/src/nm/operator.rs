//! The gain operator of an n + m family: a POD-DeepONet θ ↦ (K(1, ·), L(1, ·)).
//!
//! ```text
//! z_e = (2θ_e − low − high) / (high − low)          (the box mapped to [−1, 1]^p)
//! c   = W₂ σ(W₁ σ(W₀ z + b₀) + b₁) + b₂              (the branch, an MLP)
//! G   = Ḡ + s Σ_k c_k φ_k                            (every gain row on the training grid)
//! ```
//!
//! Ḡ is the mean of the training gains, φ_k their leading POD modes (orthonormal in the
//! trapezoidal L² of the rows) and s a fixed scale. The modes are functions on the training
//! grid that hold every jump of the gains where the plant puts it (the family's speeds are
//! fixed, so the jump lines do not move), which a smooth trunk network cannot. On another
//! grid the rows are interpolated linearly from nodes on the same side of their jump.

use std::path::Path;

use backstep_nm::{Gains, SystemConfig};
use safetensors::SafeTensors;
use serde::{Deserialize, Serialize};

use super::family::{FamilyConfig, NmFamily};
use crate::config::Activation;
use crate::error::{Error, Result};
use crate::inference::{tensor_values, Dense, Weights};
use crate::io;
use crate::linalg::matvec;
use crate::store::{weights_path, CONFIG_FILE};

/// The `format` of an n + m gain operator's `config.json`.
pub const NM_OPERATOR_FORMAT: &str = "backstep-nm-pod-deeponet/1";

/// Training settings of an n + m gain operator (`[train]` of a family file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NmTrainConfig {
    /// POD modes p kept.
    pub modes: usize,
    /// Width of the branch's hidden layers.
    pub width: usize,
    /// Activation of the hidden layers.
    pub activation: Activation,
    /// Epochs of Adam.
    pub epochs: usize,
    /// Samples per batch.
    pub batch_size: usize,
    /// Initial learning rate.
    pub learning_rate: f64,
    /// The learning rate is multiplied by `lr_gamma` every `lr_step_epochs` epochs.
    pub lr_step_epochs: usize,
    /// Step factor of the learning rate.
    pub lr_gamma: f64,
    /// Fraction of the data held out as the test set.
    pub test_fraction: f64,
    /// Seed of the split, the initial weights and the batches.
    pub seed: u64,
}

impl Default for NmTrainConfig {
    fn default() -> Self {
        NmTrainConfig {
            modes: 48,
            width: 128,
            activation: Activation::Silu,
            epochs: 600,
            batch_size: 64,
            learning_rate: 2e-3,
            lr_step_epochs: 150,
            lr_gamma: 0.5,
            test_fraction: 0.1,
            seed: 0,
        }
    }
}

impl NmTrainConfig {
    /// Validate the settings.
    pub fn check(&self) -> Result<()> {
        let bad = |what: String| Err(Error::Family(format!("[train] {what}")));
        if self.modes == 0 || self.width == 0 || self.epochs == 0 || self.batch_size == 0 {
            return bad("modes, width, epochs and batch_size must be ≥ 1".into());
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return bad(format!(
                "learning_rate = {}: must be > 0",
                self.learning_rate
            ));
        }
        if self.lr_step_epochs == 0 || !(self.lr_gamma > 0.0 && self.lr_gamma <= 1.0) {
            return bad("lr_step_epochs ≥ 1 and 0 < lr_gamma ≤ 1 are needed".into());
        }
        if !(self.test_fraction > 0.0 && self.test_fraction < 1.0) {
            return bad(format!(
                "test_fraction = {}: must lie in (0, 1)",
                self.test_fraction
            ));
        }
        Ok(())
    }
}

/// What training recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NmTrainSummary {
    /// Wall time of training, seconds.
    pub seconds: f64,
    /// Mean squared error of the scaled coefficients on the training set, last epoch.
    pub final_train_loss: f64,
    /// The same on the test set.
    pub final_test_loss: f64,
    /// Fraction of the training gains' energy (about the mean) outside the kept modes.
    pub pod_residual: f64,
    /// Training samples.
    pub train_samples: usize,
    /// Test samples.
    pub test_samples: usize,
    /// Trainable parameters of the branch.
    pub parameters: usize,
}

/// `config.json` of an n + m gain operator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NmOperatorInfo {
    /// [`NM_OPERATOR_FORMAT`].
    pub format: String,
    /// The family's base `[system]`.
    pub system: SystemConfig,
    /// The family's box and design.
    pub family: FamilyConfig,
    /// Intervals of the training grid.
    pub n: usize,
    /// The training settings.
    pub train: NmTrainConfig,
    /// The scale s of the coefficients.
    pub coef_scale: f64,
    /// What training recorded.
    pub summary: NmTrainSummary,
}

impl NmOperatorInfo {
    /// Read `config.json` of `dir`; a folder of another kind of model is named as such.
    pub fn load(dir: &Path) -> Result<Self> {
        let path = dir.join(CONFIG_FILE);
        let bytes = io::read_model_file(&path)?;
        let value: serde_json::Value =
            serde_json::from_slice(&bytes).map_err(|e| Error::corrupt(&path, e.to_string()))?;
        let format = value.get("format").and_then(|f| f.as_str()).unwrap_or("");
        if format != NM_OPERATOR_FORMAT {
            return Err(Error::WrongKind {
                path: dir.to_path_buf(),
                holds: if format.is_empty() {
                    "a 2×2 kernel operator"
                } else {
                    "a model of another format"
                },
                needs: "an n + m gain operator (backstep train --config FAMILY.toml)",
            });
        }
        serde_json::from_value(value).map_err(|e| Error::corrupt(&path, e.to_string()))
    }
}

/// Linear interpolation of one gain row from the training grid onto another, from nodes on
/// the same side of the row's jump: point j takes `w_a·G[a] + w_b·G[b]`.
#[derive(Debug, Clone)]
struct Restriction {
    /// (a, w_a, b, w_b) per target point, per row, rows one after the other.
    taps: Vec<(usize, f64, usize, f64)>,
}

impl Restriction {
    fn new(jumps: &[Option<f64>], n_train: usize, n: usize) -> Self {
        let mut taps = Vec::with_capacity(jumps.len() * (n + 1));
        for (row, jump) in jumps.iter().enumerate() {
            let base = row * (n_train + 1);
            for j in 0..=n {
                let t = j as f64 * n_train as f64 / n as f64;
                let nearest = t.round();
                if (t - nearest).abs() < 1e-9 {
                    let k = nearest as usize;
                    taps.push((base + k, 1.0, base + k, 0.0));
                    continue;
                }
                let a = t.floor() as usize;
                let b = a + 1;
                let xi = j as f64 / n as f64;
                // A jump on b itself also splits (a, b): the value at b is the one above it.
                let split = jump.filter(|&s| {
                    let (xa, xb) = (a as f64 / n_train as f64, b as f64 / n_train as f64);
                    xa < s && s <= xb
                });
                let (p, q) = match split {
                    // ξ below the jump: extrapolate from a − 1, a; on or above: from b, b + 1
                    // (a point on the line takes the diagonal's side, as the solver does).
                    Some(s) if xi < s && a >= 1 => (a - 1, a),
                    Some(s) if xi >= s && b < n_train => (b, b + 1),
                    _ => (a, b),
                };
                let f = t - p as f64;
                taps.push((base + p, 1.0 - f, base + q, f));
            }
        }
        Restriction { taps }
    }

    fn apply(&self, from: &[f64], to: &mut [f64]) {
        for (y, &(a, wa, b, wb)) in to.iter_mut().zip(&self.taps) {
            *y = wa * from[a] + wb * from[b];
        }
    }
}

/// The trained gain operator of an n + m family, evaluated in plain Rust.
#[derive(Debug, Clone)]
pub struct NmGainOperator {
    info: NmOperatorInfo,
    family: NmFamily,
    layers: [Dense; 3],
    /// Ḡ on the training grid, `[rows][n + 1]`.
    mean: Vec<f64>,
    /// φ_k on the training grid, `[rows·(n + 1)][p]`.
    basis: Vec<f64>,
    /// Ḡ and s·φ on the grid of the last [`Self::gains`] call, with its N.
    grid: Option<(usize, Vec<f64>, Vec<f64>)>,
    z: Vec<f64>,
    hidden: [Vec<f64>; 2],
    c: Vec<f64>,
}

impl NmGainOperator {
    /// Load the operator in `dir`.
    pub fn load(dir: &Path) -> Result<Self> {
        let info = NmOperatorInfo::load(dir)?;
        let path = weights_path(dir);
        let bytes = io::read_model_file(&path)?;
        Self::from_parts(info, &bytes).map_err(|reason| match reason {
            Error::Family(r) => Error::corrupt(&path, r),
            other => other,
        })
    }

    /// Build from `config.json` and the bytes of `model.safetensors`.
    pub fn from_parts(info: NmOperatorInfo, bytes: &[u8]) -> Result<Self> {
        let family = NmFamily::new(info.system.clone(), info.family.clone())?;
        let st = SafeTensors::deserialize(bytes)
            .map_err(|e| Error::Family(format!("not safetensors: {e}")))?;
        let get = |name: &str, shape: &[usize]| -> Result<Vec<f64>> {
            let view = st.tensor(name).map_err(|_| {
                Error::Family(format!(
                    "missing tensor {name} (restore the config.json saved with the weights)"
                ))
            })?;
            if view.shape() != shape {
                return Err(Error::Family(format!(
                    "tensor {name} has shape {:?}, but config.json gives {shape:?} (restore the config.json saved with the weights)",
                    view.shape()
                )));
            }
            tensor_values(name, &view).map_err(Error::Family)
        };
        let (p_in, w, p) = (family.len(), info.train.width, info.train.modes);
        let d = family.rows() * (info.n + 1);
        let dense = |k: usize, n_in: usize, n_out: usize| {
            Ok::<_, Error>(Dense {
                n_in,
                n_out,
                w: Weights::new(get(&format!("layer{k}.weight"), &[n_out, n_in])?),
                b: get(&format!("layer{k}.bias"), &[n_out])?,
            })
        };
        let layers = [dense(0, p_in, w)?, dense(1, w, w)?, dense(2, w, p)?];
        let mean = get("mean", &[d])?;
        let basis = get("basis", &[d, p])?;
        if !(info.coef_scale.is_finite() && info.coef_scale > 0.0) {
            return Err(Error::Family(format!(
                "coef_scale = {} in config.json: must be > 0",
                info.coef_scale
            )));
        }
        Ok(NmGainOperator {
            family,
            layers,
            mean,
            basis,
            grid: None,
            z: vec![0.0; p_in],
            hidden: [vec![0.0; w], vec![0.0; w]],
            c: vec![0.0; p],
            info,
        })
    }

    /// `config.json`.
    pub fn info(&self) -> &NmOperatorInfo {
        &self.info
    }

    /// The family it was trained on.
    pub fn family(&self) -> &NmFamily {
        &self.family
    }

    /// Ḡ and s·φ on N intervals (restricted from the training grid once per N).
    fn prepare(&mut self, n: usize) {
        if self.grid.as_ref().is_some_and(|(g, _, _)| *g == n) {
            return;
        }
        let (nt, p) = (self.info.n, self.info.train.modes);
        let rows = self.family.rows();
        let r = Restriction::new(&self.family.jumps(), nt, n);
        let mut mean = vec![0.0; rows * (n + 1)];
        r.apply(&self.mean, &mut mean);
        let mut basis = vec![0.0; rows * (n + 1) * p];
        let mut col_train = vec![0.0; rows * (nt + 1)];
        let mut col = vec![0.0; rows * (n + 1)];
        for k in 0..p {
            for (d, v) in col_train.iter_mut().enumerate() {
                *v = self.basis[d * p + k] * self.info.coef_scale;
            }
            r.apply(&col_train, &mut col);
            for (d, v) in col.iter().enumerate() {
                basis[d * p + k] = *v;
            }
        }
        self.grid = Some((n, mean, basis));
    }

    /// The gains of member θ on N intervals. Errors: θ of the wrong length or not finite,
    /// N < 4. θ outside the training box is evaluated (see [`NmFamily::contains`]).
    pub fn gains(&mut self, theta: &[f64], n: usize) -> Result<Gains> {
        let mut out = Gains::zeros(self.family.n(), self.family.m(), n);
        self.gains_into(theta, &mut out)?;
        Ok(out)
    }

    /// [`Self::gains`] into `out` (its N is the grid).
    pub fn gains_into(&mut self, theta: &[f64], out: &mut Gains) -> Result<()> {
        let (fam, n) = (&self.family, out.intervals);
        if theta.len() != fam.len() || theta.iter().any(|t| !t.is_finite()) {
            return Err(Error::Family(format!(
                "θ must be {} finite multipliers ({}), got {theta:?}",
                fam.len(),
                fam.names().join(", ")
            )));
        }
        if n < 4 || out.n != fam.n() || out.m != fam.m() {
            return Err(Error::Family(format!(
                "gains of {} + {} states on N ≥ 4 intervals are needed, got {} + {} on N = {n}",
                fam.n(),
                fam.m(),
                out.n,
                out.m
            )));
        }
        let c = &self.info.family;
        for (z, t) in self.z.iter_mut().zip(theta) {
            *z = (2.0 * t - c.low - c.high) / (c.high - c.low);
        }
        let act = Some(self.info.train.activation);
        let [h0, h1] = &mut self.hidden;
        self.layers[0].apply(&self.z, h0, act);
        self.layers[1].apply(h0, h1, act);
        self.layers[2].apply(h1, &mut self.c, None);
        self.prepare(n);
        let (_, mean, basis) = self.grid.as_ref().expect("prepared");
        let p = self.info.train.modes;
        for (r, row) in out.rows_mut().enumerate() {
            let at = r * (n + 1);
            matvec(&basis[at * p..(at + n + 1) * p], p, &self.c, row);
            row.iter_mut()
                .zip(&mean[at..at + n + 1])
                .for_each(|(g, m)| *g += m);
        }
        Ok(())
    }
}

/// Relative L² error of gains ĝ against g, every row stacked, trapezoidal weights in ξ.
pub fn gains_error(approx: &Gains, exact: &Gains) -> f64 {
    let w = backstep::grid::trapezoid_weights(exact.intervals);
    let (mut num, mut den) = (0.0, 0.0);
    for (a, e) in approx.rows().zip(exact.rows()) {
        for ((a, e), w) in a.iter().zip(e).zip(&w) {
            num += w * (a - e) * (a - e);
            den += w * e * e;
        }
    }
    if den > 0.0 {
        (num / den).sqrt()
    } else {
        num.sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a grid that divides the training grid the restriction picks nodes; elsewhere a
    /// function with a jump at s is interpolated exactly when it is linear on each side.
    #[test]
    fn restriction_keeps_each_side_of_the_jump() {
        let (nt, n, s) = (12, 7, 0.4);
        let f = |x: f64| if x < s { 1.0 + 2.0 * x } else { -3.0 + 0.5 * x };
        let from: Vec<f64> = (0..=nt).map(|k| f(k as f64 / nt as f64)).collect();
        let mut to = vec![0.0; n + 1];
        Restriction::new(&[Some(s)], nt, n).apply(&from, &mut to);
        for (j, v) in to.iter().enumerate() {
            let x = j as f64 / n as f64;
            assert!((v - f(x)).abs() < 1e-12, "ξ = {x}: {v} vs {}", f(x));
        }
        let mut coarse = vec![0.0; 4 + 1];
        Restriction::new(&[None], nt, 4).apply(&from, &mut coarse);
        for (j, v) in coarse.iter().enumerate() {
            assert_eq!(*v, from[3 * j]);
        }
    }
}
