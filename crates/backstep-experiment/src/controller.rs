//! The controllers a run can close the loop with, by their command-line names.

use serde::Serialize;

/// Which controller closes the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// Backstepping with the true parameters.
    Exact,
    /// U = 0.
    OpenLoop,
    /// Adaptive backstepping, gains from the numerical kernel solver.
    Adaptive,
    /// Adaptive backstepping, gains from the trained neural operator (Û).
    AdaptiveNeural,
    /// Adaptive output feedback: couplings unknown, the measurement y = φ(0) alone.
    AdaptiveOutputFeedback,
    /// Adaptive output feedback, the control kernel ĝ from the trained operator θ̂ ↦ ĝ.
    AdaptiveOutputFeedbackNeural,
    /// Backstepping with the true parameters on the state of a boundary observer.
    OutputFeedback,
}

impl ControllerKind {
    /// Every controller, in the order the Python package lists them (`CONTROLLERS`).
    pub const ALL: [Self; 7] = [
        Self::Adaptive,
        Self::AdaptiveNeural,
        Self::AdaptiveOutputFeedback,
        Self::AdaptiveOutputFeedbackNeural,
        Self::Exact,
        Self::OpenLoop,
        Self::OutputFeedback,
    ];

    /// The name used on the command line and in reports (`exact`, `open-loop`, `adaptive`,
    /// `adaptive-neural`, `adaptive-output-feedback`, `adaptive-output-feedback-neural`,
    /// `output-feedback`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Exact => "exact",
            Self::OpenLoop => "open-loop",
            Self::Adaptive => "adaptive",
            Self::AdaptiveNeural => "adaptive-neural",
            Self::AdaptiveOutputFeedback => "adaptive-output-feedback",
            Self::AdaptiveOutputFeedbackNeural => "adaptive-output-feedback-neural",
            Self::OutputFeedback => "output-feedback",
        }
    }

    /// Whether the controller estimates the couplings m (and so recomputes its gains each step).
    pub fn is_adaptive(self) -> bool {
        matches!(self, Self::Adaptive | Self::AdaptiveNeural)
    }

    /// Whether the controller reads the plant through its boundary sensor only.
    pub fn is_output_feedback(self) -> bool {
        matches!(
            self,
            Self::OutputFeedback
                | Self::AdaptiveOutputFeedback
                | Self::AdaptiveOutputFeedbackNeural
        )
    }

    /// Whether the controller is adaptive output feedback (its control kernel from the
    /// numerical solve or the operator).
    pub fn is_adaptive_output(self) -> bool {
        matches!(
            self,
            Self::AdaptiveOutputFeedback | Self::AdaptiveOutputFeedbackNeural
        )
    }

    /// Whether the controller reads a trained operator (`--model`, the guard's settings).
    pub fn is_neural(self) -> bool {
        matches!(
            self,
            Self::AdaptiveNeural | Self::AdaptiveOutputFeedbackNeural
        )
    }

    /// Whether the controller applies the true plant's gains.
    pub fn uses_true_plant(self) -> bool {
        matches!(self, Self::Exact | Self::OutputFeedback)
    }
}

impl std::str::FromStr for ControllerKind {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|c| c.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = Self::ALL.iter().map(|c| c.name()).collect();
                format!("unknown controller {s:?}: use one of {}", names.join(", "))
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_back_and_typos_list_the_choices() {
        for c in ControllerKind::ALL {
            assert_eq!(c.name().parse::<ControllerKind>(), Ok(c));
        }
        let e = "adaptiv".parse::<ControllerKind>().unwrap_err();
        assert!(
            e.contains("adaptive, adaptive-neural, adaptive-output-feedback, adaptive-output-feedback-neural, exact"),
            "{e}"
        );
    }
}
