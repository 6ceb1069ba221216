//! Rust vectors as numpy arrays, numpy arrays as Rust vectors.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use backstep::grid::Triangle;
use backstep::Theta;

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
pub fn four(name: &str, v: Vec<f64>) -> PyResult<Theta> {
    match v[..] {
        [a, b, c, d] => Ok([a, b, c, d]),
        _ => Err(PyValueError::new_err(format!(
            "{name} needs exactly four values {name}1,{name}2,{name}3,{name}4, got {}",
            v.len()
        ))),
    }
}

/// A 1-D float array as a contiguous slice copy.
pub fn to_vec(name: &str, a: &PyReadonlyArray1<'_, f64>) -> PyResult<Vec<f64>> {
    Ok(a.as_slice()
        .map_err(|e| PyValueError::new_err(format!("{name}: {e}")))?
        .to_vec())
}

/// The rows of an S × 4 array as couplings.
pub fn m_rows(m: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<Theta>> {
    let a = m.as_array();
    if a.ncols() != 4 {
        return Err(PyValueError::new_err(format!(
            "m needs 4 columns m1,m2,m3,m4, got shape {:?}",
            a.shape()
        )));
    }
    Ok(a.rows()
        .into_iter()
        .map(|r| [r[0], r[1], r[2], r[3]])
        .collect())
}
