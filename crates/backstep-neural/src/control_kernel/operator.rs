//! [`NeuralControlKernel`]: the saved control-kernel operator evaluated in plain Rust (module
//! docs of [`crate::control_kernel`]), behind [`ControlKernelSource`].
//!
//! A model folder holds `config.json` ([`ControlKernelInfo`]) and `model.safetensors`: the
//! branch's three dense layers `layer{0,1,2}.weight` `[out, in]` and `.bias` `[out]` (F32 or
//! F64), and the POD modes `basis` `[p, n + 1]` (F64) on the training grid, read at other
//! grids by linear interpolation.

use std::path::Path;

use backstep::kernel::ControlKernelSource;
use safetensors::SafeTensors;
use serde::{Deserialize, Serialize};

use super::data::ControlKernelConfig;
use crate::error::{Error, Result};
use crate::inference::{tensor_values, Dense, Weights};
use crate::io;
use crate::linalg::matvec;
use crate::store::{check_dir, weights_path, CONFIG_FILE};

/// The `format` of a control-kernel model's `config.json`.
pub const CONTROL_KERNEL_FORMAT: &str = "backstep-control-kernel/1";

/// What training reports (in `config.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlKernelSummary {
    /// Wall time of the training, seconds.
    pub seconds: f64,
    /// Mean training loss of the last epoch.
    pub final_train_loss: f64,
    /// Test loss after the last epoch.
    pub final_test_loss: f64,
    /// Share of the training shapes' energy outside the p POD modes.
    pub pod_residual: f64,
    /// Training samples.
    pub train_samples: usize,
    /// Test samples.
    pub test_samples: usize,
    /// Trainable parameters of the branch.
    pub parameters: usize,
}

/// `config.json` of a control-kernel model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlKernelInfo {
    /// [`CONTROL_KERNEL_FORMAT`].
    pub format: String,
    /// The data, network and training settings.
    pub config: ControlKernelConfig,
    /// The largest max |θ| of the training set: beyond it the operator extrapolates.
    pub theta_max: f64,
    /// The largest RMS r of θ at the sensors over the training set: the branch reads
    /// r/r_scale.
    pub r_scale: f64,
    /// Training report.
    pub summary: ControlKernelSummary,
}

impl ControlKernelInfo {
    /// Read and validate `config.json` in `dir`.
    pub fn load(dir: &Path) -> Result<Self> {
        check_dir(dir)?;
        let path = dir.join(CONFIG_FILE);
        let bytes = io::read_model_file(&path)?;
        crate::store::check_kind(&path, &bytes, CONTROL_KERNEL_FORMAT)?;
        let info: Self = serde_json::from_slice(&bytes).map_err(|e| {
            Error::corrupt(
                &path,
                format!("not the config.json of a control-kernel operator: {e}"),
            )
        })?;
        if info.format != CONTROL_KERNEL_FORMAT {
            return Err(Error::corrupt(
                &path,
                format!(
                    "format {:?}, expected {CONTROL_KERNEL_FORMAT:?}",
                    info.format
                ),
            ));
        }
        let ok = info.config.check().is_ok()
            && info.theta_max.is_finite()
            && info.theta_max > 0.0
            && info.r_scale.is_finite()
            && info.r_scale > 0.0;
        if !ok {
            return Err(Error::corrupt(&path, "settings out of range"));
        }
        Ok(info)
    }
}

/// Linear interpolation of the grid x_j = j/n at x ∈ [0, 1]: (j, t) with the value
/// (1 − t) f_j + t f_{j+1}.
fn bracket(n: usize, x: f64) -> (usize, f64) {
    let p = (x * n as f64).clamp(0.0, n as f64);
    let j = (p.floor() as usize).min(n - 1);
    (j, p - j as f64)
}

/// The sensor values θ(s_i), s_i = i/(S − 1), of θ on its grid by linear interpolation.
pub(crate) fn sensor_values(theta: &[f64], sensors: usize, out: &mut [f64]) {
    let n = theta.len() - 1;
    for (i, o) in out[..sensors].iter_mut().enumerate() {
        let (j, t) = bracket(n, i as f64 / (sensors - 1) as f64);
        *o = (1.0 - t) * theta[j] + t * theta[j + 1];
    }
}

/// The branch input (u_1..u_S, r/r_scale) from the sensor values in `input[..S]`, in place;
/// returns r, the trapezoidal RMS of the sensor values (0 for θ ≡ 0, when `input` is left
/// zero).
pub(crate) fn branch_input(input: &mut [f64], sensors: usize, r_scale: f64) -> f64 {
    let h = 1.0 / (sensors - 1) as f64;
    let v = &input[..sensors];
    let sum: f64 = v.iter().map(|x| x * x).sum::<f64>()
        - 0.5 * (v[0] * v[0] + v[sensors - 1] * v[sensors - 1]);
    let r = (h * sum).max(0.0).sqrt();
    if r > 0.0 {
        input[..sensors].iter_mut().for_each(|x| *x /= r);
    }
    input[sensors] = r / r_scale;
    r
}

/// The POD modes on the grid x_j = j/n as rows `[n + 1][p]`, interpolated from the training
/// grid.
fn modes_on(basis: &[f64], p: usize, n_train: usize, n: usize) -> Vec<f64> {
    let mut rows = vec![0.0; (n + 1) * p];
    for j in 0..=n {
        let (l, t) = bracket(n_train, j as f64 / n as f64);
        for k in 0..p {
            let mode = &basis[k * (n_train + 1)..(k + 1) * (n_train + 1)];
            rows[j * p + k] = (1.0 - t) * mode[l] + t * mode[l + 1];
        }
    }
    rows
}

/// The trained control-kernel operator on the grid x_j = j/N.
#[derive(Debug, Clone)]
pub struct NeuralControlKernel {
    info: ControlKernelInfo,
    layers: [Dense; 3],
    /// POD modes on the training grid, `[p][n_train + 1]`.
    basis: Vec<f64>,
    n: usize,
    /// The modes on the grid, `[N + 1][p]`.
    modes: Vec<f64>,
    /// The modes on a coarse check grid, `[N_c + 1][p]`.
    coarse: Option<(usize, Vec<f64>)>,
    /// Branch input, hidden layers, outputs (c_1..c_p, ℓ).
    input: Vec<f64>,
    hidden: [Vec<f64>; 2],
    out: Vec<f64>,
    /// (r/μ) e^ℓ of the last evaluation.
    scale: f64,
}

impl NeuralControlKernel {
    /// Load the model in `dir` for speed μ on N intervals. Fails if the model was trained
    /// for another μ, or its files are missing or do not match each other.
    pub fn load(dir: &Path, mu: f64, n: usize) -> Result<Self> {
        let info = ControlKernelInfo::load(dir)?;
        let path = weights_path(dir);
        let bytes = io::read_model_file(&path)?;
        let net =
            Self::from_parts(info, &bytes, n).map_err(|reason| Error::corrupt(&path, reason))?;
        let trained = net.info.config.mu;
        if (trained - mu).abs() > 1e-12 * trained.abs().max(1.0) {
            return Err(Error::PlantMismatch {
                name: "mu",
                trained,
                requested: mu,
            });
        }
        Ok(net)
    }

    /// Build from the model info and the bytes of its safetensors file.
    pub fn from_parts(
        info: ControlKernelInfo,
        bytes: &[u8],
        n: usize,
    ) -> std::result::Result<Self, String> {
        backstep::grid::check_n(n).map_err(|e| e.to_string())?;
        let st = SafeTensors::deserialize(bytes).map_err(|e| format!("not safetensors: {e}"))?;
        let get = |name: &str, shape: &[usize]| -> std::result::Result<Vec<f64>, String> {
            let view = st.tensor(name).map_err(|_| {
                format!("missing tensor {name} (restore the config.json saved with the weights)")
            })?;
            if view.shape() != shape {
                return Err(format!(
                    "tensor {name} has shape {:?}, but config.json gives {shape:?} (restore the config.json saved with the weights)",
                    view.shape()
                ));
            }
            tensor_values(name, &view)
        };
        let c = &info.config;
        let (s, w, p) = (c.sensors, c.width, c.modes);
        let dense = |k: usize, n_in: usize, n_out: usize| {
            Ok::<_, String>(Dense {
                n_in,
                n_out,
                w: Weights::new(get(&format!("layer{k}.weight"), &[n_out, n_in])?),
                b: get(&format!("layer{k}.bias"), &[n_out])?,
            })
        };
        let layers = [dense(0, s + 1, w)?, dense(1, w, w)?, dense(2, w, p + 1)?];
        let basis = get("basis", &[p, c.n + 1])?;
        Ok(Self {
            modes: modes_on(&basis, p, c.n, n),
            basis,
            n,
            coarse: None,
            layers,
            input: vec![0.0; s + 1],
            hidden: [vec![0.0; w], vec![0.0; w]],
            out: vec![0.0; p + 1],
            scale: 0.0,
            info,
        })
    }

    /// The model's `config.json`.
    pub fn info(&self) -> &ControlKernelInfo {
        &self.info
    }

    /// Evaluate the branch at θ (on the grid of N intervals); [`Self::write`] then gives g.
    fn evaluate(&mut self, theta: &[f64]) -> Result<()> {
        if theta.len() != self.n + 1 {
            return Err(Error::GridMismatch {
                expected: self.n,
                got: theta.len().saturating_sub(1),
            });
        }
        if let Some(j) = theta.iter().position(|v| !v.is_finite()) {
            return Err(backstep::Error::InvalidParameter {
                name: format!("theta[{j}]"),
                value: theta[j],
                reason: "the control kernel needs finite θ",
            }
            .into());
        }
        let c = &self.info.config;
        sensor_values(theta, c.sensors, &mut self.input);
        let r = branch_input(&mut self.input, c.sensors, self.info.r_scale);
        if r == 0.0 {
            self.scale = 0.0;
            return Ok(());
        }
        let act = Some(c.activation);
        let [h0, h1] = &mut self.hidden;
        self.layers[0].apply(&self.input, h0, act);
        self.layers[1].apply(h0, h1, act);
        self.layers[2].apply(h1, &mut self.out, None);
        let p = c.modes;
        self.scale = r / c.mu * self.out[p].exp();
        Ok(())
    }

    /// g at the points whose mode rows are `modes` (`[len][p]`), from the last evaluation.
    fn write(&self, modes: &[f64], g: &mut [f64]) {
        let p = self.info.config.modes;
        if self.scale == 0.0 {
            g.fill(0.0);
            return;
        }
        matvec(modes, p, &self.out[..p], g);
        g.iter_mut().for_each(|v| *v *= self.scale);
    }

    /// Keep the modes on a coarse grid of N_c intervals for [`Self::coarse_kernel`].
    pub fn prepare_coarse(&mut self, n_c: usize) -> Result<()> {
        backstep::grid::check_n(n_c)?;
        let c = &self.info.config;
        self.coarse = Some((n_c, modes_on(&self.basis, c.modes, c.n, n_c)));
        Ok(())
    }

    /// The last evaluation's g at the N_c + 1 coarse points (after [`Self::prepare_coarse`]).
    pub fn coarse_kernel(&self, g: &mut [f64]) {
        let (_, modes) = self.coarse.as_ref().expect("prepare_coarse first");
        self.write(modes, g);
    }
}

impl ControlKernelSource for NeuralControlKernel {
    fn name(&self) -> &str {
        "neural"
    }

    fn n(&self) -> usize {
        self.n
    }

    fn control_kernel(&mut self, theta: &[f64], g: &mut [f64]) -> backstep::Result<()> {
        self.evaluate(theta)?;
        backstep::grid::check_grid_len(self.n, &[("g", g)])?;
        self.write(&self.modes, g);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The RMS is the trapezoid rule's, and θ ≡ 0 leaves the input at zero.
    #[test]
    fn branch_input_normalises_by_the_trapezoidal_rms() {
        let mut v = vec![2.0, 2.0, 2.0, 0.0];
        assert_eq!(branch_input(&mut v, 3, 4.0), 2.0);
        assert_eq!(v, [1.0, 1.0, 1.0, 0.5]);
        let mut z = vec![0.0; 4];
        assert_eq!(branch_input(&mut z, 3, 4.0), 0.0);
        assert_eq!(z, [0.0; 4]);
    }

    /// Sensor values and mode rows interpolate linearly and hit nodes exactly.
    #[test]
    fn interpolation_is_exact_for_lines() {
        let theta: Vec<f64> = (0..=10).map(|j| 3.0 * j as f64 / 10.0 - 1.0).collect();
        let mut out = vec![0.0; 7];
        sensor_values(&theta, 7, &mut out);
        for (i, o) in out.iter().enumerate() {
            assert!((o - (3.0 * i as f64 / 6.0 - 1.0)).abs() < 1e-14);
        }
        let basis: Vec<f64> = (0..=4).map(|j| j as f64).collect();
        let rows = modes_on(&basis, 1, 4, 8);
        assert_eq!(rows, [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0]);
    }
}
