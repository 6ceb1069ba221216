//! Training pairs (θ, g) of the control-kernel operator.
//!
//! Half the samples (by default) are the θ of the observer canonical form
//! ([`backstep::kernel::Canonical`]) of plants with couplings m uniform in the box
//! |m_i| ≤ m̄_i; the other half are random smooth functions of the same size,
//!
//! ```text
//! θ(x) = ±A f(x)/max|f|,   f(x) = Σ_{k=0}^{K} (a_k cos kπx + b_k sin kπx)/(1 + k)^{3/2},
//! a_k, b_k ~ U(−1, 1)
//! ```
//!
//! with A the size max |θ| of a canonical sample drawn at random (so both halves have the
//! same distribution of sizes), because the estimate θ̂ of the gradient law is a sum of
//! delayed measurements, not a canonical form. g comes from the
//! numerical solve on the same grid. Every sample draws from its own seeded generator, so a
//! data set is the same for any number of threads.

use backstep::kernel::canonical::CanonicalBounds;
use backstep::kernel::convolution::control_kernel;
use backstep::kernel::Canonical;
use backstep::plant::{KnownPlant, ParamBounds};
use backstep::Theta;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::Activation;
use crate::error::{Error, Result};

/// Everything a control-kernel operator is built from: the plant and box of the canonical
/// map, the data set, the network and the training (`config.json` keeps it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControlKernelConfig {
    /// Right-going speed λ of the plant whose canonical forms are sampled.
    pub lambda: f64,
    /// Left-going speed μ: the operator holds for this μ only.
    pub mu: f64,
    /// Boundary coupling q ≠ 0.
    pub q: f64,
    /// Box |m_i| ≤ m̄_i of the couplings.
    pub m_bar: Theta,
    /// Number of (θ, g) pairs.
    pub samples: usize,
    /// Intervals of the grid of θ and g.
    pub n: usize,
    /// Seed of the data set, the split and the network's initialisation.
    pub seed: u64,
    /// Share of random smooth θ among the samples (the rest are canonical forms).
    pub random_fraction: f64,
    /// Highest wavenumber K of the random functions.
    pub random_modes: usize,
    /// Sensor points S of the branch input.
    pub sensors: usize,
    /// Width of the branch's two hidden layers.
    pub width: usize,
    /// POD modes p.
    pub modes: usize,
    /// Activation of the hidden layers.
    pub activation: Activation,
    /// Passes over the training set.
    pub epochs: usize,
    /// Samples per Adam step.
    pub batch_size: usize,
    /// Initial Adam learning rate.
    pub learning_rate: f64,
    /// The learning rate is multiplied by `lr_gamma` every `lr_step_epochs` epochs.
    pub lr_step_epochs: usize,
    /// Step factor of the learning rate.
    pub lr_gamma: f64,
    /// Share of the samples held out for the test loss.
    pub test_fraction: f64,
}

impl Default for ControlKernelConfig {
    fn default() -> Self {
        Self {
            lambda: 1.0,
            mu: 1.0,
            q: 1.0,
            m_bar: [2.0; 4],
            samples: 40000,
            n: 200,
            seed: 0,
            random_fraction: 0.5,
            random_modes: 8,
            sensors: 33,
            width: 128,
            modes: 24,
            activation: Activation::Silu,
            epochs: 600,
            batch_size: 64,
            learning_rate: 2e-3,
            lr_step_epochs: 150,
            lr_gamma: 0.5,
            test_fraction: 0.1,
        }
    }
}

impl ControlKernelConfig {
    /// Read and validate a TOML file of these fields (missing ones take their defaults).
    pub fn from_toml_file(path: &std::path::Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let config: Self = toml::from_str(&text)
            .map_err(|e| Error::corrupt(path, crate::config::toml_error(&text, &e)))?;
        config.check()?;
        Ok(config)
    }

    /// The plant (λ, μ, q) of the canonical map, checked.
    pub fn plant(&self) -> Result<KnownPlant> {
        Ok(KnownPlant::new(self.lambda, self.mu, self.q)?)
    }

    /// Validate every field.
    pub fn check(&self) -> Result<()> {
        self.plant()?;
        ParamBounds::new(self.m_bar)?;
        let bad = |name: &'static str, value: String, reason: &'static str| {
            Err(Error::InvalidConfig {
                name,
                value,
                reason,
            })
        };
        let counts = [
            ("samples", self.samples, 2),
            ("sensors", self.sensors, 2),
            ("width", self.width, 1),
            ("modes", self.modes, 1),
            ("epochs", self.epochs, 1),
            ("batch_size", self.batch_size, 1),
            ("lr_step_epochs", self.lr_step_epochs, 1),
        ];
        for (name, v, min) in counts {
            if v < min {
                return bad(name, format!("{v} (at least {min})"), "is too small");
            }
        }
        backstep::grid::check_n(self.n)?;
        if self.modes > self.n + 1 {
            return bad(
                "modes",
                self.modes.to_string(),
                "must not exceed the grid's n + 1 points",
            );
        }
        for (name, v) in [
            ("random_fraction", self.random_fraction),
            ("test_fraction", self.test_fraction),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return bad(name, v.to_string(), "must lie in [0, 1]");
            }
        }
        for (name, v) in [
            ("learning_rate", self.learning_rate),
            ("lr_gamma", self.lr_gamma),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(name, v.to_string(), "must be a finite number > 0");
            }
        }
        Ok(())
    }

    /// The largest |θ| over the box's corners: [`CanonicalBounds::for_box`] without its
    /// safety margin (the size of the random samples when there are no canonical ones).
    pub fn theta_bar(&self) -> Result<f64> {
        Ok(CanonicalBounds::for_box(&self.plant()?, &self.m_bar)?.theta / CanonicalBounds::MARGIN)
    }
}

/// Pairs (θ, g) on the grid x_j = j/n, row-major `[samples][n + 1]`.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlKernelData {
    /// How the set was made.
    pub config: ControlKernelConfig,
    /// θ(x_j) per sample.
    pub theta: Vec<f64>,
    /// g(x_j) per sample.
    pub g: Vec<f64>,
    /// Whether sample s is a random function (else a canonical form).
    pub random: Vec<bool>,
}

impl ControlKernelData {
    /// Generate the set of `config` (in parallel; the same for any number of threads).
    pub fn generate(config: &ControlKernelConfig) -> Result<Self> {
        config.check()?;
        let plant = config.plant()?;
        let n = config.n;
        let n_random = (config.samples as f64 * config.random_fraction).round() as usize;
        // Sample s draws from stream s + 1 of the seed: the canonical forms first (samples
        // n_random..), whose sizes the random functions (samples ..n_random) then take.
        let rng = |s: usize| {
            let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
            rng.set_stream(s as u64 + 1);
            rng
        };
        let canonical: Vec<Vec<f64>> = (n_random..config.samples)
            .into_par_iter()
            .map(|s| {
                let mut rng = rng(s);
                let mut m = [0.0; 4];
                for (m_i, b) in m.iter_mut().zip(&config.m_bar) {
                    *m_i = rng.gen_range(-b..=*b);
                }
                Ok(Canonical::of(&plant.with_m(m)?, n)?.theta)
            })
            .collect::<Result<_>>()?;
        let sizes: Vec<f64> = if canonical.is_empty() {
            vec![config.theta_bar()?]
        } else {
            canonical.iter().map(|t| max_abs(t)).collect()
        };
        let random: Vec<Vec<f64>> = (0..n_random)
            .into_par_iter()
            .map(|s| {
                let mut rng = rng(s);
                let size = sizes[rng.gen_range(0..sizes.len())];
                random_theta(&mut rng, n, config.random_modes, size)
            })
            .collect();
        let rows: Vec<(Vec<f64>, Vec<f64>)> = random
            .into_par_iter()
            .chain(canonical)
            .map(|theta| {
                let mut g = vec![0.0; n + 1];
                control_kernel(config.mu, &theta, &mut g)?;
                Ok((theta, g))
            })
            .collect::<Result<_>>()?;
        let mut data = Self {
            config: config.clone(),
            theta: Vec::with_capacity(config.samples * (n + 1)),
            g: Vec::with_capacity(config.samples * (n + 1)),
            random: (0..config.samples).map(|s| s < n_random).collect(),
        };
        for (theta, g) in rows {
            data.theta.extend(theta);
            data.g.extend(g);
        }
        Ok(data)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.random.len()
    }

    /// True without samples.
    pub fn is_empty(&self) -> bool {
        self.random.is_empty()
    }

    /// θ of sample `s`.
    pub fn theta(&self, s: usize) -> &[f64] {
        let w = self.config.n + 1;
        &self.theta[s * w..(s + 1) * w]
    }

    /// g of sample `s`.
    pub fn g(&self, s: usize) -> &[f64] {
        let w = self.config.n + 1;
        &self.g[s * w..(s + 1) * w]
    }
}

/// max |v|.
fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0_f64, |m, x| m.max(x.abs()))
}

/// A random smooth θ with max |θ| = `size` and a random sign (module docs).
fn random_theta(rng: &mut ChaCha8Rng, n: usize, modes: usize, size: f64) -> Vec<f64> {
    let coef: Vec<(f64, f64)> = (0..=modes)
        .map(|k| {
            let w = (1.0 + k as f64).powf(-1.5);
            (w * rng.gen_range(-1.0..=1.0), w * rng.gen_range(-1.0..=1.0))
        })
        .collect();
    let f: Vec<f64> = (0..=n)
        .map(|j| {
            let x = j as f64 / n as f64;
            coef.iter()
                .enumerate()
                .map(|(k, (a, b))| {
                    let w = k as f64 * std::f64::consts::PI * x;
                    a * w.cos() + b * w.sin()
                })
                .sum()
        })
        .collect();
    let sign = if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
    let scale = sign * size / max_abs(&f).max(1e-300);
    f.iter().map(|v| scale * v).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The set is reproducible, its canonical samples are canonical forms of the box, its
    /// random samples no larger than the largest of them, and every g solves the Volterra equation's discrete form.
    #[test]
    fn samples_are_seeded_bounded_and_solved() {
        let config = ControlKernelConfig {
            samples: 12,
            n: 40,
            ..Default::default()
        };
        let a = ControlKernelData::generate(&config).unwrap();
        assert_eq!(a, ControlKernelData::generate(&config).unwrap());
        assert_eq!(a.random.iter().filter(|r| **r).count(), 6);
        let canonical_max = (0..a.len())
            .filter(|&s| !a.random[s])
            .map(|s| max_abs(a.theta(s)))
            .fold(0.0, f64::max);
        for s in 0..a.len() {
            let theta = a.theta(s);
            let max = max_abs(theta);
            assert!(
                max <= canonical_max * (1.0 + 1e-12),
                "{max} > {canonical_max}"
            );
            let mut g = vec![0.0; 41];
            control_kernel(config.mu, theta, &mut g).unwrap();
            assert_eq!(g, a.g(s));
            if !a.random[s] {
                // θ(0) = (λ q m3 + m2 m3)/(λ + μ) has |θ(0)| ≤ (2·2 + 2·2)/2 on the box.
                assert!(theta[0].abs() <= 4.0 + 1e-12);
            }
        }
        let other =
            ControlKernelData::generate(&ControlKernelConfig { seed: 1, ..config }).unwrap();
        assert_ne!(a.theta, other.theta);
    }

    #[test]
    fn bad_settings_are_refused() {
        for config in [
            ControlKernelConfig {
                samples: 1,
                ..Default::default()
            },
            ControlKernelConfig {
                q: 0.0,
                ..Default::default()
            },
            ControlKernelConfig {
                random_fraction: 1.5,
                ..Default::default()
            },
            ControlKernelConfig {
                modes: 500,
                ..Default::default()
            },
            ControlKernelConfig {
                mu: -1.0,
                ..Default::default()
            },
        ] {
            assert!(ControlKernelData::generate(&config).is_err(), "{config:?}");
        }
    }
}
