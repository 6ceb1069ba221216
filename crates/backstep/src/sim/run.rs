//! The closed-loop run: configuration, loop, and the recorded trajectory.

use serde::{Deserialize, Serialize};

use super::actuator::{Actuator, ActuatorConfig, ActuatorStats};
use super::controller::Controller;
use super::plant::{estimation_error, PlantSim, PlantState, Stepper};
use super::profile::Profile;
use super::setup::Setup;
use crate::control::KernelClock;
use crate::error::{positive, Error, Result};
use crate::grid::inners;
use crate::plant::Theta;
use crate::plant::{CheckedPlant, VaryingPlant};
use crate::transport::Scheme;

/// Default largest number of control steps of one run ([`SimConfig::max_steps`]).
pub const DEFAULT_MAX_STEPS: usize = 10_000_000;

/// Settings of a closed-loop run. `Default` is the paper's case (docs/model.md#paper-experiment-defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// True plant: λ, μ, q, m (each a number or an expression of x) and shapes g. Default:
    /// the paper's constants ([`crate::PlantParams::paper`]).
    pub plant: VaryingPlant,
    /// Intervals of the spatial grid, N ≥ 4. Default 50 (dx = 0.02).
    pub n: usize,
    /// Time step (= control step), > 0. Default 0.005.
    pub dt: f64,
    /// Final time, > 0. Default 10.
    pub t_final: f64,
    /// Transport scheme. Default characteristic.
    pub scheme: Scheme,
    /// ψ(x, 0). Default 1.
    pub psi0: Profile,
    /// φ(x, 0). Default 2 sin(10x) + 3.
    pub phi0: Profile,
    /// A run whose ‖ψ‖ + ‖φ‖ exceeds this stops with [`Error::Diverged`]. Default 1e8.
    pub divergence_bound: f64,
    /// Largest number of control steps round(T/dt) a run may take (the trajectory keeps ~90
    /// bytes per step). Default 10⁷; raise it for longer runs.
    pub max_steps: usize,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            plant: VaryingPlant::default(),
            n: 50,
            dt: 0.005,
            t_final: 10.0,
            scheme: Scheme::Characteristic,
            psi0: Profile::Constant { value: 1.0 },
            phi0: Profile::Sine {
                amplitude: 2.0,
                frequency: 10.0,
                offset: 3.0,
            },
            divergence_bound: 1e8,
            max_steps: DEFAULT_MAX_STEPS,
        }
    }
}

impl SimConfig {
    /// Validate every field, and that the run stays within [`SimConfig::max_steps`].
    pub fn check(&self) -> Result<()> {
        self.check_with(&self.plant.checked()?)
    }

    /// [`SimConfig::check`] with the plant compiled once (`plant` must be `self.plant`'s).
    pub fn check_with(&self, plant: &CheckedPlant) -> Result<()> {
        self.setup_with(plant)?;
        positive("t_final", self.t_final)?;
        positive("divergence_bound", self.divergence_bound)?;
        self.psi0.check("psi0")?;
        self.phi0.check("phi0")?;
        if self.t_final < self.dt {
            return Err(Error::InvalidParameter {
                name: "t_final".into(),
                value: self.t_final,
                reason: "must be at least one time step dt",
            });
        }
        if self.max_steps == 0 {
            return Err(Error::InvalidParameter {
                name: "max_steps".into(),
                value: 0.0,
                reason: "must be at least 1",
            });
        }
        let steps = (self.t_final / self.dt).round();
        if steps > self.max_steps as f64 {
            return Err(Error::TooLarge {
                name: "steps",
                value: steps,
                what: "t_final / dt control steps",
                need: format!(
                    "{} of trajectory",
                    crate::grid::human_bytes(90.0 * steps)
                ),
                limit: format!("max_steps = {}", self.max_steps),
                hint: "use a larger dt or a shorter t_final, or raise max_steps ([sim] max_steps, or --max-steps)",
            });
        }
        Ok(())
    }

    /// Number of steps, round(T / dt).
    pub fn steps(&self) -> usize {
        (self.t_final / self.dt).round() as usize
    }

    /// The horizon actually run: steps × dt.
    pub fn horizon(&self) -> f64 {
        self.steps() as f64 * self.dt
    }

    /// What a controller for this run is built from: λ, μ, q (and the shapes g when the
    /// known plant varies in x), N, dt and the scheme. Validates the plant and the grid.
    pub fn setup(&self) -> Result<Setup> {
        self.setup_with(&self.plant.checked()?)
    }

    /// [`SimConfig::setup`] with the plant compiled once (`plant` must be `self.plant`'s).
    pub fn setup_with(&self, plant: &CheckedPlant) -> Result<Setup> {
        Setup::for_plant(plant, self.n, self.dt, self.scheme)
    }

    /// The plant stepper of this run: the constant one when every coefficient is a number.
    pub fn plant_sim(&self) -> Result<PlantSim> {
        PlantSim::for_plant(&self.plant, self.n, self.dt, self.scheme)
    }

    /// [`SimConfig::plant_sim`] with the plant compiled once.
    pub fn plant_sim_with(&self, plant: &CheckedPlant) -> Result<PlantSim> {
        let sim = PlantSim::for_checked(plant, self.n, self.dt, self.scheme)?;
        if self.plant.reflection == 0.0 {
            Ok(sim)
        } else {
            sim.with_reflection(self.plant.reflection)
        }
    }

    /// The initial state.
    pub fn initial_state(&self) -> PlantState {
        PlantState {
            psi: self.psi0.sample(self.n),
            phi: self.phi0.sample(self.n),
        }
    }
}

fn actuator_reads_energy(cfg: &ActuatorConfig) -> bool {
    cfg.trigger.kind == super::actuator::TriggerKind::Event
}

/// Per-step record of a run, sampled at t_k = k dt, k = 0..=steps.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Sample times t_k.
    pub t: Vec<f64>,
    /// U(t_k).
    pub u: Vec<f64>,
    /// ‖ψ(·, t_k)‖.
    pub psi_norm: Vec<f64>,
    /// ‖φ(·, t_k)‖.
    pub phi_norm: Vec<f64>,
    /// ‖ψ‖ + ‖φ‖.
    pub norm: Vec<f64>,
    /// m̂(t_k), when the controller estimates.
    pub m_hat: Vec<Theta>,
    /// ‖ψ − ψ̂‖ + ‖φ − φ̂‖ at t_k, when the controller runs an observer.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub estimation_error: Vec<f64>,
    /// ρ̂(t_k), when the controller estimates the canonical form.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rho_hat: Vec<f64>,
    /// The prediction error ε(t_k) = y − ŷ of the canonical model.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub prediction_error: Vec<f64>,
    /// θ̂(x_j) at the last recorded step.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub theta_hat: Vec<f64>,
    /// κ̂(x_j) at the last recorded step.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub kappa_hat: Vec<f64>,
    /// What reached the plant over [t_k, t_{k+1}) when the actuator is not ideal (delayed,
    /// held, rate-limited, saturated U; empty for the ideal actuator, where it is `u`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub applied: Vec<f64>,
    /// The times the held value was updated, with a hold or the event trigger (empty
    /// without: every t_k).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub events: Vec<f64>,
    /// What the actuator did: counts of saturated and rate-limited steps, events.
    #[serde(default)]
    pub actuator: ActuatorStats,
    /// Seconds spent producing gains (or control kernels) at step k (empty unless the loop
    /// has a [`KernelClock`], see [`ClosedLoop::with_kernel_clock`]).
    pub kernel_seconds: Vec<f64>,
}

impl Trajectory {
    /// The measured growth rate: the least-squares slope of ln(‖ψ‖ + ‖φ‖) against t over the
    /// second half of the run, t ∈ [t_end/2, t_end], with that window; samples whose norm is 0
    /// are left out. `None` with fewer than two samples in the window.
    pub fn growth_rate(&self) -> Option<(f64, [f64; 2])> {
        let t_end = *self.t.last()?;
        let t0 = *self.t.first()?;
        let from = t0 + 0.5 * (t_end - t0);
        let points: Vec<(f64, f64)> = self
            .t
            .iter()
            .zip(&self.norm)
            .filter(|&(&t, &v)| t >= from && v > 0.0 && v.is_finite())
            .map(|(&t, &v)| (t, v.ln()))
            .collect();
        if points.len() < 2 {
            return None;
        }
        let k = points.len() as f64;
        let (mt, my) = points
            .iter()
            .fold((0.0, 0.0), |(a, b), (t, y)| (a + t / k, b + y / k));
        let (stt, sty) = points.iter().fold((0.0, 0.0), |(a, b), (t, y)| {
            (a + (t - mt) * (t - mt), b + (t - mt) * (y - my))
        });
        let window = [points[0].0, points[points.len() - 1].0];
        (stt > 0.0).then(|| (sty / stt, window))
    }

    /// Total seconds spent producing gains.
    pub fn kernel_seconds_total(&self) -> f64 {
        self.kernel_seconds.iter().sum()
    }
}

/// The closed loop of one validated [`SimConfig`]: plant, controller, records.
///
/// ```
/// use backstep::adaptive::{AdaptiveConfig, AdaptiveController};
/// use backstep::sim::{ClosedLoop, SimConfig};
/// use backstep::NumericalGains;
///
/// let sim = ClosedLoop::new(SimConfig { t_final: 0.1, ..SimConfig::default() })?;
/// let setup = sim.setup();
/// let gains = NumericalGains::new(&setup.plant, setup.n)?;
/// let mut controller = AdaptiveController::new(setup, AdaptiveConfig::default(), gains)?;
/// let trajectory = sim.run(&mut controller)?;
/// assert_eq!(trajectory.t.len(), 21);
/// # Ok::<(), backstep::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct ClosedLoop {
    cfg: SimConfig,
    plant: CheckedPlant,
    setup: Setup,
    clock: Option<KernelClock>,
    actuator: ActuatorConfig,
}

impl ClosedLoop {
    /// Validate `cfg` (see [`SimConfig::check`]).
    pub fn new(cfg: SimConfig) -> Result<Self> {
        let plant = cfg.plant.checked()?;
        cfg.check_with(&plant)?;
        Ok(Self {
            setup: cfg.setup_with(&plant)?,
            plant,
            cfg,
            clock: None,
            actuator: ActuatorConfig::default(),
        })
    }

    /// The true plant, compiled once for the loop: build its stepper, gain sources and
    /// observers from it.
    pub fn plant(&self) -> &CheckedPlant {
        &self.plant
    }

    /// What controllers for this loop are built from.
    pub fn setup(&self) -> &Setup {
        &self.setup
    }

    /// The configuration.
    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }

    /// Record the seconds the controller's gain source spends at each step, read from the
    /// clock of a [`crate::control::Timed`] source, into [`Trajectory::kernel_seconds`].
    pub fn with_kernel_clock(mut self, clock: KernelClock) -> Self {
        self.clock = Some(clock);
        self
    }

    /// The loop with `actuator` between controller and plant (validated against the loop's
    /// dt): delay, hold, rate limit, saturation ([`super::actuator`]). The plant, the
    /// nonlinear plant's records and [`Controller::observe`] see what the actuator lets
    /// through; [`Trajectory::u`] keeps the computed U and [`Trajectory::applied`] the other.
    pub fn with_actuator(mut self, actuator: ActuatorConfig) -> Result<Self> {
        Actuator::new(&actuator, self.cfg.dt)?;
        self.actuator = actuator;
        Ok(self)
    }

    /// The actuator between controller and plant.
    pub fn actuator(&self) -> &ActuatorConfig {
        &self.actuator
    }

    /// The true plant's stepper, with its proximal reflection.
    pub fn plant_sim(&self) -> Result<PlantSim> {
        self.cfg.plant_sim_with(&self.plant)
    }

    /// Run to t_final.
    pub fn run(&self, controller: &mut dyn Controller) -> Result<Trajectory> {
        self.run_observed(controller, |_, _, _| {})
    }

    /// Run to t_final, calling `observe(k, t_k, state)` at every sample (after U(t_k) is
    /// applied to φ(1)), e.g. for progress bars and snapshots.
    pub fn run_observed(
        &self,
        controller: &mut dyn Controller,
        observe: impl FnMut(usize, f64, &PlantState),
    ) -> Result<Trajectory> {
        let (tr, outcome) = self.run_partial(controller, observe);
        outcome.map(|()| tr)
    }

    /// As [`ClosedLoop::run_observed`], but return the trajectory recorded so far together
    /// with the outcome, so that a diverged run can still be written out.
    pub fn run_partial(
        &self,
        controller: &mut dyn Controller,
        mut observe: impl FnMut(usize, f64, &PlantState),
    ) -> (Trajectory, Result<()>) {
        let mut tr = Trajectory::default();
        let outcome = self.march(controller, &mut tr, &mut observe);
        (tr, outcome)
    }

    /// As [`ClosedLoop::run_partial`], on another plant than the linear one of the
    /// configuration (a nonlinear plant in the loop's Riemann variables, say), from `initial`.
    /// The configuration still sets N, dt and the horizon, and the setup the controller is
    /// built for.
    pub fn run_partial_on(
        &self,
        plant: &mut dyn Stepper,
        initial: PlantState,
        controller: &mut dyn Controller,
        mut observe: impl FnMut(usize, f64, &PlantState),
    ) -> (Trajectory, Result<()>) {
        let mut tr = Trajectory::default();
        let outcome = initial
            .check_len(self.cfg.n)
            .and_then(|()| self.march_on(plant, initial, controller, &mut tr, &mut observe));
        (tr, outcome)
    }

    fn march(
        &self,
        controller: &mut dyn Controller,
        tr: &mut Trajectory,
        observe: &mut impl FnMut(usize, f64, &PlantState),
    ) -> Result<()> {
        let mut plant = self.plant_sim()?;
        self.march_on(
            &mut plant,
            self.cfg.initial_state(),
            controller,
            tr,
            observe,
        )
    }

    fn march_on(
        &self,
        plant: &mut dyn Stepper,
        mut state: PlantState,
        controller: &mut dyn Controller,
        tr: &mut Trajectory,
        observe: &mut impl FnMut(usize, f64, &PlantState),
    ) -> Result<()> {
        if let Some(theirs) = controller.setup() {
            self.setup.ensure_same(theirs)?;
        }
        let cfg = &self.cfg;
        let n = cfg.n;
        let steps = cfg.steps();
        let mut clock_seen = 0.0;
        let rho = plant.reflection();
        let ideal = self.actuator.input_is_ideal();
        let sampled = self.actuator.hold != 0.0 || actuator_reads_energy(&self.actuator);
        let mut actuator = Actuator::new(&self.actuator, cfg.dt)?;
        for k in 0..=steps {
            let t = k as f64 * cfg.dt;
            let u = controller.control(t, &state)?;
            if !u.is_finite() {
                return Err(Error::Diverged {
                    time: t,
                    what: format!("control U = {u}"),
                });
            }
            // What acts on the plant over [t_k, t_{k+1}).
            let (applied, event) = if actuator.reads_energy() {
                // ‖ψ‖², ‖φ‖² at t_k with φ(1) as the step left it.
                let [pp, ff] = inners([&state.psi, &state.phi], [(0, 0), (1, 1)]);
                actuator.push_with(k, u, [pp, ff])
            } else {
                actuator.push(k, u)
            };
            tr.actuator = actuator.stats();
            if !ideal {
                tr.applied.push(applied);
            }
            if sampled && event {
                tr.events.push(t);
            }
            state.phi[n] = if rho == 0.0 {
                applied
            } else {
                rho * state.psi[n] + applied
            };
            let [pp, ff] = inners([&state.psi, &state.phi], [(0, 0), (1, 1)]);
            let (np, nf) = (pp.sqrt(), ff.sqrt());
            if !(np + nf).is_finite() || np + nf > cfg.divergence_bound {
                return Err(Error::Diverged {
                    time: t,
                    what: format!(
                        "‖ψ‖ + ‖φ‖ = {:.3e} exceeds the bound {:.1e}",
                        np + nf,
                        cfg.divergence_bound
                    ),
                });
            }
            tr.t.push(t);
            tr.u.push(u);
            tr.psi_norm.push(np);
            tr.phi_norm.push(nf);
            tr.norm.push(np + nf);
            if let Some(clock) = &self.clock {
                let total = clock.total_seconds();
                tr.kernel_seconds.push(total - clock_seen);
                clock_seen = total;
            }
            if let Some(m) = controller.m_hat() {
                tr.m_hat.push(m);
            }
            if let Some(est) = controller.estimate() {
                tr.estimation_error.push(estimation_error(&state, est));
            }
            if let Some(c) = controller.canonical_estimate() {
                tr.rho_hat.push(c.rho);
                tr.prediction_error.push(c.prediction_error);
                tr.theta_hat.clear();
                tr.theta_hat.extend_from_slice(c.theta);
                tr.kappa_hat.clear();
                tr.kappa_hat.extend_from_slice(c.kappa);
            }
            plant.record(t, &state, applied)?;
            observe(k, t, &state);
            if k == steps {
                break;
            }
            plant.advance(&mut state, applied)?;
            controller.observe(t, plant.previous(), &state, applied)?;
        }
        Ok(())
    }
}
