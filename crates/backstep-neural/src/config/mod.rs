//! The serde configuration types: how a data set is drawn ([`DatasetConfig`]), the network
//! sizes ([`DeepOnetConfig`]), the training schedule ([`TrainConfig`]) and the saved model's
//! description ([`ModelInfo`], the model folder's `config.json`), with the input scaling
//! ([`InputScaling`]) that training and inference share. None of this needs burn.
//!
//! See `docs/neural-operator.md` for the architecture, the normalisation and the file formats.

mod dataset;
mod model_info;
mod network;
mod training;

pub use dataset::{DatasetConfig, WORDS_PER_SAMPLE};
pub use model_info::{HeadInfo, InputScaling, ModelInfo};
pub use network::{Activation, BranchKind, DeepOnetConfig};
pub use training::{TrainConfig, TrainSummary};

use crate::error::Error;
/// Format tag of `config.json`.
pub const MODEL_FORMAT: &str = "backstep-deeponet/2";

/// Largest width, basis size or channel count a network may have.
pub const MAX_WIDTH: usize = 1 << 14;
/// Largest `conv_size`.
pub const MAX_CONV_SIZE: usize = 1 << 10;
/// Largest number of trainable scalars of a network.
pub const MAX_PARAMETERS: usize = 1 << 28;

pub(crate) use backstep::error::shown;

fn invalid(name: &'static str, value: impl ToString, reason: &'static str) -> Error {
    Error::InvalidConfig {
        name,
        value: value.to_string(),
        reason,
    }
}

/// A TOML parse error as `LINE:COL: message (at \`the line\`)`, 1-based, from the error's span
/// in `text`; the bare message when it has no span.
pub fn toml_error(text: &str, e: &toml::de::Error) -> String {
    let message = e.message().trim();
    let Some(span) = e.span() else {
        return message.to_string();
    };
    let before = text.get(..span.start).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    let source_line = text.lines().nth(line - 1).unwrap_or("").trim();
    let at = if source_line.is_empty() || source_line.len() > 80 {
        String::new()
    } else {
        format!(" (at `{source_line}`)")
    };
    format!("{line}:{col}: {message}{at}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use backstep::plant::KnownPlant;
    use backstep::Theta;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn same_seed_gives_same_draws_and_other_seed_differs() {
        let c = DatasetConfig {
            samples: 4,
            n: 4,
            ..Default::default()
        };
        assert_eq!(c.draw_m(), c.draw_m());
        let d = DatasetConfig {
            seed: 1,
            ..c.clone()
        };
        assert_ne!(c.draw_m(), d.draw_m());
    }

    /// Drawing sample s alone gives the value of one generator drawing samples 0..=s in
    /// order (how data sets were drawn before samples could be drawn alone), for several
    /// seeds and boxes.
    #[test]
    fn each_sample_alone_continues_the_sequential_stream() {
        for (seed, m_bar) in [
            (0, [4.0; 4]),
            (7, [0.5, 3.0, 1e-3, 20.0]),
            (u64::MAX, [1.0; 4]),
        ] {
            let c = DatasetConfig {
                samples: 3000,
                seed,
                m_bar,
                ..Default::default()
            };
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            for s in 0..c.samples {
                let sequential: Theta =
                    std::array::from_fn(|i| rng.gen_range(-m_bar[i]..=m_bar[i]));
                assert_eq!(c.draw_m_at(s), sequential, "seed {seed}, sample {s}");
            }
        }
    }

    #[test]
    fn parameter_count_matches_the_layers() {
        // 4·128+128 + 128·128+128 + 128·130+130 (branch), 2·128+128 + 128·128+128 + 128·64+64
        // (trunk), 2 biases.
        let c = DeepOnetConfig::default();
        let branch = 640 + 16_512 + 16_770;
        let trunk = 384 + 16_512 + 8_256;
        assert_eq!(c.parameters(), branch + trunk + 2);
    }

    #[test]
    fn absurd_sizes_are_rejected_without_overflow() {
        let huge = DeepOnetConfig {
            branch: BranchKind::Conv2d,
            conv_size: usize::MAX,
            conv_channels: usize::MAX,
            ..Default::default()
        };
        assert!(huge.check().is_err());
        let wide = DeepOnetConfig {
            branch_width: MAX_WIDTH,
            trunk_width: MAX_WIDTH,
            ..Default::default()
        };
        assert!(wide.check().unwrap_err().to_string().contains("parameters"));
    }

    #[test]
    fn nan_plant_is_a_mismatch() {
        let info: ModelInfo = serde_json::from_str(include_str!(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../models/deeponet/config.json"
        )))
        .unwrap();
        let mut nan = KnownPlant::paper();
        nan.mu = f64::NAN;
        assert!(info.check_plant(&nan).is_err());
        assert!(info.check_plant(&KnownPlant::paper()).is_ok());
    }
}
