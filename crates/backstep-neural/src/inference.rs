//! Plain-Rust forward pass of a saved DeepONet: weights copied once into row-major `f64`
//! buffers, no burn and no allocation in the hot path (`docs/neural-operator.md`, "Inference").
//!
//! The layer equations are those of the burn module (`model`, feature `train`): y = act(W x + b) with W stored
//! `[out][in]` (burn stores Linear weights as `[in, out]`; they are transposed on load), and
//! valid cross-correlations for the conv layers (`[out][in][k]`, `[out][in][kh][kw]`).

use std::collections::HashMap;
use std::path::Path;

use safetensors::{Dtype, SafeTensors};

use crate::config::{Activation, BranchKind, ModelInfo};
use crate::error::{Error, Result};
use crate::io;
use crate::linalg::{dot, matvec};
use crate::store::weights_path;
use backstep::Theta;

/// The weights of a dense layer, row-major `[n_out][n_in]`: f32 when every entry is an f32
/// (as trained; half the memory traffic, widened exactly on use), else f64.
#[derive(Debug, Clone)]
pub(crate) enum Weights {
    Single(Vec<f32>),
    Double(Vec<f64>),
}

impl Weights {
    pub(crate) fn new(w: Vec<f64>) -> Self {
        if w.iter().all(|&v| (v as f32) as f64 == v) {
            Weights::Single(w.into_iter().map(|v| v as f32).collect())
        } else {
            Weights::Double(w)
        }
    }
}

/// A dense layer y = W x + b (activations in f64).
#[derive(Debug, Clone)]
pub(crate) struct Dense {
    pub(crate) n_in: usize,
    pub(crate) n_out: usize,
    pub(crate) w: Weights,
    pub(crate) b: Vec<f64>,
}

impl Dense {
    #[inline]
    pub(crate) fn apply(&self, x: &[f64], y: &mut [f64], act: Option<Activation>) {
        let y = &mut y[..self.n_out];
        match &self.w {
            Weights::Single(w) => matvec(w, self.n_in, x, y),
            Weights::Double(w) => matvec(w, self.n_in, x, y),
        }
        y.iter_mut().zip(&self.b).for_each(|(y_o, b_o)| *y_o += b_o);
        if let Some(a) = act {
            a.apply(y);
        }
    }
}

/// The entries of the F32 or F64 tensor `name` as f64; other types and non-finite entries
/// are errors.
pub(crate) fn tensor_values(
    name: &str,
    view: &safetensors::tensor::TensorView<'_>,
) -> std::result::Result<Vec<f64>, String> {
    let data: Vec<f64> = match view.dtype() {
        Dtype::F32 => view
            .data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")) as f64)
            .collect(),
        Dtype::F64 => view
            .data()
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect(),
        d => return Err(format!("tensor {name} has unsupported dtype {d:?}")),
    };
    if data.iter().any(|v| !v.is_finite()) {
        return Err(format!("tensor {name} has non-finite entries"));
    }
    Ok(data)
}

/// A valid, stride-1 cross-correlation with a 3-wide (1-D) or 3×3 (2-D) kernel.
#[derive(Debug, Clone)]
struct Conv {
    c_in: usize,
    c_out: usize,
    /// `[c_out][c_in][3]` or `[c_out][c_in][3][3]`.
    w: Vec<f64>,
    b: Vec<f64>,
}

impl Conv {
    /// 1-D: x `[c_in][len]` → y `[c_out][len − 2]`.
    fn apply_1d(&self, x: &[f64], len: usize, y: &mut [f64], act: Activation) {
        let out_len = len - 2;
        for o in 0..self.c_out {
            for l in 0..out_len {
                let mut s = self.b[o];
                for i in 0..self.c_in {
                    let w = &self.w[(o * self.c_in + i) * 3..][..3];
                    let xr = &x[i * len + l..][..3];
                    s += w[0] * xr[0] + w[1] * xr[1] + w[2] * xr[2];
                }
                y[o * out_len + l] = act.eval(s);
            }
        }
    }

    /// 2-D: x `[c_in][side][side]` → y `[c_out][side − 2][side − 2]`.
    fn apply_2d(&self, x: &[f64], side: usize, y: &mut [f64], act: Activation) {
        let out = side - 2;
        for o in 0..self.c_out {
            for r in 0..out {
                for c in 0..out {
                    let mut s = self.b[o];
                    for i in 0..self.c_in {
                        let w = &self.w[(o * self.c_in + i) * 9..][..9];
                        let xb = &x[i * side * side..];
                        for kr in 0..3 {
                            let xr = &xb[(r + kr) * side + c..][..3];
                            s += w[kr * 3] * xr[0] + w[kr * 3 + 1] * xr[1] + w[kr * 3 + 2] * xr[2];
                        }
                    }
                    y[(o * out + r) * out + c] = act.eval(s);
                }
            }
        }
    }
}

#[derive(Debug, Clone)]
enum BranchNet {
    Mlp(Vec<Dense>),
    Conv1d([Conv; 2], Vec<Dense>),
    Conv2d([Conv; 2], Vec<Dense>),
}

/// Work buffers of the forward pass (two ping-pong vectors sized for the widest layer, the raw
/// branch outputs, and the head's features or the trunk features with their constant).
#[derive(Debug, Clone)]
pub struct Scratch {
    a: Vec<f64>,
    b: Vec<f64>,
    raw: Vec<f64>,
    feat: Vec<f64>,
}

/// The least-squares head of a model folder (`head.safetensors`, `docs/neural-operator.md`,
/// "Least-squares head"): the branch's last layer replaced by u = W (h1, h2, m/m̄, 1), and
/// per kernel r basis functions f_k(x, ξ) = Σ_j [t(x, ξ), 1]_j B_jk.
#[derive(Debug, Clone)]
struct Head {
    /// Modes r per kernel.
    modes: usize,
    /// u = W φ + w₀ for φ = (h1, h2, m/m̄): 2r coefficients and the two log-sizes.
    weight: Dense,
    /// B^α, B^β, row-major `[p + 1][r]`.
    alpha_basis: Vec<f64>,
    beta_basis: Vec<f64>,
}

/// File of the least-squares head inside a model folder.
pub const HEAD_FILE: &str = "head.safetensors";

/// A trained DeepONet evaluated in plain Rust.
#[derive(Debug, Clone)]
pub struct PlainDeepOnet {
    info: ModelInfo,
    branch: BranchNet,
    trunk: Vec<Dense>,
    bias: [f64; 2],
    head: Option<Head>,
    scratch_len: usize,
}

impl PlainDeepOnet {
    /// Load `config.json` and `model.safetensors` from a model folder.
    pub fn load(dir: &Path) -> Result<Self> {
        let info = ModelInfo::load(dir)?;
        let path = weights_path(dir);
        let bytes = io::read_model_file(&path)?;
        let mut net =
            Self::from_safetensors(info, &bytes).map_err(|reason| Error::corrupt(&path, reason))?;
        if let Some(head) = &net.info.head {
            let path = dir.join(HEAD_FILE);
            let bytes = io::read_model_file(&path)?;
            let modes = head.modes;
            net.set_head(modes, &bytes)
                .map_err(|reason| Error::corrupt(&path, reason))?;
        }
        Ok(net)
    }

    /// Use the least-squares head in the safetensors `bytes` (tensors `weight`
    /// `[2 bw + 5, 2r + 2]` with the constant's row last, `alpha_basis` and `beta_basis`
    /// `[p + 1, r]`, all F64). Only MLP branches have one.
    pub fn set_head(&mut self, modes: usize, bytes: &[u8]) -> std::result::Result<(), String> {
        let BranchNet::Mlp(_) = self.branch else {
            return Err("a least-squares head needs an MLP branch".into());
        };
        let (bw, p) = (self.info.model.branch_width, self.basis());
        if modes == 0 || modes > p + 1 {
            return Err(format!(
                "head modes {modes} must be between 1 and p + 1 = {}",
                p + 1
            ));
        }
        let st = SafeTensors::deserialize(bytes).map_err(|e| format!("not safetensors: {e}"))?;
        let get = |name: &str, shape: &[usize]| -> std::result::Result<Vec<f64>, String> {
            let view = st
                .tensor(name)
                .map_err(|_| format!("missing tensor {name}"))?;
            if view.dtype() != Dtype::F64 || view.shape() != shape {
                return Err(format!(
                    "tensor {name}: expected F64 {shape:?}, found {:?} {:?}",
                    view.dtype(),
                    view.shape()
                ));
            }
            let data: Vec<f64> = view
                .data()
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
                .collect();
            if data.iter().any(|v| !v.is_finite()) {
                return Err(format!("tensor {name} has non-finite entries"));
            }
            Ok(data)
        };
        let (n_in, n_out) = (2 * bw + 4, 2 * modes + 2);
        let w_in_out = get("weight", &[n_in + 1, n_out])?;
        let mut w = vec![0.0; n_in * n_out];
        for i in 0..n_in {
            for o in 0..n_out {
                w[o * n_in + i] = w_in_out[i * n_out + o];
            }
        }
        self.head = Some(Head {
            modes,
            weight: Dense {
                n_in,
                n_out,
                w: Weights::Double(w),
                b: w_in_out[n_in * n_out..].to_vec(),
            },
            alpha_basis: get("alpha_basis", &[p + 1, modes])?,
            beta_basis: get("beta_basis", &[p + 1, modes])?,
        });
        self.scratch_len = self.scratch_len.max(n_in + 1).max(n_out);
        Ok(())
    }

    /// Build from the model info and the bytes of a safetensors file saved by burn.
    ///
    /// Every tensor the network needs must be present with the shape `info.model` implies
    /// and finite entries (F32 or F64); the error is a plain message ([`PlainDeepOnet::load`]
    /// puts the path in front).
    pub fn from_safetensors(info: ModelInfo, bytes: &[u8]) -> std::result::Result<Self, String> {
        info.validate().map_err(|e| e.to_string())?;
        let st = SafeTensors::deserialize(bytes).map_err(|e| format!("not safetensors: {e}"))?;
        // Drop enum-variant segments (e.g. `branch.Mlp.0.weight` → `branch.0.weight`).
        let variants = ["Mlp", "Conv1d", "Conv2d"];
        let mut tensors: HashMap<String, (Vec<usize>, Vec<f64>)> = HashMap::new();
        for (name, view) in st.tensors() {
            let key: Vec<&str> = name.split('.').filter(|s| !variants.contains(s)).collect();
            let data = tensor_values(&name, &view)?;
            tensors.insert(key.join("."), (view.shape().to_vec(), data));
        }
        let get = |name: &str, shape: &[usize]| -> std::result::Result<Vec<f64>, String> {
            let (s, d) = tensors
                .get(name)
                .ok_or_else(|| {
                    format!("missing tensor {name} (the network structure of config.json does not match the weights: restore the config.json saved with them)")
                })?;
            if s != shape {
                return Err(format!(
                    "tensor {name} has shape {s:?}, but the network sizes of config.json give {shape:?}: config.json and the weights disagree (restore the config.json saved with them)"
                ));
            }
            Ok(d.clone())
        };
        let dense =
            |prefix: &str, n_in: usize, n_out: usize| -> std::result::Result<Dense, String> {
                let w_in_out = get(&format!("{prefix}.weight"), &[n_in, n_out])?;
                let b = get(&format!("{prefix}.bias"), &[n_out])?;
                let mut w = vec![0.0; n_in * n_out];
                for i in 0..n_in {
                    for o in 0..n_out {
                        w[o * n_in + i] = w_in_out[i * n_out + o];
                    }
                }
                Ok(Dense {
                    n_in,
                    n_out,
                    w: Weights::new(w),
                    b,
                })
            };
        let c = &info.model;
        let p2 = c.branch_outputs();
        let conv = |prefix: &str, c_in: usize, c_out: usize, two_d: bool| {
            let shape: Vec<usize> = if two_d {
                vec![c_out, c_in, 3, 3]
            } else {
                vec![c_out, c_in, 3]
            };
            Ok::<_, String>(Conv {
                c_in,
                c_out,
                w: get(&format!("{prefix}.weight"), &shape)?,
                b: get(&format!("{prefix}.bias"), &[c_out])?,
            })
        };
        let (cw, bw) = (c.conv_channels, c.branch_width);
        let branch = match c.branch {
            BranchKind::Mlp => BranchNet::Mlp(vec![
                dense("branch.0", 4, bw)?,
                dense("branch.1", bw, bw)?,
                dense("branch.2", bw, p2)?,
            ]),
            kind => {
                let two_d = kind == BranchKind::Conv2d;
                let convs = [
                    conv("branch.conv.0", 4, cw, two_d)?,
                    conv("branch.conv.1", cw, cw, two_d)?,
                ];
                let linear = vec![
                    dense("branch.linear.0", c.conv_flat(), bw)?,
                    dense("branch.linear.1", bw, p2)?,
                ];
                if two_d {
                    BranchNet::Conv2d(convs, linear)
                } else {
                    BranchNet::Conv1d(convs, linear)
                }
            }
        };
        let tw = c.trunk_width;
        let trunk = vec![
            dense("trunk.0", 2, tw)?,
            dense("trunk.1", tw, tw)?,
            dense("trunk.2", tw, c.basis)?,
        ];
        let bias = get("bias", &[2])?;
        // The widest layer input or output (the conv inputs are 4 or cw channels × the
        // sequence length or image area; sizes are bounded by the checked config).
        let s = c.conv_size;
        let conv_len = match c.branch {
            BranchKind::Mlp => 0,
            BranchKind::Conv1d => s,
            BranchKind::Conv2d => s * s,
        };
        let scratch_len = [bw, tw, p2, c.basis + 1, 4 * conv_len, cw * conv_len, 4]
            .into_iter()
            .max()
            .unwrap_or(4);
        Ok(Self {
            bias: [bias[0], bias[1]],
            info,
            branch,
            trunk,
            head: None,
            scratch_len,
        })
    }

    /// The saved configuration.
    pub fn info(&self) -> &ModelInfo {
        &self.info
    }

    /// Number of basis functions p.
    pub fn basis(&self) -> usize {
        self.info.model.basis
    }

    /// Work buffers sized for this network.
    pub fn scratch(&self) -> Scratch {
        Scratch {
            a: vec![0.0; self.scratch_len],
            b: vec![0.0; self.scratch_len],
            raw: vec![0.0; self.scratch_len],
            feat: vec![0.0; self.scratch_len],
        }
    }

    /// Coefficients per kernel K of the output form α̂ = Σ_k c^α_k f^α_k(x, ξ): p + 1 (the
    /// trunk features and the constant of the bias), or the head's r modes.
    pub fn coefficients(&self) -> usize {
        self.head.as_ref().map_or(self.basis() + 1, |h| h.modes)
    }

    /// Whether β uses α's features f^β = f^α (no head).
    pub fn shared_features(&self) -> bool {
        self.head.is_none()
    }

    /// The coefficients c^α (`out[..K]`) and c^β (`out[K..2K]`) for the raw parameters m,
    /// output factors m̃3 s e^{ℓ} included; `out` has length 2K.
    pub fn coefficients_into(&self, m: &Theta, scratch: &mut Scratch, out: &mut [f64]) {
        let k = self.coefficients();
        let mut raw = std::mem::take(&mut scratch.raw);
        let (sa, sb) = match &self.head {
            None => {
                let p = self.basis();
                self.branch(m, scratch, &mut raw);
                let (sa, sb) = self.output_scales(m, &raw);
                out[..p].copy_from_slice(&raw[..p]);
                out[p] = self.bias[0];
                out[k..k + p].copy_from_slice(&raw[p..2 * p]);
                out[k + p] = self.bias[1];
                (sa, sb)
            }
            Some(head) => {
                self.head_features(m, scratch);
                head.weight.apply(&scratch.feat, &mut raw, None);
                let m3 = self.info.m3_factor(m);
                out[..2 * k].copy_from_slice(&raw[..2 * k]);
                (
                    m3 * self.info.alpha_scale * raw[2 * k].exp(),
                    m3 * self.info.beta_scale * raw[2 * k + 1].exp(),
                )
            }
        };
        scratch.raw = raw;
        out[..k].iter_mut().for_each(|c| *c *= sa);
        out[k..2 * k].iter_mut().for_each(|c| *c *= sb);
    }

    /// The head's input (h1, h2, m/m̄) into `scratch.feat`.
    fn head_features(&self, m: &Theta, scratch: &mut Scratch) {
        let mut feat = std::mem::take(&mut scratch.feat);
        self.head_features_into(m, scratch, &mut feat);
        scratch.feat = feat;
    }

    /// The activations h1, h2 of an MLP branch's two hidden layers and the branch input m/m̄,
    /// into `out` (2 bw + 4 entries; nothing for other branches).
    pub(crate) fn head_features_into(&self, m: &Theta, scratch: &mut Scratch, out: &mut [f64]) {
        let BranchNet::Mlp(layers) = &self.branch else {
            return;
        };
        let act = self.info.model.activation;
        let bw = self.info.model.branch_width;
        let a = &mut scratch.a;
        a[..4].copy_from_slice(&self.info.branch_input(m));
        layers[0].apply(a, &mut out[..bw], Some(act));
        let (h1, rest) = out.split_at_mut(bw);
        layers[1].apply(h1, &mut rest[..bw], Some(act));
        rest[bw..bw + 4].copy_from_slice(&a[..4]);
    }

    /// The features f^α (`fa`, K entries) and, unless [`PlainDeepOnet::shared_features`],
    /// f^β (`fb`) at (x, ξ).
    pub fn features(&self, x: f64, xi: f64, scratch: &mut Scratch, fa: &mut [f64], fb: &mut [f64]) {
        let p = self.basis();
        let mut t = std::mem::take(&mut scratch.feat);
        self.trunk(x, xi, scratch, &mut t[..p]);
        t[p] = 1.0;
        match &self.head {
            None => fa[..=p].copy_from_slice(&t[..=p]),
            Some(head) => {
                // f_k = Σ_j t_j B_jk: B is [p + 1][r], so f = Bᵀ t.
                let r = head.modes;
                for (f, basis) in [(&mut *fa, &head.alpha_basis), (&mut *fb, &head.beta_basis)] {
                    f[..r].fill(0.0);
                    for (j, &tj) in t[..=p].iter().enumerate() {
                        let row = &basis[j * r..(j + 1) * r];
                        f[..r].iter_mut().zip(row).for_each(|(fk, b)| *fk += tj * b);
                    }
                }
            }
        }
        scratch.feat = t;
    }

    /// Branch outputs (b ∈ R^{2p}, then ℓ ∈ R² with the scale head) for the raw parameters m;
    /// `out` has length [`DeepOnetConfig::branch_outputs`](crate::config::DeepOnetConfig::branch_outputs).
    pub fn branch(&self, m: &Theta, scratch: &mut Scratch, out: &mut [f64]) {
        let act = self.info.model.activation;
        let Scratch { a, b, .. } = scratch;
        let m_scaled = self.info.branch_input(m);
        let s = self.info.model.conv_size;
        let stack = |layers: &[Dense], a: &mut Vec<f64>, b: &mut Vec<f64>, out: &mut [f64]| {
            let last = layers.len() - 1;
            for (k, layer) in layers.iter().enumerate() {
                if k == last {
                    layer.apply(a, out, None);
                } else {
                    layer.apply(a, b, Some(act));
                    std::mem::swap(a, b);
                }
            }
        };
        match &self.branch {
            BranchNet::Mlp(layers) => {
                a[..4].copy_from_slice(&m_scaled);
                stack(layers, a, b, out);
            }
            BranchNet::Conv1d(convs, linear) => {
                for (i, &mi) in m_scaled.iter().enumerate() {
                    a[i * s..(i + 1) * s].fill(mi);
                }
                convs[0].apply_1d(a, s, b, act);
                convs[1].apply_1d(b, s - 2, a, act);
                stack(linear, a, b, out);
            }
            BranchNet::Conv2d(convs, linear) => {
                for (i, &mi) in m_scaled.iter().enumerate() {
                    a[i * s * s..(i + 1) * s * s].fill(mi);
                }
                convs[0].apply_2d(a, s, b, act);
                convs[1].apply_2d(b, s - 2, a, act);
                stack(linear, a, b, out);
            }
        }
    }

    /// Trunk features t(x, ξ) ∈ R^p.
    pub fn trunk(&self, x: f64, xi: f64, scratch: &mut Scratch, out: &mut [f64]) {
        let act = self.info.model.activation;
        let Scratch { a, b, .. } = scratch;
        a[..2].copy_from_slice(&self.info.trunk_input(x, xi));
        let last = self.trunk.len() - 1;
        for (k, layer) in self.trunk.iter().enumerate() {
            if k == last {
                layer.apply(a, out, Some(act));
            } else {
                layer.apply(a, b, Some(act));
                std::mem::swap(a, b);
            }
        }
    }

    /// Output biases (b₀^α, b₀^β) before the output scales.
    pub fn bias(&self) -> [f64; 2] {
        self.bias
    }

    /// The output factors (m̃3 s_α e^{ℓ_α}, m̃3 s_β e^{ℓ_β}) for parameters `m` and their branch
    /// outputs `b`.
    pub fn output_scales(&self, m: &Theta, b: &[f64]) -> (f64, f64) {
        let m3 = self.info.m3_factor(m);
        let (sa, sb) = (m3 * self.info.alpha_scale, m3 * self.info.beta_scale);
        if self.info.model.scale_head {
            let p = self.basis();
            (sa * b[2 * p].exp(), sb * b[2 * p + 1].exp())
        } else {
            (sa, sb)
        }
    }

    /// α̂, β̂ at arbitrary points (allocates; for tests and one-off evaluations).
    pub fn eval_points(&self, m: &Theta, x: &[f64], xi: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let k = self.coefficients();
        let mut scratch = self.scratch();
        let mut c = vec![0.0; 2 * k];
        self.coefficients_into(m, &mut scratch, &mut c);
        let (mut fa, mut fb) = (vec![0.0; k], vec![0.0; k]);
        let mut alpha = Vec::with_capacity(x.len());
        let mut beta = Vec::with_capacity(x.len());
        for (&xk, &xik) in x.iter().zip(xi) {
            self.features(xk, xik, &mut scratch, &mut fa, &mut fb);
            let fb = if self.shared_features() { &fa } else { &fb };
            alpha.push(dot(&c[..k], &fa));
            beta.push(dot(&c[k..], fb));
        }
        (alpha, beta)
    }
}
