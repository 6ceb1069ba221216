//! `backstep.NeuralOperator`: the trained DeepONet's gains and kernels.

use std::path::PathBuf;

use backstep::grid::check_triangle;
use backstep::plant::VaryingFamily;
use backstep::GainSource;
use backstep::{Gains, Kernels, KnownPlant};
use backstep_experiment::source::{load_neural, model_dir, outside_box};
use backstep_neural::KernelOperator;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::args::{count, flag, path_opt, real, Flag, Int, PathArg, Real};
use crate::arrays::{four, triangle, vec1, Floats, Pair1, Pair2, Rows4};
use crate::errors::{warn, IntoPy};
use crate::kernels::batch_rows;
use backstep::Theta;

/// A trained operator loaded from a model folder, evaluated on N intervals.
#[pyclass(module = "backstep")]
pub struct NeuralOperator {
    neural: Box<dyn KernelOperator>,
    dir: PathBuf,
    n: usize,
    allow_extrapolation: bool,
}

impl NeuralOperator {
    /// Refuse couplings outside the training box unless extrapolation was allowed (then warn).
    fn inside(&self, py: Python<'_>, m: &Theta) -> PyResult<()> {
        let bound = self.neural.info().m_bar;
        if !outside_box(m, &bound) {
            return Ok(());
        }
        let msg = format!(
            "m = {m:?} lies outside the box [-m_bar, m_bar] with m_bar = {bound:?} that the operator was trained on"
        );
        if !self.allow_extrapolation {
            return Err(PyValueError::new_err(format!(
                "{msg}; pass allow_extrapolation=True to evaluate it there anyway, or use KernelSolver"
            )));
        }
        warn(py, &format!("{msg}: the operator extrapolates"))
    }
}

#[pymethods]
impl NeuralOperator {
    /// Load `model` (default: the bundled `models/deeponet`) for λ, μ, q on N intervals.
    /// Couplings outside the training box are refused unless `allow_extrapolation=True`
    /// (then evaluated, with a warning).
    #[new]
    #[pyo3(signature = (model=None, n=Int::of(50), lam=Real::of(1.0), mu=Real::of(1.0), q=Real::of(1.0), allow_extrapolation=Flag::of(false)), text_signature = "(model=None, n=50, lam=1.0, mu=1.0, q=1.0, allow_extrapolation=False)")]
    fn new(
        py: Python<'_>,
        model: Option<PathArg>,
        n: Int,
        lam: Real,
        mu: Real,
        q: Real,
        allow_extrapolation: Flag,
    ) -> PyResult<Self> {
        let n = count("n", &n)?;
        let model = path_opt("model", model.as_ref())?;
        let allow_extrapolation = flag("allow_extrapolation", &allow_extrapolation)?;
        let (lam, mu, q) = (real("lam", &lam)?, real("mu", &mu)?, real("q", &q)?);
        let plant = KnownPlant::new(lam, mu, q).py()?;
        let dir = model_dir(model.as_deref());
        let family = VaryingFamily::from(plant);
        let neural = py.detach(|| load_neural(Some(&dir), &family, n)).py()?;
        Ok(Self {
            neural,
            dir,
            n,
            allow_extrapolation,
        })
    }

    /// Intervals N of the grid.
    #[getter]
    fn n(&self) -> usize {
        self.n
    }

    /// The model folder.
    #[getter]
    fn model(&self) -> PathBuf {
        self.dir.clone()
    }

    /// The model's saved configuration (`config.json`) as a dict.
    #[getter]
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = serde_json::to_string(self.neural.info()).py()?;
        py.import("json")?.call_method1("loads", (text,))
    }

    /// The operator's gains (α̂(1, ξ_j), β̂(1, ξ_j)) for couplings m.
    fn gains<'py>(&mut self, py: Python<'py>, m: Floats) -> PyResult<Pair1<'py>> {
        let m = four("m", m)?;
        self.inside(py, &m)?;
        let mut g = Gains::zeros(self.n);
        self.neural.gains(&m, &mut g).py()?;
        Ok((vec1(py, g.alpha), vec1(py, g.beta)))
    }

    /// The operator's kernels on the triangle as (N+1) × (N+1) arrays, NaN above the diagonal.
    fn kernels<'py>(&mut self, py: Python<'py>, m: Floats) -> PyResult<Pair2<'py>> {
        let m = four("m", m)?;
        self.inside(py, &m)?;
        check_triangle(self.n).py()?;
        let mut k = Kernels::zeros(self.n);
        let neural = &mut self.neural;
        py.detach(|| neural.kernels(&m, &mut k)).py()?;
        Ok((
            triangle(py, self.n, &k.alpha),
            triangle(py, self.n, &k.beta),
        ))
    }

    /// Gains for each row of an S × 4 array of couplings: two S × (N+1) arrays, evaluated in
    /// parallel on the threads of the rayon pool, each row the same bits as ``gains``.
    fn gains_batch<'py>(&mut self, py: Python<'py>, m: Rows4) -> PyResult<Pair2<'py>> {
        for mi in &m.0 {
            self.inside(py, mi)?;
        }
        batch_rows(py, &self.neural, &m.0)
    }

    fn __repr__(&self) -> String {
        format!(
            "NeuralOperator(model={:?}, n={})",
            self.dir.display().to_string(),
            self.n
        )
    }
}
