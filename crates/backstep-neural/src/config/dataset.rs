//! How a kernel data set is drawn: [`DatasetConfig`].

use backstep::plant::{KnownPlant, VaryingFamily};
use backstep::Theta;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::*;
use crate::error::Result;

/// How a kernel data set is generated (`docs/neural-operator.md`, "Dataset").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DatasetConfig {
    /// Number of parameter vectors S. Default 2000, at least 1.
    pub samples: usize,
    /// Intervals N of the kernel triangle grid. Default 50, at least 2; the two kernels on the
    /// triangle must fit the core crate's memory limit ([`backstep::grid::check_triangle`]).
    pub n: usize,
    /// Seed of the ChaCha8 generator drawing m. Default 0.
    pub seed: u64,
    /// Half-widths m̄ of the parameter box. Default (4, 4, 4, 4), each > 0.
    pub m_bar: Theta,
    /// Transport speed λ > 0. Default 1.
    pub lambda: f64,
    /// Transport speed μ > 0. Default 1.
    pub mu: f64,
    /// Boundary reflection q. Default 1.
    pub q: f64,
    /// The plant family when λ, μ or the coupling shapes vary in x: the kernels are those of
    /// m_i(x) = θ_i g_i(x) with θ drawn from the box (the `m` of the data), and `lambda`, `mu`,
    /// `q` must be the family's values at x = 0. Default none: constant λ, μ, unit shapes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub family: Option<VaryingFamily>,
}

impl Default for DatasetConfig {
    fn default() -> Self {
        Self {
            samples: 2000,
            n: 50,
            seed: 0,
            m_bar: [4.0; 4],
            lambda: 1.0,
            mu: 1.0,
            q: 1.0,
            family: None,
        }
    }
}

impl DatasetConfig {
    /// Validate the configuration.
    pub fn check(&self) -> Result<()> {
        if self.samples == 0 {
            return Err(invalid("samples", self.samples, "must be at least 1"));
        }
        backstep::grid::check_triangle(self.n)?;
        check_m_bar(&self.m_bar)?;
        let plant = self.plant()?;
        if let Some(family) = &self.family {
            let grid = family.grid(2)?;
            let at_zero = KnownPlant::new(grid.lambda[0], grid.mu[0], family.q)?;
            if at_zero != plant {
                return Err(invalid(
                    "family",
                    format!("{at_zero:?} at x = 0"),
                    "lambda, mu and q must be the family's values at x = 0",
                ));
            }
        }
        Ok(())
    }

    /// The family's coefficients when they vary in x (`None` for a constant family).
    pub fn varying_family(&self) -> Option<&VaryingFamily> {
        self.family.as_ref().filter(|f| f.as_constant().is_none())
    }

    /// The known plant (λ, μ, q), validated.
    pub fn plant(&self) -> Result<KnownPlant> {
        Ok(KnownPlant::new(self.lambda, self.mu, self.q)?)
    }

    /// The S parameter vectors, drawn in order from the seeded generator.
    pub fn draw_m(&self) -> Vec<Theta> {
        (0..self.samples).map(|s| self.draw_m_at(s)).collect()
    }

    /// Parameter vector `s`: four uniform draws from the seeded ChaCha8 stream at word
    /// [`WORDS_PER_SAMPLE`] · s, the same values as drawing samples 0..s first, so that any
    /// part of the data set can be generated alone.
    pub fn draw_m_at(&self, s: usize) -> Theta {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_word_pos(WORDS_PER_SAMPLE * s as u128);
        std::array::from_fn(|i| rng.gen_range(-self.m_bar[i]..=self.m_bar[i]))
    }
}

/// 32-bit words of the generator's stream one parameter vector uses: a uniform f64 in a closed
/// range takes one 64-bit draw, and m has four.
pub const WORDS_PER_SAMPLE: u128 = 8;

pub(super) fn check_m_bar(m_bar: &Theta) -> Result<()> {
    for &b in m_bar {
        if !(b.is_finite() && b > 0.0) {
            return Err(invalid("m_bar", b, "must be finite and > 0"));
        }
    }
    Ok(())
}
