//! The saved model folder: `model.safetensors` (the weights, as burn writes them) beside
//! `config.json` ([`ModelInfo`]); `docs/neural-operator.md`, "Model folder".
//!
//! Reading needs no burn: [`ModelInfo::load`] here and
//! [`PlainDeepOnet::load`](crate::PlainDeepOnet::load) for the weights. Writing and loading
//! the weights as a burn module (`save_model`, `load_burn`) need the `train` feature.

use std::path::{Path, PathBuf};

pub use crate::config::{ModelInfo, TrainSummary, MODEL_FORMAT};
use crate::error::{Error, Result};
use crate::io;

#[cfg(feature = "train")]
mod burn_io;
#[cfg(feature = "train")]
pub use burn_io::{load_burn, save_model};

/// File name of the weights inside a model folder.
pub const WEIGHTS_FILE: &str = "model.safetensors";
/// File name of the configuration inside a model folder.
pub const CONFIG_FILE: &str = "config.json";

impl ModelInfo {
    /// Read and validate `config.json` in `dir`.
    pub fn load(dir: &Path) -> Result<Self> {
        check_dir(dir)?;
        let path = dir.join(CONFIG_FILE);
        let bytes = io::read_model_file(&path)?;
        check_kind(&path, &bytes, MODEL_FORMAT)?;
        ModelInfo::from_slice(&bytes).map_err(|reason| Error::corrupt(&path, reason))
    }
}

/// What a model's `format` tag says it is, in words (`None` for a tag of no known kind).
fn kind_of(format: &str) -> Option<&'static str> {
    match format.split('/').next()? {
        "backstep-deeponet" => Some("a kernel operator m ↦ (α, β), like models/deeponet"),
        "backstep-control-kernel" => Some(
            "a control-kernel operator θ ↦ g of adaptive output feedback, like models/deeponet-control-kernel",
        ),
        _ => None,
    }
}

/// [`Error::WrongKind`] when the `config.json` bytes at `path` are of another known kind of
/// model than the format tag `expected`; anything else is left to the full parse.
pub(crate) fn check_kind(path: &Path, bytes: &[u8], expected: &str) -> Result<()> {
    #[derive(serde::Deserialize)]
    struct Tag {
        format: String,
    }
    let Ok(tag) = serde_json::from_slice::<Tag>(bytes) else {
        return Ok(());
    };
    match (kind_of(&tag.format), kind_of(expected)) {
        (Some(holds), Some(needs)) if holds != needs => Err(Error::WrongKind {
            path: path.to_path_buf(),
            holds,
            needs,
        }),
        _ => Ok(()),
    }
}

/// [`Error::ModelNotFound`] unless `dir` is a folder.
pub(crate) fn check_dir(dir: &Path) -> Result<()> {
    if !dir.is_dir() {
        return Err(Error::ModelNotFound {
            path: dir.to_path_buf(),
        });
    }
    Ok(())
}

/// Path of the weights file in a model folder.
pub fn weights_path(dir: &Path) -> PathBuf {
    dir.join(WEIGHTS_FILE)
}
