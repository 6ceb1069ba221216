//! Rust vectors as numpy arrays, numpy arrays as Rust vectors.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use backstep::grid::Triangle;
use backstep::Theta;

use crate::errors::IntoPy;

/// Two 1-D arrays, e.g. the gains (α(1,·), β(1,·)).
pub type Pair1<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// Two 2-D arrays, e.g. the kernels (α, β) on the triangle.
pub type Pair2<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>);

/// A vector as a 1-D array (moved, not copied).
pub fn vec1(py: Python<'_>, v: Vec<f64>) -> Bound<'_, PyArray1<f64>> {
    v.into_pyarray(py)
}

/// Rows of equal length `cols` as a 2-D array.
pub fn rows(py: Python<'_>, flat: Vec<f64>, cols: usize) -> PyResult<Bound<'_, PyArray2<f64>>> {
    let r = flat.len().checked_div(cols).unwrap_or(0);
    let a = Array2::from_shape_vec((r, cols), flat)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py))
}

/// A kernel packed by rows (row i holds ξ_0..ξ_i) as the (N+1) × (N+1) array `k[i, j]` =
/// k(x_i, ξ_j); the entries above the diagonal (ξ > x, outside the triangle) are NaN.
pub fn triangle<'py>(py: Python<'py>, n: usize, packed: &[f64]) -> Bound<'py, PyArray2<f64>> {
    let mut a = Array2::from_elem((n + 1, n + 1), f64::NAN);
    for i in 0..=n {
        for j in 0..=i {
            a[[i, j]] = packed[Triangle::index(i, j)];
        }
    }
    a.into_pyarray(py)
}

/// The couplings of a plant: a float array when all are numbers, else a list of numbers and
/// expression strings.
pub fn coefficients<'py>(
    py: Python<'py>,
    m: &[backstep::Coefficient; 4],
) -> PyResult<Bound<'py, PyAny>> {
    let values: Option<Vec<f64>> = m.iter().map(backstep::Coefficient::as_number).collect();
    match values {
        Some(v) => Ok(vec1(py, v).into_any()),
        None => {
            let text =
                serde_json::to_string(m).map_err(|e| PyValueError::new_err(e.to_string()))?;
            py.import("json")?.call_method1("loads", (text,))
        }
    }
}

/// A numpy array of the items (e.g. strings: a unicode array).
pub fn numpy_array<'py, T: IntoPyObject<'py>>(
    py: Python<'py>,
    items: Vec<T>,
) -> PyResult<Bound<'py, PyAny>> {
    py.import("numpy")?.call_method1("array", (items,))
}

/// Four couplings (m1, m2, m3, m4) from any sequence of four numbers.
pub fn four(name: &str, Floats(v): Floats) -> PyResult<Theta> {
    backstep_experiment::overrides::four(name, &v).py()
}

/// The couplings `m` from what numpy users pass: a list or tuple of numbers, a 1-D array of
/// any real dtype (float32 included), numpy scalars inside. A string, a nested sequence or a
/// 2-D array is refused with a message that names `m` and says what it must be.
pub struct Floats(pub Vec<f64>);

impl<'a, 'py> FromPyObject<'a, 'py> for Floats {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let a = real_array(&obj)?;
        let shape: Vec<usize> = a.getattr("shape")?.extract()?;
        if shape.len() != 1 {
            return Err(PyValueError::new_err(format!(
                "m must be four numbers m1,m2,m3,m4 (a list or a 1-D array), got an array of shape {shape:?}"
            )));
        }
        Ok(Self(a.call_method0("tolist")?.extract()?))
    }
}

/// Couplings `m` by rows, as an (S, 4) array, a list of lists or any array-like of a real
/// dtype.
pub struct Rows4(pub Vec<Theta>);

impl<'a, 'py> FromPyObject<'a, 'py> for Rows4 {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let a = real_array(&obj)?;
        let shape: Vec<usize> = a.getattr("shape")?.extract()?;
        if shape.len() != 2 || shape[1] != 4 {
            return Err(PyValueError::new_err(format!(
                "m needs 4 columns m1,m2,m3,m4 (an (S, 4) array), got shape {shape:?}"
            )));
        }
        let rows: Vec<Vec<f64>> = a.call_method0("tolist")?.extract()?;
        Ok(Self(
            rows.iter().map(|r| [r[0], r[1], r[2], r[3]]).collect(),
        ))
    }
}

/// `obj` as a float64 numpy array, if it holds real numbers only.
fn real_array<'py>(obj: &Borrowed<'_, 'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let py = obj.py();
    if obj.is_instance_of::<pyo3::types::PyString>() {
        return Err(PyValueError::new_err(format!(
            "m must be numbers (a list or a numpy array), not the string {}",
            obj.repr()?
        )));
    }
    let np = py.import("numpy")?;
    let a = np
        .call_method1("asarray", (obj,))
        .map_err(|_| PyValueError::new_err("m must be numbers (a list or a numpy array)"))?;
    let kind: String = a.getattr("dtype")?.getattr("kind")?.extract()?;
    if !"biuf".contains(kind.as_str()) || kind.is_empty() {
        return Err(PyValueError::new_err(format!(
            "m must be real numbers, got {}",
            obj.repr()?
        )));
    }
    a.call_method1("astype", ("float64",))
}
