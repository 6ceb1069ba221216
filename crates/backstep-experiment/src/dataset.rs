//! The data set of a plant family: what `backstep dataset` and `backstep.dataset` draw.

use std::path::PathBuf;

use anyhow::{Context, Result};
use backstep::GeneralPlant;
use backstep_neural::{DatasetConfig, KernelDataset};

/// The data-set configuration for the family of `plant` (its λ(x), μ(x), q and shapes g; its
/// m is replaced by the draws θ ∈ [−m̄, m̄]⁴), checked. A constant family gives the
/// constant-coefficient data set.
pub fn family_dataset(
    plant: &GeneralPlant,
    samples: usize,
    n: usize,
    seed: u64,
    m_bar: f64,
) -> Result<DatasetConfig> {
    let family = plant.family();
    let grid = family.grid(2)?;
    let config = DatasetConfig {
        samples,
        n,
        seed,
        m_bar: [m_bar; 4],
        lambda: grid.lambda[0],
        mu: grid.mu[0],
        q: family.q,
        family: family.as_constant().is_none().then_some(family),
    };
    config.check()?;
    Ok(config)
}

/// Read data-set files (whole or shards of one data set, each once, in any order) and join
/// them into one ([`KernelDataset::merge`]).
pub fn merge_files(files: &[PathBuf]) -> Result<KernelDataset> {
    let parts = files
        .iter()
        .map(|f| KernelDataset::load(f))
        .collect::<Result<Vec<_>, _>>()?;
    let names = || {
        files
            .iter()
            .map(|f| f.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    KernelDataset::merge(parts).with_context(|| format!("cannot merge {}", names()))
}
