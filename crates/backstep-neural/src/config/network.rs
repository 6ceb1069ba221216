//! The network's structure and sizes: [`DeepOnetConfig`], [`BranchKind`], [`Activation`].

use serde::{Deserialize, Serialize};

use super::*;
use crate::error::Result;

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
    /// Apply to one value (the plain-Rust inference path).
    #[inline]
    pub fn eval(self, x: f64) -> f64 {
        match self {
            Activation::Tanh => x.tanh(),
            Activation::Relu => x.max(0.0),
            Activation::Silu => crate::silu::silu(x),
        }
    }

    /// Apply to every entry of `y`, in place (SiLU with AVX2 where the CPU has it; the same
    /// bits as [`Activation::eval`]).
    pub fn apply(self, y: &mut [f64]) {
        match self {
            Activation::Silu => crate::silu::silu_in_place(y),
            _ => y.iter_mut().for_each(|v| *v = self.eval(*v)),
        }
    }
}

/// Sizes of the DeepONet (`docs/neural-operator.md`, "Architecture"). Defaults give a
/// ~40k-parameter MLP-branch network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DeepOnetConfig {
    /// Branch structure. Default `mlp`.
    pub branch: BranchKind,
    /// Width of the branch's hidden linear layers. Default 128, in 1..=[`MAX_WIDTH`].
    pub branch_width: usize,
    /// Channels of both conv layers (conv branches only). Default 16, in 1..=[`MAX_WIDTH`].
    pub conv_channels: usize,
    /// Length (Conv1d) or side (Conv2d) of the constant input. Default 8, in
    /// 5..=[`MAX_CONV_SIZE`].
    pub conv_size: usize,
    /// Width of the trunk's hidden layers (the trunk has 3 linear layers). Default 128.
    pub trunk_width: usize,
    /// Number of basis functions p. Default 64, in 1..=[`MAX_WIDTH`].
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
    /// Validate the sizes: each in range and at most [`MAX_PARAMETERS`] scalars in all.
    pub fn check(&self) -> Result<()> {
        let in_range =
            |name: &'static str, v: usize, min: usize, max: usize, reason: &'static str| {
                if v < min || v > max {
                    Err(invalid(name, v, reason))
                } else {
                    Ok(())
                }
            };
        const WIDTH: &str = "must be in 1..=16384";
        in_range("branch_width", self.branch_width, 1, MAX_WIDTH, WIDTH)?;
        in_range("trunk_width", self.trunk_width, 1, MAX_WIDTH, WIDTH)?;
        in_range("basis", self.basis, 1, MAX_WIDTH, WIDTH)?;
        if self.branch != BranchKind::Mlp {
            in_range("conv_channels", self.conv_channels, 1, MAX_WIDTH, WIDTH)?;
            in_range(
                "conv_size",
                self.conv_size,
                5,
                MAX_CONV_SIZE,
                "must be in 5..=1024 (two valid 3-wide convolutions)",
            )?;
        }
        let params = self.parameters_f64();
        if params > MAX_PARAMETERS as f64 {
            return Err(invalid(
                "model",
                format!("{params:.3e} parameters"),
                "must have at most 2^28 parameters",
            ));
        }
        Ok(())
    }

    /// Number of trainable scalars (for a configuration that passed [`DeepOnetConfig::check`]).
    pub fn parameters(&self) -> usize {
        self.parameters_f64() as usize
    }

    /// The parameter count in floating point, so that absurd sizes cannot overflow.
    fn parameters_f64(&self) -> f64 {
        let lin = |i: usize, o: usize| (i as f64 + 1.0) * o as f64;
        let (bw, tw, p2) = (self.branch_width, self.trunk_width, self.branch_outputs());
        let cw = self.conv_channels as f64;
        let taps = match self.branch {
            BranchKind::Mlp => 0.0,
            BranchKind::Conv1d => 3.0,
            BranchKind::Conv2d => 9.0,
        };
        let branch = match self.branch {
            BranchKind::Mlp => lin(4, bw) + lin(bw, bw) + lin(bw, p2),
            _ => {
                (4.0 * taps + 1.0) * cw
                    + (cw * taps + 1.0) * cw
                    + (self.conv_flat_f64() + 1.0) * bw as f64
                    + lin(bw, p2)
            }
        };
        branch + lin(2, tw) + lin(tw, tw) + lin(tw, self.basis) + 2.0
    }

    /// Length of the branch output: 2p, plus 2 with the scale head.
    pub fn branch_outputs(&self) -> usize {
        2 * self.basis + if self.scale_head { 2 } else { 0 }
    }

    /// Length of the flattened conv output fed to the branch's linear layers (0 for the MLP
    /// branch; for a configuration that passed [`DeepOnetConfig::check`]).
    pub fn conv_flat(&self) -> usize {
        self.conv_flat_f64() as usize
    }

    fn conv_flat_f64(&self) -> f64 {
        let s = self.conv_size.saturating_sub(4) as f64;
        let c = self.conv_channels as f64;
        match self.branch {
            BranchKind::Mlp => 0.0,
            BranchKind::Conv1d => c * s,
            BranchKind::Conv2d => c * s * s,
        }
    }
}
