//! Python arguments as Rust values, one conversion for every entry point. Extraction never
//! fails: a value of the wrong type is kept as what was given, and the function names the
//! argument when it reads it. A wrong type raises `TypeError`, a value out of range
//! `ValueError`, both saying the argument's name, what it must be and what was given
//! ("n must be an integer ≥ 0, got 50.0 (a float)"), never a word of the binding layer
//! ("C long", "PyString", "usize").

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyFloat, PyInt, PyString, PyTuple};

/// What was given, as Python writes it, with its type: `50.0 (a float)`.
pub fn shown(obj: &Bound<'_, PyAny>) -> String {
    let repr = obj.repr().map_or_else(|_| "?".into(), |r| r.to_string());
    let repr = if repr.chars().count() > 60 {
        format!("{}…", repr.chars().take(60).collect::<String>())
    } else {
        repr
    };
    let ty = obj
        .get_type()
        .name()
        .map_or_else(|_| "?".into(), |n| n.to_string());
    let article = if ty.starts_with(['a', 'e', 'i', 'o', 'u']) {
        "an"
    } else {
        "a"
    };
    format!("{repr} ({article} {ty})")
}

/// A Python int of any size (numpy integers included; not a bool, not a float), or what was
/// given instead.
#[derive(Debug, Clone)]
pub struct Int(Result<Whole, String>);

/// An integer's value, when it fits in an i128, and its digits.
#[derive(Debug, Clone)]
struct Whole {
    value: Option<i128>,
    text: String,
}

impl Int {
    /// The default of a signature.
    pub fn of(v: i64) -> Self {
        Self(Ok(Whole {
            value: Some(v.into()),
            text: v.to_string(),
        }))
    }

    /// What was given, as Python writes it.
    pub fn shown(&self) -> String {
        match &self.0 {
            Ok(w) => w.text.clone(),
            Err(s) => s.clone(),
        }
    }

    /// The value, or the `TypeError` of a value that is not an integer, saying `must`.
    fn whole(&self, name: &str, must: &str) -> PyResult<&Whole> {
        self.0
            .as_ref()
            .map_err(|given| PyTypeError::new_err(format!("{name} must be {must}, got {given}")))
    }
}

impl<'a, 'py> FromPyObject<'a, 'py> for Int {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let obj = obj.to_owned();
        if obj.is_instance_of::<PyBool>()
            || obj.is_instance_of::<PyFloat>()
            || obj.is_instance_of::<PyString>()
        {
            return Ok(Self(Err(shown(&obj))));
        }
        let int = if obj.is_instance_of::<PyInt>() {
            Ok(obj.clone())
        } else {
            obj.py().import("operator")?.call_method1("index", (&obj,))
        };
        Ok(Self(match int {
            Ok(int) => Ok(Whole {
                value: int.extract::<i128>().ok(),
                text: int.str()?.to_string(),
            }),
            Err(_) => Err(shown(&obj)),
        }))
    }
}

/// A count or size: an integer ≥ 0.
pub fn count(name: &str, v: &Int) -> PyResult<usize> {
    let w = v.whole(name, "an integer ≥ 0")?;
    w.value
        .and_then(|x| usize::try_from(x).ok())
        .ok_or_else(|| {
            let why = match w.value {
                Some(x) if x < 0 => "≥ 0",
                _ => "from 0 to 2**64 - 1",
            };
            PyValueError::new_err(format!("{name} must be an integer {why}, got {}", w.text))
        })
}

/// An optional count.
pub fn count_opt(name: &str, v: Option<&Int>) -> PyResult<Option<usize>> {
    v.map(|v| count(name, v)).transpose()
}

/// A seed: 0 ≤ seed < 2⁶⁴.
pub fn seed(name: &str, v: &Int) -> PyResult<u64> {
    let must = format!("an integer with 0 ≤ {name} < 2**64");
    let w = v.whole(name, &must)?;
    w.value
        .and_then(|x| u64::try_from(x).ok())
        .ok_or_else(|| PyValueError::new_err(format!("{name} must be {must}, got {}", w.text)))
}

/// A real number: a Python or numpy int or float (not a bool, a string or a complex), or what
/// was given instead. NaN and inf pass, for the library's own checks to name.
#[derive(Debug, Clone)]
pub struct Real(Result<f64, String>);

impl Real {
    /// The default of a signature.
    pub const fn of(v: f64) -> Self {
        Self(Ok(v))
    }
}

impl<'a, 'py> FromPyObject<'a, 'py> for Real {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let obj = obj.to_owned();
        if obj.is_instance_of::<PyBool>() || obj.is_instance_of::<PyString>() {
            return Ok(Self(Err(shown(&obj))));
        }
        Ok(Self(obj.extract::<f64>().map_err(|_| shown(&obj))))
    }
}

/// The number `name`.
pub fn real(name: &str, v: &Real) -> PyResult<f64> {
    v.0.clone()
        .map_err(|given| PyTypeError::new_err(format!("{name} must be a number, got {given}")))
}

/// An optional number.
pub fn real_opt(name: &str, v: Option<&Real>) -> PyResult<Option<f64>> {
    v.map(|v| real(name, v)).transpose()
}

/// A string, or what was given instead.
#[derive(Debug, Clone)]
pub struct Text(Result<String, String>);

impl Text {
    /// The default of a signature.
    pub fn of(s: &str) -> Self {
        Self(Ok(s.to_string()))
    }
}

impl<'a, 'py> FromPyObject<'a, 'py> for Text {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let obj = obj.to_owned();
        Ok(Self(
            obj.cast::<PyString>()
                .map(|s| s.to_string())
                .map_err(|_| shown(&obj)),
        ))
    }
}

/// The string `name`.
pub fn text(name: &str, v: &Text) -> PyResult<String> {
    v.0.clone()
        .map_err(|given| PyTypeError::new_err(format!("{name} must be a string, got {given}")))
}

/// An optional string.
pub fn text_opt(name: &str, v: Option<&Text>) -> PyResult<Option<String>> {
    v.map(|v| text(name, v)).transpose()
}

/// True or False (a numpy bool included; not an int), or what was given instead.
#[derive(Debug, Clone)]
pub struct Flag(Result<bool, String>);

impl Flag {
    /// The default of a signature.
    pub const fn of(v: bool) -> Self {
        Self(Ok(v))
    }
}

impl<'a, 'py> FromPyObject<'a, 'py> for Flag {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let obj = obj.to_owned();
        if obj.is_instance_of::<PyInt>() && !obj.is_instance_of::<PyBool>() {
            return Ok(Self(Err(shown(&obj))));
        }
        Ok(Self(obj.extract::<bool>().map_err(|_| shown(&obj))))
    }
}

/// The flag `name`.
pub fn flag(name: &str, v: &Flag) -> PyResult<bool> {
    v.0.clone()
        .map_err(|given| PyTypeError::new_err(format!("{name} must be True or False, got {given}")))
}

/// An optional flag.
pub fn flag_opt(name: &str, v: Option<&Flag>) -> PyResult<Option<bool>> {
    v.map(|v| flag(name, v)).transpose()
}

/// A shard of a data set: `"I/N"` or the pair `(I, N)`, or what was given instead.
#[derive(Debug, Clone)]
pub struct ShardArg(Result<String, String>);

impl<'a, 'py> FromPyObject<'a, 'py> for ShardArg {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let obj = obj.to_owned();
        if let Ok(s) = obj.cast::<PyString>() {
            return Ok(Self(Ok(s.to_string())));
        }
        let pair = obj
            .cast::<PyTuple>()
            .ok()
            .filter(|t| t.len() == 2)
            .and_then(|t| t.extract::<(Int, Int)>().ok())
            .filter(|(i, n)| i.0.is_ok() && n.0.is_ok());
        Ok(Self(match pair {
            Some((i, n)) => Ok(format!("{}/{}", i.shown(), n.shown())),
            None => Err(shown(&obj)),
        }))
    }
}

/// The shard `name` as `"I/N"`.
pub fn shard(name: &str, v: &ShardArg) -> PyResult<String> {
    v.0.clone().map_err(|given| {
        PyTypeError::new_err(format!(
            "{name} must be \"I/N\" or a pair (I, N) of integers (shard I of N, counted from 0), got {given}"
        ))
    })
}

/// Numbers, e.g. the grid spacings of `table`: a list, a tuple or a 1-D array of reals, or
/// what was given instead.
#[derive(Debug, Clone)]
pub struct Reals(Result<Vec<f64>, String>);

impl Reals {
    /// The default of a signature.
    pub fn of(v: &[f64]) -> Self {
        Self(Ok(v.to_vec()))
    }
}

impl<'a, 'py> FromPyObject<'a, 'py> for Reals {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let obj = obj.to_owned();
        if obj.is_instance_of::<PyString>() {
            return Ok(Self(Err(shown(&obj))));
        }
        let Ok(items) = obj.try_iter() else {
            return Ok(Self(Err(shown(&obj))));
        };
        let mut v = Vec::new();
        for item in items {
            match item?.extract::<Real>()?.0 {
                Ok(x) => v.push(x),
                Err(_) => return Ok(Self(Err(shown(&obj)))),
            }
        }
        Ok(Self(Ok(v)))
    }
}

/// The numbers `name`.
pub fn reals(name: &str, v: &Reals) -> PyResult<Vec<f64>> {
    v.0.clone().map_err(|given| {
        PyTypeError::new_err(format!("{name} must be a list of numbers, got {given}"))
    })
}

/// A path: a `str` or an `os.PathLike`, or what was given instead.
#[derive(Debug, Clone)]
pub struct PathArg(Result<std::path::PathBuf, String>);

impl<'a, 'py> FromPyObject<'a, 'py> for PathArg {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let obj = obj.to_owned();
        let path = obj
            .py()
            .import("os")?
            .call_method1("fspath", (&obj,))
            .and_then(|p| p.extract::<std::path::PathBuf>());
        Ok(Self(path.map_err(|_| shown(&obj))))
    }
}

/// The path `name`.
pub fn path(name: &str, v: &PathArg) -> PyResult<std::path::PathBuf> {
    v.0.clone().map_err(|given| {
        PyTypeError::new_err(format!(
            "{name} must be a path (a str or an os.PathLike), got {given}"
        ))
    })
}

/// An optional path.
pub fn path_opt(name: &str, v: Option<&PathArg>) -> PyResult<Option<std::path::PathBuf>> {
    v.map(|v| path(name, v)).transpose()
}

/// Paths: a list or tuple of `str` or `os.PathLike` (not one string), or what was given.
#[derive(Debug, Clone)]
pub struct PathsArg(Result<Vec<std::path::PathBuf>, String>);

impl<'a, 'py> FromPyObject<'a, 'py> for PathsArg {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let obj = obj.to_owned();
        let refused = || Ok(Self(Err(shown(&obj))));
        if obj.is_instance_of::<PyString>() {
            return refused();
        }
        let Ok(items) = obj.try_iter() else {
            return refused();
        };
        let mut v = Vec::new();
        for item in items {
            match item?.extract::<PathArg>()?.0 {
                Ok(p) => v.push(p),
                Err(_) => return refused(),
            }
        }
        Ok(Self(Ok(v)))
    }
}

/// The paths `name`.
pub fn paths(name: &str, v: &PathsArg) -> PyResult<Vec<std::path::PathBuf>> {
    v.0.clone().map_err(|given| {
        PyTypeError::new_err(format!(
            "{name} must be a list of paths (str or os.PathLike), got {given}"
        ))
    })
}

/// Values on a grid: a 1-D array-like of real numbers (a list, a numpy array of any real
/// dtype), or what was given instead.
#[derive(Debug, Clone)]
pub struct Vector(Result<Vec<f64>, String>);

impl<'a, 'py> FromPyObject<'a, 'py> for Vector {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let obj = obj.to_owned();
        if obj.is_instance_of::<PyString>() {
            return Ok(Self(Err(shown(&obj))));
        }
        let np = obj.py().import("numpy")?;
        let Ok(a) = np.call_method1("asarray", (&obj, "float64")) else {
            return Ok(Self(Err(shown(&obj))));
        };
        let shape: Vec<usize> = a.getattr("shape")?.extract()?;
        if shape.len() != 1 {
            return Ok(Self(Err(format!("an array of shape {shape:?}"))));
        }
        let a = np.call_method1("ascontiguousarray", (a,))?;
        let a: numpy::PyReadonlyArray1<'_, f64> = a.extract()?;
        Ok(Self(Ok(a.as_slice()?.to_vec())))
    }
}

/// The values `name`.
pub fn vector(name: &str, v: &Vector) -> PyResult<Vec<f64>> {
    v.0.clone().map_err(|given| {
        PyTypeError::new_err(format!(
            "{name} must be a 1-D array of numbers, got {given}"
        ))
    })
}
