//! Experiment files and mappings: the `config=` argument of `simulate`, `kernels`,
//! `observer_gains` and `dataset`. A mapping is read as the TOML file of the same shape
//! would be: the same types, the same NaN and inf, errors naming the dotted key.

use std::path::PathBuf;

use backstep::VaryingPlant;
use backstep_experiment::Experiment;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use crate::errors::IntoPy;

/// The experiment from a path, a mapping or nothing (the paper's case). A mapping has the
/// file's shape (`{"sim": {...}, "adaptive": {...}}`); numpy arrays and scalars in it are
/// read as lists and numbers, NaN and inf as TOML's `nan` and `inf`.
pub fn experiment(py: Python<'_>, config: Option<&Bound<'_, PyAny>>) -> PyResult<Experiment> {
    let Some(config) = config else {
        return Ok(Experiment::default());
    };
    if crate::nm::is_system_dict(Some(config))? {
        return Err(not_2x2());
    }
    if let Ok(d) = config.cast::<PyDict>() {
        let exp: Experiment = from_table(&table(d)?)?;
        return exp
            .linearized()
            .map_err(|e| malformed(&crate::errors::one_line(&e)));
    }
    let path: PathBuf = py
        .import("os")?
        .call_method1("fspath", (config,))
        .map_err(|_| {
            PyValueError::new_err(format!(
                "config must be a path or a dict, not {}",
                crate::args::shown(config)
            ))
        })?
        .extract()?;
    Experiment::load(&path).or_else(|e| {
        if crate::nm::file_has_system(&path) {
            return Err(not_2x2());
        }
        Err(e).py()
    })
}

/// `malformed config dict: {what}`.
pub fn malformed(what: &str) -> PyErr {
    PyValueError::new_err(format!("malformed config dict: {what}"))
}

/// A config mapping as the TOML table a file of the same shape holds: str keys; numbers,
/// strings, bools, lists, tuples and mappings as values; numpy arrays and scalars as lists
/// and numbers; NaN and ±inf kept (TOML's `nan`, `inf`). `None` and other objects are
/// refused, naming the key.
pub fn table(config: &Bound<'_, PyDict>) -> PyResult<toml::Table> {
    let mut t = toml::Table::new();
    for (k, v) in config.iter() {
        let key = key_of(&k, "")?;
        let value = value(&v, &key)?;
        t.insert(key, value);
    }
    Ok(t)
}

fn key_of(k: &Bound<'_, PyAny>, parent: &str) -> PyResult<String> {
    k.cast::<PyString>().map(|s| s.to_string()).map_err(|_| {
        malformed(&format!(
            "keys must be strings, got {} in {}",
            crate::args::shown(k),
            if parent.is_empty() {
                "the top level"
            } else {
                parent
            }
        ))
    })
}

/// One value at the dotted key `key`.
fn value(obj: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
    use toml::Value;
    if obj.is_none() {
        return Err(malformed(&format!(
            "{key} = None: leave the key out for its default"
        )));
    }
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(Value::Boolean(b.is_true()));
    }
    if obj.is_instance_of::<PyInt>() {
        return obj.extract::<i64>().map(Value::Integer).map_err(|_| {
            malformed(&format!(
                "{key} = {} is out of the range of integers (±2**63)",
                crate::args::shown(obj)
            ))
        });
    }
    if let Ok(f) = obj.cast::<PyFloat>() {
        return Ok(Value::Float(f.value()));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Value::String(s.to_string()));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, v) in d.iter() {
            let name = key_of(&k, key)?;
            let inner = value(&v, &format!("{key}.{name}"))?;
            t.insert(name, inner);
        }
        return Ok(Value::Table(t));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let items = obj
            .try_iter()?
            .enumerate()
            .map(|(i, item)| value(&item?, &format!("{key}[{i}]")))
            .collect::<PyResult<Vec<_>>>()?;
        return Ok(Value::Array(items));
    }
    // numpy arrays and scalars (float32, int64, bool_): their Python lists and numbers.
    if obj.hasattr("tolist")? && obj.hasattr("dtype")? {
        return value(&obj.call_method0("tolist")?, key);
    }
    Err(malformed(&format!(
        "{key} must be a number, a string, a bool, a list or a mapping, got {}",
        crate::args::shown(obj)
    )))
}

/// `T` from a config table, as from a file of that table; an error names the dotted key
/// (`malformed config dict: sim.dt: invalid type: string "fast", expected a number`).
pub fn from_table<T: serde::de::DeserializeOwned>(table: &toml::Table) -> PyResult<T> {
    let text = toml::to_string(table).map_err(|e| malformed(&e.to_string()))?;
    toml::from_str(&text).map_err(|e| {
        let message = plain(e.message());
        match e.span().map(|s| key_at(&text, s.start)) {
            Some(key) if !key.is_empty() => malformed(&format!("{key}: {message}")),
            _ => malformed(&message),
        }
    })
}

/// serde's names of Rust types in the words of the library.
pub fn plain(message: &str) -> String {
    message
        .replace("expected usize", "expected an integer ≥ 0")
        .replace("expected u64", "expected an integer ≥ 0")
        .replace("expected u32", "expected an integer ≥ 0")
        .replace("expected i64", "expected an integer")
        .replace("expected f64", "expected a number")
        .replace("floating point `", "number `")
}

/// The dotted key of the TOML line holding byte `offset` of `text`: the table header above it
/// and the line's key (the header itself on a header line).
fn key_at(text: &str, offset: usize) -> String {
    let offset = offset.min(text.len());
    let start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let end = text[start..].find('\n').map_or(text.len(), |i| start + i);
    let header = |l: &str| {
        let l = l.trim();
        l.strip_prefix("[[")
            .and_then(|h| h.strip_suffix("]]"))
            .or_else(|| l.strip_prefix('[').and_then(|h| h.strip_suffix(']')))
            .map(|h| h.replace('"', ""))
    };
    let line = &text[start..end];
    if let Some(h) = header(line) {
        return h;
    }
    let table = text[..start].lines().rev().find_map(header);
    let key = line.split_once('=').map(|(k, _)| k.trim().replace('"', ""));
    match (table, key) {
        (Some(t), Some(k)) => format!("{t}.{k}"),
        (Some(t), None) => t,
        (None, Some(k)) => k,
        (None, None) => String::new(),
    }
}

/// The refusal of an n + m `[system]` config by a function of the 2×2 plant.
fn not_2x2() -> PyErr {
    PyValueError::new_err(
        "config holds an n + m [system] table, which only kernels() and simulate() read; this function is for the 2×2 plant ([sim.plant])",
    )
}

/// The plant of a config: the `[sim.plant]` of an experiment file or mapping, or a mapping
/// of the plant table itself (`{"lambda": "1 + x", "m": [...]}`); the paper's plant without
/// one.
pub fn plant(py: Python<'_>, config: Option<&Bound<'_, PyAny>>) -> PyResult<VaryingPlant> {
    if let Some(d) = config.and_then(|c| c.cast::<PyDict>().ok()) {
        if !d.contains("sim")? && !d.contains("system")? {
            let wrapped = PyDict::new(py);
            let sim = PyDict::new(py);
            sim.set_item("plant", d)?;
            wrapped.set_item("sim", sim)?;
            return Ok(experiment(py, Some(wrapped.as_any()))?.sim.plant);
        }
    }
    Ok(experiment(py, config)?.sim.plant)
}
