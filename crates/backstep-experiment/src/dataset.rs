//! The data set of a plant family: what `backstep dataset` and `backstep.dataset` draw.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use backstep::grid::{human_bytes, Triangle};
use backstep::VaryingPlant;
use backstep_neural::{DatasetConfig, KernelDataset, Shard};

/// The data-set configuration for the family of `plant` (its λ(x), μ(x), q and shapes g; its
/// m is replaced by the draws θ ∈ [−m̄, m̄]⁴), checked, and refused when it (or its `shard`)
/// would not fit in the memory this machine has available ([`check_memory`]). A constant
/// family gives the constant-coefficient data set.
pub fn family_dataset(
    plant: &VaryingPlant,
    samples: usize,
    n: usize,
    seed: u64,
    m_bar: f64,
    shard: Option<Shard>,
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
    if let Some(available) = available_memory() {
        check_memory(&config, shard, available)?;
    }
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

/// Refuse an output file that is one of the inputs `files` (the merged set would replace a
/// shard that may still be needed); a file that does not exist yet is none of them.
pub fn check_out_is_new(files: &[PathBuf], out: &Path) -> Result<()> {
    let Ok(target) = out.canonicalize() else {
        return Ok(());
    };
    if let Some(f) = files
        .iter()
        .find(|f| f.canonicalize().is_ok_and(|c| c == target))
    {
        bail!(
            "the output {} is the input {}: write the merged set to another file",
            out.display(),
            f.display()
        );
    }
    Ok(())
}

/// Bytes a data set (or one shard of it) holds in memory until it is written: per sample the
/// two kernels on the (N+1)(N+2)/2 points of the triangle and the four couplings, in f64.
pub fn memory_bytes(config: &DatasetConfig, shard: Option<Shard>) -> f64 {
    let samples = shard.map_or(config.samples, |sh| sh.range(config.samples).len());
    let points = Triangle { n: config.n }.len() as f64;
    samples as f64 * (2.0 * points + 4.0) * 8.0
}

/// The memory this machine has available now (`MemAvailable` of `/proc/meminfo`), if known.
pub fn available_memory() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024.0)
}

/// Refuse, before any work, a data set (or shard) that would not fit in `available` bytes.
pub fn check_memory(config: &DatasetConfig, shard: Option<Shard>, available: f64) -> Result<()> {
    let need = memory_bytes(config, shard);
    if need > available {
        let fit = (available
            / memory_bytes(
                &DatasetConfig {
                    samples: 1,
                    ..config.clone()
                },
                None,
            ))
        .floor()
        .max(1.0);
        let shards = (need / available).ceil().max(2.0);
        bail!(
            "{} samples at N = {} need {} of memory until they are written, and {} is available: ask for at most {fit} samples per run, or write the data set in {shards} or more shards (--shard I/N), each of which fits",
            shard.map_or(config.samples, |sh| sh.range(config.samples).len()),
            config.n,
            human_bytes(need),
            human_bytes(available)
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_data_set_larger_than_memory_is_refused_with_the_remedy() {
        let config = DatasetConfig {
            samples: 1_000_000_000,
            n: 50,
            ..DatasetConfig::default()
        };
        // 1326 points: (2 × 1326 + 4) × 8 bytes = 21 248 bytes a sample.
        assert_eq!(memory_bytes(&config, None), 1e9 * 21_248.0);
        let e = check_memory(&config, None, 16e9).unwrap_err().to_string();
        assert!(
            e.contains("1000000000 samples at N = 50 need 21.2 TB"),
            "{e}"
        );
        assert!(
            e.contains("at most 753012 samples") && e.contains("--shard"),
            "{e}"
        );
        let shard = Shard::new(0, 2000).unwrap();
        assert!(check_memory(&config, Some(shard), 16e9).is_ok());
        assert!(check_memory(&DatasetConfig::default(), None, 16e9).is_ok());
    }
}
