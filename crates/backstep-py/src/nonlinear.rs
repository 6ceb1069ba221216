//! `backstep.NonlinearEpisode`: a nonlinear plant (traffic, channel) stepped from Python with
//! the physical value at its outlet, beside the baselines' actions (the traffic environment
//! is built on it).

use backstep_experiment::nonlinear::Episode;
use backstep_experiment::{Experiment, ModelConfig};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::args::{real, real_opt, seed as seed_of, Int, Real};
use crate::arrays::vec1;
use crate::config::experiment;
use crate::errors::IntoPy;

/// ``NonlinearEpisode(config=None, *, amplitude=None, sensor_noise=None, seed=None)``: the PDE
/// of an experiment's ``[model]`` (default: the traffic preset, ``experiments/traffic-arz.toml``)
/// from its initial wave (relative ``amplitude``, default the file's), advanced one control
/// step ``dt`` at a time by :meth:`step` with the physical value at x = L (the outlet flow in
/// veh/s, or the gate discharge per unit width in m²/s). The baselines' values for the current
/// state: :meth:`open_loop_value`, :meth:`backstepping_value` (state feedback) and
/// :meth:`output_feedback_value` (an observer on the ``[observer]`` sensor, with seeded
/// Gaussian noise ``sensor_noise``).
#[pyclass(module = "backstep", unsendable)]
pub struct NonlinearEpisode {
    episode: Episode,
    exp: Experiment,
}

#[pymethods]
impl NonlinearEpisode {
    #[new]
    #[pyo3(signature = (config=None, *, amplitude=None, sensor_noise=None, seed=None))]
    fn new(
        py: Python<'_>,
        config: Option<&Bound<'_, PyAny>>,
        amplitude: Option<Real>,
        sensor_noise: Option<Real>,
        seed: Option<Int>,
    ) -> PyResult<Self> {
        let amplitude = real_opt("amplitude", amplitude.as_ref())?;
        let sensor_noise = real_opt("sensor_noise", sensor_noise.as_ref())?;
        let seed = seed.map(|s| seed_of("seed", &s)).transpose()?;
        let mut exp = match config {
            Some(_) => experiment(py, config)?,
            None => Experiment::traffic().py()?,
        };
        let Some(model) = exp.model.as_mut() else {
            return Err(PyValueError::new_err(
                "the config has no [model] table: see experiments/traffic-arz.toml",
            ));
        };
        if let Some(a) = amplitude {
            model.amplitude = a;
        }
        if let Some(s) = sensor_noise {
            exp.observer.noise = s;
        }
        if let Some(s) = seed {
            exp.observer.seed = s;
        }
        let episode = Episode::new(&exp).py()?;
        Ok(Self { episode, exp })
    }

    /// Hold ``value`` at x = L for one control step.
    fn step(&mut self, py: Python<'_>, value: Real) -> PyResult<()> {
        let value = real("value", &value)?;
        let episode = &mut self.episode;
        py.detach(|| episode.step(value)).py()
    }

    /// The two physical fields at the N + 1 grid points (SI: density veh/m and speed m/s, or
    /// depth m and discharge per unit width m²/s).
    fn fields<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let [a, b] = self.episode.fields().py()?;
        Ok((vec1(py, a).into_any(), vec1(py, b).into_any()))
    }

    /// The grid points x_k = kL/N (m).
    fn x<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let (n, l) = (self.exp.sim.n, self.model().length());
        vec1(py, (0..=n).map(|k| l * k as f64 / n as f64).collect()).into_any()
    }

    /// ‖(a − a*)/a*‖ + ‖(b − b*)/b*‖ of the two fields (L² on x/L ∈ [0, 1]).
    fn deviation(&self) -> f64 {
        self.episode.deviation()
    }

    /// The time reached (s).
    #[getter]
    fn time(&self) -> f64 {
        self.episode.time()
    }

    /// The control step dt (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.exp.sim.dt
    }

    /// The equilibrium's two fields (uniform for the road): (a*, b*) at the grid points.
    fn equilibrium<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let m = self.model();
        let (n, l) = (self.exp.sim.n, m.length());
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for k in 0..=n {
            let e = m.equilibrium_fields(l * k as f64 / n as f64);
            a.push(e[0]);
            b.push(e[1]);
        }
        Ok((vec1(py, a).into_any(), vec1(py, b).into_any()))
    }

    /// The open loop's value at x = L: the equilibrium outflow.
    fn open_loop_value(&self) -> f64 {
        self.episode.open_loop_value()
    }

    /// Backstepping with the state: the value at x = L that sets φ(L) = ∫α ψ + ∫β φ.
    fn backstepping_value(&mut self) -> PyResult<f64> {
        self.episode.backstepping_value().py()
    }

    /// Backstepping on the observer's estimate from the boundary sensor.
    fn output_feedback_value(&self) -> f64 {
        self.episode.output_feedback_value()
    }
}

impl NonlinearEpisode {
    fn model(&self) -> &ModelConfig {
        self.exp.model.as_ref().expect("checked in new")
    }
}
