//! The serde configuration types: how a data set is drawn ([`DatasetConfig`]), the network
//! sizes ([`DeepOnetConfig`]), the training schedule ([`TrainConfig`]) and the saved model's
//! description ([`ModelInfo`], the model folder's `config.json`), with the input scaling
//! ([`InputScaling`]) that training and inference share. None of this needs burn.
//!
//! See `docs/neural-operator.md` for the architecture, the normalisation and the file formats.

use std::path::Path;

use backstep::plant::{KnownPlant, PlantFamily};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use backstep::Theta;

/// Format tag of `config.json`.
pub const MODEL_FORMAT: &str = "backstep-deeponet/2";

/// Largest width, basis size or channel count a network may have.
pub const MAX_WIDTH: usize = 1 << 14;
/// Largest `conv_size`.
pub const MAX_CONV_SIZE: usize = 1 << 10;
/// Largest number of trainable scalars of a network.
pub const MAX_PARAMETERS: usize = 1 << 28;

fn invalid(name: &'static str, value: impl ToString, reason: &'static str) -> Error {
    Error::InvalidConfig {
        name,
        value: value.to_string(),
        reason,
    }
}

/// How a kernel data set is generated (`docs/neural-operator.md`, "Dataset").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DatasetConfig {
    /// Number of parameter vectors S. Default 2000, at least 1.
    pub samples: usize,
    /// Intervals N of the kernel triangle grid. Default 50, at least 2; the two kernels on the
    /// triangle must fit the core crate's memory limit ([`backstep::grid::check_triangle`]).
    pub n: usize,
    /// Seed of the ChaCha8 generator drawing m. Default 0.
    pub seed: u64,
    /// Half-widths m̄ of the parameter box. Default (4, 4, 4, 4), each > 0.
    pub m_bar: Theta,
    /// Transport speed λ > 0. Default 1.
    pub lambda: f64,
    /// Transport speed μ > 0. Default 1.
    pub mu: f64,
    /// Boundary reflection q. Default 1.
    pub q: f64,
    /// The plant family when λ, μ or the coupling shapes vary in x: the kernels are those of
    /// m_i(x) = θ_i g_i(x) with θ drawn from the box (the `m` of the data), and `lambda`, `mu`,
    /// `q` must be the family's values at x = 0. Default none: constant λ, μ, unit shapes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub family: Option<PlantFamily>,
}

impl Default for DatasetConfig {
    fn default() -> Self {
        Self {
            samples: 2000,
            n: 50,
            seed: 0,
            m_bar: [4.0; 4],
            lambda: 1.0,
            mu: 1.0,
            q: 1.0,
            family: None,
        }
    }
}

impl DatasetConfig {
    /// Validate the configuration.
    pub fn check(&self) -> Result<()> {
        if self.samples == 0 {
            return Err(invalid("samples", self.samples, "must be at least 1"));
        }
        backstep::grid::check_triangle(self.n)?;
        check_m_bar(&self.m_bar)?;
        let plant = self.plant()?;
        if let Some(family) = &self.family {
            let grid = family.grid(2)?;
            let at_zero = KnownPlant::new(grid.lambda[0], grid.mu[0], family.q)?;
            if at_zero != plant {
                return Err(invalid(
                    "family",
                    format!("{at_zero:?} at x = 0"),
                    "lambda, mu and q must be the family's values at x = 0",
                ));
            }
        }
        Ok(())
    }

    /// The family's coefficients when they vary in x (`None` for a constant family).
    pub fn varying_family(&self) -> Option<&PlantFamily> {
        self.family.as_ref().filter(|f| f.as_constant().is_none())
    }

    /// The known plant (λ, μ, q), validated.
    pub fn plant(&self) -> Result<KnownPlant> {
        Ok(KnownPlant::new(self.lambda, self.mu, self.q)?)
    }

    /// The S parameter vectors, drawn in order from the seeded generator.
    pub fn draw_m(&self) -> Vec<Theta> {
        (0..self.samples).map(|s| self.draw_m_at(s)).collect()
    }

    /// Parameter vector `s`: four uniform draws from the seeded ChaCha8 stream at word
    /// [`WORDS_PER_SAMPLE`] · s, the same values as drawing samples 0..s first, so that any
    /// part of the data set can be generated alone.
    pub fn draw_m_at(&self, s: usize) -> Theta {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_word_pos(WORDS_PER_SAMPLE * s as u128);
        std::array::from_fn(|i| rng.gen_range(-self.m_bar[i]..=self.m_bar[i]))
    }
}

/// 32-bit words of the generator's stream one parameter vector uses: a uniform f64 in a closed
/// range takes one 64-bit draw, and m has four.
pub const WORDS_PER_SAMPLE: u128 = 8;

fn check_m_bar(m_bar: &Theta) -> Result<()> {
    for &b in m_bar {
        if !(b.is_finite() && b > 0.0) {
            return Err(invalid("m_bar", b, "must be finite and > 0"));
        }
    }
    Ok(())
}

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
            Activation::Silu => x / (1.0 + (-x).exp()),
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

/// Training hyper-parameters, read from `experiments/train.toml`
/// (`docs/neural-operator.md`, "Training").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Network sizes (`[model]` table).
    pub model: DeepOnetConfig,
    /// Phase-1 passes over the training set (branch and trunk). Default 100, at least 1.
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
    /// Phase-2 epochs: the branch alone on the frozen trunk. Default 8000; 0 skips phase 2.
    pub branch_epochs: usize,
    /// Initial Adam learning rate of phase 2. Default 2e-3, > 0.
    pub branch_learning_rate: f64,
    /// Phase-2 step schedule: lr *= lr_gamma every `branch_lr_step_epochs`. Default 1600.
    pub branch_lr_step_epochs: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            model: DeepOnetConfig::default(),
            epochs: 100,
            batch_size: 32,
            learning_rate: 1e-3,
            lr_step_epochs: 100,
            lr_gamma: 0.5,
            test_fraction: 0.1,
            seed: 0,
            branch_epochs: 8000,
            branch_learning_rate: 2e-3,
            branch_lr_step_epochs: 1600,
        }
    }
}

/// A TOML parse error as `LINE:COL: message (at \`the line\`)`, 1-based, from the error's span
/// in `text`; the bare message when it has no span.
pub fn toml_error(text: &str, e: &toml::de::Error) -> String {
    let message = e.message().trim();
    let Some(span) = e.span() else {
        return message.to_string();
    };
    let before = text.get(..span.start).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    let source_line = text.lines().nth(line - 1).unwrap_or("").trim();
    let at = if source_line.is_empty() || source_line.len() > 80 {
        String::new()
    } else {
        format!(" (at `{source_line}`)")
    };
    format!("{line}:{col}: {message}{at}")
}

impl TrainConfig {
    /// Read a TOML file.
    pub fn from_toml_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let config: TrainConfig =
            toml::from_str(&text).map_err(|e| Error::corrupt(path, toml_error(&text, &e)))?;
        config.check()?;
        Ok(config)
    }

    /// Validate the configuration.
    pub fn check(&self) -> Result<()> {
        self.model.check()?;
        for (name, v) in [
            ("epochs", self.epochs),
            ("batch_size", self.batch_size),
            ("lr_step_epochs", self.lr_step_epochs),
            ("branch_lr_step_epochs", self.branch_lr_step_epochs),
        ] {
            if v == 0 {
                return Err(invalid(name, v, "must be at least 1"));
            }
        }
        for (name, lr) in [
            ("learning_rate", self.learning_rate),
            ("branch_learning_rate", self.branch_learning_rate),
        ] {
            if !(lr.is_finite() && lr > 0.0) {
                return Err(invalid(name, lr, "must be > 0"));
            }
        }
        if !(self.lr_gamma > 0.0 && self.lr_gamma <= 1.0) {
            return Err(invalid("lr_gamma", self.lr_gamma, "must be in (0, 1]"));
        }
        if !(self.test_fraction > 0.0 && self.test_fraction < 1.0) {
            return Err(invalid(
                "test_fraction",
                self.test_fraction,
                "must be in (0, 1)",
            ));
        }
        Ok(())
    }
}

/// What a training run reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct TrainSummary {
    /// Phase-1 epochs run (branch and trunk).
    pub epochs: usize,
    /// Phase-2 epochs run (branch alone on the frozen trunk).
    pub branch_epochs: usize,
    /// Mean ½ (‖y_α − Q c_α‖² + ‖y_β − Q c_β‖²)/P over the training samples: the part of the
    /// loss outside the trunk's span, which phase 2 cannot lower (`None` without phase 2).
    pub trunk_residual: Option<f64>,
    /// Wall-clock seconds of the training loop.
    pub seconds: f64,
    /// Mean training loss (normalised MSE) of the last epoch.
    pub final_train_loss: f64,
    /// Test loss (normalised MSE) after the last epoch.
    pub final_test_loss: f64,
    /// Number of training samples.
    pub train_samples: usize,
    /// Number of test samples.
    pub test_samples: usize,
    /// Number of trainable scalars.
    pub parameters: usize,
}

/// The input scaling of the DeepONet, shared by training and inference
/// (`docs/neural-operator.md`, "Inputs and normalisation" and "The m3 factor"):
///
/// ```text
/// branch input  m / m̄           trunk input  (2x − 1, 2ξ − 1)           m̃3 = m3 / m̄3
/// ```
///
/// m̃3 is also entry 2 of the branch input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputScaling {
    /// Half-widths m̄ of the training box.
    pub m_bar: Theta,
}

impl InputScaling {
    /// The branch input m / m̄.
    #[inline]
    pub fn branch_input(&self, m: &Theta) -> Theta {
        std::array::from_fn(|i| m[i] / self.m_bar[i])
    }

    /// The trunk input (2x − 1, 2ξ − 1): the triangle mapped into [−1, 1]².
    #[inline]
    pub fn trunk_input(&self, x: f64, xi: f64) -> [f64; 2] {
        [2.0 * x - 1.0, 2.0 * xi - 1.0]
    }

    /// The output factor m̃3 = m3 / m̄3 (both kernels vanish with m3).
    #[inline]
    pub fn m3_factor(&self, m: &Theta) -> f64 {
        m[2] / self.m_bar[2]
    }
}

/// Everything needed to rebuild and use a trained operator: `config.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelInfo {
    /// Always [`MODEL_FORMAT`].
    pub format: String,
    /// Network sizes.
    pub model: DeepOnetConfig,
    /// λ the kernels were computed for.
    pub lambda: f64,
    /// μ the kernels were computed for.
    pub mu: f64,
    /// q the kernels were computed for.
    pub q: f64,
    /// Half-widths m̄ of the training box; the branch sees m / m̄.
    pub m_bar: Theta,
    /// Scale s_α of α/m̃3 (RMS over the training set): α̂ = m̃3 s_α × network output.
    pub alpha_scale: f64,
    /// Scale s_β of β, likewise.
    pub beta_scale: f64,
    /// The data the model was trained on.
    pub dataset: DatasetConfig,
    /// The training configuration.
    pub train: TrainConfig,
    /// Results of the training run.
    pub summary: TrainSummary,
    /// The least-squares head, if one was fitted (`head.safetensors`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub head: Option<HeadInfo>,
}

/// How the least-squares head of a model was fitted (`docs/neural-operator.md`,
/// "Least-squares head").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeadInfo {
    /// Modes r per kernel.
    pub modes: usize,
    /// The data set the head was fitted on.
    pub dataset: DatasetConfig,
    /// Relative singular-value cutoff of the least-squares solve.
    pub rcond: f64,
    /// Columns of the feature matrix the cutoff dropped (its numerical rank deficit).
    pub dropped: usize,
    /// Seconds the fit took.
    pub seconds: f64,
}

impl ModelInfo {
    /// Parse and validate the bytes of a `config.json`.
    ///
    /// The error is a plain message; [`ModelInfo::load`] puts the path in front.
    pub fn from_slice(bytes: &[u8]) -> std::result::Result<Self, String> {
        let info: ModelInfo =
            serde_json::from_slice(bytes).map_err(|e| format!("invalid config: {e}"))?;
        info.validate().map_err(|e| e.to_string())?;
        Ok(info)
    }

    /// Check the fields a model's use depends on: the format tag, the network sizes, the
    /// plant, the box and the output scales.
    pub fn validate(&self) -> Result<()> {
        if self.format != MODEL_FORMAT {
            return Err(invalid(
                "format",
                format!("{:?}", self.format),
                "must be \"backstep-deeponet/2\"",
            ));
        }
        self.model.check()?;
        self.plant()?;
        check_m_bar(&self.m_bar)?;
        for (name, s) in [
            ("alpha_scale", self.alpha_scale),
            ("beta_scale", self.beta_scale),
        ] {
            if !(s.is_finite() && s > 0.0) {
                return Err(invalid(name, s, "must be finite and > 0"));
            }
        }
        Ok(())
    }

    /// The known plant (λ, μ, q) the model was trained for, validated.
    pub fn plant(&self) -> Result<KnownPlant> {
        Ok(KnownPlant::new(self.lambda, self.mu, self.q)?)
    }

    /// Check that the model was trained for this plant's λ, μ, q.
    pub fn check_plant(&self, plant: &KnownPlant) -> Result<()> {
        for (name, trained, requested) in [
            ("lambda", self.lambda, plant.lambda),
            ("mu", self.mu, plant.mu),
            ("q", self.q, plant.q),
        ] {
            let close = (trained - requested).abs() <= 1e-12 * (1.0 + trained.abs());
            // `close` is false if either side is NaN: a mismatch.
            if !close {
                return Err(Error::PlantMismatch {
                    name,
                    trained,
                    requested,
                });
            }
        }
        Ok(())
    }

    /// Check that the model was trained for this plant family: `None` asks for constant λ, μ
    /// and unit shapes (then [`ModelInfo::check_plant`] compares λ, μ, q).
    pub fn check_family(&self, family: Option<&PlantFamily>) -> Result<()> {
        let requested = family.filter(|f| f.as_constant().is_none());
        let trained = self.dataset.varying_family();
        if trained == requested {
            return Ok(());
        }
        let show = |f: Option<&PlantFamily>| match f {
            Some(f) => format!(
                "lambda = {}, mu = {}, q = {}, g = [{}]",
                f.lambda,
                f.mu,
                f.q,
                f.g.iter()
                    .map(|g| g.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            None => "constant coefficients".into(),
        };
        Err(Error::FamilyMismatch {
            trained: show(trained),
            requested: show(requested),
        })
    }

    /// The input scaling of this model.
    pub fn scaling(&self) -> InputScaling {
        InputScaling { m_bar: self.m_bar }
    }

    /// The branch input m / m̄ ([`InputScaling::branch_input`]).
    pub fn branch_input(&self, m: &Theta) -> Theta {
        self.scaling().branch_input(m)
    }

    /// The trunk input (2x − 1, 2ξ − 1) ([`InputScaling::trunk_input`]).
    pub fn trunk_input(&self, x: f64, xi: f64) -> [f64; 2] {
        self.scaling().trunk_input(x, xi)
    }

    /// The output factor m̃3 = m3 / m̄3 ([`InputScaling::m3_factor`]).
    pub fn m3_factor(&self, m: &Theta) -> f64 {
        self.scaling().m3_factor(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_gives_same_draws_and_other_seed_differs() {
        let c = DatasetConfig {
            samples: 4,
            n: 4,
            ..Default::default()
        };
        assert_eq!(c.draw_m(), c.draw_m());
        let d = DatasetConfig {
            seed: 1,
            ..c.clone()
        };
        assert_ne!(c.draw_m(), d.draw_m());
    }

    /// Drawing sample s alone gives the value of one generator drawing samples 0..=s in
    /// order (how data sets were drawn before samples could be drawn alone), for several
    /// seeds and boxes.
    #[test]
    fn each_sample_alone_continues_the_sequential_stream() {
        for (seed, m_bar) in [
            (0, [4.0; 4]),
            (7, [0.5, 3.0, 1e-3, 20.0]),
            (u64::MAX, [1.0; 4]),
        ] {
            let c = DatasetConfig {
                samples: 3000,
                seed,
                m_bar,
                ..Default::default()
            };
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            for s in 0..c.samples {
                let sequential: Theta =
                    std::array::from_fn(|i| rng.gen_range(-m_bar[i]..=m_bar[i]));
                assert_eq!(c.draw_m_at(s), sequential, "seed {seed}, sample {s}");
            }
        }
    }

    #[test]
    fn parameter_count_matches_the_layers() {
        // 4·128+128 + 128·128+128 + 128·130+130 (branch), 2·128+128 + 128·128+128 + 128·64+64
        // (trunk), 2 biases.
        let c = DeepOnetConfig::default();
        let branch = 640 + 16_512 + 16_770;
        let trunk = 384 + 16_512 + 8_256;
        assert_eq!(c.parameters(), branch + trunk + 2);
    }

    #[test]
    fn absurd_sizes_are_rejected_without_overflow() {
        let huge = DeepOnetConfig {
            branch: BranchKind::Conv2d,
            conv_size: usize::MAX,
            conv_channels: usize::MAX,
            ..Default::default()
        };
        assert!(huge.check().is_err());
        let wide = DeepOnetConfig {
            branch_width: MAX_WIDTH,
            trunk_width: MAX_WIDTH,
            ..Default::default()
        };
        assert!(wide.check().unwrap_err().to_string().contains("parameters"));
    }

    #[test]
    fn nan_plant_is_a_mismatch() {
        let info: ModelInfo = serde_json::from_str(include_str!(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../models/deeponet/config.json"
        )))
        .unwrap();
        let mut nan = KnownPlant::paper();
        nan.mu = f64::NAN;
        assert!(info.check_plant(&nan).is_err());
        assert!(info.check_plant(&KnownPlant::paper()).is_ok());
    }
}
