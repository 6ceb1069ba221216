//! The operator seam: what the guard, the kernel-error metrics and the figures need of a
//! trained operator θ ↦ (α, β), whatever its architecture.
//!
//! [`NeuralGains`] (the DeepONet of this crate) implements it; another architecture does by
//! implementing [`KernelOperator`], and its model folder records which one it is in
//! `config.json` (`format`, `model`).

use std::path::Path;

use backstep::plant::VaryingFamily;
use backstep::{GainSource, Gains, Kernels};

use crate::config::ModelInfo;
use crate::error::Result;
use crate::gains::NeuralGains;
use backstep::Theta;

/// The operator in the model folder `dir`, of the architecture its `config.json` records, for
/// the plants of `family` on `n` intervals. (`backstep-deeponet/*` is the one architecture
/// today: [`NeuralGains`].)
pub fn load_operator(
    dir: &Path,
    family: &VaryingFamily,
    n: usize,
) -> Result<Box<dyn KernelOperator>> {
    let neural = NeuralGains::load_family(dir, family, n)?;
    crate::accuracy::check_recorded_accuracy(&neural, family, dir)?;
    Ok(Box::new(neural))
}

/// A trained operator on N intervals: the gains as a [`GainSource`], the whole triangle, and
/// a cheap re-evaluation of its last gains on a coarse grid (for the guard's check).
pub trait KernelOperator: GainSource + std::fmt::Debug + Send + Sync {
    /// The model's saved description: its architecture, plant (family) and training box.
    fn info(&self) -> &ModelInfo;
    /// α̂, β̂ on the whole triangle for θ (`out.n` = N).
    fn kernels(&mut self, theta: &Theta, out: &mut Kernels) -> Result<()>;
    /// The same operator on `n` intervals.
    fn resized(&self, n: usize) -> Result<Box<dyn KernelOperator>>;
    /// Make [`KernelOperator::coarse_gains`] evaluate on the grid of `n_c` intervals.
    fn prepare_coarse(&mut self, n_c: usize) -> Result<()>;
    /// The gains of the last evaluation ([`GainSource::gains`]) at the points of the prepared
    /// coarse grid, without a new evaluation of θ: α̂ into `out.alpha`, β̂ into `out.beta`.
    fn coarse_gains(&self, out: &mut Gains);
    /// A copy of the operator.
    fn clone_box(&self) -> Box<dyn KernelOperator>;
}

impl KernelOperator for NeuralGains {
    fn info(&self) -> &ModelInfo {
        NeuralGains::info(self)
    }
    fn kernels(&mut self, theta: &Theta, out: &mut Kernels) -> Result<()> {
        NeuralGains::kernels(self, theta, out)
    }
    fn resized(&self, n: usize) -> Result<Box<dyn KernelOperator>> {
        Ok(Box::new(NeuralGains::resized(self, n)?))
    }
    fn prepare_coarse(&mut self, n_c: usize) -> Result<()> {
        self.set_coarse(n_c)
    }
    fn coarse_gains(&self, out: &mut Gains) {
        self.last_coarse_gains(&mut out.alpha, &mut out.beta);
    }
    fn clone_box(&self) -> Box<dyn KernelOperator> {
        Box::new(self.clone())
    }
}

impl Clone for Box<dyn KernelOperator> {
    fn clone(&self) -> Self {
        self.clone_box()
    }
}
