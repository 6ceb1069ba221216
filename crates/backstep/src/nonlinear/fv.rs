//! A finite-volume solver for 2×2 balance laws U_t + F(U)_x = S(x, U) on [0, L].
//!
//! Cell averages U_i on N cells of width Δx are advanced by the semi-discrete scheme
//!
//! ```text
//! dU_i/dt = −(F_{i+½} − F_{i−½}) / Δx + S(x_i, U_i),
//! F_{i+½} = HLL(U⁻_{i+½}, U⁺_{i+½}),   U^∓ = U_i ± σ_i/2, U_{i+1} ∓ σ_{i+1}/2,
//! ```
//!
//! with slopes σ_i limited component by component (MUSCL; monotonised central by default; in
//! the model's reconstruction variables, by default the conserved ones) and
//! the strong-stability-preserving Runge–Kutta method of order two (Heun) in time, at the step
//! Δt = CFL · Δx / max|eigenvalue| (CFL ≤ ½ keeps the first component, a density or a depth,
//! non-negative). The reconstruction stays between neighbouring averages, so the HLL flux with
//! wave-speed bounds that enclose the Riemann fan preserves positivity (Toro, *Riemann Solvers
//! and Numerical Methods for Fluid Dynamics*, 3rd ed., §10.3 and §14.4).
//!
//! Boundaries are ghost cells: periodic, a wall (the model's mirror state), zero gradient, or
//! the model's physical condition with a prescribed value (an inflow, an actuated outlet),
//! recomputed from the adjacent interior cell at every stage.

use crate::error::{Error, Result};

/// A state (or flux) of the 2×2 system, in conserved variables.
pub type State = [f64; 2];

/// Which end of the interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// x = 0.
    Left,
    /// x = L.
    Right,
}

/// What a balance law U_t + F(U)_x = S(x, U) tells the solver.
pub trait BalanceLaw {
    /// The flux F(U).
    fn flux(&self, u: State) -> State;
    /// The eigenvalues of F′(U), in ascending order.
    fn eigenvalues(&self, u: State) -> [f64; 2];
    /// The source S(x, U); none by default.
    fn source(&self, _x: f64, _u: State) -> State {
        [0.0, 0.0]
    }
    /// Why U is not a physical state, in the model's words ("density ρ = 0.2 veh/m above
    /// the jam density ρ_m = 0.16 veh/m"); `None` inside the physical domain.
    fn outside_domain(&self, u: State) -> Option<String>;
    /// Bounds (s_L, s_R) of the wave speeds of the Riemann problem (U_L, U_R) for the HLL
    /// flux; by default Davis' estimate min/max of both states' eigenvalues.
    fn wave_speeds(&self, l: State, r: State) -> (f64, f64) {
        let (el, er) = (self.eigenvalues(l), self.eigenvalues(r));
        (el[0].min(er[0]), el[1].max(er[1]))
    }
    /// The variables the slopes are limited in (by default the conserved ones). A depth and a
    /// velocity, say, keep the velocity of a reconstructed nearly dry face bounded.
    fn reconstructed(&self, u: State) -> State {
        u
    }
    /// The conserved state of reconstructed variables (the inverse of
    /// [`BalanceLaw::reconstructed`]).
    fn conserved(&self, w: State) -> State {
        w
    }
    /// The mirror state behind a wall (zero normal flux of the first component).
    fn reflect(&self, u: State) -> State;
    /// The ghost state that imposes the model's physical condition with `value` at `side`,
    /// given the adjacent interior cell.
    fn prescribed(&self, side: Side, interior: State, value: f64) -> Result<State>;
}

/// A boundary condition, imposed through two ghost cells.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Boundary {
    /// The other end's cells (set both sides periodic).
    Periodic,
    /// A closed end: the mirror images of the interior cells.
    Wall,
    /// Zero gradient: the interior cell repeated.
    Transmissive,
    /// The model's physical condition at this end with this value
    /// ([`BalanceLaw::prescribed`]).
    Prescribed(f64),
}

/// The slope limiter of the MUSCL reconstruction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Limiter {
    /// minmod(Δ⁻, Δ⁺): the most diffusive second-order limiter.
    Minmod,
    /// minmod(2Δ⁻, (Δ⁻ + Δ⁺)/2, 2Δ⁺) (van Leer's monotonised central).
    #[default]
    MonotonizedCentral,
    /// Zero slopes: the first-order Godunov-type scheme.
    FirstOrder,
}

impl Limiter {
    fn slope(self, minus: f64, plus: f64) -> f64 {
        match self {
            Limiter::Minmod => minmod(minus, plus),
            Limiter::MonotonizedCentral => {
                minmod(2.0 * minus, minmod(0.5 * (minus + plus), 2.0 * plus))
            }
            Limiter::FirstOrder => 0.0,
        }
    }
}

fn minmod(a: f64, b: f64) -> f64 {
    if a * b <= 0.0 {
        0.0
    } else if a.abs() < b.abs() {
        a
    } else {
        b
    }
}

/// Largest CFL number accepted: the positivity bound of HLL with a MUSCL reconstruction.
pub const CFL_MAX: f64 = 0.5;

/// Number of ghost cells on each side (the reconstruction reaches two cells out).
const GHOSTS: usize = 2;

/// The solver: the model, the grid, the boundary conditions and the cell averages.
#[derive(Debug, Clone)]
pub struct FiniteVolume<M> {
    model: M,
    length: f64,
    dx: f64,
    cfl: f64,
    limiter: Limiter,
    left: Boundary,
    right: Boundary,
    t: f64,
    /// Cell averages with two ghost cells on each side.
    u: Vec<State>,
    stage: Vec<State>,
    rate: Vec<State>,
    reconstructed: Vec<State>,
    slopes: Vec<State>,
    fluxes: Vec<State>,
    /// L_h(U*) of an equilibrium U*, subtracted from every rate ([`FiniteVolume::balanced`]).
    balance: Option<Vec<State>>,
}

impl<M: BalanceLaw> FiniteVolume<M> {
    /// `cells` cells on [0, `length`], with `initial(x)` sampled at the cell centres (the
    /// midpoint value, a second-order approximation of the average), CFL number `cfl` in
    /// (0, ½] and the given boundaries (periodic on both sides or on neither).
    pub fn new(
        model: M,
        length: f64,
        cells: usize,
        cfl: f64,
        (left, right): (Boundary, Boundary),
        initial: impl Fn(f64) -> State,
    ) -> Result<Self> {
        crate::error::positive("length", length)?;
        if cells < 4 {
            return Err(Error::InvalidGrid {
                name: "cells",
                value: cells,
                reason: "the finite-volume solver needs at least 4 cells",
            });
        }
        if !(cfl > 0.0 && cfl <= CFL_MAX) {
            return Err(Error::InvalidParameter {
                name: "cfl".into(),
                value: cfl,
                reason: "must lie in (0, 0.5], the positivity bound of the scheme",
            });
        }
        if (left == Boundary::Periodic) != (right == Boundary::Periodic) {
            return Err(Error::InvalidParameter {
                name: "boundary".into(),
                value: f64::NAN,
                reason: "periodic boundaries must be set on both sides",
            });
        }
        let dx = length / cells as f64;
        let total = cells + 2 * GHOSTS;
        let mut u = vec![[0.0; 2]; total];
        for (i, cell) in u[GHOSTS..GHOSTS + cells].iter_mut().enumerate() {
            *cell = initial((i as f64 + 0.5) * dx);
        }
        let fv = Self {
            model,
            length,
            dx,
            cfl,
            limiter: Limiter::default(),
            left,
            right,
            t: 0.0,
            stage: u.clone(),
            rate: vec![[0.0; 2]; total],
            reconstructed: vec![[0.0; 2]; total],
            slopes: vec![[0.0; 2]; total],
            fluxes: vec![[0.0; 2]; cells + 1],
            balance: None,
            u,
        };
        for (i, c) in fv.cells_state().iter().enumerate() {
            if let Some(why) = fv.model.outside_domain(*c) {
                return Err(Error::InitialState {
                    what: format!(
                        "in cell {i} (x = {:.4}) is outside the physical domain: {why}",
                        (i as f64 + 0.5) * dx
                    ),
                });
            }
        }
        Ok(fv)
    }

    /// The same solver with the equilibrium of cell values `equilibrium` made an exact steady
    /// state of the scheme: its residual L_h(U*), O(Δx²) on a smooth equilibrium, is
    /// subtracted from every rate, with the boundary conditions as they are now. The order is
    /// unchanged; a steady state that is not at rest (a channel flowing down its slope) then
    /// stays put to round-off instead of drifting to the scheme's own.
    pub fn balanced(mut self, equilibrium: &[State]) -> Result<Self> {
        let cells = self.cells();
        if equilibrium.len() != cells {
            return Err(Error::LengthMismatch {
                what: "equilibrium cells",
                expected: cells,
                got: equilibrium.len(),
            });
        }
        let mut star = self.u.clone();
        star[GHOSTS..GHOSTS + cells].copy_from_slice(equilibrium);
        self.balance = None;
        self.rates(&mut star)?;
        self.balance = Some(self.rate.clone());
        Ok(self)
    }

    /// The same solver with another slope limiter.
    pub fn with_limiter(mut self, limiter: Limiter) -> Self {
        self.limiter = limiter;
        self
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The model, to change what its boundary conditions read.
    pub fn model_mut(&mut self) -> &mut M {
        &mut self.model
    }

    /// Number of cells.
    pub fn cells(&self) -> usize {
        self.u.len() - 2 * GHOSTS
    }

    /// Cell width Δx.
    pub fn dx(&self) -> f64 {
        self.dx
    }

    /// Length L of the interval.
    pub fn length(&self) -> f64 {
        self.length
    }

    /// Time reached.
    pub fn time(&self) -> f64 {
        self.t
    }

    /// The cell averages U_i, i = 0..cells (centre x_i = (i + ½) Δx).
    pub fn cells_state(&self) -> &[State] {
        &self.u[GHOSTS..self.u.len() - GHOSTS]
    }

    /// The ghost states just outside x = 0 and x = L (centres −Δx/2 and L + Δx/2), as the
    /// boundary conditions set them from the current averages.
    pub fn boundary_states(&self) -> Result<(State, State)> {
        let mut u = self.u.clone();
        self.fill_ghosts(&mut u)?;
        Ok((u[GHOSTS - 1], u[u.len() - GHOSTS]))
    }

    /// Set the value of a [`Boundary::Prescribed`] condition (an inflow, an actuation).
    pub fn set_boundary(&mut self, side: Side, boundary: Boundary) {
        match side {
            Side::Left => self.left = boundary,
            Side::Right => self.right = boundary,
        }
    }

    /// ∫₀^L U dx (the cells' totals): conserved up to boundary fluxes and sources.
    pub fn integral(&self) -> State {
        let mut s = [0.0; 2];
        for c in self.cells_state() {
            s[0] += c[0] * self.dx;
            s[1] += c[1] * self.dx;
        }
        s
    }

    /// The stable step CFL · Δx / max|eigenvalue| for the current averages.
    pub fn stable_step(&self) -> Result<f64> {
        let mut smax = 0.0_f64;
        for c in self.cells_state() {
            let e = self.model.eigenvalues(*c);
            smax = smax.max(e[0].abs()).max(e[1].abs());
        }
        if !(smax.is_finite() && smax > 0.0) {
            return Err(Error::Diverged {
                time: self.t,
                what: format!("largest wave speed {smax} of the finite-volume state"),
            });
        }
        Ok(self.cfl * self.dx / smax)
    }

    /// Advance by `duration` in steps no longer than the stable one (the last one shortened to
    /// land on t + duration); returns the number of steps. Fails, leaving a state that is not
    /// to be used, when a state leaves the physical domain ([`BalanceLaw::outside_domain`]).
    pub fn advance(&mut self, duration: f64) -> Result<usize> {
        let end = self.t + duration;
        let mut steps = 0;
        while self.t < end - 1e-12 * end.abs().max(1.0) {
            let dt = self.stable_step()?.min(end - self.t);
            self.step(dt)?;
            steps += 1;
        }
        self.t = end;
        Ok(steps)
    }

    /// One SSP-RK2 step of length `dt`: U¹ = U + Δt L(U), U ← ½ U + ½ (U¹ + Δt L(U¹)).
    pub fn step(&mut self, dt: f64) -> Result<()> {
        let mut u = std::mem::take(&mut self.u);
        let mut stage = std::mem::take(&mut self.stage);
        let result = self.stages(&mut u, &mut stage, dt);
        self.u = u;
        self.stage = stage;
        result?;
        self.t += dt;
        self.check_admissible()
    }

    fn stages(&mut self, u: &mut [State], stage: &mut [State], dt: f64) -> Result<()> {
        let range = GHOSTS..u.len() - GHOSTS;
        self.rates(u)?;
        for i in range.clone() {
            for c in 0..2 {
                stage[i][c] = u[i][c] + dt * self.rate[i][c];
            }
        }
        self.rates(stage)?;
        for i in range {
            for c in 0..2 {
                u[i][c] = 0.5 * u[i][c] + 0.5 * (stage[i][c] + dt * self.rate[i][c]);
            }
        }
        Ok(())
    }

    /// Fill the ghost cells of `u` from its interior and the boundary conditions.
    fn fill_ghosts(&self, u: &mut [State]) -> Result<()> {
        let total = u.len();
        let (first, last) = (GHOSTS, total - GHOSTS - 1);
        for g in 0..GHOSTS {
            // Ghost g cells out from each end: index first − 1 − g and last + 1 + g.
            u[first - 1 - g] = match self.left {
                Boundary::Periodic => u[last - g],
                Boundary::Wall => self.model.reflect(u[first + g]),
                Boundary::Transmissive => u[first],
                Boundary::Prescribed(v) => self.model.prescribed(Side::Left, u[first], v)?,
            };
            u[last + 1 + g] = match self.right {
                Boundary::Periodic => u[first + g],
                Boundary::Wall => self.model.reflect(u[last - g]),
                Boundary::Transmissive => u[last],
                Boundary::Prescribed(v) => self.model.prescribed(Side::Right, u[last], v)?,
            };
        }
        Ok(())
    }

    /// L(U) = −(F_{i+½} − F_{i−½}) / Δx + S(x_i, U_i) into `self.rate` (interior cells).
    fn rates(&mut self, u: &mut [State]) -> Result<()> {
        self.fill_ghosts(u)?;
        let total = u.len();
        // The reconstructed variables W_i, kept in `stage_w`; their limited slopes σ_i.
        let w = &mut self.reconstructed;
        for (wi, ui) in w.iter_mut().zip(u.iter()) {
            *wi = self.model.reconstructed(*ui);
        }
        for i in 1..total - 1 {
            for c in 0..2 {
                self.slopes[i][c] = self
                    .limiter
                    .slope(w[i][c] - w[i - 1][c], w[i + 1][c] - w[i][c]);
            }
        }
        // Interface k sits between cells GHOSTS − 1 + k and GHOSTS + k.
        for (k, f) in self.fluxes.iter_mut().enumerate() {
            let (a, b) = (GHOSTS - 1 + k, GHOSTS + k);
            let l = [
                w[a][0] + 0.5 * self.slopes[a][0],
                w[a][1] + 0.5 * self.slopes[a][1],
            ];
            let r = [
                w[b][0] - 0.5 * self.slopes[b][0],
                w[b][1] - 0.5 * self.slopes[b][1],
            ];
            *f = hll(
                &self.model,
                self.model.conserved(l),
                self.model.conserved(r),
            );
        }
        for (k, i) in (GHOSTS..total - GHOSTS).enumerate() {
            let x = (k as f64 + 0.5) * self.dx;
            let s = self.model.source(x, u[i]);
            for c in 0..2 {
                self.rate[i][c] = -(self.fluxes[k + 1][c] - self.fluxes[k][c]) / self.dx + s[c];
            }
            if let Some(b) = &self.balance {
                for c in 0..2 {
                    self.rate[i][c] -= b[i][c];
                }
            }
        }
        Ok(())
    }

    /// Every cell inside the physical domain, else the first one outside, named with its
    /// place and what is wrong.
    fn check_admissible(&self) -> Result<()> {
        for (i, c) in self.cells_state().iter().enumerate() {
            if let Some(why) = self.model.outside_domain(*c) {
                return Err(Error::Diverged {
                    time: self.t,
                    what: format!(
                        "the state left the physical domain in cell {i} (x = {:.4}): {why}",
                        (i as f64 + 0.5) * self.dx
                    ),
                });
            }
        }
        Ok(())
    }
}

/// The HLL flux (Harten, Lax and van Leer 1983) of the Riemann problem (U_L, U_R).
pub fn hll<M: BalanceLaw + ?Sized>(model: &M, l: State, r: State) -> State {
    let (sl, sr) = model.wave_speeds(l, r);
    if sl >= 0.0 {
        return model.flux(l);
    }
    if sr <= 0.0 {
        return model.flux(r);
    }
    let (fl, fr) = (model.flux(l), model.flux(r));
    let mut f = [0.0; 2];
    for c in 0..2 {
        f[c] = (sr * fl[c] - sl * fr[c] + sl * sr * (r[c] - l[c])) / (sr - sl);
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nonlinear::saint_venant::SaintVenant;

    fn l1(a: &[State], b: &[State], dx: f64, c: usize) -> f64 {
        a.iter().zip(b).map(|(p, q)| (p[c] - q[c]).abs() * dx).sum()
    }

    /// Averages of pairs of cells: a solution on the next coarser grid.
    fn restrict(fine: &[State]) -> Vec<State> {
        fine.chunks(2)
            .map(|p| [0.5 * (p[0][0] + p[1][0]), 0.5 * (p[0][1] + p[1][1])])
            .collect()
    }

    fn smooth_wave(cells: usize, limiter: Limiter) -> Vec<State> {
        let tau = std::f64::consts::TAU;
        // The midpoint rule would start every grid with its own O(Δx²) error; the exact cell
        // averages of H = 1 + 0.2 sin(2πx) do not.
        let dx = 1.0 / cells as f64;
        let avg = |x: f64| {
            let (a, b) = (x - 0.5 * dx, x + 0.5 * dx);
            1.0 + 0.2 * ((tau * a).cos() - (tau * b).cos()) / (tau * dx)
        };
        let mut fv = FiniteVolume::new(
            SaintVenant::frictionless(1.0),
            1.0,
            cells,
            0.45,
            (Boundary::Periodic, Boundary::Periodic),
            |x| [avg(x), 0.3],
        )
        .unwrap()
        .with_limiter(limiter);
        fv.advance(0.1).unwrap();
        fv.cells_state().to_vec()
    }

    /// Richardson's estimate on four grids (100 … 800 cells) of a smooth periodic wave:
    /// the observed order log₂(e_h / e_{h/2}) of the differences between successive grids.
    #[test]
    fn a_smooth_solution_converges_at_second_order_in_l1() {
        let grids: Vec<Vec<State>> = [100, 200, 400, 800]
            .iter()
            .map(|&n| smooth_wave(n, Limiter::MonotonizedCentral))
            .collect();
        let diff: Vec<f64> = (0..3)
            .map(|k| {
                let (coarse, fine) = (&grids[k], restrict(&grids[k + 1]));
                l1(coarse, &fine, 1.0 / coarse.len() as f64, 0)
            })
            .collect();
        let orders: Vec<f64> = diff.windows(2).map(|d| (d[0] / d[1]).log2()).collect();
        println!("L1 differences {diff:?}, orders {orders:.3?}");
        assert!(
            orders.iter().all(|&p| p >= 1.8),
            "orders {orders:?}, differences {diff:?}"
        );
        // The first-order scheme on the same problem: order about one, so the test can fail.
        let first: Vec<Vec<State>> = [100, 200, 400]
            .iter()
            .map(|&n| smooth_wave(n, Limiter::FirstOrder))
            .collect();
        let d1 = l1(&first[0], &restrict(&first[1]), 0.01, 0);
        let d2 = l1(&first[1], &restrict(&first[2]), 0.005, 0);
        assert!(
            (d1 / d2).log2() < 1.3,
            "first-order scheme: order {}",
            (d1 / d2).log2()
        );
    }

    /// Between two walls no mass enters or leaves: ∫H dx is constant to round-off.
    #[test]
    fn mass_is_conserved_between_walls() {
        let mut fv = FiniteVolume::new(
            SaintVenant::frictionless(9.81),
            10.0,
            200,
            0.45,
            (Boundary::Wall, Boundary::Wall),
            |x| [1.0 + 0.5 * (-(x - 4.0) * (x - 4.0)).exp(), 0.0],
        )
        .unwrap();
        let before = fv.integral()[0];
        let steps = fv.advance(5.0).unwrap();
        let after = fv.integral()[0];
        println!("mass between walls: {before} → {after} in {steps} steps");
        assert!(steps > 100);
        assert!(
            ((after - before) / before).abs() < 1e-13,
            "mass {before} → {after}"
        );
        // The wave reached the walls: the momentum is not zero on the way.
        assert!(fv.cells_state().iter().any(|c| c[1].abs() > 1e-3));
    }

    /// Ritter's dam break on a dry bed (Stoker, *Water Waves*, 1957, §10.8): depth h_l on
    /// x < x0, dry beyond; for −c0 t < x − x0 < 2c0 t the depth is (2c0 − ξ)²/(9g), ξ = (x − x0)/t.
    fn ritter(x: f64, t: f64) -> f64 {
        let (g, hl, x0): (f64, f64, f64) = (1.0, 1.0, 0.5);
        let c0 = (g * hl).sqrt();
        let xi = (x - x0) / t;
        if xi <= -c0 {
            hl
        } else if xi < 2.0 * c0 {
            (2.0 * c0 - xi).powi(2) / (9.0 * g)
        } else {
            0.0
        }
    }

    fn dam_break(cells: usize) -> (f64, f64) {
        let mut fv = FiniteVolume::new(
            SaintVenant::frictionless(1.0),
            1.0,
            cells,
            0.45,
            (Boundary::Transmissive, Boundary::Transmissive),
            |x| [if x < 0.5 { 1.0 } else { 0.0 }, 0.0],
        )
        .unwrap();
        let mut min_h = f64::INFINITY;
        while fv.time() < 0.15 - 1e-12 {
            let dt = fv.stable_step().unwrap().min(0.15 - fv.time());
            fv.step(dt).unwrap();
            min_h = fv.cells_state().iter().fold(min_h, |m, c| m.min(c[0]));
        }
        let dx = fv.dx();
        let err = fv
            .cells_state()
            .iter()
            .enumerate()
            .map(|(i, c)| (c[0] - ritter((i as f64 + 0.5) * dx, 0.15)).abs() * dx)
            .sum();
        (err, min_h)
    }

    #[test]
    fn the_dry_dam_break_stays_non_negative_and_converges_to_ritters_solution() {
        let (e200, min200) = dam_break(200);
        let (e800, min800) = dam_break(800);
        println!("dry dam break: L1 error {e200:.3e} (200 cells), {e800:.3e} (800); min depth {min200:e}, {min800:e}");
        assert!(
            min200 >= 0.0 && min800 >= 0.0,
            "negative depth {min200} {min800}"
        );
        assert!(e800 < 2e-3, "L1 error {e800}");
        // A front into a dry bed converges at a reduced order; it still converges.
        assert!(e200 / e800 > 2.0, "L1 errors {e200} → {e800}");
    }

    #[test]
    fn bad_settings_are_refused() {
        let sv = || SaintVenant::frictionless(1.0);
        let flat = |_: f64| [1.0, 0.0];
        let open = (Boundary::Transmissive, Boundary::Transmissive);
        assert!(FiniteVolume::new(sv(), 1.0, 100, 0.6, open, flat).is_err());
        assert!(FiniteVolume::new(sv(), 1.0, 2, 0.4, open, flat).is_err());
        assert!(FiniteVolume::new(sv(), -1.0, 100, 0.4, open, flat).is_err());
        let half = (Boundary::Periodic, Boundary::Wall);
        assert!(FiniteVolume::new(sv(), 1.0, 100, 0.4, half, flat).is_err());
        assert!(FiniteVolume::new(sv(), 1.0, 100, 0.4, open, |_| [-1.0, 0.0]).is_err());
    }
}
