//! `backstep.kernels` and `backstep.KernelSolver`: α, β from the marching solver or the
//! trained operator, as `backstep kernel` reports them.

use std::path::PathBuf;
use std::time::Instant;

use backstep::grid::check_triangle;
use backstep::plant::Coefficient;
use backstep::{Gains, GeneralPlant, KernelSolver as Solver, Kernels, KnownPlant, PlantParams};
use numpy::{PyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{four, rows, triangle, vec1, Pair1, Pair2};
use crate::errors::IntoPy;
use crate::operator::load;

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |a, b| a.max(b.abs()))
}

/// What one solve produced (the CLI's report before it is written).
struct Solved {
    gains: Gains,
    max_abs: (f64, f64),
    kernels: Option<Kernels>,
    seconds: f64,
}

fn solve(
    p: &PlantParams,
    n: usize,
    full: bool,
    source: &str,
    model: Option<PathBuf>,
) -> anyhow::Result<Solved> {
    match source {
        "numerical" => {
            let mut solver = Solver::new(n)?;
            let mut gains = Gains::zeros(n);
            if full {
                check_triangle(n)?;
                let mut k = Kernels::zeros(n);
                let t0 = Instant::now();
                solver.kernels(p, &mut k)?;
                let seconds = t0.elapsed().as_secs_f64();
                return Ok(Solved {
                    gains: k.gains(),
                    max_abs: (max_abs(&k.alpha), max_abs(&k.beta)),
                    kernels: Some(k),
                    seconds,
                });
            }
            let t0 = Instant::now();
            solver.gains(p, &mut gains)?;
            let seconds = t0.elapsed().as_secs_f64();
            let max_abs = solver.gains_and_max_abs(p, &mut gains)?;
            Ok(Solved {
                gains,
                max_abs,
                kernels: None,
                seconds,
            })
        }
        "neural" => {
            check_triangle(n)?;
            let mut neural = load(model.as_deref(), &p.known(), n)?;
            let mut k = Kernels::zeros(n);
            let mut gains = Gains::zeros(n);
            let t0 = Instant::now();
            if full {
                neural.kernels(&p.m, &mut k)?;
                gains = k.gains();
            } else {
                neural.gains_into(&p.m, &mut gains)?;
            }
            let seconds = t0.elapsed().as_secs_f64();
            if !full {
                neural.kernels(&p.m, &mut k)?;
            }
            Ok(Solved {
                gains,
                max_abs: (max_abs(&k.alpha), max_abs(&k.beta)),
                kernels: full.then_some(k),
                seconds,
            })
        }
        other => anyhow::bail!("unknown kernel source {other:?}: use \"numerical\" or \"neural\""),
    }
}

/// Solve the backstepping kernels for the plant (λ, μ, q, m) on N intervals, as
/// `backstep kernel` does; see the stub file for the keys of the returned dict.
#[pyfunction]
#[pyo3(signature = (lam=1.0, mu=1.0, q=1.0, m=vec![0.4, 0.6, 1.0, 0.8], n=50, full=false, source="numerical", model=None))]
#[allow(clippy::too_many_arguments)]
pub fn kernels<'py>(
    py: Python<'py>,
    lam: f64,
    mu: f64,
    q: f64,
    m: Vec<f64>,
    n: usize,
    full: bool,
    source: &str,
    model: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let m = four("m", m)?;
    // Checked as the command line checks a plant (λ, μ, q, then the couplings), for the same
    // messages.
    let known = KnownPlant::new(lam, mu, q).py()?;
    GeneralPlant {
        lambda: lam.into(),
        mu: mu.into(),
        q,
        m: m.map(Coefficient::Constant),
        ..GeneralPlant::default()
    }
    .check()
    .py()?;
    let p = known.with_m(m).py()?;
    if model.is_some() && source != "neural" {
        return Err(PyValueError::new_err(
            "model is only read with source=\"neural\"",
        ));
    }
    let source = source.to_string();
    let s = py.detach(move || solve(&p, n, full, &source, model)).py()?;
    let d = PyDict::new(py);
    d.set_item("n", n)?;
    d.set_item("xi", vec1(py, backstep::grid::points(n)))?;
    d.set_item("alpha_row", vec1(py, s.gains.alpha))?;
    d.set_item("beta_row", vec1(py, s.gains.beta))?;
    d.set_item("alpha_max_abs", s.max_abs.0)?;
    d.set_item("beta_max_abs", s.max_abs.1)?;
    d.set_item("solve_seconds", s.seconds)?;
    if let Some(k) = s.kernels {
        d.set_item("alpha", triangle(py, n, &k.alpha))?;
        d.set_item("beta", triangle(py, n, &k.beta))?;
    }
    Ok(d)
}

/// The marching solver for one known plant (λ, μ, q) on N intervals, reused across calls.
#[pyclass(module = "backstep")]
pub struct KernelSolver {
    plant: KnownPlant,
    solver: Solver,
}

impl KernelSolver {
    fn params(&self, m: Vec<f64>) -> PyResult<PlantParams> {
        self.plant.with_m(four("m", m)?).py()
    }
}

#[pymethods]
impl KernelSolver {
    /// Solver for λ, μ, q on N intervals.
    #[new]
    #[pyo3(signature = (n=50, lam=1.0, mu=1.0, q=1.0))]
    fn new(n: usize, lam: f64, mu: f64, q: f64) -> PyResult<Self> {
        Ok(Self {
            plant: KnownPlant::new(lam, mu, q).py()?,
            solver: Solver::new(n).py()?,
        })
    }

    /// Intervals N of the grid.
    #[getter]
    fn n(&self) -> usize {
        self.solver.n()
    }

    /// The grid ξ_j = j/N.
    #[getter]
    fn xi<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec1(py, backstep::grid::points(self.solver.n()))
    }

    /// The gains (α(1, ξ_j), β(1, ξ_j)) for couplings m, in O(N) memory.
    fn gains<'py>(&mut self, py: Python<'py>, m: Vec<f64>) -> PyResult<Pair1<'py>> {
        let p = self.params(m)?;
        let mut g = Gains::zeros(self.solver.n());
        let solver = &mut self.solver;
        py.detach(|| solver.gains(&p, &mut g)).py()?;
        Ok((vec1(py, g.alpha), vec1(py, g.beta)))
    }

    /// Both kernels on the triangle as (N+1) × (N+1) arrays k[i, j] = k(x_i, ξ_j), NaN above
    /// the diagonal.
    fn kernels<'py>(&mut self, py: Python<'py>, m: Vec<f64>) -> PyResult<Pair2<'py>> {
        let p = self.params(m)?;
        let n = self.solver.n();
        check_triangle(n).py()?;
        let mut k = Kernels::zeros(n);
        let solver = &mut self.solver;
        py.detach(|| solver.kernels(&p, &mut k)).py()?;
        Ok((triangle(py, n, &k.alpha), triangle(py, n, &k.beta)))
    }

    /// Gains for each row of an S × 4 array of couplings: two S × (N+1) arrays. The GIL is
    /// released for the whole batch.
    fn gains_batch<'py>(
        &mut self,
        py: Python<'py>,
        m: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Pair2<'py>> {
        let ms = m_rows(&m)?;
        let n = self.solver.n();
        let (plant, solver) = (self.plant, &mut self.solver);
        let (a, b) = py
            .detach(|| -> anyhow::Result<(Vec<f64>, Vec<f64>)> {
                let mut a = Vec::with_capacity(ms.len() * (n + 1));
                let mut b = Vec::with_capacity(ms.len() * (n + 1));
                let mut g = Gains::zeros(n);
                for (index, mi) in ms.iter().enumerate() {
                    plant
                        .with_m(*mi)
                        .and_then(|p| solver.gains(&p, &mut g))
                        .map_err(|e| {
                            anyhow::Error::from(e).context(format!("row {index}, m = {mi:?}"))
                        })?;
                    a.extend_from_slice(&g.alpha);
                    b.extend_from_slice(&g.beta);
                }
                Ok((a, b))
            })
            .py()?;
        Ok((rows(py, a, n + 1)?, rows(py, b, n + 1)?))
    }

    fn __repr__(&self) -> String {
        format!(
            "KernelSolver(n={}, lam={}, mu={}, q={})",
            self.solver.n(),
            self.plant.lambda,
            self.plant.mu,
            self.plant.q
        )
    }
}

/// The rows of an S × 4 array as couplings.
pub fn m_rows(m: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<[f64; 4]>> {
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
