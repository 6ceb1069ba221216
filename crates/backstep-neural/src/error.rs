//! Error type of the neural-operator crate.
//!
//! Variants that carry a cause return it from [`std::error::Error::source`] and leave it out
//! of their own message, so that `{:#}` (anyhow) prints each cause once.

use backstep::Theta;
use std::path::PathBuf;

/// A boxed cause from a dependency (burn).
pub type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// Everything that can go wrong when building data, training, saving or loading the operator.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file could not be read or written.
    #[error("I/O error on {path}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A model folder or one of its files is missing.
    #[error("model not found: {path} does not exist (train one with `backstep train`)")]
    ModelNotFound {
        /// The missing path.
        path: PathBuf,
    },
    /// A file exists but its content is not what it should be.
    #[error("corrupt file {path}: {reason}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// The model was trained for a different plant (λ, μ, q) than the one asked for.
    #[error("model mismatch: trained for {name} = {trained}, asked for {requested}")]
    PlantMismatch {
        /// `lambda`, `mu` or `q`.
        name: &'static str,
        /// The value the model was trained with.
        trained: f64,
        /// The value the caller asked for.
        requested: f64,
    },
    /// The model was trained for another family of plants (λ(x), μ(x), q, shapes g).
    #[error("model mismatch: trained for {trained}, asked for {requested}")]
    FamilyMismatch {
        /// The family the model was trained for.
        trained: String,
        /// The family the caller asked for.
        requested: String,
    },
    /// A model folder's files disagree: its operator misses the accuracy its
    /// `accuracy.json` records (an edited `config.json`, or files of two models).
    #[error("the model in {path} does not reproduce the accuracy it records: at m = {theta:?} its gains are {error_percent:.3} % off the numerical solver's, where its accuracy.json allows at most {allowed_percent:.3} %; its config.json (m_bar, lambda, mu, q or the architecture) is not the one its weights were trained with: restore the folder or retrain the model")]
    Unfaithful {
        /// The model folder.
        path: PathBuf,
        /// The probe point θ.
        theta: Theta,
        /// The gains' relative error there, in percent.
        error_percent: f64,
        /// The largest error the folder's accuracy allows, in percent.
        allowed_percent: f64,
    },
    /// A model folder of another kind than the one asked for.
    #[error("{path} holds {holds}, and this needs {needs}: give a folder of that kind")]
    WrongKind {
        /// The folder's `config.json`.
        path: PathBuf,
        /// The kind it holds.
        holds: &'static str,
        /// The kind needed.
        needs: &'static str,
    },
    /// A configuration value is outside its valid range.
    #[error("invalid configuration {name} = {value}: {reason}")]
    InvalidConfig {
        /// Field name.
        name: &'static str,
        /// The rejected value, as text.
        value: String,
        /// What the valid range is.
        reason: &'static str,
    },
    /// A parameter vector m̂ has a non-finite entry.
    #[error("non-finite parameter m_hat[{index}] = {value}")]
    NonFinite {
        /// Index into m̂.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A kernel buffer lives on a different grid than the operator was set up for.
    #[error("grid mismatch: operator set up for N = {expected}, buffer has N = {got}")]
    GridMismatch {
        /// N the operator's trunk features were cached for.
        expected: usize,
        /// N of the buffer passed in.
        got: usize,
    },
    /// The kernel solver failed for one sample of a data set (the cause is the source).
    #[error("sample {index}, m = {m:?}")]
    Sample {
        /// Index of the sample in the data set.
        index: usize,
        /// Its parameter vector.
        m: Theta,
        /// The solver's error.
        source: Box<backstep::Error>,
    },
    /// Training produced a non-finite loss.
    #[error("training diverged at epoch {epoch}: loss = {loss}")]
    Diverged {
        /// Epoch (1-based).
        epoch: usize,
        /// The loss value.
        loss: f64,
    },
    /// The kernel solver of an n + m family failed for one sample of a data set.
    #[error("sample {index}, θ = {theta:?}")]
    NmSample {
        /// Index of the sample in the data set.
        index: usize,
        /// Its multipliers.
        theta: Vec<f64>,
        /// The solver's error.
        source: Box<backstep_nm::Error>,
    },
    /// An n + m family, its data or its operator do not fit together or with the request.
    #[error("{0}")]
    Family(String),
    /// A step failed (`what`: "loading the operator in DIR"), with its cause.
    #[error("{what}")]
    Step {
        /// The step.
        what: String,
        /// Why it failed.
        source: Box<Error>,
    },
    /// The n + m crate rejected an input.
    #[error(transparent)]
    Nm(#[from] backstep_nm::Error),
    /// The core crate rejected an input (plant parameters, grid size, buffer lengths).
    #[error(transparent)]
    Core(#[from] backstep::Error),
    /// burn reported an error (saving or loading weights, schedulers, tensor data).
    #[error("burn: {what}")]
    Burn {
        /// What was being done.
        what: String,
        /// burn's error.
        source: BoxError,
    },
}

impl Error {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    pub(crate) fn corrupt(path: impl Into<PathBuf>, reason: impl Into<String>) -> Self {
        Error::Corrupt {
            path: path.into(),
            reason: reason.into(),
        }
    }

    #[cfg(feature = "train")]
    pub(crate) fn burn(what: impl Into<String>, source: impl Into<BoxError>) -> Self {
        Error::Burn {
            what: what.into(),
            source: source.into(),
        }
    }
}

impl From<Error> for backstep::Error {
    /// Core errors come back as they were; every other error is kept whole as the cause of
    /// [`backstep::Error::GainSource`].
    fn from(e: Error) -> Self {
        match e {
            Error::Core(e) => e,
            e => backstep::Error::gain_source(e),
        }
    }
}

/// Result alias of the neural-operator crate.
pub type Result<T> = std::result::Result<T, Error>;
