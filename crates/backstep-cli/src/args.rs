//! Arguments shared by several commands. Every numeric flag takes negative values in the
//! natural spelling (`--q -0.7`, `--m -3,3.5,-2,1`).

use anyhow::{bail, Result};
use backstep::{GeneralPlant, KnownPlant};
use clap::Args;

/// The known plant data `--lambda`, `--mu`, `--q`; each one not given keeps its base value
/// (the paper's 1 for `kernel` and `dataset`, the config file's for `simulate`).
#[derive(Debug, Clone, Copy, Default, Args)]
pub struct PlantArgs {
    /// Speed λ > 0 of ψ [default: 1; simulate: the config's].
    #[arg(long, allow_hyphen_values = true)]
    pub lambda: Option<f64>,
    /// Speed μ > 0 of φ [default: 1; simulate: the config's].
    #[arg(long, allow_hyphen_values = true)]
    pub mu: Option<f64>,
    /// Boundary reflection q [default: 1; simulate: the config's].
    #[arg(long, allow_hyphen_values = true)]
    pub q: Option<f64>,
}

impl PlantArgs {
    /// A general plant with the flags given applied (each a number), validated as numbers.
    pub fn apply_general(&self, mut base: GeneralPlant) -> Result<GeneralPlant> {
        KnownPlant {
            lambda: self.lambda.unwrap_or(1.0),
            mu: self.mu.unwrap_or(1.0),
            q: self.q.unwrap_or(base.q),
        }
        .check()?;
        if let Some(v) = self.lambda {
            base.lambda = v.into();
        }
        if let Some(v) = self.mu {
            base.mu = v.into();
        }
        if let Some(v) = self.q {
            base.q = v;
        }
        Ok(base)
    }
}

/// `--m m1,m2,m3,m4` as the four couplings.
pub fn parse_m(m: &[f64]) -> Result<[f64; 4]> {
    match m {
        [a, b, c, d] => Ok([*a, *b, *c, *d]),
        _ => bail!("--m needs exactly four values m1,m2,m3,m4, got {}", m.len()),
    }
}

pub use crate::limits::check_kernel_work;
