//! Errors as Python exceptions, with the command line's one-line message.
//!
//! The message is the error and its causes joined by `": "`, as `backstep` prints it after
//! `error: `. Bad input (a parameter out of range, a grid too coarse or too large, a corrupt
//! or mismatched model) raises `ValueError`; a missing model folder `FileNotFoundError`;
//! other I/O `OSError`; a run that diverged [`DivergedError`] (a `RuntimeError`).

use pyo3::create_exception;
use pyo3::exceptions::PyUserWarning;
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

create_exception!(
    backstep,
    DivergedError,
    PyRuntimeError,
    "The closed loop diverged; `.args[1]` holds the result up to the last good sample."
);

/// The error and its causes on one line, as the command line prints them.
pub fn one_line(e: &anyhow::Error) -> String {
    format!("{e:#}").replace('\n', " ")
}

/// Whether the error is a divergence of the closed loop.
pub fn is_diverged(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        matches!(
            c.downcast_ref::<backstep::Error>(),
            Some(backstep::Error::Diverged { .. })
        )
    })
}

/// The Python exception for `e`: its class from the kind of failure, its message the CLI's.
pub fn to_py(e: anyhow::Error) -> PyErr {
    let msg = one_line(&e);
    if is_diverged(&e) {
        return DivergedError::new_err(msg);
    }
    for cause in e.chain() {
        // A step's cause (`Error::Step`) comes boxed.
        let neural = cause.downcast_ref::<backstep_neural::Error>().or_else(|| {
            cause
                .downcast_ref::<Box<backstep_neural::Error>>()
                .map(|b| &**b)
        });
        if let Some(n) = neural {
            match n {
                backstep_neural::Error::ModelNotFound { .. } => {
                    return PyFileNotFoundError::new_err(msg)
                }
                backstep_neural::Error::Io { .. } => return PyOSError::new_err(msg),
                backstep_neural::Error::Diverged { .. } => return PyRuntimeError::new_err(msg),
                _ => {}
            }
        }
        if cause.downcast_ref::<std::io::Error>().is_some() {
            return PyOSError::new_err(msg);
        }
    }
    PyValueError::new_err(msg)
}

/// `Result<T, E>` into a Python result, for any error `anyhow` accepts.
pub trait IntoPy<T> {
    /// Convert the error with [`to_py`].
    fn py(self) -> pyo3::PyResult<T>;
}

impl<T, E: Into<anyhow::Error>> IntoPy<T> for Result<T, E> {
    fn py(self) -> pyo3::PyResult<T> {
        self.map_err(|e| to_py(e.into()))
    }
}

/// Issue a `UserWarning` with `msg`.
pub fn warn(py: Python<'_>, msg: &str) -> PyResult<()> {
    let msg = std::ffi::CString::new(msg).expect("no NUL in the message");
    PyErr::warn(py, &py.get_type::<PyUserWarning>(), &msg, 1)
}
