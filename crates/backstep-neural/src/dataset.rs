//! Training data for the operator: parameter vectors m and their kernels α, β
//! (`docs/neural-operator.md`, "Dataset").
//!
//! m is drawn uniformly from the box [−m̄₁, m̄₁] × … × [−m̄₄, m̄₄] with a seeded ChaCha8
//! generator; the kernels come from the marching solver [`backstep::solve_kernels`] on an
//! N-interval triangle grid, or, for a plant family whose coefficients vary in x
//! ([`DatasetConfig::family`]), from [`backstep::VaryingSolver`] with m_i(x) = m_i g_i(x). The file format is safetensors:
//!
//! ```text
//! m      F64 [S, 4]     parameter vectors
//! alpha  F64 [S, P]     α(x_i, ξ_j) packed by rows, P = (N+1)(N+2)/2
//! beta   F64 [S, P]     β(x_i, ξ_j) packed by rows
//! x      F64 [P]        x_i of each packed entry
//! xi     F64 [P]        ξ_j of each packed entry
//! metadata: format = "backstep-kernels/1", config = DatasetConfig as JSON,
//!           shard = "I/N" (only in a shard file)
//! ```
//!
//! so that Python reads it with `safetensors.numpy.load_file`. Sample s's m comes from its own
//! place in the seeded stream ([`DatasetConfig::draw_m_at`]), so [`Shard`] I of N can be
//! generated alone and [`KernelDataset::merge`] joins the shards into the data set that one
//! run writes, byte for byte.

use std::collections::{BTreeMap, HashMap};
use std::ops::Range;
use std::path::Path;

use backstep::grid::Triangle;
use indicatif::ProgressBar;
use rayon::prelude::*;
use safetensors::{Dtype, SafeTensors};

pub use crate::config::DatasetConfig;
use crate::error::{Error, Result};
use crate::io;
use backstep::Theta;

/// Format tag stored in the safetensors metadata.
pub const DATASET_FORMAT: &str = "backstep-kernels/1";

/// Part `index` (from 0) of `count` of a data set: the samples
/// ⌊index·S/count⌋ ≤ s < ⌊(index+1)·S/count⌋.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// Which part, 0 ≤ index < count.
    pub index: usize,
    /// Number of parts, ≥ 1.
    pub count: usize,
}

impl Shard {
    /// Validated constructor: `index < count`.
    pub fn new(index: usize, count: usize) -> Result<Self> {
        if index >= count {
            return Err(Error::InvalidConfig {
                name: "shard",
                value: format!("{index}/{count}"),
                reason: "must be I/N with 0 ≤ I < N (shards count from 0)",
            });
        }
        Ok(Self { index, count })
    }

    /// The sample indices of this shard of `samples`.
    pub fn range(&self, samples: usize) -> Range<usize> {
        let at = |i: usize| (i as u128 * samples as u128 / self.count as u128) as usize;
        at(self.index)..at(self.index + 1)
    }

    /// Check that every shard of `samples` holds at least one sample.
    pub fn check(&self, samples: usize) -> Result<()> {
        Self::new(self.index, self.count)?;
        if self.count > samples {
            return Err(Error::InvalidConfig {
                name: "shard",
                value: self.to_string(),
                reason: "needs at least one sample per shard: N ≤ samples",
            });
        }
        Ok(())
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl std::str::FromStr for Shard {
    type Err = Error;

    /// `I/N`, e.g. `0/4`.
    fn from_str(text: &str) -> Result<Self> {
        let bad = || Error::InvalidConfig {
            name: "shard",
            value: text.to_string(),
            reason: "must be I/N with 0 ≤ I < N, e.g. 0/4",
        };
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let parse = |v: &str| v.trim().parse::<usize>().map_err(|_| bad());
        Self::new(parse(i)?, parse(n)?)
    }
}

/// Parameter vectors and their kernels on one triangle grid: the whole data set, or one
/// [`Shard`] of it.
#[derive(Debug, Clone, PartialEq)]
pub struct KernelDataset {
    /// How the data set was generated (`samples` counts the whole set, not just this shard).
    pub config: DatasetConfig,
    /// Which part of the data set this is; `None` for the whole set.
    pub shard: Option<Shard>,
    /// Parameter vectors m, one per sample.
    pub m: Vec<Theta>,
    /// α packed by rows, sample after sample: `alpha[s * P + k]`.
    pub alpha: Vec<f64>,
    /// β packed like `alpha`.
    pub beta: Vec<f64>,
}

impl KernelDataset {
    /// Generate the data set (in parallel over samples), without a progress bar.
    pub fn generate(config: &DatasetConfig) -> Result<Self> {
        Self::generate_with_progress(config, &ProgressBar::hidden())
    }

    /// Generate the data set, advancing `progress` once per sample.
    ///
    /// The result does not depend on the number of threads: m is drawn sequentially first.
    /// If the solver fails, the error ([`Error::Sample`]) names the first failing sample.
    pub fn generate_with_progress(config: &DatasetConfig, progress: &ProgressBar) -> Result<Self> {
        Self::generate_part(config, None, progress)
    }

    /// Generate shard `shard` of the data set (all of it for `None`), advancing `progress`
    /// once per sample. Its samples equal those of the whole set at the same indices.
    pub fn generate_part(
        config: &DatasetConfig,
        shard: Option<Shard>,
        progress: &ProgressBar,
    ) -> Result<Self> {
        config.check()?;
        if let Some(sh) = shard {
            sh.check(config.samples)?;
        }
        let plant = config.plant()?;
        let range = shard.map_or(0..config.samples, |sh| sh.range(config.samples));
        let first = range.start;
        let m: Vec<Theta> = range.map(|s| config.draw_m_at(s)).collect();
        let p_len = Triangle { n: config.n }.len();
        progress.set_length(m.len() as u64);
        let kernels: Vec<backstep::Result<backstep::Kernels>> = match config.varying_family() {
            None => m
                .par_iter()
                .map(|mi| {
                    let k = plant
                        .with_m(*mi)
                        .and_then(|p| backstep::solve_kernels(&p, config.n));
                    progress.inc(1);
                    k
                })
                .collect(),
            // m_i(x) = θ_i g_i(x) with θ = m: one varying-coefficient solver per thread.
            Some(family) => {
                let grid = family.grid(config.n)?;
                m.par_iter()
                    .map_init(
                        || backstep::VaryingSolver::new(grid.clone()),
                        |solver, theta| {
                            let mut k = backstep::Kernels::zeros(config.n);
                            let solved = match solver {
                                Ok(s) => s.kernels(theta, &mut k).map(|()| k),
                                Err(e) => Err(e.clone()),
                            };
                            progress.inc(1);
                            solved
                        },
                    )
                    .collect()
            }
        };
        progress.finish();
        let mut alpha = Vec::with_capacity(m.len() * p_len);
        let mut beta = Vec::with_capacity(m.len() * p_len);
        for (index, k) in kernels.into_iter().enumerate() {
            let k = k.map_err(|source| Error::Sample {
                index: first + index,
                m: m[index],
                source: Box::new(source),
            })?;
            alpha.extend_from_slice(&k.alpha);
            beta.extend_from_slice(&k.beta);
        }
        Ok(Self {
            config: config.clone(),
            shard,
            m,
            alpha,
            beta,
        })
    }

    /// Join the shards of one data set (each of 0..N once, in any order) into the whole set,
    /// equal to generating it in one run. A single unsharded data set is returned as it is.
    pub fn merge(mut parts: Vec<KernelDataset>) -> Result<Self> {
        let bad = |value: String, reason: &'static str| Error::InvalidConfig {
            name: "shards",
            value,
            reason,
        };
        let Some(first) = parts.first() else {
            return Err(bad("none".into(), "need at least one data set"));
        };
        if parts.len() == 1 && first.shard.is_none() {
            return Ok(parts.remove(0));
        }
        let config = first.config.clone();
        let mut listed = Vec::with_capacity(parts.len());
        for part in &parts {
            part.check()?;
            if part.config != config {
                return Err(bad(
                    serde_json::to_string(&part.config).expect("config serialises"),
                    "must all be shards of one data set (same samples, n, seed, m_bar, lambda, mu, q)",
                ));
            }
            let Some(sh) = part.shard else {
                return Err(bad(
                    "a whole data set".into(),
                    "cannot be merged with others: only shards (dataset --shard I/N) can",
                ));
            };
            listed.push(sh);
        }
        parts.sort_by_key(|p| p.shard.map(|sh| sh.index));
        let count = listed[0].count;
        let complete = parts.len() == count
            && parts
                .iter()
                .enumerate()
                .all(|(i, p)| p.shard == Some(Shard { index: i, count }));
        if !complete {
            let mut names: Vec<String> = listed.iter().map(Shard::to_string).collect();
            names.sort();
            return Err(bad(
                names.join(", "),
                "must be every shard 0/N … (N−1)/N of the data set exactly once",
            ));
        }
        let mut whole = Self {
            config,
            shard: None,
            m: Vec::with_capacity(parts.iter().map(|p| p.m.len()).sum()),
            alpha: Vec::new(),
            beta: Vec::new(),
        };
        let p_len = whole.points();
        whole.alpha.reserve(whole.config.samples * p_len);
        whole.beta.reserve(whole.config.samples * p_len);
        for part in parts {
            whole.m.extend_from_slice(&part.m);
            whole.alpha.extend_from_slice(&part.alpha);
            whole.beta.extend_from_slice(&part.beta);
        }
        whole.check()?;
        Ok(whole)
    }

    /// The sample indices this data set holds: all S, or its shard's.
    pub fn range(&self) -> Range<usize> {
        self.shard
            .map_or(0..self.config.samples, |sh| sh.range(self.config.samples))
    }

    /// Check that the buffers agree with the configuration (S samples, P points each) and
    /// hold finite values only.
    pub fn check(&self) -> Result<()> {
        self.config.check()?;
        if let Some(sh) = self.shard {
            sh.check(self.config.samples)?;
        }
        let (s, p) = (self.range().len(), self.points());
        let bad = |name: &'static str, got: usize, want: usize| {
            Err(Error::InvalidConfig {
                name,
                value: format!("{got} values"),
                reason: if want == s {
                    "must have one entry per sample (config.samples, or the shard's part)"
                } else {
                    "must have samples × (N+1)(N+2)/2 values"
                },
            })
        };
        if self.m.len() != s {
            return bad("m", self.m.len(), s);
        }
        let sp = s.saturating_mul(p);
        for (name, v) in [("alpha", &self.alpha), ("beta", &self.beta)] {
            if v.len() != sp {
                return bad(name, v.len(), sp);
            }
        }
        let finite = self.m.iter().flatten().chain(&self.alpha).chain(&self.beta);
        if let Some(v) = finite.copied().find(|v| !v.is_finite()) {
            return Err(Error::InvalidConfig {
                name: "data",
                value: v.to_string(),
                reason: "every m, alpha and beta value must be finite",
            });
        }
        Ok(())
    }

    /// Number of samples S.
    pub fn len(&self) -> usize {
        self.m.len()
    }

    /// Whether the data set has no samples.
    pub fn is_empty(&self) -> bool {
        self.m.is_empty()
    }

    /// Packed triangle length P = (N+1)(N+2)/2.
    pub fn points(&self) -> usize {
        Triangle { n: self.config.n }.len()
    }

    /// α of sample `s`, packed by rows.
    pub fn alpha_of(&self, s: usize) -> &[f64] {
        let p = self.points();
        &self.alpha[s * p..(s + 1) * p]
    }

    /// β of sample `s`, packed by rows.
    pub fn beta_of(&self, s: usize) -> &[f64] {
        let p = self.points();
        &self.beta[s * p..(s + 1) * p]
    }

    /// The data set as the bytes of a safetensors file.
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        self.check()?;
        let (x, xi) = triangle_coordinates(self.config.n);
        let s = self.len();
        let p = self.points();
        let m_flat: Vec<f64> = self.m.iter().flatten().copied().collect();
        let config = serde_json::to_string(&self.config).expect("config serialises");
        f64_safetensors(
            &[
                ("m", &m_flat, vec![s, 4]),
                ("alpha", &self.alpha, vec![s, p]),
                ("beta", &self.beta, vec![s, p]),
                ("x", &x, vec![p]),
                ("xi", &xi, vec![p]),
            ],
            DATASET_FORMAT,
            config,
            self.shard,
        )
        .map_err(|e| Error::InvalidConfig {
            name: "data",
            value: e.to_string(),
            reason: "must serialise as safetensors",
        })
    }

    /// Write the data set as safetensors, atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        io::write_atomic(path, &self.to_bytes()?)
    }

    /// Read a data set written by [`KernelDataset::save`].
    pub fn load(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        Self::from_bytes(&bytes).map_err(|reason| Error::corrupt(path, reason))
    }

    /// Parse and validate the bytes of a data set file; the error is a plain message
    /// ([`KernelDataset::load`] puts the path in front).
    pub fn from_bytes(bytes: &[u8]) -> std::result::Result<Self, String> {
        let (_, header) =
            SafeTensors::read_metadata(bytes).map_err(|e| format!("not safetensors: {e}"))?;
        let meta = header.metadata().as_ref().ok_or("no metadata")?;
        if meta.get("format").map(String::as_str) != Some(DATASET_FORMAT) {
            return Err(format!("format is not {DATASET_FORMAT}"));
        }
        let config: DatasetConfig =
            serde_json::from_str(meta.get("config").ok_or("no config in metadata")?)
                .map_err(|e| format!("config: {e}"))?;
        config.check().map_err(|e| format!("config: {e}"))?;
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
        let p = Triangle { n: config.n }.len();
        let s = shard.map_or(config.samples, |sh| sh.range(config.samples).len());
        let m_flat = read_f64(&st, "m", &[s, 4])?;
        let alpha = read_f64(&st, "alpha", &[s, p])?;
        let beta = read_f64(&st, "beta", &[s, p])?;
        let m = m_flat
            .chunks_exact(4)
            .map(|c| [c[0], c[1], c[2], c[3]])
            .collect();
        let data = Self {
            config,
            shard,
            m,
            alpha,
            beta,
        };
        data.check().map_err(|e| e.to_string())?;
        Ok(data)
    }
}

/// A data set file's bytes: each `(name, values, shape)` as an F64 tensor, and the metadata
/// `format`, `config` (JSON) and, for a shard, `shard`, in key order ([`sorted_metadata`]).
pub(crate) fn f64_safetensors(
    tensors: &[(&str, &[f64], Vec<usize>)],
    format: &str,
    config: String,
    shard: Option<Shard>,
) -> std::result::Result<Vec<u8>, safetensors::SafeTensorError> {
    let buffers: Vec<Vec<u8>> = tensors
        .iter()
        .map(|(_, v, _)| v.iter().flat_map(|a| a.to_le_bytes()).collect())
        .collect();
    let views = tensors
        .iter()
        .zip(&buffers)
        .map(|((name, _, shape), data)| {
            safetensors::tensor::TensorView::new(Dtype::F64, shape.clone(), data)
                .map(|v| (*name, v))
        })
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let mut meta = BTreeMap::new();
    meta.insert("format".to_string(), format.to_string());
    meta.insert("config".to_string(), config);
    if let Some(sh) = shard {
        meta.insert("shard".to_string(), sh.to_string());
    }
    let hashed: HashMap<String, String> = meta.clone().into_iter().collect();
    let written = serde_json::to_string(&hashed).expect("metadata serialises");
    let mut bytes = safetensors::serialize(views, Some(hashed))?;
    sorted_metadata(&mut bytes, &written, &meta);
    Ok(bytes)
}

/// Put the metadata entries of a serialised file in key order, so that the same data set
/// always has the same bytes. The writer emits them in hash-map order: `written` is that
/// JSON object, `sorted` the same entries; both have the same length.
pub(crate) fn sorted_metadata(bytes: &mut [u8], written: &str, sorted: &BTreeMap<String, String>) {
    let sorted = serde_json::to_string(sorted).expect("metadata serialises");
    let header_len = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes")) as usize;
    let header = &mut bytes[8..8 + header_len];
    if let Some(at) = header
        .windows(written.len())
        .position(|w| w == written.as_bytes())
    {
        header[at..at + sorted.len()].copy_from_slice(sorted.as_bytes());
    }
}

/// Read an F64 tensor of the given shape.
pub(crate) fn read_f64(
    st: &SafeTensors<'_>,
    name: &str,
    shape: &[usize],
) -> std::result::Result<Vec<f64>, String> {
    let t = st.tensor(name).map_err(|e| format!("tensor {name}: {e}"))?;
    if t.dtype() != Dtype::F64 || t.shape() != shape {
        return Err(format!(
            "tensor {name}: expected F64 {shape:?}, found {:?} {:?}",
            t.dtype(),
            t.shape()
        ));
    }
    Ok(t.data()
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect())
}

/// Coordinates (x_i, ξ_j) of the packed triangle entries of an N-interval grid.
pub fn triangle_coordinates(n: usize) -> (Vec<f64>, Vec<f64>) {
    let len = Triangle { n }.len();
    let mut x = Vec::with_capacity(len);
    let mut xi = Vec::with_capacity(len);
    for i in 0..=n {
        for j in 0..=i {
            x.push(i as f64 / n as f64);
            xi.push(j as f64 / n as f64);
        }
    }
    (x, xi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dataset_round_trips_through_safetensors() {
        let config = DatasetConfig {
            samples: 5,
            n: 8,
            seed: 3,
            ..Default::default()
        };
        let data = KernelDataset::generate(&config).unwrap();
        assert_eq!(data.alpha.len(), 5 * 45);
        assert!(data.m.iter().flatten().all(|v| v.abs() <= 4.0));
        let dir = std::env::temp_dir().join(format!("backstep-ds-{}", std::process::id()));
        let path = dir.join("d.safetensors");
        data.save(&path).unwrap();
        let back = KernelDataset::load(&path).unwrap();
        assert_eq!(back, data);
        assert_eq!(
            KernelDataset::from_bytes(&data.to_bytes().unwrap()),
            Ok(data)
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A solver failure names the sample and its m once; the core error is the source.
    #[test]
    fn failing_solve_names_the_sample() {
        let config = DatasetConfig {
            samples: 20,
            n: 10,
            m_bar: [100.0; 4],
            ..Default::default()
        };
        let err = KernelDataset::generate(&config).unwrap_err();
        let Error::Sample { index, m, source } = &err else {
            panic!("expected a sample error, got {err:?}");
        };
        assert_eq!(*m, config.draw_m()[*index]);
        let shown = err.to_string();
        assert!(
            shown.starts_with(&format!("sample {index}, m = [")),
            "{shown}"
        );
        // The cause is not repeated in the message (anyhow's `{:#}` appends it once).
        assert!(!shown.contains(&source.to_string()), "{shown}");
        let chained = std::error::Error::source(&err).map(|s| s.to_string());
        assert_eq!(chained, Some(source.to_string()));
    }

    #[test]
    fn inconsistent_buffers_are_rejected() {
        let config = DatasetConfig {
            samples: 2,
            n: 4,
            ..Default::default()
        };
        let mut data = KernelDataset::generate(&config).unwrap();
        assert!(data.check().is_ok());
        data.alpha.pop();
        assert!(data.check().is_err());
        assert!(data.to_bytes().is_err());
        data.alpha.push(f64::NAN);
        assert!(data.check().unwrap_err().to_string().contains("finite"));
    }

    fn small() -> DatasetConfig {
        DatasetConfig {
            samples: 23,
            n: 6,
            seed: 11,
            m_bar: [3.0, 2.0, 1.5, 0.5],
            ..Default::default()
        }
    }

    fn shards(config: &DatasetConfig, count: usize) -> Vec<KernelDataset> {
        (0..count)
            .map(|i| {
                let sh = Some(Shard::new(i, count).unwrap());
                KernelDataset::generate_part(config, sh, &ProgressBar::hidden()).unwrap()
            })
            .collect()
    }

    #[test]
    fn shards_partition_the_samples_in_order() {
        for (samples, count) in [(23, 1), (23, 4), (23, 23), (2000, 3), (usize::MAX, 7)] {
            let mut next = 0;
            for i in 0..count {
                let r = Shard::new(i, count).unwrap().range(samples);
                assert_eq!(r.start, next);
                assert!(r.len() >= samples / count && r.len() <= samples / count + 1);
                next = r.end;
            }
            assert_eq!(next, samples);
        }
        assert_eq!(
            "2/5".parse::<Shard>().unwrap(),
            Shard { index: 2, count: 5 }
        );
        for bad in ["5/5", "1", "-1/4", "a/b", "1/0", ""] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
        let err = KernelDataset::generate_part(
            &small(),
            Some(Shard::new(0, 24).unwrap()),
            &ProgressBar::hidden(),
        )
        .unwrap_err();
        assert!(err.to_string().contains("N ≤ samples"), "{err}");
    }

    /// The merged shards are the whole data set: equal values and equal file bytes, for shard
    /// files given in any order; each shard round-trips through its file.
    #[test]
    fn merged_shards_equal_the_whole_data_set_byte_for_byte() {
        let config = small();
        let whole = KernelDataset::generate(&config).unwrap();
        let bytes = whole.to_bytes().unwrap();
        for count in [1, 2, 5, 23] {
            let mut parts = shards(&config, count);
            for part in &parts {
                let back = KernelDataset::from_bytes(&part.to_bytes().unwrap()).unwrap();
                assert_eq!(&back, part);
            }
            parts.reverse();
            let merged = KernelDataset::merge(parts).unwrap();
            assert_eq!(merged, whole, "{count} shards");
            assert_eq!(merged.to_bytes().unwrap(), bytes, "{count} shards");
        }
    }

    /// The metadata entries are written in key order, whatever order the hash map holds
    /// them in: fresh maps (fresh hash keys) give the same bytes each time.
    #[test]
    fn the_same_data_set_always_has_the_same_bytes() {
        let config = small();
        let data = KernelDataset::generate(&config).unwrap();
        let first = data.to_bytes().unwrap();
        for _ in 0..20 {
            assert_eq!(data.to_bytes().unwrap(), first);
        }
        let bytes = shards(&config, 3)[1].to_bytes().unwrap();
        let len = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        let header = std::str::from_utf8(&bytes[8..8 + len]).unwrap();
        let (config_at, format_at, shard_at) = (
            header.find(r#""config":"#).unwrap(),
            header.find(r#""format":"#).unwrap(),
            header.find(r#""shard":"1/3""#).unwrap(),
        );
        assert!(config_at < format_at && format_at < shard_at, "{header}");
    }

    #[test]
    fn incomplete_or_foreign_shards_are_refused() {
        let config = small();
        let msg = |parts: Vec<KernelDataset>| KernelDataset::merge(parts).unwrap_err().to_string();
        let parts = shards(&config, 3);
        let e = msg(vec![parts[0].clone(), parts[2].clone()]);
        assert!(e.contains("0/3, 2/3") && e.contains("exactly once"), "{e}");
        let e = msg(vec![parts[0].clone(), parts[1].clone(), parts[1].clone()]);
        assert!(e.contains("1/3, 1/3"), "{e}");
        let other = shards(
            &DatasetConfig {
                seed: 12,
                ..config.clone()
            },
            3,
        );
        let e = msg(vec![parts[0].clone(), parts[1].clone(), other[2].clone()]);
        assert!(
            e.contains("shards of one data set") && e.contains("\"seed\":12"),
            "{e}"
        );
        let whole = KernelDataset::generate(&config).unwrap();
        let e = msg(vec![whole.clone(), parts[0].clone()]);
        assert!(e.contains("only shards"), "{e}");
        assert!(msg(vec![]).contains("at least one"));
        // A single whole data set merges to itself; a single shard of several does not.
        assert_eq!(KernelDataset::merge(vec![whole.clone()]).unwrap(), whole);
        assert!(KernelDataset::merge(vec![parts[0].clone()]).is_err());
    }

    #[test]
    fn grid_beyond_the_memory_limit_is_rejected() {
        let config = DatasetConfig {
            samples: 1,
            n: backstep::grid::MAX_N,
            ..Default::default()
        };
        assert!(matches!(
            KernelDataset::generate(&config).unwrap_err(),
            Error::Core(backstep::Error::TooLarge { .. })
        ));
    }
}
