//! The DeepONet Φ_N: m ↦ (α, β) on the triangle (SPEC §4), as a burn module for training.
//!
//! ```text
//! (b, ℓ) = branch(m / m̄) ∈ R^{2p} × R²,   t = trunk(2x − 1, 2ξ − 1) ∈ R^p,   m̃3 = m3 / m̄3
//! α̂(x, ξ) = m̃3 s_α e^{ℓ_α} (Σ_k b_k t_k + b₀^α),   β̂(x, ξ) = m̃3 s_β e^{ℓ_β} (Σ_k b_{p+k} t_k + b₀^β)
//! ```
//!
//! The factor m̃3 is exact structure: α(x, x) = −m3/(λ+μ) is the only source of the Goursat
//! problem, so α and β vanish with m3 and α/m3, β/m3 are smooth in m. Without it the
//! normalised kernels flip sign across m3 = 0, a jump no smooth branch can fit.
//! The trunk is shared by both kernels (p basis functions), the branch gives 2p coefficients
//! and, with `scale_head` (the default), two log-scales ℓ (else ℓ = 0). s_α, s_β are the RMS of
//! α/m̃3, β/m̃3 over the training set (stored in the model's `config.json`). Their size spans
//! orders of magnitude over the box [−4, 4]⁴; the scale head lets the dot product fit shapes of
//! unit size while ℓ carries the magnitude.
//! Branch structures ([`BranchKind`]): an MLP on m; or m fed as a constant sequence (4
//! channels × `conv_size`) to two Conv1d layers, or as a constant image (4 channels ×
//! `conv_size` × `conv_size`) to two Conv2d layers, each followed by flatten and two linear
//! layers, as in the paper.

use burn::module::Param;
use burn::nn::conv::{Conv1d, Conv1dConfig, Conv2d, Conv2dConfig};
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Structure of the branch net.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum BranchKind {
    /// Three linear layers on m.
    #[default]
    Mlp,
    /// m as a constant 4-channel sequence: two Conv1d (kernel 3), flatten, two linear layers.
    Conv1d,
    /// m as a constant 4-channel image: two Conv2d (3×3), flatten, two linear layers.
    Conv2d,
}

/// Activation applied after every hidden layer (and the last trunk layer).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// tanh(x).
    Tanh,
    /// max(x, 0).
    Relu,
    /// x σ(x) (SiLU / swish).
    #[default]
    Silu,
}

impl Activation {
    /// Apply to a burn tensor.
    pub(crate) fn forward<const D: usize>(self, x: Tensor<D>) -> Tensor<D> {
        match self {
            Activation::Tanh => activation::tanh(x),
            Activation::Relu => activation::relu(x),
            Activation::Silu => activation::silu(x),
        }
    }

    /// Apply to one value (the plain-Rust inference path).
    #[inline]
    pub fn eval(self, x: f64) -> f64 {
        match self {
            Activation::Tanh => x.tanh(),
            Activation::Relu => x.max(0.0),
            Activation::Silu => x / (1.0 + (-x).exp()),
        }
    }
}

/// Sizes of the DeepONet. Defaults give a ~40k-parameter MLP-branch network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DeepOnetConfig {
    /// Branch structure. Default `mlp`.
    pub branch: BranchKind,
    /// Width of the branch's hidden linear layers. Default 128, at least 1.
    pub branch_width: usize,
    /// Channels of both conv layers (conv branches only). Default 16, at least 1.
    pub conv_channels: usize,
    /// Length (Conv1d) or side (Conv2d) of the constant input. Default 8, at least 5.
    pub conv_size: usize,
    /// Width of the trunk's hidden layers (the trunk has 3 linear layers). Default 128.
    pub trunk_width: usize,
    /// Number of basis functions p. Default 64, at least 1.
    pub basis: usize,
    /// Activation. Default `silu`.
    pub activation: Activation,
    /// Whether the branch also outputs the log-scales ℓ_α, ℓ_β. Default true.
    pub scale_head: bool,
}

impl Default for DeepOnetConfig {
    fn default() -> Self {
        Self {
            branch: BranchKind::Mlp,
            branch_width: 128,
            conv_channels: 16,
            conv_size: 8,
            trunk_width: 128,
            basis: 64,
            activation: Activation::Silu,
            scale_head: true,
        }
    }
}

impl DeepOnetConfig {
    /// Validate the sizes.
    pub fn check(&self) -> Result<()> {
        let at_least = |name: &'static str, v: usize, min: usize, reason: &'static str| {
            if v < min {
                Err(Error::InvalidConfig {
                    name,
                    value: v.to_string(),
                    reason,
                })
            } else {
                Ok(())
            }
        };
        at_least("branch_width", self.branch_width, 1, "must be at least 1")?;
        at_least("trunk_width", self.trunk_width, 1, "must be at least 1")?;
        at_least("basis", self.basis, 1, "must be at least 1")?;
        if self.branch != BranchKind::Mlp {
            at_least("conv_channels", self.conv_channels, 1, "must be at least 1")?;
            at_least(
                "conv_size",
                self.conv_size,
                5,
                "must be at least 5 (two valid 3-wide convolutions)",
            )?;
        }
        Ok(())
    }

    /// Length of the branch output: 2p, plus 2 with the scale head.
    pub fn branch_outputs(&self) -> usize {
        2 * self.basis + if self.scale_head { 2 } else { 0 }
    }

    /// Length of the flattened conv output fed to the branch's linear layers.
    pub(crate) fn conv_flat(&self) -> usize {
        let s = self.conv_size - 4;
        match self.branch {
            BranchKind::Mlp => 0,
            BranchKind::Conv1d => self.conv_channels * s,
            BranchKind::Conv2d => self.conv_channels * s * s,
        }
    }
}

/// Conv1d branch: two convolutions then two linear layers.
#[derive(Module, Debug)]
pub struct ConvBranch1d {
    conv: Vec<Conv1d>,
    linear: Vec<Linear>,
}

/// Conv2d branch: two convolutions then two linear layers.
#[derive(Module, Debug)]
pub struct ConvBranch2d {
    conv: Vec<Conv2d>,
    linear: Vec<Linear>,
}

/// The branch net in one of its three structures.
#[derive(Module, Debug)]
pub enum Branch {
    /// Three linear layers.
    Mlp(Vec<Linear>),
    /// Two Conv1d, flatten, two linear.
    Conv1d(ConvBranch1d),
    /// Two Conv2d, flatten, two linear.
    Conv2d(ConvBranch2d),
}

/// The DeepONet as a burn module (training and reference forward pass).
#[derive(Module, Debug)]
pub struct DeepOnet {
    branch: Branch,
    trunk: Vec<Linear>,
    /// Output biases (b₀^α, b₀^β).
    bias: Param<Tensor<1>>,
    #[module(skip)]
    config: DeepOnetConfig,
}

impl DeepOnet {
    /// A freshly initialised network on `device` (seed the device first for reproducibility).
    pub fn new(config: &DeepOnetConfig, device: &Device) -> Self {
        let c = config;
        let p2 = c.branch_outputs();
        let lin = |i, o| LinearConfig::new(i, o).init(device);
        let branch = match c.branch {
            BranchKind::Mlp => Branch::Mlp(vec![
                lin(4, c.branch_width),
                lin(c.branch_width, c.branch_width),
                lin(c.branch_width, p2),
            ]),
            BranchKind::Conv1d => Branch::Conv1d(ConvBranch1d {
                conv: vec![
                    Conv1dConfig::new(4, c.conv_channels, 3).init(device),
                    Conv1dConfig::new(c.conv_channels, c.conv_channels, 3).init(device),
                ],
                linear: vec![lin(c.conv_flat(), c.branch_width), lin(c.branch_width, p2)],
            }),
            BranchKind::Conv2d => Branch::Conv2d(ConvBranch2d {
                conv: vec![
                    Conv2dConfig::new([4, c.conv_channels], [3, 3]).init(device),
                    Conv2dConfig::new([c.conv_channels, c.conv_channels], [3, 3]).init(device),
                ],
                linear: vec![lin(c.conv_flat(), c.branch_width), lin(c.branch_width, p2)],
            }),
        };
        let trunk = vec![
            lin(2, c.trunk_width),
            lin(c.trunk_width, c.trunk_width),
            lin(c.trunk_width, c.basis),
        ];
        Self {
            branch,
            trunk,
            bias: Param::from_tensor(Tensor::zeros([2], device)),
            config: c.clone(),
        }
    }

    /// The sizes this network was built with.
    pub fn config(&self) -> &DeepOnetConfig {
        &self.config
    }

    /// Branch outputs [B, 2p (+2)] from normalised parameters m/m̄ [B, 4].
    pub fn branch_forward(&self, m_scaled: Tensor<2>) -> Tensor<2> {
        let act = self.config.activation;
        let linear_stack = |layers: &[Linear], mut h: Tensor<2>| {
            let last = layers.len() - 1;
            for (k, layer) in layers.iter().enumerate() {
                h = layer.forward(h);
                if k < last {
                    h = act.forward(h);
                }
            }
            h
        };
        let [b, _] = m_scaled.dims();
        let s = self.config.conv_size;
        match &self.branch {
            Branch::Mlp(layers) => linear_stack(layers, m_scaled),
            Branch::Conv1d(net) => {
                let mut h: Tensor<3> = m_scaled.unsqueeze_dim::<3>(2).repeat_dim(2, s);
                for conv in &net.conv {
                    h = act.forward(conv.forward(h));
                }
                let flat = h.reshape([b as i32, -1]);
                linear_stack(&net.linear, flat)
            }
            Branch::Conv2d(net) => {
                let mut h: Tensor<4> = m_scaled
                    .unsqueeze_dim::<3>(2)
                    .unsqueeze_dim::<4>(3)
                    .repeat_dim(2, s)
                    .repeat_dim(3, s);
                for conv in &net.conv {
                    h = act.forward(conv.forward(h));
                }
                let flat = h.reshape([b as i32, -1]);
                linear_stack(&net.linear, flat)
            }
        }
    }

    /// Trunk features [P, p] at scaled coordinates (2x − 1, 2ξ − 1) [P, 2].
    pub fn trunk_forward(&self, coords: Tensor<2>) -> Tensor<2> {
        let act = self.config.activation;
        let mut h = coords;
        for layer in &self.trunk {
            h = act.forward(layer.forward(h));
        }
        h
    }

    /// Normalised kernels (α̂/s_α, β̂/s_β), each [B, P], for m/m̄ [B, 4] at coordinates [P, 2].
    pub fn forward(&self, m_scaled: Tensor<2>, coords: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let m3 = m_scaled.clone().narrow(1, 2, 1);
        let (alpha, beta, log_scale) = self.forward_parts(m_scaled, coords);
        let (sa, sb) = match log_scale {
            Some(l) => {
                let scale = l.exp() * m3;
                (scale.clone().narrow(1, 0, 1), scale.narrow(1, 1, 1))
            }
            None => (m3.clone(), m3),
        };
        (alpha * sa, beta * sb)
    }

    /// The dot products (Σ b t + b₀ for α and β, each [B, P]) and the log-scales ℓ [B, 2]
    /// (`None` without the scale head).
    pub fn forward_parts(
        &self,
        m_scaled: Tensor<2>,
        coords: Tensor<2>,
    ) -> (Tensor<2>, Tensor<2>, Option<Tensor<2>>) {
        let (b_alpha, b_beta, log_scale) = self.branch_parts(m_scaled);
        let t = self.trunk_forward(coords).transpose();
        let [bias_alpha, bias_beta] = self.bias_parts();
        let alpha = b_alpha.matmul(t.clone()) + bias_alpha;
        let beta = b_beta.matmul(t) + bias_beta;
        (alpha, beta, log_scale)
    }

    /// The branch outputs split into the coefficients b_α, b_β [B, p] and the log-scales
    /// ℓ [B, 2] (`None` without the scale head).
    pub fn branch_parts(&self, m_scaled: Tensor<2>) -> (Tensor<2>, Tensor<2>, Option<Tensor<2>>) {
        let p = self.config.basis;
        let b = self.branch_forward(m_scaled);
        let log_scale = self
            .config
            .scale_head
            .then(|| b.clone().narrow(1, 2 * p, 2));
        (b.clone().narrow(1, 0, p), b.narrow(1, p, p), log_scale)
    }

    /// The output biases b₀^α, b₀^β, each [1, 1].
    pub fn bias_parts(&self) -> [Tensor<2>; 2] {
        let bias = self.bias.val();
        [
            bias.clone().narrow(0, 0, 1).unsqueeze::<2>(),
            bias.narrow(0, 1, 1).unsqueeze::<2>(),
        ]
    }
}
