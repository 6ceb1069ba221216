//! Time stepping of the plant
//!
//! ```text
//! ψ_t + λ ψ_x = m1 ψ + m2 φ,   ψ(0,t) = q φ(0,t)
//! φ_t − μ φ_x = m3 ψ + m4 φ,   φ(1,t) = ρ ψ(1,t) + U(t)   (U held constant over a step)
//! ```
//!
//! The proximal reflection ρ ([`PlantSim::with_reflection`]) is 0 unless set; then every
//! step takes the path of φ(1) = U. With ρ ≠ 0 the outflow ψ(1) of each (predictor and
//! corrector) stage, which does not depend on φ(1), sets φ(1) = ρ ψ(1) + U at the stage's end.
//!
//! With the characteristic scheme the coupling sources are treated by Heun's predictor–corrector
//! along the characteristics (second order in time); with the upwind scheme by explicit Euler.
//! The characteristic scheme splits each control step into [`substeps`] internal steps.
//! For a [`VaryingGrid`] the speeds and couplings vary in x (the couplings are node values, the
//! transport follows the travel times) and the number of internal steps is set by the largest
//! speed. An observer's stepper ([`super::observer`]) is the same with the output injection
//! p·(y − ŷ) added to the sources.

use crate::error::{Error, Result};
use crate::grid::{check_grid_len, l2_norm};
use crate::kernel::Sensor;
use crate::plant::Theta;
use crate::plant::{PlantParams, VaryingGrid};
use crate::simd::avx_twin;
use crate::transport::{substeps, substeps_varying, Advection, AtFeet, Scheme};

/// The plant state on the grid x_j = j/N.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PlantState {
    /// ψ(x_j).
    pub psi: Vec<f64>,
    /// φ(x_j).
    pub phi: Vec<f64>,
}

impl PlantState {
    /// ‖ψ‖ + ‖φ‖ (L² norms, trapezoidal rule).
    pub fn norm(&self) -> f64 {
        l2_norm(&self.psi) + l2_norm(&self.phi)
    }

    /// Fail unless ψ and φ both live on the grid of N intervals.
    pub fn check_len(&self, n: usize) -> Result<()> {
        check_grid_len(n, &[("state.psi", &self.psi), ("state.phi", &self.phi)])
    }

    /// Whether every value is finite.
    pub fn is_finite(&self) -> bool {
        self.psi.iter().chain(&self.phi).all(|v| v.is_finite())
    }
}

/// Stepper for the plant on a fixed grid and time step; owns its scratch buffers.
#[derive(Debug, Clone)]
pub struct PlantSim {
    m: Couplings,
    q: f64,
    scheme: Scheme,
    substeps: usize,
    psi_adv: Advection,
    phi_adv: Advection,
    s_psi: Vec<f64>,
    s_phi: Vec<f64>,
    s_psi_pred: Vec<f64>,
    s_phi_pred: Vec<f64>,
    psi_pred: Vec<f64>,
    phi_pred: Vec<f64>,
    /// ψ and φ with their sources at the feet, from the predictor for the corrector.
    psi_feet: AtFeet,
    phi_feet: AtFeet,
    /// State at the start of the current internal step.
    old: PlantState,
    /// State at the start of the current control step.
    start: PlantState,
    /// Output injection when the stepper runs an observer.
    injection: Option<Injection>,
    /// Proximal reflection ρ: φ(1) = ρ ψ(1) + U.
    reflection: f64,
}

/// The couplings m_i: numbers, or values m_i(x_j) on the nodes.
#[derive(Debug, Clone)]
enum Couplings {
    Constant(Theta),
    Varying([Vec<f64>; 4]),
}

/// Reject a time step that makes the explicit coupling unstable: dt · max_i Σ_k |M_ik| < 1.
pub fn check_coupling_step(m: &Theta, dt: f64) -> Result<()> {
    let rate = (m[0].abs() + m[1].abs()).max(m[2].abs() + m[3].abs());
    if dt * rate >= 1.0 {
        return Err(Error::InvalidParameter {
            name: "dt".into(),
            value: dt,
            reason: "too large for the in-domain coupling: need dt · max(|m1|+|m2|, |m3|+|m4|) < 1",
        });
    }
    Ok(())
}

impl PlantSim {
    /// Stepper for `params` on N intervals with step dt.
    pub fn new(params: &PlantParams, n: usize, dt: f64, scheme: Scheme) -> Result<Self> {
        let params = params.check()?;
        let substeps = substeps(&[params.lambda, params.mu], n, dt, scheme);
        let h = dt / substeps as f64;
        let psi_adv = Advection::new(params.lambda, n, h, scheme)?;
        let phi_adv = Advection::new(-params.mu, n, h, scheme)?;
        check_coupling_step(&params.m, dt)?;
        let m = Couplings::Constant(params.m);
        Ok(Self::with(
            n, m, params.q, substeps, psi_adv, phi_adv, scheme,
        ))
    }

    /// Stepper for a plant sampled on its grid, with couplings θ_i g_i(x) for θ = 1, i.e. the
    /// shapes of `grid` are the couplings m_i(x) (see [`VaryingGrid::actual`]).
    /// The constant stepper when [`VaryingGrid::as_constant`] says so.
    pub fn varying(grid: &VaryingGrid, dt: f64, scheme: Scheme) -> Result<Self> {
        let n = grid.n;
        if let Some((plant, m)) = grid.as_constant() {
            return Self::new(&plant.with_m(m)?, n, dt, scheme);
        }
        let substeps = substeps_varying(grid.max_speed(), n, dt, scheme);
        let h = dt / substeps as f64;
        let psi_adv = Advection::varying(&grid.lambda, &grid.t_lambda, true, h, scheme)?;
        let phi_adv = Advection::varying(&grid.mu, &grid.t_mu, false, h, scheme)?;
        let max_abs = |v: &[f64]| v.iter().fold(0.0_f64, |a, b| a.max(b.abs()));
        check_coupling_step(&grid.shape.each_ref().map(|v| max_abs(v)), dt)?;
        Ok(Self::with(
            n,
            Couplings::Varying(grid.shape.clone()),
            grid.q,
            substeps,
            psi_adv,
            phi_adv,
            scheme,
        ))
    }

    fn with(
        n: usize,
        m: Couplings,
        q: f64,
        substeps: usize,
        psi_adv: Advection,
        phi_adv: Advection,
        scheme: Scheme,
    ) -> Self {
        let z = vec![0.0; n + 1];
        Self {
            m,
            q,
            scheme,
            substeps,
            psi_adv,
            phi_adv,
            s_psi: z.clone(),
            s_phi: z.clone(),
            s_psi_pred: z.clone(),
            s_phi_pred: z.clone(),
            psi_pred: z.clone(),
            phi_pred: z.clone(),
            psi_feet: AtFeet::new(n),
            phi_feet: AtFeet::new(n),
            old: PlantState {
                psi: z.clone(),
                phi: z.clone(),
            },
            start: PlantState {
                psi: z.clone(),
                phi: z,
            },
            injection: None,
            reflection: 0.0,
        }
    }

    /// The stepper of the true plant `plant` (every coefficient known) on N intervals: the
    /// constant one when every coefficient is a number.
    pub fn for_plant(
        plant: &crate::VaryingPlant,
        n: usize,
        dt: f64,
        scheme: Scheme,
    ) -> Result<Self> {
        Self::for_checked(&plant.checked()?, n, dt, scheme)
    }

    /// [`PlantSim::for_plant`] of a plant compiled once.
    pub fn for_checked(
        plant: &crate::plant::CheckedPlant,
        n: usize,
        dt: f64,
        scheme: Scheme,
    ) -> Result<Self> {
        Self::varying(&VaryingGrid::actual(plant.fns(), n)?, dt, scheme)
    }

    /// The same stepper with the output injection of an observer.
    pub(crate) fn with_injection(mut self, injection: Injection) -> Self {
        self.injection = Some(injection);
        self
    }

    /// The same stepper with the proximal reflection φ(1, t) = ρ ψ(1, t) + U(t).
    pub fn with_reflection(mut self, rho: f64) -> Result<Self> {
        if !rho.is_finite() {
            return Err(Error::InvalidParameter {
                name: "reflection".into(),
                value: rho,
                reason: "must be finite",
            });
        }
        self.reflection = rho;
        Ok(self)
    }

    /// The proximal reflection ρ (0 unless set).
    pub fn reflection(&self) -> f64 {
        self.reflection
    }

    /// The state before the last [`PlantSim::step`].
    pub fn previous(&self) -> &PlantState {
        &self.start
    }

    /// Internal steps per control step (see [`substeps`]).
    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// Advance `state` by dt with the boundary input U held at `u`. No allocation.
    pub fn step(&mut self, state: &mut PlantState, u: f64) {
        self.step_measured(state, u, (0.0, 0.0));
    }

    /// As [`PlantSim::step`]; an observer's stepper reads the measurement y, linear in time
    /// from `y.0` at t to `y.1` at t + dt (a plant's ignores it).
    pub(crate) fn step_measured(&mut self, state: &mut PlantState, u: f64, y: (f64, f64)) {
        self.start.psi.copy_from_slice(&state.psi);
        self.start.phi.copy_from_slice(&state.phi);
        let s = self.substeps as f64;
        for i in 0..self.substeps {
            // The substep writes every node of `state` from `old`.
            std::mem::swap(&mut self.old.psi, &mut state.psi);
            std::mem::swap(&mut self.old.phi, &mut state.phi);
            let at = |k: f64| y.0 + (y.1 - y.0) * k / s;
            self.substep(state, u, (at(i as f64), at(i as f64 + 1.0)));
        }
    }

    /// One internal step from `self.old` into `state`, with the measurement y at its ends.
    fn substep(&mut self, state: &mut PlantState, u: f64, y: (f64, f64)) {
        let m = &self.m;
        let q = self.q;
        let rho = self.reflection;
        let old = &self.old;
        let n = old.psi.len() - 1;
        // φ(1) = ρ ψ(1) + U at the start of the substep; at its end, first with ψ(1) of the
        // start (provisional: it only sets node N, which the outflow ψ(1) then replaces).
        let end_old = if rho == 0.0 { u } else { rho * old.psi[n] + u };
        let inj = self.injection.as_ref();
        let at = |y: f64| inj.map(|i| (i, y));
        sources(
            m,
            at(y.0),
            &old.psi,
            &old.phi,
            &mut self.s_psi,
            &mut self.s_phi,
        );
        // ψ's inflow: q φ(0) for the plant and the collocated observer, q y0 for the
        // anti-collocated observer, whose ψ̂(0) is set from the measurement.
        let measured = inj.is_some_and(|i| i.sensor == Sensor::AntiCollocated);
        let inflow = |phi0: f64, y: f64| if measured { q * y } else { q * phi0 };
        let g_psi_old = inflow(old.phi[0], y.0);
        match self.scheme {
            Scheme::Upwind => {
                self.phi_adv.step(
                    &old.phi,
                    &self.s_phi,
                    &self.s_phi,
                    end_old,
                    end_old,
                    &mut state.phi,
                );
                self.psi_adv.step(
                    &old.psi,
                    &self.s_psi,
                    &self.s_psi,
                    g_psi_old,
                    inflow(state.phi[0], y.1),
                    &mut state.psi,
                );
                if rho != 0.0 {
                    state.phi[n] = rho * state.psi[n] + u;
                }
            }
            Scheme::Characteristic => {
                // Predictor: sources frozen at t.
                self.phi_adv.predict(
                    &old.phi,
                    &self.s_phi,
                    (end_old, end_old),
                    &mut self.phi_pred,
                    &mut self.phi_feet,
                );
                self.psi_adv.predict(
                    &old.psi,
                    &self.s_psi,
                    (g_psi_old, inflow(self.phi_pred[0], y.1)),
                    &mut self.psi_pred,
                    &mut self.psi_feet,
                );
                let end_pred = if rho == 0.0 {
                    u
                } else {
                    let end = rho * self.psi_pred[n] + u;
                    self.phi_pred[n] = end;
                    end
                };
                sources(
                    m,
                    at(y.1),
                    &self.psi_pred,
                    &self.phi_pred,
                    &mut self.s_psi_pred,
                    &mut self.s_phi_pred,
                );
                // Corrector: trapezoid between the source at t and the predicted one at t + dt.
                self.phi_adv.correct(
                    &self.phi_feet,
                    &self.s_phi,
                    &self.s_phi_pred,
                    (end_old, end_pred),
                    &mut state.phi,
                );
                self.psi_adv.correct(
                    &self.psi_feet,
                    &self.s_psi,
                    &self.s_psi_pred,
                    (g_psi_old, inflow(state.phi[0], y.1)),
                    &mut state.psi,
                );
                if rho != 0.0 {
                    state.phi[n] = rho * state.psi[n] + u;
                }
            }
        }
    }
}

/// The injection p1(x)(y − ŷ), p2(x)(y − ŷ) inside the observer's stepper.
#[derive(Debug, Clone)]
pub(crate) struct Injection {
    pub(crate) sensor: Sensor,
    pub(crate) p1: Vec<f64>,
    pub(crate) p2: Vec<f64>,
}

/// The plant as the closed loop advances it: the linear [`PlantSim`], or a nonlinear plant
/// seen through its Riemann variables ([`crate::nonlinear::NonlinearPlant`]).
pub trait Stepper {
    /// Advance `state` by one control step dt with U held at `u`.
    fn advance(&mut self, state: &mut PlantState, u: f64) -> Result<()>;
    /// The state before the last [`Stepper::advance`].
    fn previous(&self) -> &PlantState;
    /// The proximal reflection ρ of φ(1) = ρ ψ(1) + U (0 unless the plant has one).
    fn reflection(&self) -> f64 {
        0.0
    }
    /// Called at every sample t_k with the state and the control U(t_k) about to be held
    /// (a plant that keeps records of its own, in physical units, keeps them here).
    fn record(&mut self, _t: f64, _state: &PlantState, _u: f64) -> Result<()> {
        Ok(())
    }
}

impl Stepper for PlantSim {
    fn advance(&mut self, state: &mut PlantState, u: f64) -> Result<()> {
        self.step(state, u);
        Ok(())
    }
    fn previous(&self) -> &PlantState {
        PlantSim::previous(self)
    }
    fn reflection(&self) -> f64 {
        self.reflection
    }
}

/// ‖ψ − ψ̂‖ + ‖φ − φ̂‖ (L² norms, trapezoidal rule); the states must share a grid. No
/// allocation.
pub fn estimation_error(state: &PlantState, estimate: &PlantState) -> f64 {
    let norm = |a: &[f64], b: &[f64]| -> f64 {
        let n = a.len() - 1;
        let d = |j: usize| (a[j] - b[j]).powi(2);
        let inner: f64 = (1..n).map(d).sum();
        (1.0 / n as f64 * (inner + 0.5 * (d(0) + d(n)))).sqrt()
    };
    norm(&state.psi, &estimate.psi) + norm(&state.phi, &estimate.phi)
}

avx_twin! {
    /// m·(ψ, φ), plus p·(y − ŷ) when `inj` holds an observer's injection and measurement y.
    fn sources(
        m: &Couplings,
        inj: Option<(&Injection, f64)>,
        psi: &[f64],
        phi: &[f64],
        s_psi: &mut [f64],
        s_phi: &mut [f64],
    ) {
        let len = psi.len();
        let (phi, s_psi, s_phi) = (&phi[..len], &mut s_psi[..len], &mut s_phi[..len]);
        match m {
            Couplings::Constant([m1, m2, m3, m4]) => {
                for j in 0..len {
                    s_psi[j] = m1 * psi[j] + m2 * phi[j];
                    s_phi[j] = m3 * psi[j] + m4 * phi[j];
                }
            }
            Couplings::Varying(m) => {
                let [m1, m2, m3, m4] = m.each_ref().map(|v| &v[..len]);
                for j in 0..len {
                    s_psi[j] = m1[j] * psi[j] + m2[j] * phi[j];
                    s_phi[j] = m3[j] * psi[j] + m4[j] * phi[j];
                }
            }
        }
        if let Some((inj, y)) = inj {
            let e = y - inj.sensor.measure(psi, phi);
            for j in 0..psi.len() {
                s_psi[j] += inj.p1[j] * e;
                s_phi[j] += inj.p2[j] * e;
            }
        }
    }
}
