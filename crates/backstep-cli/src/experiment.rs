//! Experiment files: the TOML that `backstep simulate --config` reads.
//!
//! ```toml
//! [sim]                 # backstep::sim::SimConfig
//! n = 50
//! dt = 0.005
//! [sim.plant]           # backstep::PlantParams
//! m = [0.4, 0.6, 1.0, 0.8]
//! [adaptive]            # backstep::adaptive::AdaptiveConfig
//! rho = [40.0, 40.0, 40.0, 40.0]
//! ```
//!
//! Every field is optional; missing ones take the paper's values.

use std::path::Path;

use anyhow::{Context, Result};
use backstep::adaptive::AdaptiveConfig;
use backstep::sim::SimConfig;
use serde::{Deserialize, Serialize};

/// A complete experiment: plant, grid, time stepping and adaptive settings.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Experiment {
    /// Plant, grid, horizon, scheme and initial data.
    pub sim: SimConfig,
    /// Adaptive-law gains, bounds and initial values.
    pub adaptive: AdaptiveConfig,
}

impl Experiment {
    /// Read and validate a TOML file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read config {}", path.display()))?;
        let exp: Self = toml::from_str(&text)
            .map_err(|e| anyhow::anyhow!("malformed config {}: {}", path.display(), e.message()))?;
        Ok(exp)
    }

    /// Validate every section.
    pub fn check(&self) -> Result<()> {
        self.sim.check()?;
        self.adaptive.check()?;
        Ok(())
    }
}
