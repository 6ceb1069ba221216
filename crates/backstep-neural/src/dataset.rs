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
//! metadata: format = "backstep-kernels/1", config = DatasetConfig as JSON
//! ```
//!
//! so that Python reads it with `safetensors.numpy.load_file`.

use std::collections::HashMap;
use std::path::Path;

use backstep::grid::Triangle;
use indicatif::ProgressBar;
use rayon::prelude::*;
use safetensors::{Dtype, SafeTensors};

pub use crate::config::DatasetConfig;
use crate::error::{Error, Result};
use crate::io;

/// Format tag stored in the safetensors metadata.
pub const DATASET_FORMAT: &str = "backstep-kernels/1";

/// Parameter vectors and their kernels on one triangle grid.
#[derive(Debug, Clone, PartialEq)]
pub struct KernelDataset {
    /// How the data was generated.
    pub config: DatasetConfig,
    /// Parameter vectors m, one per sample.
    pub m: Vec<[f64; 4]>,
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
        config.check()?;
        let plant = config.plant()?;
        let m = config.draw_m();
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
                index,
                m: m[index],
                source: Box::new(source),
            })?;
            alpha.extend_from_slice(&k.alpha);
            beta.extend_from_slice(&k.beta);
        }
        Ok(Self {
            config: config.clone(),
            m,
            alpha,
            beta,
        })
    }

    /// Check that the buffers agree with the configuration (S samples, P points each) and
    /// hold finite values only.
    pub fn check(&self) -> Result<()> {
        self.config.check()?;
        let (s, p) = (self.config.samples, self.points());
        let bad = |name: &'static str, got: usize, want: usize| {
            Err(Error::InvalidConfig {
                name,
                value: format!("{got} values"),
                reason: if want == s {
                    "must have one entry per sample (config.samples)"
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
        let bytes_of = |v: &[f64]| -> Vec<u8> { v.iter().flat_map(|a| a.to_le_bytes()).collect() };
        let buffers = [
            ("m", bytes_of(&m_flat), vec![s, 4]),
            ("alpha", bytes_of(&self.alpha), vec![s, p]),
            ("beta", bytes_of(&self.beta), vec![s, p]),
            ("x", bytes_of(&x), vec![p]),
            ("xi", bytes_of(&xi), vec![p]),
        ];
        let serialise = |e: safetensors::SafeTensorError| Error::InvalidConfig {
            name: "data",
            value: e.to_string(),
            reason: "must serialise as safetensors",
        };
        let views = buffers
            .iter()
            .map(|(name, data, shape)| {
                safetensors::tensor::TensorView::new(Dtype::F64, shape.clone(), data)
                    .map(|v| (*name, v))
            })
            .collect::<std::result::Result<Vec<_>, _>>()
            .map_err(serialise)?;
        let mut meta = HashMap::new();
        meta.insert("format".to_string(), DATASET_FORMAT.to_string());
        meta.insert(
            "config".to_string(),
            serde_json::to_string(&self.config).expect("config serialises"),
        );
        safetensors::serialize(views, Some(meta)).map_err(serialise)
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
        let st = SafeTensors::deserialize(bytes).map_err(|e| format!("not safetensors: {e}"))?;
        let p = Triangle { n: config.n }.len();
        let s = config.samples;
        let m_flat = read_f64(&st, "m", &[s, 4])?;
        let alpha = read_f64(&st, "alpha", &[s, p])?;
        let beta = read_f64(&st, "beta", &[s, p])?;
        let m = m_flat
            .chunks_exact(4)
            .map(|c| [c[0], c[1], c[2], c[3]])
            .collect();
        let data = Self {
            config,
            m,
            alpha,
            beta,
        };
        data.check().map_err(|e| e.to_string())?;
        Ok(data)
    }
}

/// Read an F64 tensor of the given shape.
fn read_f64(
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
