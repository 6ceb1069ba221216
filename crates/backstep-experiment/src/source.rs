//! Where the gains come from: the numerical solver or a trained operator folder, bare or
//! guarded.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use backstep::kernel::ControlKernelSource;
use backstep::kernel::Sensor;
use backstep::plant::VaryingFamily;
use backstep::Theta;
use backstep::{GainSource, Gains};
use backstep_neural::control_kernel::guard::tolerance_for;
use backstep_neural::control_kernel::CONTROL_KERNEL_MODEL;
use backstep_neural::guard::GuardStep;
use backstep_neural::operator::load_operator;
use backstep_neural::{
    bundled_model_dir, default_model_dir, GuardConfig, GuardReport, GuardedControlKernel,
    GuardedGains, KernelOperator, NeuralControlKernel,
};

/// The model folder: `--model` if given, else the bundled one.
pub fn model_dir(model: Option<&Path>) -> PathBuf {
    model
        .map(Path::to_path_buf)
        .unwrap_or_else(default_model_dir)
}

/// The model folder of observer gains from the operator: `--model` if given, else the bundled
/// operator of the paper's plant's dual for `sensor`: `models/deeponet` itself for the
/// collocated sensor, `models/deeponet-observer` (q = 0) for the anti-collocated one.
pub fn observer_model_dir(model: Option<&Path>, sensor: Sensor) -> PathBuf {
    match (model, sensor) {
        (Some(m), _) => m.to_path_buf(),
        (None, Sensor::Collocated) => default_model_dir(),
        (None, Sensor::AntiCollocated) => bundled_model_dir("deeponet-observer"),
    }
}

/// Load the trained operator in `model` (default: the bundled one) for this plant family
/// (constant coefficients included) and grid; its architecture is the one its folder records.
pub fn load_neural(
    model: Option<&Path>,
    family: &VaryingFamily,
    n: usize,
) -> Result<Box<dyn KernelOperator>> {
    let dir = model_dir(model);
    check_folder(&dir)?;
    load_operator(&dir, family, n)
        .with_context(|| format!("cannot use the model in {}", dir.display()))
}

/// A model is a folder: name the folder when given one of its files.
fn check_folder(dir: &Path) -> Result<()> {
    if dir.is_file() {
        let folder = dir.parent().unwrap_or(Path::new("."));
        bail!(
            "the model is a folder (config.json beside the weights), and {} is a file: use {}",
            dir.display(),
            folder.display()
        );
    }
    Ok(())
}

/// Whether θ lies outside the box |θ_i| ≤ m̄_i an operator was trained on. Unlike
/// `!ParamBounds::contains`, a NaN entry does not count as outside: it is left to the
/// operator's own check, which names the non-finite entry.
pub fn outside_box(theta: &Theta, m_bar: &Theta) -> bool {
    theta.iter().zip(m_bar).any(|(t, b)| t.abs() > *b)
}

/// The operator of an `adaptive-neural` run: guarded (the default) or bare.
#[derive(Debug)]
pub enum NeuralSource {
    /// `[guard] enabled = false`: the operator's gains at every step.
    Bare(Box<dyn KernelOperator>),
    /// Checked on line, with the numerical solver as fallback.
    Guarded(Box<GuardedGains>),
}

impl NeuralSource {
    /// Load the operator in `model` for this plant family and grid, guarded as `guard` says,
    /// for an adaptive law with bounds `m_bar`.
    ///
    /// Fails if `m_bar` exceeds the box the operator was trained on, unless
    /// `guard.allow_extrapolation` is set.
    pub fn load(
        model: Option<&Path>,
        family: &VaryingFamily,
        n: usize,
        guard: &GuardConfig,
        m_bar: &Theta,
    ) -> Result<Self> {
        guard.check()?;
        let neural = load_neural(model, family, n)?;
        let dir = model_dir(model);
        let trained = neural.info().m_bar;
        if !guard.allow_extrapolation && m_bar.iter().zip(&trained).any(|(b, t)| b > t) {
            bail!(
                "the adaptive bound m_bar = {m_bar:?} exceeds the box m ∈ [−m̄, m̄] with m̄ = {trained:?} that the operator in {} was trained on; lower [adaptive] m_bar, or pass --allow-extrapolation (estimates outside the box then use the numerical solver)",
                dir.display()
            );
        }
        if !guard.enabled {
            return Ok(Self::Bare(neural));
        }
        let tolerance = guard.tolerance_for(&dir).with_context(|| {
            format!(
                "no default guard tolerance for {} (set --guard-tolerance)",
                dir.display()
            )
        })?;
        let guarded = GuardedGains::new(neural, family, *guard, tolerance)?;
        Ok(Self::Guarded(Box::new(guarded)))
    }

    /// The gain source for the controller.
    pub fn source(&mut self) -> Box<dyn GainSource + '_> {
        match self {
            Self::Bare(nn) => Box::new(nn.as_mut()),
            Self::Guarded(g) => Box::new(g.as_mut()),
        }
    }

    /// The operator itself (for kernel-error evaluations and maps).
    pub fn neural_mut(&mut self) -> &mut dyn KernelOperator {
        match self {
            Self::Bare(nn) => nn.as_mut(),
            Self::Guarded(g) => g.neural_mut(),
        }
    }

    /// The guard, if any.
    pub fn guard(&self) -> Option<&GuardedGains> {
        match self {
            Self::Bare(_) => None,
            Self::Guarded(g) => Some(g),
        }
    }

    /// The guard's summary, if any.
    pub fn report(&self) -> Option<GuardReport> {
        self.guard().map(GuardedGains::report)
    }

    /// The gains that control step `k` applied for the estimate `m_hat`.
    pub fn applied(&mut self, k: usize, m_hat: &Theta, out: &mut Gains) -> Result<()> {
        match self {
            Self::Bare(nn) => nn.gains(m_hat, out)?,
            Self::Guarded(g) => g.applied(k, m_hat, out)?,
        }
        Ok(())
    }
}

/// The folder of the control-kernel operator: `--model` if given, else the bundled
/// `models/deeponet-control-kernel`.
pub fn control_kernel_model_dir(model: Option<&Path>) -> PathBuf {
    model
        .map(Path::to_path_buf)
        .unwrap_or_else(|| bundled_model_dir(CONTROL_KERNEL_MODEL))
}

/// The operator θ̂ ↦ ĝ of an `adaptive-output-feedback-neural` run: guarded (the default) or
/// bare.
#[derive(Debug)]
pub enum ControlKernelOperator {
    /// `[guard] enabled = false`: the operator's ĝ at every step.
    Bare(Box<NeuralControlKernel>),
    /// Checked on line against two coarse solves, with the numerical solve as fallback.
    Guarded(Box<GuardedControlKernel>),
}

impl ControlKernelOperator {
    /// Load the operator in `model` (default: the bundled one) for speed μ on N intervals,
    /// guarded as `guard` says.
    pub fn load(model: Option<&Path>, mu: f64, n: usize, guard: &GuardConfig) -> Result<Self> {
        guard.check()?;
        let dir = control_kernel_model_dir(model);
        check_folder(&dir)?;
        let neural = NeuralControlKernel::load(&dir, mu, n).with_context(|| {
            format!(
                "cannot use the control-kernel operator in {}",
                dir.display()
            )
        })?;
        if !guard.enabled {
            return Ok(Self::Bare(Box::new(neural)));
        }
        let tolerance = tolerance_for(guard, &dir).with_context(|| {
            format!(
                "no default guard tolerance for {} (set --guard-tolerance)",
                dir.display()
            )
        })?;
        let guarded = GuardedControlKernel::new(neural, *guard, tolerance)?;
        Ok(Self::Guarded(Box::new(guarded)))
    }

    /// The largest max |θ| of the operator's training set.
    pub fn theta_max(&self) -> f64 {
        match self {
            Self::Bare(nn) => nn.info().theta_max,
            Self::Guarded(g) => g.neural().info().theta_max,
        }
    }

    /// The control-kernel source for the controller.
    pub fn source(&mut self) -> &mut dyn ControlKernelSource {
        match self {
            Self::Bare(nn) => nn.as_mut(),
            Self::Guarded(g) => g.as_mut(),
        }
    }

    /// The guard's summary, if any.
    pub fn report(&self) -> Option<GuardReport> {
        match self {
            Self::Bare(_) => None,
            Self::Guarded(g) => Some(g.report()),
        }
    }

    /// The guard's per-step log, if any.
    pub fn steps(&self) -> Option<&[GuardStep]> {
        match self {
            Self::Bare(_) => None,
            Self::Guarded(g) => Some(g.steps()),
        }
    }
}
