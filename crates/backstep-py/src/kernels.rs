//! `backstep.kernels` and `backstep.KernelSolver`: α, β from the marching solver or the
//! trained operator, as `backstep kernel` reports them.

use std::path::PathBuf;

use backstep::control::gains_batch;
use backstep::grid::check_triangle;
use backstep::kernel::Sensor;
use backstep::{
    GainSource, Gains, KernelSolver as Solver, Kernels, KnownPlant, NumericalGains, PlantParams,
    Theta, VaryingPlant,
};
use backstep_experiment::report::{
    canonical_form as canonical_form_of, check_model, observer_gains as observer_gains_of,
    solve_kernels, Source,
};
use backstep_experiment::{PlantOverrides, Spelling};
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::args::{count, flag, path_opt, real, real_opt, text, Flag, Int, PathArg, Real, Text};
use crate::arrays::{four, rows, triangle, vec1, Floats, Pair1, Pair2, Rows4};
use crate::config::plant;
use crate::errors::{warn, IntoPy};

/// Solve the backstepping kernels on N intervals, as ``backstep kernel`` does, for the plant
/// (``lam``, ``mu``, ``q``, ``m``) or the ``[sim.plant]`` of ``config`` (an experiment file, a
/// mapping of the same shape, or a mapping of the plant table; coefficients may be
/// expressions of x), each keyword overriding it.
///
/// A ``config`` with an n + m ``[system]`` table (a file, or a mapping ``{"system": {...}}``)
/// returns that system's keys instead: ``n``, ``states_right``, ``states_left``, ``xi``,
/// ``k_row`` (m, n, N+1), ``l_row`` (m, m, N+1), ``solve_seconds``; with ``full=True`` also
/// ``k`` (m, n, N+1, N+1), ``l`` (m, m, N+1, N+1), NaN above the diagonal.
///
/// Returns ``n``, ``xi``, ``alpha_row``, ``beta_row`` (the gains), ``alpha_max_abs``,
/// ``beta_max_abs``, ``solve_seconds``; with ``full=True`` also ``alpha``, ``beta`` as
/// (N+1, N+1) arrays, NaN above the diagonal. ``source="neural"`` evaluates the operator in
/// ``model`` (default: the bundled one), refusing couplings outside its training box unless
/// ``allow_extrapolation=True`` (the numerical solver then answers and ``fallback`` is
/// ``"domain"``).
#[pyfunction]
#[pyo3(signature = (lam=None, mu=None, q=None, m=None, n=Int::of(50), full=Flag::of(false), source=Text::of("numerical"), model=None, config=None, allow_extrapolation=Flag::of(false)), text_signature = "(lam=None, mu=None, q=None, m=None, n=50, full=False, source='numerical', model=None, config=None, allow_extrapolation=False)")]
#[allow(clippy::too_many_arguments)]
pub fn kernels<'py>(
    py: Python<'py>,
    lam: Option<Real>,
    mu: Option<Real>,
    q: Option<Real>,
    m: Option<Floats>,
    n: Int,
    full: Flag,
    source: Text,
    model: Option<PathArg>,
    config: Option<&Bound<'py, PyAny>>,
    allow_extrapolation: Flag,
) -> PyResult<Bound<'py, PyDict>> {
    let n = count("n", &n)?;
    let model = path_opt("model", model.as_ref())?;
    let (lam, mu, q) = plant_numbers(&lam, &mu, &q)?;
    let (full, allow_extrapolation) = (
        flag("full", &full)?,
        flag("allow_extrapolation", &allow_extrapolation)?,
    );
    let source = text("source", &source)?;
    let source = source.as_str();
    if let Some(input) = crate::nm::system_of(py, config)? {
        let refused = [
            ("lam", lam.map(|v| format!("{v:?}"))),
            ("mu", mu.map(|v| format!("{v:?}"))),
            ("q", q.map(|v| format!("{v:?}"))),
            ("m", m.map(|Floats(v)| format!("{v:?}"))),
            (
                "allow_extrapolation",
                allow_extrapolation.then(|| "True".into()),
            ),
        ];
        return crate::nm::kernels(py, input, n, full, source, model, &refused);
    }
    let plant = overridden_plant(py, config, lam, mu, q, m)?;
    let source = source_of(source, &model)?;
    let s = py
        .detach(|| {
            solve_kernels(
                &plant,
                n,
                full,
                source,
                model.as_deref(),
                allow_extrapolation,
                Spelling::Keyword,
            )
        })
        .py()?;
    if s.fallback.is_some() {
        warn(py, "m lies outside the operator's training box: the numerical solver answered (fallback = \"domain\")")?;
    }
    let d = PyDict::new(py);
    d.set_item("n", n)?;
    d.set_item("xi", vec1(py, backstep::grid::points(n)))?;
    d.set_item("alpha_row", vec1(py, s.gains.alpha))?;
    d.set_item("beta_row", vec1(py, s.gains.beta))?;
    d.set_item("alpha_max_abs", s.max_abs.0)?;
    d.set_item("beta_max_abs", s.max_abs.1)?;
    d.set_item("solve_seconds", s.seconds)?;
    if let Some(f) = s.fallback {
        d.set_item("fallback", f)?;
    }
    if let Some(k) = s.kernels {
        d.set_item("alpha", triangle(py, n, &k.alpha))?;
        d.set_item("beta", triangle(py, n, &k.beta))?;
    }
    Ok(d)
}

/// The output-injection gains p1(x_k), p2(x_k) of a boundary observer, as
/// ``backstep kernel --observer`` prints them: ``n``, ``sensor``, ``x``, ``p1``, ``p2``,
/// ``solve_seconds``. ``sensor`` is ``"anti-collocated"`` (y0 = phi(0)) or ``"collocated"``
/// (y1 = psi(1)); the plant as for :func:`kernels`. ``source="neural"`` evaluates the operator
/// of the plant's dual (default models: ``deeponet-observer`` anti-collocated, ``deeponet``
/// collocated; constant coefficients).
#[pyfunction]
#[pyo3(signature = (sensor=Text::of("anti-collocated"), lam=None, mu=None, q=None, m=None, n=Int::of(50), config=None, source=Text::of("numerical"), model=None), text_signature = "(sensor='anti-collocated', lam=None, mu=None, q=None, m=None, n=50, config=None, source='numerical', model=None)")]
#[allow(clippy::too_many_arguments)]
pub fn observer_gains<'py>(
    py: Python<'py>,
    sensor: Text,
    lam: Option<Real>,
    mu: Option<Real>,
    q: Option<Real>,
    m: Option<Floats>,
    n: Int,
    config: Option<&Bound<'py, PyAny>>,
    source: Text,
    model: Option<PathArg>,
) -> PyResult<Bound<'py, PyDict>> {
    let sensor: Sensor = text("sensor", &sensor)?
        .parse()
        .map_err(PyValueError::new_err)?;
    let n = count("n", &n)?;
    let model = path_opt("model", model.as_ref())?;
    let (lam, mu, q) = plant_numbers(&lam, &mu, &q)?;
    let plant = overridden_plant(py, config, lam, mu, q, m)?;
    let source = source_of(&text("source", &source)?, &model)?;
    let r = py
        .detach(|| observer_gains_of(&plant, sensor, n, source, model.as_deref()))
        .py()?;
    let d = PyDict::new(py);
    d.set_item("n", r.n)?;
    d.set_item("sensor", r.sensor)?;
    d.set_item("x", vec1(py, r.x))?;
    d.set_item("p1", vec1(py, r.p1))?;
    d.set_item("p2", vec1(py, r.p2))?;
    d.set_item("solve_seconds", r.solve_seconds)?;
    Ok(d)
}

/// The plant's observer canonical form, as ``backstep kernel --canonical`` prints it: ``n``,
/// ``x``, ``theta``, ``kappa``, ``rho`` and the control kernel ``g`` of theta, with
/// ``solve_seconds``; the plant as for :func:`kernels` (constant coefficients, q != 0).
#[pyfunction]
#[pyo3(signature = (lam=None, mu=None, q=None, m=None, n=Int::of(50), config=None), text_signature = "(lam=None, mu=None, q=None, m=None, n=50, config=None)")]
pub fn canonical_form<'py>(
    py: Python<'py>,
    lam: Option<Real>,
    mu: Option<Real>,
    q: Option<Real>,
    m: Option<Floats>,
    n: Int,
    config: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let n = count("n", &n)?;
    let (lam, mu, q) = plant_numbers(&lam, &mu, &q)?;
    let plant = overridden_plant(py, config, lam, mu, q, m)?;
    let r = py.detach(|| canonical_form_of(&plant, n)).py()?;
    let d = PyDict::new(py);
    d.set_item("n", r.n)?;
    d.set_item("x", vec1(py, r.x))?;
    d.set_item("theta", vec1(py, r.theta))?;
    d.set_item("kappa", vec1(py, r.kappa))?;
    d.set_item("rho", r.rho)?;
    d.set_item("g", vec1(py, r.g))?;
    d.set_item("solve_seconds", r.solve_seconds)?;
    Ok(d)
}

/// The optional numbers λ, μ, q of a plant, by their Python names.
pub(crate) fn plant_numbers(
    lam: &Option<Real>,
    mu: &Option<Real>,
    q: &Option<Real>,
) -> PyResult<(Option<f64>, Option<f64>, Option<f64>)> {
    Ok((
        real_opt("lam", lam.as_ref())?,
        real_opt("mu", mu.as_ref())?,
        real_opt("q", q.as_ref())?,
    ))
}

/// The kernel source named `source`; a `model` is only read by the operator.
fn source_of(source: &str, model: &Option<PathBuf>) -> PyResult<Source> {
    let source: Source = source.parse().map_err(PyValueError::new_err)?;
    check_model(source, model.is_some(), Spelling::Keyword).py()?;
    Ok(source)
}

/// The plant of `config` (default: the paper's) with the keywords applied.
fn overridden_plant(
    py: Python<'_>,
    config: Option<&Bound<'_, PyAny>>,
    lam: Option<f64>,
    mu: Option<f64>,
    q: Option<f64>,
    m: Option<Floats>,
) -> PyResult<VaryingPlant> {
    let overrides = PlantOverrides {
        lambda: lam,
        mu,
        q,
        m: m.map(|m| four("m", m)).transpose()?,
    };
    overrides.apply(plant(py, config)?).py()
}

/// The marching solver for one known plant (λ, μ, q) on N intervals, reused across calls.
#[pyclass(module = "backstep")]
pub struct KernelSolver {
    plant: KnownPlant,
    solver: Solver,
}

impl KernelSolver {
    fn params(&self, m: Floats) -> PyResult<PlantParams> {
        self.plant.with_m(four("m", m)?).py()
    }
}

#[pymethods]
impl KernelSolver {
    /// Solver for λ, μ, q on N intervals.
    #[new]
    #[pyo3(signature = (n=Int::of(50), lam=Real::of(1.0), mu=Real::of(1.0), q=Real::of(1.0)), text_signature = "(n=50, lam=1.0, mu=1.0, q=1.0)")]
    fn new(n: Int, lam: Real, mu: Real, q: Real) -> PyResult<Self> {
        let (lam, mu, q) = (real("lam", &lam)?, real("mu", &mu)?, real("q", &q)?);
        Ok(Self {
            plant: KnownPlant::new(lam, mu, q).py()?,
            solver: Solver::new(count("n", &n)?).py()?,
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
    fn gains<'py>(&mut self, py: Python<'py>, m: Floats) -> PyResult<Pair1<'py>> {
        let p = self.params(m)?;
        let mut g = Gains::zeros(self.solver.n());
        let solver = &mut self.solver;
        py.detach(|| solver.gains(&p, &mut g)).py()?;
        Ok((vec1(py, g.alpha), vec1(py, g.beta)))
    }

    /// Both kernels on the triangle as (N+1) × (N+1) arrays k[i, j] = k(x_i, ξ_j), NaN above
    /// the diagonal.
    fn kernels<'py>(&mut self, py: Python<'py>, m: Floats) -> PyResult<Pair2<'py>> {
        let p = self.params(m)?;
        let n = self.solver.n();
        check_triangle(n).py()?;
        let mut k = Kernels::zeros(n);
        let solver = &mut self.solver;
        py.detach(|| solver.kernels(&p, &mut k)).py()?;
        Ok((triangle(py, n, &k.alpha), triangle(py, n, &k.beta)))
    }

    /// Gains for each row of an S × 4 array of couplings: two S × (N+1) arrays, solved in
    /// parallel on the threads of the rayon pool (``RAYON_NUM_THREADS`` sets their number),
    /// each row the same bits as ``gains``. The GIL is released for the whole batch.
    fn gains_batch<'py>(&mut self, py: Python<'py>, m: Rows4) -> PyResult<Pair2<'py>> {
        let source = NumericalGains::new(&self.plant, self.solver.n()).py()?;
        batch_rows(py, &source, &m.0)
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

/// `gains_batch` of `source` for the rows `ms`, as two S × (N+1) arrays; a failing row is
/// named with its couplings.
pub(crate) fn batch_rows<'py, S>(py: Python<'py>, source: &S, ms: &[Theta]) -> PyResult<Pair2<'py>>
where
    S: GainSource + Clone + Send + Sync,
{
    let n = source.n();
    let batch = py.detach(|| gains_batch(source, ms)).map_err(|e| match e {
        backstep::Error::BatchRow { row, source } => {
            PyValueError::new_err(format!("row {row}, m = {:?}: {source}", ms[row]))
        }
        e => crate::errors::to_py(e.into()),
    })?;
    Ok((rows(py, batch.alpha, n + 1)?, rows(py, batch.beta, n + 1)?))
}
