//! Data sets of an n + m family: seeded multipliers θ and the gains K(1, ·), L(1, ·) of each
//! member from the n + m kernel solver, as one safetensors file, whole or in shards.
//!
//! Sample s draws θ uniformly from the family's box with the generator seeded by `seed` and
//! positioned at sample s, so shard I/N holds exactly the samples the whole set holds at the
//! same indices, and the shards merged are the whole set's bytes.

use std::path::Path;

use backstep_nm::{Gains, KernelSolver};
use indicatif::ProgressBar;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use safetensors::SafeTensors;
use serde::{Deserialize, Serialize};

use super::family::{FamilyConfig, NmFamily};
use crate::dataset::{f64_safetensors, read_f64, Shard};
use crate::error::{Error, Result};
use crate::io;

/// The `format` of an n + m data set file's metadata.
pub const NM_DATASET_FORMAT: &str = "backstep-nm-gains/1";

/// How an n + m data set was generated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NmDataConfig {
    /// The base `[system]`.
    pub system: backstep_nm::SystemConfig,
    /// The `[family]` box and design.
    pub family: FamilyConfig,
    /// Intervals N of the gains' grid.
    pub n: usize,
    /// Samples of the whole set.
    pub samples: usize,
    /// Seed of the draw of θ.
    pub seed: u64,
}

impl NmDataConfig {
    /// The checked family.
    pub fn family(&self) -> Result<NmFamily> {
        NmFamily::new(self.system.clone(), self.family.clone())
    }

    /// Validate: the family, 4 ≤ N ≤ the solver's limit, at least one sample.
    pub fn check(&self) -> Result<NmFamily> {
        let family = self.family()?;
        if self.n < 4 || self.n > backstep_nm::kernel::MAX_N {
            return Err(Error::Family(format!(
                "n = {}: the gains' grid needs 4 ≤ N ≤ {}",
                self.n,
                backstep_nm::kernel::MAX_N
            )));
        }
        if self.samples == 0 {
            return Err(Error::Family(
                "samples = 0: a data set needs at least one sample".into(),
            ));
        }
        Ok(family)
    }

    /// θ of sample `s`: uniform in [low, high]^p, the generator at word 2·p·s.
    pub fn theta_at(&self, s: usize, p: usize) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_word_pos(2 * p as u128 * s as u128);
        (0..p)
            .map(|_| rng.gen_range(self.family.low..=self.family.high))
            .collect()
    }
}

/// The gains of one member on N intervals, by the n + m solver, in the family's design.
pub fn solve_gains(family: &NmFamily, theta: &[f64], n: usize) -> Result<Gains> {
    let system = family.member(theta)?;
    let kernels = KernelSolver::new(&system, n)?
        .with_design(family.design())
        .solve()?;
    Ok(kernels.gains())
}

/// Multipliers and gains: the whole data set, or one shard of it.
#[derive(Debug, Clone, PartialEq)]
pub struct NmDataset {
    /// How it was generated (`samples` counts the whole set).
    pub config: NmDataConfig,
    /// Which part this is; `None` for the whole set.
    pub shard: Option<Shard>,
    /// θ, `[len][p]`.
    pub theta: Vec<f64>,
    /// The gains of each sample, `[len][rows][N + 1]` (rows as [`Gains::rows`]).
    pub gains: Vec<f64>,
}

impl NmDataset {
    /// Generate shard `shard` (all for `None`), in parallel over samples, advancing `progress`
    /// once per sample. A failing solve names its sample and θ.
    pub fn generate(
        config: &NmDataConfig,
        shard: Option<Shard>,
        progress: &ProgressBar,
    ) -> Result<Self> {
        let family = config.check()?;
        if let Some(sh) = shard {
            sh.check(config.samples)?;
        }
        let p = family.len();
        let range = shard.map_or(0..config.samples, |sh| sh.range(config.samples));
        let first = range.start;
        let theta: Vec<Vec<f64>> = range.map(|s| config.theta_at(s, p)).collect();
        progress.set_length(theta.len() as u64);
        let solved: Vec<Result<Gains>> = theta
            .par_iter()
            .map(|t| {
                let g = solve_gains(&family, t, config.n);
                progress.inc(1);
                g
            })
            .collect();
        progress.finish();
        let width = family.rows() * (config.n + 1);
        let mut gains = Vec::with_capacity(theta.len() * width);
        for (index, g) in solved.into_iter().enumerate() {
            let g = g.map_err(|e| match e {
                Error::Nm(source) => Error::NmSample {
                    index: first + index,
                    theta: theta[index].clone(),
                    source: Box::new(source),
                },
                other => other,
            })?;
            g.rows().for_each(|r| gains.extend_from_slice(r));
        }
        Ok(NmDataset {
            config: config.clone(),
            shard,
            theta: theta.into_iter().flatten().collect(),
            gains,
        })
    }

    /// Samples held.
    pub fn len(&self) -> usize {
        self.theta.len() / self.p()
    }

    /// Whether no sample is held.
    pub fn is_empty(&self) -> bool {
        self.theta.is_empty()
    }

    /// p, multipliers per sample.
    pub fn p(&self) -> usize {
        self.config.family().map(|f| f.len()).unwrap_or(1).max(1)
    }

    /// Values per sample: rows × (N + 1).
    pub fn width(&self) -> usize {
        self.gains.len() / self.len().max(1)
    }

    /// θ of held sample s.
    pub fn theta_of(&self, s: usize) -> &[f64] {
        let p = self.p();
        &self.theta[s * p..(s + 1) * p]
    }

    /// The gains of held sample s, rows one after the other.
    pub fn gains_of(&self, s: usize) -> &[f64] {
        let w = self.width();
        &self.gains[s * w..(s + 1) * w]
    }

    /// The bytes of the safetensors file: `theta` and `gains` (F64), the config and shard
    /// in the metadata, in key order (the same data always give the same bytes).
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        let family = self.config.check()?;
        let (s, p, w) = (
            self.len(),
            family.len(),
            family.rows() * (self.config.n + 1),
        );
        let config = serde_json::to_string(&self.config).expect("config serialises");
        f64_safetensors(
            &[
                ("theta", &self.theta, vec![s, p]),
                ("gains", &self.gains, vec![s, w]),
            ],
            NM_DATASET_FORMAT,
            config,
            self.shard,
        )
        .map_err(|e| Error::Family(format!("data set: {e}")))
    }

    /// Write atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        io::write_atomic(path, &self.to_bytes()?)
    }

    /// Read a file written by [`Self::save`].
    pub fn load(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        Self::from_bytes(&bytes).map_err(|reason| Error::corrupt(path, reason))
    }

    /// Whether the bytes are an n + m data set (its metadata's format).
    pub fn is_nm(bytes: &[u8]) -> bool {
        SafeTensors::read_metadata(bytes).is_ok_and(|(_, h)| {
            h.metadata()
                .as_ref()
                .and_then(|m| m.get("format"))
                .is_some_and(|f| f == NM_DATASET_FORMAT)
        })
    }

    /// Parse and check the bytes of a data set file.
    pub fn from_bytes(bytes: &[u8]) -> std::result::Result<Self, String> {
        let (_, header) =
            SafeTensors::read_metadata(bytes).map_err(|e| format!("not safetensors: {e}"))?;
        let meta = header.metadata().as_ref().ok_or("no metadata")?;
        if meta.get("format").map(String::as_str) != Some(NM_DATASET_FORMAT) {
            return Err(format!(
                "format is not {NM_DATASET_FORMAT} (an n + m data set)"
            ));
        }
        let config: NmDataConfig =
            serde_json::from_str(meta.get("config").ok_or("no config in metadata")?)
                .map_err(|e| format!("config: {e}"))?;
        let family = config.check().map_err(|e| format!("config: {e}"))?;
        let shard = match meta.get("shard") {
            Some(text) => {
                let sh: Shard = text.parse().map_err(|e| format!("shard: {e}"))?;
                sh.check(config.samples)
                    .map_err(|e| format!("shard: {e}"))?;
                Some(sh)
            }
            None => None,
        };
        let st = SafeTensors::deserialize(bytes).map_err(|e| format!("not safetensors: {e}"))?;
        let s = shard.map_or(config.samples, |sh| sh.range(config.samples).len());
        let (p, w) = (family.len(), family.rows() * (config.n + 1));
        let theta = read_f64(&st, "theta", &[s, p])?;
        let gains = read_f64(&st, "gains", &[s, w])?;
        if gains.iter().chain(&theta).any(|v| !v.is_finite()) {
            return Err("holds values that are not finite".into());
        }
        Ok(NmDataset {
            config,
            shard,
            theta,
            gains,
        })
    }

    /// Join the shards of one data set (each of 0..N once, any order) into the whole set.
    pub fn merge(mut parts: Vec<NmDataset>) -> Result<Self> {
        let Some(first) = parts.first() else {
            return Err(Error::Family("merge: no data set given".into()));
        };
        if parts.len() == 1 && first.shard.is_none() {
            return Ok(parts.remove(0));
        }
        let config = first.config.clone();
        if parts.iter().any(|p| p.config != config) {
            return Err(Error::Family(
                "merge: the files are not shards of one data set (same system, family, n, samples, seed)".into(),
            ));
        }
        parts.sort_by_key(|p| p.shard.map(|sh| sh.index));
        let count = parts[0].shard.map_or(0, |sh| sh.count);
        let complete = parts.len() == count
            && parts
                .iter()
                .enumerate()
                .all(|(i, p)| p.shard == Some(Shard { index: i, count }));
        if !complete {
            return Err(Error::Family(
                "merge: need every shard 0/N … (N−1)/N of the data set exactly once".into(),
            ));
        }
        let mut whole = NmDataset {
            config,
            shard: None,
            theta: Vec::new(),
            gains: Vec::new(),
        };
        for p in parts {
            whole.theta.extend(p.theta);
            whole.gains.extend(p.gains);
        }
        Ok(whole)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn two_plus_two() -> NmDataConfig {
        let family = NmFamily::from_toml(
            r#"
            [system]
            lambda = [1.0, 1.5]
            mu = [2.0, 1.0]
            sigma_pm = [[0.5, 0.0], [0.0, 0.5]]
            sigma_mp = [[1.0, 0.5], [0.5, 1.0]]
            sigma_mm = [[0.0, 0.5], [0.3, 0.0]]
            q0 = [[0.5, 0.0], [0.0, 0.5]]
            "#,
        )
        .unwrap();
        NmDataConfig {
            system: family.system_config().clone(),
            family: family.config().clone(),
            n: 16,
            samples: 6,
            seed: 7,
        }
    }

    /// Shards merged are the whole set, byte for byte; the file round-trips.
    #[test]
    fn shards_merge_to_the_whole_set() {
        let config = two_plus_two();
        let bar = ProgressBar::hidden();
        let whole = NmDataset::generate(&config, None, &bar).unwrap();
        assert_eq!(whole.len(), 6);
        assert_eq!(whole.p(), 8);
        let parts: Vec<NmDataset> = (0..3)
            .map(|i| NmDataset::generate(&config, Some(Shard::new(i, 3).unwrap()), &bar).unwrap())
            .rev()
            .collect();
        let merged = NmDataset::merge(parts).unwrap();
        assert_eq!(merged.to_bytes().unwrap(), whole.to_bytes().unwrap());
        let back = NmDataset::from_bytes(&whole.to_bytes().unwrap()).unwrap();
        assert_eq!(back, whole);
        assert!(NmDataset::is_nm(&whole.to_bytes().unwrap()));
        // Each sample's gains are the solver's gains of its member.
        let family = config.family().unwrap();
        let g = solve_gains(&family, whole.theta_of(4), 16).unwrap();
        let flat: Vec<f64> = g.rows().flatten().copied().collect();
        assert_eq!(whole.gains_of(4), &flat[..]);
        assert!(whole.theta.iter().all(|t| (0.0..=2.0).contains(t)));
    }

    /// A shard list with a gap is refused.
    #[test]
    fn incomplete_shards_are_refused() {
        let config = two_plus_two();
        let bar = ProgressBar::hidden();
        let parts: Vec<NmDataset> = [0, 2]
            .iter()
            .map(|&i| NmDataset::generate(&config, Some(Shard::new(i, 3).unwrap()), &bar).unwrap())
            .collect();
        assert!(NmDataset::merge(parts)
            .unwrap_err()
            .to_string()
            .contains("every shard"));
    }
}
