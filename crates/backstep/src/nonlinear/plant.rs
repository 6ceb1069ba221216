//! A nonlinear plant in the closed loop: the finite-volume state seen through the Riemann
//! variables (ψ, φ) of its linearisation, and the controller's U turned into the physical
//! actuation at x = L.

use super::fv::{BalanceLaw, Boundary, FiniteVolume, Side, State};
use crate::error::{Error, Result};
use crate::plant::VaryingPlant;
use crate::sim::{PlantState, Stepper};

/// A nonlinear 2×2 balance law with an equilibrium U*(x) and the map to the variables of the
/// linear plant the controllers are designed on. x is the physical abscissa in [0, L]; the
/// linear plant lives on ξ = x/L ∈ [0, 1].
pub trait Model: BalanceLaw {
    /// The length L.
    fn length(&self) -> f64;
    /// The equilibrium U*(x), in conserved variables.
    fn equilibrium(&self, x: f64) -> State;
    /// The value of the physical condition at x = 0 (the inflow), held throughout.
    fn inflow(&self) -> f64;
    /// The value of the physical condition at x = L at equilibrium (the actuation at rest).
    fn outflow(&self) -> f64;
    /// The Riemann variables (ψ, φ) of U about the equilibrium state `reference` (of the same
    /// place): the deviation that the linear plant's state approximates to first order.
    fn riemann_about(&self, u: State, reference: State) -> [f64; 2];
    /// The Riemann variables of U at x, about U*(x).
    fn riemann(&self, x: f64, u: State) -> [f64; 2] {
        self.riemann_about(u, self.equilibrium(x))
    }
    /// The value of the physical condition at x = L that makes the outlet state's φ about
    /// `reference` equal `phi`, given the cell next to the outlet (the inverse of the
    /// actuation map).
    fn actuation(&self, interior: State, phi: f64, reference: State) -> f64;
    /// The equilibrium at x with its first variable (the density, the depth) scaled by 1 + s
    /// at the equilibrium flow: the initial wave of a run.
    fn perturbed(&self, x: f64, s: f64) -> State;
    /// The physical variables of U (density and speed, or depth and discharge).
    fn physical(&self, u: State) -> [f64; 2];
    /// Why U is outside the regime the boundary conditions and the linearisation assume (one
    /// wave each way: congested traffic, subcritical flow); `None` inside it.
    fn outside_regime(&self, u: State) -> Option<String>;
    /// The linear plant in (ψ, φ) on ξ ∈ [0, 1]: λ, μ, q and m1..m4.
    fn linearization(&self) -> Result<VaryingPlant>;

    /// The proximal reflection ρ that holding the physical value at x = L implies for the
    /// linearisation: with the value at its equilibrium ([`Model::outflow`]), a wave ψ(L)
    /// reaching the outlet leaves φ(L) = ρ ψ(L) there, to first order. The linear plant's
    /// φ(L) = U hides it (the continuous actuation recomputes the value from U at every stage);
    /// an actuator that holds or delays the physical value between updates meets it. Central
    /// differences about U*(L) of the ghost state that [`BalanceLaw::prescribed`] gives for an
    /// interior state whose φ is unchanged.
    fn implied_reflection(&self) -> Result<f64> {
        let star = self.equilibrium(self.length());
        let value = self.outflow();
        let reference = self.prescribed(Side::Right, star, value)?;
        let h = [
            1e-4 * star[0].abs().max(1e-3),
            1e-4 * star[1].abs().max(1e-3),
        ];
        let shifted = |c: usize, s: f64| {
            let mut u = star;
            u[c] += s * h[c];
            u
        };
        let phi = |u: State| self.riemann_about(u, star)[1];
        // d = (a h0, b h1) with a ∂φ/∂u0 h0 + b ∂φ/∂u1 h1 = 0: the interior's φ stays put.
        let (d0, d1) = (
            phi(shifted(0, 1.0)) - phi(shifted(0, -1.0)),
            phi(shifted(1, 1.0)) - phi(shifted(1, -1.0)),
        );
        let scale = d0.abs().max(d1.abs());
        if scale == 0.0 || !scale.is_finite() {
            return Err(Error::InvalidParameter {
                name: "implied reflection".into(),
                value: scale,
                reason: "the outlet state's φ does not depend on the state",
            });
        }
        let (a, b) = (d1 / scale, -d0 / scale);
        let ghost = |s: f64| -> Result<[f64; 2]> {
            let u = [star[0] + s * a * h[0], star[1] + s * b * h[1]];
            Ok(self.riemann_about(self.prescribed(Side::Right, u, value)?, reference))
        };
        let (plus, minus) = (ghost(1.0)?, ghost(-1.0)?);
        let (dpsi, dphi) = (plus[0] - minus[0], plus[1] - minus[1]);
        if dpsi == 0.0 || !dpsi.is_finite() {
            return Err(Error::InvalidParameter {
                name: "implied reflection".into(),
                value: dpsi,
                reason: "no outgoing wave reaches the outlet",
            });
        }
        Ok(dphi / dpsi)
    }
}

/// What the nonlinear plant records at each sample t_k, in physical units.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NonlinearRecord {
    /// ‖(a − a*)/a*‖ + ‖(b − b*)/b*‖ for the physical variables (a, b) (ρ and v, or H and Q),
    /// L² norms on ξ = x/L ∈ [0, 1], at each sample.
    pub deviation: Vec<f64>,
    /// The physical actuation applied from t_k on (the outlet flow, say).
    pub actuation: Vec<f64>,
    /// Times of the field snapshots.
    pub field_t: Vec<f64>,
    /// The physical variables at the cell centres at each snapshot.
    pub fields: Vec<Vec<[f64; 2]>>,
}

/// How the controller's U reaches the plant at x = L.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Actuation {
    /// φ(L) = U over the whole step: the physical value (outlet flow, gate discharge) follows
    /// the outlet state at every stage of the solver, as the linear design assumes.
    #[default]
    Continuous,
    /// The physical value that gives φ(L) = U at t_k, held over the step (a ramp meter or a
    /// gate that is set once per control period).
    SampleAndHold,
    /// The equilibrium value whatever U is: the open loop of the physical plant.
    Equilibrium,
}

impl Actuation {
    /// The name in files and flags.
    pub fn name(self) -> &'static str {
        match self {
            Actuation::Continuous => "continuous",
            Actuation::SampleAndHold => "sample-and-hold",
            Actuation::Equilibrium => "equilibrium",
        }
    }
}

/// A model whose outlet condition is the controller's: the physical value at x = L is either
/// held (`phi = None`) or recomputed from the outlet cell to give φ(L) = `phi`.
#[derive(Debug, Clone)]
pub struct Actuated<M> {
    /// The model.
    pub model: M,
    phi: Option<f64>,
    /// The outlet's ghost state at equilibrium, about which φ(L) is read.
    reference: State,
}

impl<M: Model> BalanceLaw for Actuated<M> {
    fn flux(&self, u: State) -> State {
        self.model.flux(u)
    }
    fn eigenvalues(&self, u: State) -> [f64; 2] {
        self.model.eigenvalues(u)
    }
    fn source(&self, x: f64, u: State) -> State {
        self.model.source(x, u)
    }
    fn outside_domain(&self, u: State) -> Option<String> {
        self.model.outside_domain(u)
    }
    fn wave_speeds(&self, l: State, r: State) -> (f64, f64) {
        self.model.wave_speeds(l, r)
    }
    fn reconstructed(&self, u: State) -> State {
        self.model.reconstructed(u)
    }
    fn conserved(&self, w: State) -> State {
        self.model.conserved(w)
    }
    fn reflect(&self, u: State) -> State {
        self.model.reflect(u)
    }
    fn prescribed(&self, side: Side, interior: State, value: f64) -> Result<State> {
        let value = match (side, self.phi) {
            (Side::Right, Some(phi)) => self.model.actuation(interior, phi, self.reference),
            _ => value,
        };
        self.model.prescribed(side, interior, value)
    }
}

/// The fewest intervals N of the loop's grid that read a nonlinear plant.
pub const MIN_INTERVALS: usize = 4;

/// The finite-volume plant, advanced one control step at a time, read and actuated through
/// the Riemann variables on the loop's grid ξ_k = k/N.
#[derive(Debug, Clone)]
pub struct NonlinearPlant<M> {
    fv: FiniteVolume<Actuated<M>>,
    /// The equilibrium at the cell centres, about which the cells are read.
    star: Vec<State>,
    /// The ghost states at equilibrium (left, right): the references of the boundary values.
    ghost_star: (State, State),
    n: usize,
    dt: f64,
    actuation: Actuation,
    previous: PlantState,
    field_every: usize,
    samples: usize,
    record: NonlinearRecord,
}

impl<M: Model> NonlinearPlant<M> {
    /// `model` on `cells` finite volumes from the physical state `initial(x)`, read on N
    /// intervals and advanced by the control step `dt`, actuated as `actuation` says; the
    /// fields are kept every `field_every`-th sample.
    pub fn new(
        model: M,
        cells: usize,
        n: usize,
        dt: f64,
        initial: impl Fn(f64) -> State,
        actuation: Actuation,
        field_every: usize,
    ) -> Result<Self> {
        crate::error::positive("dt", dt)?;
        if n < MIN_INTERVALS {
            return Err(Error::InvalidGrid {
                name: "n",
                value: n,
                reason: "a nonlinear plant is read on at least 4 intervals of the loop's grid",
            });
        }
        let length = model.length();
        let (inflow, outflow) = (model.inflow(), model.outflow());
        let fv = FiniteVolume::new(
            Actuated {
                model,
                phi: None,
                reference: [0.0; 2],
            },
            length,
            cells,
            super::CFL,
            (Boundary::Prescribed(inflow), Boundary::Prescribed(outflow)),
            initial,
        )?;
        let dx = fv.dx();
        for (i, c) in fv.cells_state().iter().enumerate() {
            if let Some(why) = fv.model().model.outside_regime(*c) {
                return Err(Error::InitialState {
                    what: format!(
                        "at x = {:.4} (cell {i}) is outside the regime the boundary conditions need, one wave each way: {why}; a smaller amplitude of the initial wave stays in it",
                        (i as f64 + 0.5) * dx
                    ),
                });
            }
        }
        let star: Vec<State> = (0..cells)
            .map(|i| fv.model().model.equilibrium((i as f64 + 0.5) * dx))
            .collect();
        let mut fv = fv.balanced(&star)?;
        let m = &fv.model().model;
        let ghost_star = (
            m.prescribed(Side::Left, star[0], inflow)?,
            m.prescribed(Side::Right, star[cells - 1], outflow)?,
        );
        fv.model_mut().reference = ghost_star.1;
        Ok(Self {
            fv,
            star,
            ghost_star,
            n,
            dt,
            actuation,
            previous: PlantState {
                psi: vec![0.0; n + 1],
                phi: vec![0.0; n + 1],
            },
            field_every: field_every.max(1),
            samples: 0,
            record: NonlinearRecord::default(),
        })
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.fv.model().model
    }

    /// The finite-volume solver.
    pub fn solver(&self) -> &FiniteVolume<Actuated<M>> {
        &self.fv
    }

    /// The records so far.
    pub fn records(&self) -> &NonlinearRecord {
        &self.record
    }

    /// The records, taken out.
    pub fn into_records(self) -> NonlinearRecord {
        self.record
    }

    /// (ψ, φ) at ξ_k = k/N: the Riemann variables of the cells (and of the ghost cells just
    /// outside, which carry the boundary conditions, about their own equilibrium values),
    /// interpolated linearly.
    pub fn state(&self) -> Result<PlantState> {
        let model = self.model();
        let (left, right) = self.fv.boundary_states()?;
        let mut r = vec![model.riemann_about(left, self.ghost_star.0)];
        let cells = self.fv.cells_state().iter().zip(&self.star);
        r.extend(cells.map(|(c, e)| model.riemann_about(*c, *e)));
        r.push(model.riemann_about(right, self.ghost_star.1));
        let [psi, phi] = self.on_nodes(&r);
        let state = PlantState { psi, phi };
        if !state.is_finite() {
            return Err(Error::Diverged {
                time: self.fv.time(),
                what: "the Riemann variables of the finite-volume state".into(),
            });
        }
        Ok(state)
    }

    /// Values at the ghost cell, the cells and the other ghost cell (centres −Δx/2 … L + Δx/2),
    /// interpolated linearly to x_k = kL/N.
    fn on_nodes(&self, r: &[[f64; 2]]) -> [Vec<f64>; 2] {
        let cells = self.fv.cells();
        let mut out = [vec![0.0; self.n + 1], vec![0.0; self.n + 1]];
        for k in 0..=self.n {
            // Extended index of x: cell centres sit at s = x/Δx + ½.
            let s = (k as f64 / self.n as f64) * cells as f64 + 0.5;
            let j = (s.floor() as usize).min(cells);
            let w = s - j as f64;
            for c in 0..2 {
                out[c][k] = (1.0 - w) * r[j][c] + w * r[j + 1][c];
            }
        }
        out
    }

    /// The physical variables at x_k = kL/N (the boundary values from the ghost cells).
    pub fn physical_on_nodes(&self) -> Result<[Vec<f64>; 2]> {
        let model = self.model();
        let (left, right) = self.fv.boundary_states()?;
        let mut r = vec![model.physical(left)];
        r.extend(self.fv.cells_state().iter().map(|c| model.physical(*c)));
        r.push(model.physical(right));
        Ok(self.on_nodes(&r))
    }

    /// The physical value at x = L that gives φ(L) = `u` with the current outlet cell.
    pub fn actuation_for(&self, u: f64) -> f64 {
        let last = *self.fv.cells_state().last().expect("at least 4 cells");
        self.model().actuation(last, u, self.ghost_star.1)
    }

    /// The φ(L) that the physical value `value` at x = L gives with the current outlet cell.
    pub fn phi_of(&self, value: f64) -> Result<f64> {
        let last = *self.fv.cells_state().last().expect("at least 4 cells");
        let ghost = self.model().prescribed(Side::Right, last, value)?;
        Ok(self.model().riemann_about(ghost, self.ghost_star.1)[1])
    }

    /// Hold the physical value `value` at x = L over the following steps (an environment's
    /// action), whatever the actuation mode.
    pub fn hold(&mut self, value: f64) {
        self.fv.model_mut().phi = None;
        self.fv
            .set_boundary(Side::Right, Boundary::Prescribed(value));
    }

    /// ‖(a − a*)/a*‖ + ‖(b − b*)/b*‖ of the physical variables, on the cell centres.
    pub fn deviation(&self) -> f64 {
        let model = self.model();
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for (c, star) in self.fv.cells_state().iter().zip(&self.star) {
            let (p, e) = (model.physical(*c), model.physical(*star));
            a.push((p[0] - e[0]) / e[0]);
            b.push((p[1] - e[1]) / e[1]);
        }
        cell_norm(&a) + cell_norm(&b)
    }
}

/// The L² norm on [0, 1] of values at the centres of equal cells (the midpoint rule).
fn cell_norm(v: &[f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

impl<M: Model> Stepper for NonlinearPlant<M> {
    fn advance(&mut self, state: &mut PlantState, _u: f64) -> Result<()> {
        self.previous.clone_from(state);
        self.fv.advance(self.dt)?;
        *state = self.state()?;
        Ok(())
    }

    fn previous(&self) -> &PlantState {
        &self.previous
    }

    /// Sets the outlet for the step from t_k and records the deviation, the physical
    /// actuation and (every `field_every`-th sample) the fields.
    fn record(&mut self, t: f64, _state: &PlantState, u: f64) -> Result<()> {
        let last = *self.fv.cells_state().last().expect("at least 4 cells");
        let model = self.model();
        let applied = match self.actuation {
            Actuation::Equilibrium => model.outflow(),
            Actuation::Continuous | Actuation::SampleAndHold => {
                model.actuation(last, u, self.ghost_star.1)
            }
        };
        if !applied.is_finite() {
            return Err(Error::Diverged {
                time: t,
                what: format!("the actuation for U = {u}"),
            });
        }
        let deviation = self.deviation();
        self.record.deviation.push(deviation);
        self.record.actuation.push(applied);
        if self.samples.is_multiple_of(self.field_every) {
            self.record.field_t.push(t);
            let model = self.model();
            let fields = self.fv.cells_state().iter().map(|c| model.physical(*c));
            let fields = fields.collect();
            self.record.fields.push(fields);
        }
        self.samples += 1;
        let continuous = self.actuation == Actuation::Continuous;
        self.fv.model_mut().phi = continuous.then_some(u);
        self.fv
            .set_boundary(Side::Right, Boundary::Prescribed(applied));
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nonlinear::{Arz, SaintVenant};
    use crate::sim::{ClosedLoop, ExactBackstepping, OpenLoop, SimConfig};

    /// The fourth-order central difference of `f` at `x` with step `h`.
    fn d4(f: impl Fn(f64) -> State, x: f64, h: f64) -> State {
        let (a, b, c, d) = (f(x - 2.0 * h), f(x - h), f(x + h), f(x + 2.0 * h));
        [0, 1].map(|k| (a[k] - 8.0 * b[k] + 8.0 * c[k] - d[k]) / (12.0 * h))
    }

    /// The largest |∂_t(ψ, φ)| of the nonlinear PDE minus that of the linear plant, over 49
    /// interior points, for U = `perturbed(x, ε)`: the PDE's rate U_t = −F(U)_x + S mapped
    /// through the Riemann variables, against −λψ_ξ + m1ψ + m2φ and μφ_ξ + m3ψ + m4φ with
    /// the plant's own coefficients. Derivatives by fourth-order differences, so the residual
    /// is the linearisation's, O(ε²).
    fn pde_residual<M: Model>(
        model: &M,
        plant: &VaryingPlant,
        eps: f64,
        perturbed: impl Fn(f64, f64) -> State,
    ) -> f64 {
        let fns = plant.compile().unwrap();
        let l = model.length();
        let u = |x: f64| perturbed(x, eps);
        let r = |x: f64| model.riemann(x, u(x));
        let mut worst = 0.0_f64;
        for j in 1..50 {
            let x = l * j as f64 / 50.0;
            let h = l * 1e-3;
            let flux_x = d4(|y| model.flux(u(y)), x, h);
            let s = model.source(x, u(x));
            let ut = [s[0] - flux_x[0], s[1] - flux_x[1]];
            let scale = u(x)[0].abs().max(u(x)[1].abs()) / ut[0].abs().max(ut[1].abs()).max(1e-300);
            let tau = 1e-4 * scale;
            let nonlinear = d4(
                |t| {
                    let v = u(x);
                    model.riemann(x, [v[0] + t * ut[0], v[1] + t * ut[1]])
                },
                0.0,
                tau,
            );
            let (rx, rv) = (d4(r, x, h), r(x));
            let xi = x / l;
            let m = |i: usize| fns.coupling(i, xi);
            let linear = [
                -fns.lambda.eval(xi) * l * rx[0] + m(0) * rv[0] + m(1) * rv[1],
                fns.mu.eval(xi) * l * rx[1] + m(2) * rv[0] + m(3) * rv[1],
            ];
            worst = worst
                .max((nonlinear[0] - linear[0]).abs())
                .max((nonlinear[1] - linear[1]).abs());
        }
        worst
    }

    /// |ψ(0) − q φ(0)| at the inflow state that the physical condition sets next to a
    /// perturbed interior.
    fn bc_residual<M: Model>(model: &M, eps: f64, perturbed: impl Fn(f64, f64) -> State) -> f64 {
        let q = model.linearization().unwrap().q;
        let ghost = model
            .prescribed(Side::Left, perturbed(0.0, eps), model.inflow())
            .unwrap();
        let r = model.riemann(0.0, ghost);
        (r[0] - q * r[1]).abs()
    }

    /// log₁₀ of successive ratios for ε = 10⁻¹, 10⁻², 10⁻³: the slopes on a log–log plot.
    fn slopes(f: impl Fn(f64) -> f64) -> Vec<f64> {
        let e: Vec<f64> = [1e-1, 1e-2, 1e-3].iter().map(|&eps| f(eps)).collect();
        e.windows(2).map(|w| (w[0] / w[1]).log10()).collect()
    }

    fn arz_wave(arz: Arz) -> impl Fn(f64, f64) -> State {
        move |x, eps| {
            let s = std::f64::consts::PI * x / arz.length;
            let rho = arz.rho_star * (1.0 + eps * (3.0 * s).sin());
            let v = arz.v_star() * (1.0 + 0.5 * eps * (2.0 * s).cos());
            arz.state(rho, v)
        }
    }

    fn channel_wave(sv: SaintVenant) -> impl Fn(f64, f64) -> State {
        move |x, eps| {
            let s = std::f64::consts::PI * x / sv.length;
            let e = sv.equilibrium(x);
            [
                e[0] * (1.0 + eps * (3.0 * s).sin()),
                e[1] * (1.0 + eps * (2.0 * s).cos()),
            ]
        }
    }

    #[test]
    fn the_linearisations_are_the_pdes_to_first_order() {
        let arz = Arz::default();
        let sv = SaintVenant::default();
        for (name, pde, bc) in [
            (
                "arz",
                slopes(|e| pde_residual(&arz, &arz.linearization().unwrap(), e, arz_wave(arz))),
                slopes(|e| bc_residual(&arz, e, arz_wave(arz))),
            ),
            (
                "saint-venant",
                slopes(|e| pde_residual(&sv, &sv.linearization().unwrap(), e, channel_wave(sv))),
                slopes(|e| bc_residual(&sv, e, channel_wave(sv))),
            ),
        ] {
            println!("{name}: residual slopes {pde:.3?} (PDE), {bc:.3?} (inflow)");
            for s in pde.iter().chain(&bc) {
                assert!(
                    (1.9..2.1).contains(s),
                    "{name}: slopes {pde:?} (PDE), {bc:?} (inflow)"
                );
            }
        }
        // A wrong coupling is caught: the residual then falls only like ε.
        let mut wrong_plant = arz.linearization().unwrap();
        wrong_plant.m[2] = 0.0.into();
        let wrong = slopes(|e| pde_residual(&arz, &wrong_plant, e, arz_wave(arz)));
        assert!(wrong.iter().all(|s| (0.9..1.1).contains(s)), "{wrong:?}");
    }

    #[test]
    fn the_actuation_sets_phi_at_the_outlet() {
        let arz = Arz::default();
        let sv = SaintVenant::default();
        for phi in [-0.3, -0.01, 0.0, 0.02, 0.2] {
            let inner = arz_wave(arz)(arz.length, 0.05);
            let ghost = arz
                .prescribed(
                    Side::Right,
                    inner,
                    arz.actuation(inner, phi, arz.equilibrium(arz.length)),
                )
                .unwrap();
            assert!(
                (arz.riemann(arz.length, ghost)[1] - phi).abs() < 1e-12,
                "arz, φ = {phi}"
            );
            let inner = channel_wave(sv)(sv.length, 0.05);
            let ghost = sv
                .prescribed(
                    Side::Right,
                    inner,
                    sv.actuation(inner, phi, sv.equilibrium(sv.length)),
                )
                .unwrap();
            assert!(
                (sv.riemann(sv.length, ghost)[1] - phi).abs() < 1e-9,
                "channel, φ = {phi}"
            );
        }
    }

    /// The 10 % density wave of the traffic benchmark, ρ*(1 + 0.1 sin(3πx/L)) at the flow q*.
    fn stop_and_go(arz: Arz) -> impl Fn(f64) -> State {
        move |x| arz.perturbed(x, 0.1 * (3.0 * std::f64::consts::PI * x / arz.length).sin())
    }

    fn actuation(hold: bool) -> Actuation {
        if hold {
            Actuation::Equilibrium
        } else {
            Actuation::Continuous
        }
    }

    #[test]
    fn backstepping_settles_the_nonlinear_road_and_the_open_loop_does_not() {
        let arz = Arz::default();
        let cfg = SimConfig {
            plant: arz.linearization().unwrap(),
            n: 50,
            dt: 0.25,
            t_final: 240.0,
            ..SimConfig::default()
        };
        let sim = ClosedLoop::new(cfg).unwrap();
        let run = |hold: bool| {
            let mut plant =
                NonlinearPlant::new(arz, 100, 50, 0.25, stop_and_go(arz), actuation(hold), 1000)
                    .unwrap();
            let initial = plant.state().unwrap();
            let setup = sim.setup();
            let (tr, outcome) = if hold {
                sim.run_partial_on(&mut plant, initial, &mut OpenLoop, |_, _, _| {})
            } else {
                let gains = setup.actual_gains(sim.plant()).unwrap();
                let mut c = ExactBackstepping::new(setup, gains).unwrap();
                sim.run_partial_on(&mut plant, initial, &mut c, |_, _, _| {})
            };
            outcome.unwrap();
            assert_eq!(tr.t.len(), 961);
            plant.into_records()
        };
        let closed = run(false);
        let open = run(true);
        let (c, o) = (&closed.deviation, &open.deviation);
        assert_eq!(c.len(), 961);
        assert!(c[0] > 0.05, "initial deviation {}", c[0]);
        assert!(
            *c.last().unwrap() < 1e-3,
            "closed loop at T: {}",
            c.last().unwrap()
        );
        assert!(
            *o.last().unwrap() > 1e-2,
            "open loop at T: {}",
            o.last().unwrap()
        );
        println!(
            "deviation at T: closed {:.3e}, open {:.3e}",
            c.last().unwrap(),
            o.last().unwrap()
        );
    }
}

#[cfg(test)]
mod linearisation_in_time {
    use super::*;
    use crate::nonlinear::Arz;
    use crate::sim::{ClosedLoop, OpenLoop, SimConfig};

    /// (ψ, φ) at every sample of a run with U = 0 (the outlet speed held at v*).
    fn states(sim: &ClosedLoop, plant: &mut dyn Stepper, initial: PlantState) -> Vec<PlantState> {
        let mut out = Vec::new();
        let (_, outcome) =
            sim.run_partial_on(plant, initial, &mut OpenLoop, |_, _, s| out.push(s.clone()));
        outcome.unwrap();
        out
    }

    fn loop_for(arz: Arz, n: usize) -> ClosedLoop {
        ClosedLoop::new(SimConfig {
            plant: arz.linearization().unwrap(),
            n,
            // λ dt N = 1, μ dt N = 2: the characteristic shifts of the linear plant are exact.
            dt: 50.0 / n as f64,
            t_final: 100.0,
            ..SimConfig::default()
        })
        .unwrap()
    }

    /// From the wave ρ*(1 + ε sin(3πx/L)) at the flow q*, the nonlinear road and its linear
    /// plant (from the same Riemann variables) part at O(ε²) over 100 s (> t_F = 75 s), down
    /// to the floor that the two discretisations leave, which is linear in ε: about 1.6 % of
    /// the amplitude with the linear reference extrapolated from N = 100 and 200
    /// (2 lin(2N) − lin(N); it falls slowly with N, 4.0 %, 1.6 %, 1.0 % from N = 50, 100, 200).
    /// Measured: 3.57·10⁻², 4.29·10⁻⁴, 1.64·10⁻⁵ for ε = 10⁻¹, 10⁻², 10⁻³, slope 1.92 on the
    /// first decade. The pointwise check of the linearisation
    /// (`the_linearisations_are_the_pdes_to_first_order`) has no such floor: slope 2.00.
    #[test]
    fn the_nonlinear_road_departs_from_its_linearisation_at_second_order() {
        let arz = Arz::default();
        let nn = 100;
        let (coarse, fine) = (loop_for(arz, nn), loop_for(arz, 2 * nn));
        let mut d = Vec::new();
        for eps in [1e-1, 1e-2, 1e-3] {
            let initial = move |x: f64| {
                arz.perturbed(x, eps * (3.0 * std::f64::consts::PI * x / arz.length).sin())
            };
            let run = |sim: &ClosedLoop, nonlinear: bool| {
                let n = sim.config().n;
                let mut nl = NonlinearPlant::new(
                    arz,
                    800,
                    n,
                    sim.config().dt,
                    initial,
                    Actuation::Continuous,
                    usize::MAX,
                )
                .unwrap();
                let start = nl.state().unwrap();
                if nonlinear {
                    states(sim, &mut nl, start)
                } else {
                    states(sim, &mut sim.config().plant_sim().unwrap(), start)
                }
            };
            let (a, b, c) = (run(&coarse, true), run(&coarse, false), run(&fine, false));
            let mut worst = 0.0_f64;
            for (k, (p, q)) in a.iter().zip(&b).enumerate() {
                let r = &c[2 * k];
                let diff = |x: &[f64], y: &[f64], z: &[f64], upto: usize| {
                    let v: Vec<f64> = (0..upto).map(|j| x[j] - (2.0 * z[2 * j] - y[j])).collect();
                    crate::grid::l2_norm(&v)
                };
                let e = diff(&p.psi, &q.psi, &r.psi, nn + 1) + diff(&p.phi, &q.phi, &r.phi, nn);
                worst = worst.max(e);
            }
            println!(
                "ε = {eps:e}: max ‖nonlinear − linear‖ = {worst:.3e}, / ε² = {:.3}",
                worst / (eps * eps)
            );
            d.push(worst);
        }
        let slopes: Vec<f64> = d.windows(2).map(|w| (w[0] / w[1]).log10()).collect();
        println!("slopes {slopes:.3?}");
        assert!(
            (1.8..2.2).contains(&slopes[0]),
            "slopes {slopes:?}, differences {d:?}"
        );
        // First order is right everywhere: the difference is a small part of the amplitude.
        assert!(d[2] < 0.03 * 1e-3, "differences {d:?}");
    }
}
