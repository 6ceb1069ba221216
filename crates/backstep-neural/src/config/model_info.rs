//! The saved model's description (`config.json`): [`ModelInfo`], [`HeadInfo`], and the
//! input scaling training and inference share ([`InputScaling`]).

use backstep::plant::{KnownPlant, VaryingFamily};
use backstep::Theta;
use serde::{Deserialize, Serialize};

use super::dataset::check_m_bar;
use super::*;
use crate::error::{Error, Result};

/// The input scaling of the DeepONet, shared by training and inference
/// (`docs/neural-operator.md`, "Inputs and normalisation" and "The m3 factor"):
///
/// ```text
/// branch input  m / m̄           trunk input  (2x − 1, 2ξ − 1)           m̃3 = m3 / m̄3
/// ```
///
/// m̃3 is also entry 2 of the branch input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputScaling {
    /// Half-widths m̄ of the training box.
    pub m_bar: Theta,
}

impl InputScaling {
    /// The branch input m / m̄.
    #[inline]
    pub fn branch_input(&self, m: &Theta) -> Theta {
        std::array::from_fn(|i| m[i] / self.m_bar[i])
    }

    /// The trunk input (2x − 1, 2ξ − 1): the triangle mapped into [−1, 1]².
    #[inline]
    pub fn trunk_input(&self, x: f64, xi: f64) -> [f64; 2] {
        [2.0 * x - 1.0, 2.0 * xi - 1.0]
    }

    /// The output factor m̃3 = m3 / m̄3 (both kernels vanish with m3).
    #[inline]
    pub fn m3_factor(&self, m: &Theta) -> f64 {
        m[2] / self.m_bar[2]
    }
}

/// Everything needed to rebuild and use a trained operator: `config.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelInfo {
    /// Always [`MODEL_FORMAT`].
    pub format: String,
    /// Network sizes.
    pub model: DeepOnetConfig,
    /// λ the kernels were computed for.
    pub lambda: f64,
    /// μ the kernels were computed for.
    pub mu: f64,
    /// q the kernels were computed for.
    pub q: f64,
    /// Half-widths m̄ of the training box; the branch sees m / m̄.
    pub m_bar: Theta,
    /// Scale s_α of α/m̃3 (RMS over the training set): α̂ = m̃3 s_α × network output.
    pub alpha_scale: f64,
    /// Scale s_β of β, likewise.
    pub beta_scale: f64,
    /// The data the model was trained on.
    pub dataset: DatasetConfig,
    /// The training configuration.
    pub train: TrainConfig,
    /// Results of the training run.
    pub summary: TrainSummary,
    /// The least-squares head, if one was fitted (`head.safetensors`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub head: Option<HeadInfo>,
}

/// How the least-squares head of a model was fitted (`docs/neural-operator.md`,
/// "Least-squares head").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeadInfo {
    /// Modes r per kernel.
    pub modes: usize,
    /// The data set the head was fitted on.
    pub dataset: DatasetConfig,
    /// Relative singular-value cutoff of the least-squares solve.
    pub rcond: f64,
    /// Columns of the feature matrix the cutoff dropped (its numerical rank deficit).
    pub dropped: usize,
    /// Seconds the fit took.
    pub seconds: f64,
}

impl ModelInfo {
    /// Parse and validate the bytes of a `config.json`.
    ///
    /// The error is a plain message; [`ModelInfo::load`] puts the path in front.
    pub fn from_slice(bytes: &[u8]) -> std::result::Result<Self, String> {
        let info: ModelInfo =
            serde_json::from_slice(bytes).map_err(|e| format!("invalid config: {e}"))?;
        info.validate().map_err(|e| e.to_string())?;
        Ok(info)
    }

    /// Check the fields a model's use depends on: the format tag, the network sizes, the
    /// plant, the box and the output scales.
    pub fn validate(&self) -> Result<()> {
        if self.format != MODEL_FORMAT {
            return Err(invalid(
                "format",
                format!("{:?}", self.format),
                "must be \"backstep-deeponet/2\"",
            ));
        }
        self.model.check()?;
        self.plant()?;
        check_m_bar(&self.m_bar)?;
        for (name, s) in [
            ("alpha_scale", self.alpha_scale),
            ("beta_scale", self.beta_scale),
        ] {
            if !(s.is_finite() && s > 0.0) {
                return Err(invalid(name, shown(s), "must be finite and > 0"));
            }
        }
        Ok(())
    }

    /// The known plant (λ, μ, q) the model was trained for, validated.
    pub fn plant(&self) -> Result<KnownPlant> {
        Ok(KnownPlant::new(self.lambda, self.mu, self.q)?)
    }

    /// Check that the model was trained for this plant's λ, μ, q.
    pub fn check_plant(&self, plant: &KnownPlant) -> Result<()> {
        for (name, trained, requested) in [
            ("lambda", self.lambda, plant.lambda),
            ("mu", self.mu, plant.mu),
            ("q", self.q, plant.q),
        ] {
            let close = (trained - requested).abs() <= 1e-12 * (1.0 + trained.abs());
            // `close` is false if either side is NaN: a mismatch.
            if !close {
                return Err(Error::PlantMismatch {
                    name,
                    trained,
                    requested,
                });
            }
        }
        Ok(())
    }

    /// Check that the model was trained for this plant family: `None` asks for constant λ, μ
    /// and unit shapes (then [`ModelInfo::check_plant`] compares λ, μ, q).
    pub fn check_family(&self, family: Option<&VaryingFamily>) -> Result<()> {
        let requested = family.filter(|f| f.as_constant().is_none());
        let trained = self.dataset.varying_family();
        if trained == requested {
            return Ok(());
        }
        let show = |f: Option<&VaryingFamily>| match f {
            Some(f) => format!(
                "lambda = {}, mu = {}, q = {}, g = [{}]",
                f.lambda,
                f.mu,
                f.q,
                f.g.iter()
                    .map(|g| g.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            None => "constant coefficients".into(),
        };
        Err(Error::FamilyMismatch {
            trained: show(trained),
            requested: show(requested),
        })
    }

    /// The input scaling of this model.
    pub fn scaling(&self) -> InputScaling {
        InputScaling { m_bar: self.m_bar }
    }

    /// The branch input m / m̄ ([`InputScaling::branch_input`]).
    pub fn branch_input(&self, m: &Theta) -> Theta {
        self.scaling().branch_input(m)
    }

    /// The trunk input (2x − 1, 2ξ − 1) ([`InputScaling::trunk_input`]).
    pub fn trunk_input(&self, x: f64, xi: f64) -> [f64; 2] {
        self.scaling().trunk_input(x, xi)
    }

    /// The output factor m̃3 = m3 / m̄3 ([`InputScaling::m3_factor`]).
    pub fn m3_factor(&self, m: &Theta) -> f64 {
        self.scaling().m3_factor(m)
    }
}
