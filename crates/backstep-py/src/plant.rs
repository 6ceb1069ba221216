//! `backstep.Plant`: the plant stepped one control interval at a time with a given U, and
//! `backstep.backstepping_u`, the control law; together they make the Gymnasium environment.

use backstep::grid::l2_norm;
use backstep::sim::{PlantSim, PlantState};
use backstep::transport::Scheme;
use backstep::{Gains, VaryingPlant};
use backstep_experiment::PlantOverrides;
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::args::{count, real, text, vector, Int, Real, Text, Vector};
use crate::arrays::{coefficients, four, vec1, Floats};
use crate::config::plant;
use crate::errors::IntoPy;

/// The plant (lam, mu, q, m), or the ``[sim.plant]`` of ``config`` (coefficients may vary in
/// x), on N intervals, advanced by one control step dt per :meth:`step`.
#[pyclass(module = "backstep")]
pub struct Plant {
    plant: VaryingPlant,
    sim: PlantSim,
    state: PlantState,
    n: usize,
    dt: f64,
    steps: u64,
}

impl Plant {
    fn checked_state(&self, psi: Vec<f64>, phi: Vec<f64>) -> PyResult<PlantState> {
        let state = PlantState { psi, phi };
        state.check_len(self.n).py()?;
        if !state.is_finite() {
            return Err(PyValueError::new_err(
                "invalid state: every psi and phi value must be finite",
            ));
        }
        Ok(state)
    }
}

#[pymethods]
impl Plant {
    /// The plant with true couplings m (default: the paper's, or the config's); the state
    /// starts at ψ = φ = 0.
    #[new]
    #[pyo3(signature = (lam=None, mu=None, q=None, m=None, n=Int::of(50), dt=Real::of(0.005), scheme=Text::of("characteristic"), config=None), text_signature = "(lam=None, mu=None, q=None, m=None, n=50, dt=0.005, scheme='characteristic', config=None)")]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        lam: Option<Real>,
        mu: Option<Real>,
        q: Option<Real>,
        m: Option<Floats>,
        n: Int,
        dt: Real,
        scheme: Text,
        config: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let scheme = text("scheme", &scheme)?;
        let (general, sim, n) = build(py, (lam, mu, q, m), &n, &dt, &scheme, config)?;
        let dt = sim_dt(&dt)?;
        Ok(Self {
            plant: general,
            sim,
            state: PlantState {
                psi: vec![0.0; n + 1],
                phi: vec![0.0; n + 1],
            },
            n,
            dt,
            steps: 0,
        })
    }

    /// Set the state (ψ(x_j), φ(x_j)), j = 0..=N, and the time to 0.
    fn reset(&mut self, psi: Vector, phi: Vector) -> PyResult<()> {
        self.state = self.checked_state(vector("psi", &psi)?, vector("phi", &phi)?)?;
        self.steps = 0;
        Ok(())
    }

    /// Hold φ(1) = U over one control step [t, t + dt] and advance the plant.
    fn step(&mut self, py: Python<'_>, u: Real) -> PyResult<()> {
        let u = real("u", &u)?;
        if !u.is_finite() {
            return Err(PyValueError::new_err(format!(
                "invalid control U = {u}: must be finite"
            )));
        }
        let (sim, state) = (&mut self.sim, &mut self.state);
        state.phi[self.n] = u;
        py.detach(|| sim.step(state, u));
        self.steps += 1;
        Ok(())
    }

    /// ψ(x_j) (a copy).
    #[getter]
    fn psi<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec1(py, self.state.psi.clone())
    }

    /// φ(x_j) (a copy).
    #[getter]
    fn phi<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec1(py, self.state.phi.clone())
    }

    /// ‖ψ‖ (L², trapezoidal rule).
    #[getter]
    fn psi_norm(&self) -> f64 {
        l2_norm(&self.state.psi)
    }

    /// ‖φ‖ (L², trapezoidal rule).
    #[getter]
    fn phi_norm(&self) -> f64 {
        l2_norm(&self.state.phi)
    }

    /// Time t = steps · dt since the last reset.
    #[getter]
    fn t(&self) -> f64 {
        self.steps as f64 * self.dt
    }

    /// Intervals N.
    #[getter]
    fn n(&self) -> usize {
        self.n
    }

    /// Control step dt.
    #[getter]
    fn dt(&self) -> f64 {
        self.dt
    }

    /// The true couplings m (an array; a list with the expressions of a varying plant).
    #[getter]
    fn m<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        coefficients(py, &self.plant.m)
    }

    /// The grid x_j = j/N.
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec1(py, backstep::grid::points(self.n))
    }

    fn __repr__(&self) -> String {
        let p = &self.plant;
        let m: Vec<String> = p.m.iter().map(|c| c.shown()).collect();
        format!(
            "Plant(lam={}, mu={}, q={}, m=[{}], n={}, dt={})",
            p.lambda.shown(),
            p.mu.shown(),
            p.q,
            m.join(", "),
            self.n,
            self.dt
        )
    }
}

/// The plant (lam, mu, q, m) over the config's, checked, and its stepper on N intervals with
/// the control step dt: (plant, stepper, N).
pub(crate) fn build(
    py: Python<'_>,
    (lam, mu, q, m): (Option<Real>, Option<Real>, Option<Real>, Option<Floats>),
    n: &Int,
    dt: &Real,
    scheme: &str,
    config: Option<&Bound<'_, PyAny>>,
) -> PyResult<(VaryingPlant, PlantSim, usize)> {
    let n = count("n", n)?;
    let dt = sim_dt(dt)?;
    let (lam, mu, q) = crate::kernels::plant_numbers(&lam, &mu, &q)?;
    let overrides = PlantOverrides {
        lambda: lam,
        mu,
        q,
        m: m.map(|m| four("m", m)).transpose()?,
    };
    let general = overrides.apply(plant(py, config)?).py()?;
    general.check().py()?;
    let scheme: Scheme = scheme.parse().map_err(PyValueError::new_err)?;
    let n = backstep::grid::check_n(n).py()?;
    let sim = PlantSim::for_plant(&general, n, dt, scheme).py()?;
    Ok((general, sim, n))
}

/// The control step dt: finite and > 0.
fn sim_dt(dt: &Real) -> PyResult<f64> {
    let dt = real("dt", dt)?;
    if !(dt.is_finite() && dt > 0.0) {
        return Err(PyValueError::new_err(format!(
            "invalid parameter dt = {dt}: must be finite and > 0"
        )));
    }
    Ok(dt)
}

/// U = ∫₀¹ α(1,ξ) ψ dξ + ∫₀¹ β(1,ξ) φ dξ on the grid (trapezoidal rule, φ(1) = U solved
/// exactly; `phi[N]` is not read).
#[pyfunction]
pub fn backstepping_u(alpha: Vector, beta: Vector, psi: Vector, phi: Vector) -> PyResult<f64> {
    let g = Gains {
        alpha: vector("alpha", &alpha)?,
        beta: vector("beta", &beta)?,
    };
    let (psi, phi) = (vector("psi", &psi)?, vector("phi", &phi)?);
    backstep::backstepping_u(&g, &psi, &phi, 0.0).py()
}
