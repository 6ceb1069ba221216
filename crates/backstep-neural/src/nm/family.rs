//! A family of n + m plants: a `[system]` whose couplings are multipliers of known shapes.
//!
//! ```text
//! σ_e(x) = θ_e s_e(x),    θ ∈ [low, high]^p,    e = 1..p
//! ```
//!
//! with s_e the nonzero coupling entries of the `[system]` table (Σ⁺⁺, Σ⁺⁻, Σ⁻⁺, Σ⁻⁻ in that
//! order, each row by row) and the speeds, Q0 and the free values fixed. The speeds fixing
//! the characteristics, every member's kernels jump on the same lines, so an operator's
//! output basis can hold the jumps where they are. The member θ = (1, …, 1) is the
//! `[system]` as written.

use backstep::plant::Coefficient;
use backstep_nm::{Design, System, SystemConfig};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// `[family]`: the box of the multipliers and the design whose gains are learned.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FamilyConfig {
    /// Smallest multiplier (default 0: the uncoupled plant is a member).
    #[serde(default = "default_low")]
    pub low: f64,
    /// Largest multiplier (default 2).
    #[serde(default = "default_high")]
    pub high: f64,
    /// `classical` (default) or `minimum-time`: which kernels' gains.
    #[serde(default = "default_design")]
    pub design: String,
    /// The member a run or a kernel report uses (p multipliers, default all 1: the
    /// `[system]` as written).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub theta: Option<Vec<f64>>,
}

fn default_low() -> f64 {
    0.0
}

fn default_high() -> f64 {
    2.0
}

fn default_design() -> String {
    "classical".into()
}

impl Default for FamilyConfig {
    fn default() -> Self {
        FamilyConfig {
            low: default_low(),
            high: default_high(),
            design: default_design(),
            theta: None,
        }
    }
}

/// Which of the four coupling matrices an entry of θ multiplies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Block {
    PlusPlus,
    PlusMinus,
    MinusPlus,
    MinusMinus,
}

impl Block {
    fn name(self) -> &'static str {
        match self {
            Block::PlusPlus => "sigma_pp",
            Block::PlusMinus => "sigma_pm",
            Block::MinusPlus => "sigma_mp",
            Block::MinusMinus => "sigma_mm",
        }
    }

    fn of(self, c: &mut SystemConfig) -> &mut Option<Vec<Vec<Coefficient>>> {
        match self {
            Block::PlusPlus => &mut c.sigma_pp,
            Block::PlusMinus => &mut c.sigma_pm,
            Block::MinusPlus => &mut c.sigma_mp,
            Block::MinusMinus => &mut c.sigma_mm,
        }
    }
}

/// The checked family: the base system, the box and the entries θ multiplies.
#[derive(Debug, Clone)]
pub struct NmFamily {
    system: SystemConfig,
    config: FamilyConfig,
    design: Design,
    /// (matrix, row, column) of θ_1..θ_p.
    entries: Vec<(Block, usize, usize)>,
    n: usize,
    m: usize,
    mu: Vec<f64>,
}

impl NmFamily {
    /// Check the base system and the box: a valid `[system]`, at least one nonzero coupling,
    /// low < high finite, a known design, and `theta` (if given) of length p inside the box.
    pub fn new(system: SystemConfig, config: FamilyConfig) -> Result<Self> {
        let checked = System::new(&system)?;
        let design = match config.design.as_str() {
            "classical" => Design::Classical,
            "minimum-time" => Design::MinimumTime,
            other => {
                return Err(Error::Family(format!(
                    "[family] design = \"{other}\": must be \"classical\" or \"minimum-time\""
                )))
            }
        };
        if !(config.low.is_finite() && config.high.is_finite() && config.low < config.high) {
            return Err(Error::Family(format!(
                "[family] low = {}, high = {}: the multipliers' box needs finite low < high",
                config.low, config.high
            )));
        }
        let mut entries = Vec::new();
        let mut probe = system.clone();
        for block in [
            Block::PlusPlus,
            Block::PlusMinus,
            Block::MinusPlus,
            Block::MinusMinus,
        ] {
            if let Some(rows) = block.of(&mut probe) {
                for (i, row) in rows.iter().enumerate() {
                    for (j, c) in row.iter().enumerate() {
                        if c.as_number() != Some(0.0) {
                            entries.push((block, i, j));
                        }
                    }
                }
            }
        }
        if entries.is_empty() {
            return Err(Error::Family(
                "[family]: the [system] has no nonzero coupling to multiply (give sigma_pp, sigma_pm, sigma_mp or sigma_mm)".into(),
            ));
        }
        let family = NmFamily {
            n: checked.n(),
            m: checked.m(),
            mu: checked.mu().to_vec(),
            system,
            config,
            design,
            entries,
        };
        if let Some(theta) = &family.config.theta {
            family.check_theta(theta)?;
        }
        Ok(family)
    }

    /// Read `[system]` and `[family]` (default box if absent) from an experiment file's text;
    /// other tables are refused.
    pub fn from_toml(text: &str) -> Result<Self> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct File {
            system: SystemConfig,
            #[serde(default)]
            family: FamilyConfig,
        }
        let file: File = toml::from_str(text).map_err(|e| Error::Family(e.message().into()))?;
        Self::new(file.system, file.family)
    }

    /// The base `[system]` as written.
    pub fn system_config(&self) -> &SystemConfig {
        &self.system
    }

    /// The `[family]` table.
    pub fn config(&self) -> &FamilyConfig {
        &self.config
    }

    /// The design whose gains the family's operator gives.
    pub fn design(&self) -> Design {
        self.design
    }

    /// n, right-going states.
    pub fn n(&self) -> usize {
        self.n
    }

    /// m, left-going states (controls).
    pub fn m(&self) -> usize {
        self.m
    }

    /// p, the number of multipliers.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Never true: a family has at least one multiplier.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The multiplier names, e.g. `sigma_mp[1][2]` (indices from 1).
    pub fn names(&self) -> Vec<String> {
        self.entries
            .iter()
            .map(|(b, i, j)| format!("{}[{}][{}]", b.name(), i + 1, j + 1))
            .collect()
    }

    /// The member of `[family] theta`, or (1, …, 1).
    pub fn theta(&self) -> Vec<f64> {
        self.config
            .theta
            .clone()
            .unwrap_or_else(|| vec![1.0; self.len()])
    }

    /// Gain rows per sample: m·n rows of K and m·m of L.
    pub fn rows(&self) -> usize {
        self.m * (self.n + self.m)
    }

    /// Where the gains jump on x = 1: L_ij(1, ·) for j > i at ξ = μ_j/μ_i (the characteristic
    /// through the origin); L_ij(1, ·) for j < i at ξ = 1 (zero on [0, 1), its diagonal value
    /// at ξ = 1 alone); the gains of K are continuous. Index as [`backstep_nm::Gains::rows`].
    pub fn jumps(&self) -> Vec<Option<f64>> {
        let (n, m) = (self.n, self.m);
        let mut out = vec![None; m * n];
        for i in 0..m {
            for j in 0..m {
                out.push(match j.cmp(&i) {
                    std::cmp::Ordering::Greater => Some(self.mu[j] / self.mu[i]),
                    std::cmp::Ordering::Less => Some(1.0),
                    std::cmp::Ordering::Equal => None,
                });
            }
        }
        out
    }

    /// Errors unless θ has length p, is finite and lies in the box.
    pub fn check_theta(&self, theta: &[f64]) -> Result<()> {
        if theta.len() != self.len() {
            return Err(Error::Family(format!(
                "θ has {} multipliers, but the family has {} ({})",
                theta.len(),
                self.len(),
                self.names().join(", ")
            )));
        }
        if let Some(e) = theta
            .iter()
            .position(|t| !(t.is_finite() && *t >= self.config.low && *t <= self.config.high))
        {
            return Err(Error::Family(format!(
                "θ of {} = {} lies outside the family's box [{}, {}]",
                self.names()[e],
                theta[e],
                self.config.low,
                self.config.high
            )));
        }
        Ok(())
    }

    /// Whether θ lies in the box (finite, of length p).
    pub fn contains(&self, theta: &[f64]) -> bool {
        self.check_theta(theta).is_ok()
    }

    /// The member σ_e = θ_e s_e as a `[system]` table (θ of length p; any finite values).
    pub fn member_config(&self, theta: &[f64]) -> Result<SystemConfig> {
        if theta.len() != self.len() || theta.iter().any(|t| !t.is_finite()) {
            return Err(Error::Family(format!(
                "θ must be {} finite multipliers ({}), got {theta:?}",
                self.len(),
                self.names().join(", ")
            )));
        }
        let mut c = self.system.clone();
        for (&(block, i, j), &t) in self.entries.iter().zip(theta) {
            let rows = block
                .of(&mut c)
                .as_mut()
                .expect("entries come from present blocks");
            let e = &mut rows[i][j];
            *e = match e {
                Coefficient::Constant(v) => Coefficient::Constant(t * *v),
                Coefficient::Expression(s) => Coefficient::Expression(format!("({t:.17})*({s})")),
            };
        }
        Ok(c)
    }

    /// The member σ_e = θ_e s_e, checked.
    pub fn member(&self, theta: &[f64]) -> Result<System> {
        Ok(System::new(&self.member_config(theta)?)?)
    }
}
