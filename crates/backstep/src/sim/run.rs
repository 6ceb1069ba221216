//! The closed-loop run: configuration, loop, and the recorded trajectory.

use serde::{Deserialize, Serialize};

use super::controller::Controller;
use super::plant::{PlantSim, PlantState};
use super::profile::Profile;
use crate::error::{positive, Error, Result};
use crate::grid::{check_n, l2_norm};
use crate::plant::PlantParams;
use crate::transport::Scheme;

/// Settings of a closed-loop run. `Default` is the paper's case (SPEC §5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// True plant parameters. Default: [`PlantParams::paper`].
    pub plant: PlantParams,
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
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            plant: PlantParams::paper(),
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
        }
    }
}

impl SimConfig {
    /// Validate every field.
    pub fn check(&self) -> Result<()> {
        self.plant.check()?;
        check_n(self.n)?;
        positive("dt", self.dt)?;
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
        Ok(())
    }

    /// Number of steps, round(T / dt).
    pub fn steps(&self) -> usize {
        (self.t_final / self.dt).round() as usize
    }

    /// The initial state.
    pub fn initial_state(&self) -> PlantState {
        PlantState {
            psi: self.psi0.sample(self.n),
            phi: self.phi0.sample(self.n),
        }
    }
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
    pub m_hat: Vec<[f64; 4]>,
    /// Seconds spent producing gains at step k.
    pub kernel_seconds: Vec<f64>,
}

impl Trajectory {
    /// Total seconds spent producing gains.
    pub fn kernel_seconds_total(&self) -> f64 {
        self.kernel_seconds.iter().sum()
    }
}

/// Run the closed loop. `observe(k, t_k, state)` is called at every sample (after U(t_k) is
/// applied to φ(1)), e.g. for progress bars and snapshots.
pub fn simulate(
    cfg: &SimConfig,
    controller: &mut dyn Controller,
    mut observe: impl FnMut(usize, f64, &PlantState),
) -> Result<Trajectory> {
    cfg.check()?;
    let n = cfg.n;
    let mut plant = PlantSim::new(&cfg.plant, n, cfg.dt, cfg.scheme)?;
    let mut state = cfg.initial_state();
    let steps = cfg.steps();
    let mut tr = Trajectory::default();
    for k in 0..=steps {
        let t = k as f64 * cfg.dt;
        let u = controller.control(t, &state)?;
        if !u.is_finite() {
            return Err(Error::Diverged {
                time: t,
                what: format!("control U = {u}"),
            });
        }
        state.phi[n] = u;
        let (np, nf) = (l2_norm(&state.psi), l2_norm(&state.phi));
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
        tr.kernel_seconds.push(controller.kernel_seconds());
        if let Some(m) = controller.m_hat() {
            tr.m_hat.push(m);
        }
        observe(k, t, &state);
        if k == steps {
            break;
        }
        plant.step(&mut state, u);
        controller.observe(t, plant.previous(), &state, u)?;
    }
    Ok(tr)
}
