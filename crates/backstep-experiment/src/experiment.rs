//! Experiment files: the TOML that `backstep simulate --config`, `backstep table` and
//! `backstep.simulate(config=…)` read.
//!
//! ```toml
//! [sim]                 # backstep::sim::SimConfig
//! n = 50
//! dt = 0.005
//! [sim.plant]           # backstep::VaryingPlant: numbers, or expressions of x in quotes
//! m = [0.4, 0.6, 1.0, 0.8]
//! [adaptive]            # backstep::adaptive::AdaptiveConfig
//! rho = [40.0, 40.0, 40.0, 40.0]
//! [guard]               # backstep_neural::GuardConfig (adaptive-neural only)
//! every = 1
//! [observer]            # backstep::sim::ObserverConfig (output-feedback only)
//! sensor = "anti-collocated"
//! [adaptive_output]     # backstep::adaptive::AdaptiveOutputConfig (adaptive-output-feedback)
//! estimator = "gradient"
//! [proportional]        # controllers::proportional::ProportionalConfig (proportional)
//! gain = 0.5
//! [actuator]            # backstep::sim::ActuatorConfig: the input delay
//! delay = 0.01
//! [design]              # DesignConfig: the reflection the law keeps (exact)
//! keep_reflection = 0.3
//! ```
//!
//! Every field is optional; missing ones take the paper's values.

use std::path::Path;

use anyhow::{anyhow, Context, Result};
use backstep::adaptive::{AdaptiveConfig, AdaptiveOutputConfig};
use backstep::sim::{ActuatorConfig, ObserverConfig, SimConfig};
use backstep::VaryingPlant;
use backstep_neural::config::toml_error;
use backstep_neural::GuardConfig;
use serde::{Deserialize, Serialize};

use crate::controllers::proportional::ProportionalConfig;
use crate::nonlinear::ModelConfig;

/// A complete experiment: plant, grid, time stepping and adaptive settings.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Experiment {
    /// Plant, grid, horizon, scheme and initial data.
    pub sim: SimConfig,
    /// Adaptive-law gains, bounds and initial values.
    pub adaptive: AdaptiveConfig,
    /// The on-line check of the operator in `adaptive-neural` runs.
    pub guard: GuardConfig,
    /// The observer of `output-feedback` runs: sensor, noise, seed and initial estimate (the
    /// noise and seed also of `adaptive-output-feedback` runs).
    pub observer: ObserverConfig,
    /// `adaptive-output-feedback`: estimator, gains, bounds and initial estimates.
    pub adaptive_output: AdaptiveOutputConfig,
    /// `proportional`: the gain of U = −k ψ(1) (default 0.5 without the table).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub proportional: Option<ProportionalConfig>,
    /// The nonlinear PDE whose linearisation `[sim.plant]` is (derived from it when given),
    /// and that `--plant nonlinear` runs on.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model: Option<ModelConfig>,
    /// The actuator between controller and plant: the input delay `delay` (docs/actuation.md).
    #[serde(skip_serializing_if = "ActuatorConfig::is_ideal")]
    pub actuator: ActuatorConfig,
    /// Options of the backstepping design: `keep_reflection` (`exact` only).
    #[serde(skip_serializing_if = "DesignConfig::is_default")]
    pub design: DesignConfig,
}

/// Options of the backstepping design (`[design]`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DesignConfig {
    /// The part ρ̃ of the plant's proximal reflection ρ the law keeps: U = −(ρ − ρ̃) ψ(1) +
    /// ∫α ψ + ∫β φ, target φ(1) = ρ̃ ψ(1); finite. Default 0 (full cancellation).
    pub keep_reflection: f64,
}

impl DesignConfig {
    /// Whether it is the default design (full cancellation).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

impl Experiment {
    /// Read a TOML file (not yet validated: see [`Experiment::check`]).
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read config {}", path.display()))?;
        Self::parse(&text).map_err(|e| {
            // `FILE:LINE:COL: message` when the error has a position.
            let sep = if e.starts_with(|c: char| c.is_ascii_digit()) {
                ""
            } else {
                " "
            };
            anyhow!("malformed config {}:{sep}{e}", path.display())
        })
    }

    /// The traffic preset of `experiments/traffic-arz.toml`: the ARZ road of `[model]`'s
    /// defaults, N = 50, dt = 0.25 s, T = 240 s.
    pub fn traffic() -> Result<Self> {
        Self {
            sim: SimConfig {
                n: 50,
                dt: 0.25,
                t_final: 240.0,
                ..SimConfig::default()
            },
            model: Some(ModelConfig::default()),
            ..Self::default()
        }
        .linearized()
    }

    /// The file at `path`, or the paper's case without one.
    pub fn load_or_default(path: Option<&Path>) -> Result<Self> {
        path.map_or_else(|| Ok(Self::default()), Self::load)
    }

    /// Parse TOML text; the error reads `LINE:COL: message (at `the line`)`. With a `[model]`
    /// table, `[sim.plant]` is its linearisation.
    pub fn parse(text: &str) -> std::result::Result<Self, String> {
        let exp: Self = toml::from_str(text).map_err(|e| toml_error(text, &e))?;
        exp.linearized().map_err(|e| e.to_string())
    }

    /// With a `[model]`, the experiment whose `[sim.plant]` is the model's linearisation (a
    /// `[sim.plant]` of its own is refused unless it is that one).
    pub fn linearized(mut self) -> Result<Self> {
        if let Some(model) = &self.model {
            let plant = model.linearization()?;
            if self.sim.plant != VaryingPlant::default() && self.sim.plant != plant {
                return Err(anyhow!("a [model] experiment's plant is the model's linearisation: remove [sim.plant] (backstep linearize prints it)"));
            }
            self.sim.plant = plant;
        }
        Ok(self)
    }

    /// Validate every section.
    pub fn check(&self) -> Result<()> {
        self.sim.check()?;
        self.check_controllers()
    }

    /// Validate the sections other than `[sim]` (the closed loop checks that one).
    pub fn check_controllers(&self) -> Result<()> {
        self.adaptive.check()?;
        self.guard.check()?;
        self.observer.check()?;
        self.adaptive_output.check()?;
        self.actuator.check()?;
        if !self.design.keep_reflection.is_finite() {
            anyhow::bail!(
                "keep_reflection = {} must be a finite number",
                self.design.keep_reflection
            );
        }
        if let Some(m) = &self.model {
            m.check()?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

    const PAPER: &str = include_str!("../../../experiments/paper.toml");

    #[test]
    fn errors_name_the_line_the_column_and_the_key() {
        let e = Experiment::parse("[sim]\nn = 50\n[sim.plant]\nm = [1.0, 2.0, 3.0]\n").unwrap_err();
        assert!(e.starts_with("4:5:"), "{e}");
        assert!(e.contains("m = [1.0, 2.0, 3.0]"), "{e}");
        let e = Experiment::parse("[sim]\nnn = 50\n").unwrap_err();
        assert!(e.starts_with("2:1:") && e.contains("nn"), "{e}");
        let e = Experiment::parse("[sim\n").unwrap_err();
        assert!(e.starts_with("1:"), "{e}");
        let e = Experiment::parse("[sim]\ndt = \"fast\"\n").unwrap_err();
        assert!(e.contains("dt = \"fast\""), "{e}");
        assert_eq!(Experiment::parse(PAPER).unwrap(), Experiment::default());
    }

    #[test]
    fn actuator_and_design_tables_round_trip_and_stay_out_of_the_default_echo() {
        let text = "[sim.plant]\nlambda = 1.0\nmu = 1.0\nq = 1.0\nm = [0.0, 0.0, 0.0, 0.0]\nreflection = 0.6\n[actuator]\ndelay = 0.01\n[design]\nkeep_reflection = 0.3\n";
        let exp = Experiment::parse(text).unwrap();
        assert_eq!(exp.sim.plant.reflection, 0.6);
        assert_eq!(exp.actuator.delay, 0.01);
        assert_eq!(exp.design.keep_reflection, 0.3);
        let back = toml::to_string(&exp).unwrap();
        assert_eq!(Experiment::parse(&back).unwrap(), exp);
        let echo = serde_json::to_value(Experiment::default()).unwrap();
        assert!(echo.get("actuator").is_none() && echo.get("design").is_none());
        assert!(echo["sim"]["plant"].get("reflection").is_none());
        let bad = Experiment::parse("[actuator]\ndelay = -1.0\n").unwrap();
        assert!(bad.check().is_err());
    }

    /// 10 000 seeded cases of random bytes and of mutated valid files: the parser and the
    /// validation return errors, never panic.
    #[test]
    fn random_and_mutated_files_never_panic() {
        let config = Config {
            cases: 10_000,
            failure_persistence: None,
            ..Config::default()
        };
        let mut runner =
            TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &[3; 32]));
        let bytes = PAPER.as_bytes().to_vec();
        let len = bytes.len();
        // Random bytes, or the paper's file with 1–7 byte flips, insertions or truncations.
        let strategy = prop_oneof![
            prop::collection::vec(any::<u8>(), 0..400),
            prop::collection::vec((0..len, any::<u8>(), 0..3u8), 1..8).prop_map(move |edits| {
                let mut v = bytes.clone();
                for (at, byte, kind) in edits {
                    if v.is_empty() {
                        break;
                    }
                    let at = at.min(v.len() - 1);
                    match kind {
                        0 => v[at] = byte,
                        1 => v.insert(at, byte),
                        _ => v.truncate(at),
                    }
                }
                v
            }),
        ];
        runner
            .run(&strategy, |bytes| {
                let text = String::from_utf8_lossy(&bytes);
                if let Ok(exp) = Experiment::parse(&text) {
                    let _ = exp.check();
                }
                Ok(())
            })
            .unwrap();
    }
}
