//! `backstep._backstep.EpisodeBatch` and `PlantBatch`: K plants advanced together, one call
//! per control step for all of them (in parallel on the rayon pool, the GIL released), their
//! observations written into one (K, …) array; the vector environments are built on them.
//! Each plant is stepped exactly as its single counterpart (`NonlinearEpisode`, `Plant`), so
//! a batch gives the same bits on any number of threads.

use backstep::grid::l2_norm;
use backstep::sim::{PlantSim, PlantState};
use backstep::VaryingPlant;
use backstep_experiment::nonlinear::Episode;
use backstep_experiment::Experiment;
use numpy::{PyArray1, PyReadwriteArray2, PyReadwriteArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use rayon::prelude::*;

use crate::args::{count, real_opt, reals, text, Int, Real, Reals, Text};
use crate::arrays::{vec1, Floats, Pair1};
use crate::errors::{is_diverged, one_line, to_py, IntoPy};

/// A buffer of `rows` rows of `cols` values each (C order), as a mutable slice.
fn rows_of<'a>(
    buf: &'a mut [f64],
    rows: usize,
    cols: usize,
    name: &str,
) -> PyResult<&'a mut [f64]> {
    if buf.len() != rows * cols {
        return Err(PyValueError::new_err(format!(
            "{name} must hold {rows} rows of {cols} values, got {} values",
            buf.len()
        )));
    }
    Ok(buf)
}

/// K values, one per plant.
fn per_plant(name: &str, v: &Reals, k: usize) -> PyResult<Vec<f64>> {
    let v = reals(name, v)?;
    if v.len() != k {
        return Err(PyValueError::new_err(format!(
            "{name} must hold {k} values (one per plant), got {}",
            v.len()
        )));
    }
    Ok(v)
}

/// Whether `e`, from a step, says the plant left its physical domain, as the single
/// environments read it: a diverged state, or a gate discharge that no subcritical depth at
/// the gate carries.
fn physical_end(e: &anyhow::Error) -> bool {
    is_diverged(e)
        || e.chain().any(|c| {
            matches!(
                c.downcast_ref::<backstep::Error>(),
                Some(backstep::Error::InvalidParameter { name, .. }) if name == "gate discharge"
            )
        })
}

/// ``EpisodeBatch(config, num_envs, *, sensor_noise=None)``: K episodes of the nonlinear plant
/// of ``config``'s ``[model]``, each started by :meth:`reset` from its own wave and seed, then
/// advanced together by :meth:`step`; an observation row is the fields at the N + 1 grid
/// points, the first field and then the second.
#[pyclass(module = "backstep")]
pub struct EpisodeBatch {
    exp: Experiment,
    episodes: Vec<Option<Episode>>,
    /// Each episode's deviation at its current state.
    deviation: Vec<f64>,
}

impl EpisodeBatch {
    fn width(&self) -> usize {
        2 * (self.exp.sim.n + 1)
    }

    fn started(&mut self) -> PyResult<Vec<&mut Episode>> {
        self.episodes
            .iter_mut()
            .map(|e| e.as_mut())
            .collect::<Option<Vec<_>>>()
            .ok_or_else(|| PyValueError::new_err("every episode must be reset before it is used"))
    }
}

/// The fields of `episode` into `row` (the first field, then the second).
fn write_fields(episode: &Episode, row: &mut [f64]) -> anyhow::Result<()> {
    let [a, b] = episode.fields()?;
    let (ra, rb) = row.split_at_mut(a.len());
    ra.copy_from_slice(&a);
    rb.copy_from_slice(&b);
    Ok(())
}

#[pymethods]
impl EpisodeBatch {
    #[new]
    #[pyo3(signature = (config, num_envs, *, sensor_noise=None))]
    fn new(
        py: Python<'_>,
        config: &Bound<'_, PyAny>,
        num_envs: Int,
        sensor_noise: Option<Real>,
    ) -> PyResult<Self> {
        let k = count("num_envs", &num_envs)?;
        if k == 0 {
            return Err(PyValueError::new_err(
                "num_envs must be an integer >= 1, got 0",
            ));
        }
        let mut exp = crate::config::experiment(py, Some(config))?;
        if exp.model.is_none() {
            return Err(PyValueError::new_err(
                "the config has no [model] table: see experiments/traffic-arz.toml",
            ));
        }
        if let Some(s) = real_opt("sensor_noise", sensor_noise.as_ref())? {
            exp.observer.noise = s;
        }
        Ok(Self {
            exp,
            episodes: (0..k).map(|_| None).collect(),
            deviation: vec![f64::NAN; k],
        })
    }

    /// Start the episodes ``index`` (in parallel) from the waves of relative ``amplitude``
    /// with the observer's noise seeded by ``seed``, and write their observations into the
    /// rows ``index`` of ``obs`` (K × 2(N + 1)). Returns their deviations.
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        index: Vec<usize>,
        amplitude: Reals,
        seed: Vec<u64>,
        mut obs: PyReadwriteArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (k, width) = (self.episodes.len(), self.width());
        let amplitude = reals("amplitude", &amplitude)?;
        if amplitude.len() != index.len() || seed.len() != index.len() {
            return Err(PyValueError::new_err(
                "index, amplitude and seed must have the same length",
            ));
        }
        if let Some(&i) = index.iter().find(|&&i| i >= k) {
            return Err(PyValueError::new_err(format!(
                "index {i} out of range for {k} episodes"
            )));
        }
        let exp = &self.exp;
        let built: Vec<anyhow::Result<Episode>> = py.detach(|| {
            index
                .par_iter()
                .zip(&amplitude)
                .zip(&seed)
                .map(|((_, &a), &s)| {
                    let mut e = exp.clone();
                    e.model.as_mut().expect("checked in new").amplitude = a;
                    e.observer.seed = s;
                    Episode::new(&e)
                })
                .collect()
        });
        let buf = obs.as_slice_mut()?;
        let buf = rows_of(buf, k, width, "obs")?;
        let mut deviations = Vec::with_capacity(index.len());
        for (&i, episode) in index.iter().zip(built) {
            let episode = episode.py()?;
            write_fields(&episode, &mut buf[i * width..(i + 1) * width]).py()?;
            self.deviation[i] = episode.deviation();
            deviations.push(self.deviation[i]);
            self.episodes[i] = Some(episode);
        }
        Ok(vec1(py, deviations))
    }

    /// Hold ``value[i]`` at x = L for one control step on every episode i with
    /// ``active[i]``, in parallel, writing its observation into row i of ``obs``. Returns
    /// (deviation, time, reason): after the step, or, where the plant left its physical
    /// domain, before it with the reason (a string; ``None`` elsewhere), the row untouched:
    /// ((deviation, time), reason).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        value: Reals,
        active: Vec<bool>,
        mut obs: PyReadwriteArray2<'py, f64>,
    ) -> PyResult<(Pair1<'py>, Vec<Option<String>>)> {
        let (k, width) = (self.episodes.len(), self.width());
        let value = per_plant("value", &value, k)?;
        if active.len() != k {
            return Err(PyValueError::new_err(format!(
                "active must hold {k} flags, got {}",
                active.len()
            )));
        }
        let buf = obs.as_slice_mut()?;
        let buf = rows_of(buf, k, width, "obs")?;
        let deviation = &mut self.deviation;
        let mut episodes = self
            .episodes
            .iter_mut()
            .map(|e| e.as_mut())
            .collect::<Option<Vec<_>>>()
            .ok_or_else(|| PyValueError::new_err("every episode must be reset before it steps"))?;
        let mut time = vec![0.0; k];
        let outcome: Vec<anyhow::Result<Option<String>>> = py.detach(|| {
            episodes
                .par_iter_mut()
                .zip(buf.par_chunks_mut(width))
                .zip(deviation.par_iter_mut())
                .zip(time.par_iter_mut())
                .zip(value.par_iter().zip(active.par_iter()))
                .map(|((((episode, row), dev), t), (&v, &on))| {
                    let before = episode.time();
                    if on {
                        if let Err(e) = episode.step(v) {
                            *t = before;
                            return if physical_end(&e) {
                                Ok(Some(one_line(&e)))
                            } else {
                                Err(e)
                            };
                        }
                        write_fields(episode, row)?;
                        *dev = episode.deviation();
                    }
                    *t = episode.time();
                    Ok(None)
                })
                .collect()
        });
        let reasons = outcome
            .into_iter()
            .collect::<anyhow::Result<Vec<_>>>()
            .map_err(to_py)?;
        Ok(((vec1(py, self.deviation.clone()), vec1(py, time)), reasons))
    }

    /// Each episode's open-loop value at x = L (the equilibrium outflow).
    fn open_loop_values<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let v = self
            .started()?
            .iter()
            .map(|e| e.open_loop_value())
            .collect();
        Ok(vec1(py, v))
    }

    /// Each episode's value at x = L of backstepping on its state (in parallel).
    fn backstepping_values<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let mut episodes = self.started()?;
        let v: anyhow::Result<Vec<f64>> = py.detach(|| {
            episodes
                .par_iter_mut()
                .map(|e| e.backstepping_value())
                .collect()
        });
        Ok(vec1(py, v.py()?))
    }

    /// Each episode's value at x = L of backstepping on its observer's estimate.
    fn output_feedback_values<'py>(
        &mut self,
        py: Python<'py>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let v = self
            .started()?
            .iter()
            .map(|e| e.output_feedback_value())
            .collect();
        Ok(vec1(py, v))
    }

    /// The number of episodes K.
    fn __len__(&self) -> usize {
        self.episodes.len()
    }
}

/// ``PlantBatch(num_envs, lam=None, mu=None, q=None, m=None, n=50, dt=0.005,
/// scheme='characteristic', config=None)``: K copies of :class:`Plant`, each set by
/// :meth:`reset` and advanced together by :meth:`step`; a state row is ψ(x_j) and then φ(x_j).
#[pyclass(module = "backstep")]
pub struct PlantBatch {
    plants: Vec<(PlantSim, PlantState)>,
    n: usize,
}

#[pymethods]
impl PlantBatch {
    #[new]
    #[pyo3(signature = (num_envs, lam=None, mu=None, q=None, m=None, n=Int::of(50), dt=Real::of(0.005), scheme=Text::of("characteristic"), config=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        num_envs: Int,
        lam: Option<Real>,
        mu: Option<Real>,
        q: Option<Real>,
        m: Option<Floats>,
        n: Int,
        dt: Real,
        scheme: Text,
        config: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let k = count("num_envs", &num_envs)?;
        if k == 0 {
            return Err(PyValueError::new_err(
                "num_envs must be an integer >= 1, got 0",
            ));
        }
        let scheme = text("scheme", &scheme)?;
        let (_, sim, n): (VaryingPlant, PlantSim, usize) =
            crate::plant::build(py, (lam, mu, q, m), &n, &dt, &scheme, config)?;
        let zero = PlantState {
            psi: vec![0.0; n + 1],
            phi: vec![0.0; n + 1],
        };
        Ok(Self {
            plants: vec![(sim, zero); k],
            n,
        })
    }

    /// Set plant ``index`` to the state (ψ(x_j), φ(x_j)), j = 0..=N.
    fn reset(&mut self, index: usize, psi: Reals, phi: Reals) -> PyResult<()> {
        let k = self.plants.len();
        let Some((_, state)) = self.plants.get_mut(index) else {
            return Err(PyValueError::new_err(format!(
                "index {index} out of range for {k} plants"
            )));
        };
        let new = PlantState {
            psi: reals("psi", &psi)?,
            phi: reals("phi", &phi)?,
        };
        new.check_len(self.n).py()?;
        if !new.is_finite() {
            return Err(PyValueError::new_err(
                "invalid state: every psi and phi value must be finite",
            ));
        }
        *state = new;
        Ok(())
    }

    /// Hold φ(1) = ``u[i]`` over one control step on every plant i with ``active[i]``, in
    /// parallel; write every plant's state into ``state`` (K × 2 × (N + 1)) and return
    /// (‖ψ‖, ‖φ‖) of each (L², trapezoidal rule).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        u: Reals,
        active: Vec<bool>,
        mut state: PyReadwriteArray3<'py, f64>,
    ) -> PyResult<Pair1<'py>> {
        let (k, width) = (self.plants.len(), 2 * (self.n + 1));
        let u = per_plant("u", &u, k)?;
        if active.len() != k {
            return Err(PyValueError::new_err(format!(
                "active must hold {k} flags, got {}",
                active.len()
            )));
        }
        if let Some(v) = u.iter().zip(&active).find(|(v, &on)| on && !v.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "invalid control U = {}: must be finite",
                v.0
            )));
        }
        let buf = rows_of(state.as_slice_mut()?, k, width, "state")?;
        let n = self.n;
        let norms: Vec<(f64, f64)> = py.detach(|| {
            self.plants
                .par_iter_mut()
                .zip(buf.par_chunks_mut(width))
                .zip(u.par_iter().zip(active.par_iter()))
                .map(|(((sim, s), row), (&u, &on))| {
                    if on {
                        s.phi[n] = u;
                        sim.step(s, u);
                    }
                    let (rp, rf) = row.split_at_mut(n + 1);
                    rp.copy_from_slice(&s.psi);
                    rf.copy_from_slice(&s.phi);
                    (l2_norm(&s.psi), l2_norm(&s.phi))
                })
                .collect()
        });
        let (a, b) = norms.into_iter().unzip();
        Ok((vec1(py, a), vec1(py, b)))
    }

    /// The number of plants K.
    fn __len__(&self) -> usize {
        self.plants.len()
    }
}
