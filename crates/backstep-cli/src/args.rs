//! Arguments shared by several commands. Every numeric flag takes negative values in the
//! natural spelling (`--q -0.7`, `--m -3,3.5,-2,1`).

use std::path::Path;

use anyhow::Result;
use backstep::VaryingPlant;
use backstep_experiment::overrides::four;
use backstep_experiment::{Experiment, PlantOverrides};
use clap::Args;

/// The known plant data `--lambda`, `--mu`, `--q`; each one not given keeps its base value
/// (the config file's, else the paper's 1).
#[derive(Debug, Clone, Copy, Default, Args)]
pub struct PlantArgs {
    /// Speed λ > 0 of ψ [default: the config's, else 1].
    #[arg(long, allow_hyphen_values = true)]
    pub lambda: Option<f64>,
    /// Speed μ > 0 of φ [default: the config's, else 1].
    #[arg(long, allow_hyphen_values = true)]
    pub mu: Option<f64>,
    /// Boundary reflection q [default: the config's, else 1].
    #[arg(long, allow_hyphen_values = true)]
    pub q: Option<f64>,
}

impl PlantArgs {
    /// The overrides of the plant, with `--m` if given.
    pub fn overrides(&self, m: Option<&[f64]>) -> Result<PlantOverrides> {
        Ok(PlantOverrides {
            lambda: self.lambda,
            mu: self.mu,
            q: self.q,
            m: m.map(|m| four("--m", m)).transpose()?,
        })
    }

    /// The `[sim.plant]` of `config` (default: the paper's plant) with the flags applied.
    pub fn plant(&self, config: Option<&Path>, m: Option<&[f64]>) -> Result<VaryingPlant> {
        let base = Experiment::load_or_default(config)?.sim.plant;
        self.overrides(m)?.apply(base)
    }
}
