//! Marching solver, second order or better, of the kernel equations with coefficients that
//! vary in x
//! (docs/model.md#spatially-varying-coefficients):
//!
//! ```text
//! μ(x) α_x − λ(ξ) α_ξ = (λ′(ξ) + m1(ξ) − m4(x)) α + m3(ξ) β,       α(x, x) = −m3(x)/(λ(x)+μ(x))
//! μ(x) β_x + μ(ξ) β_ξ = m2(ξ) α + (m4(ξ) − m4(x) − μ′(ξ)) β,       β(x, 0) = q λ(0)/μ(0) α(x, 0)
//! ```
//!
//! with m_i = θ_i g_i for the shapes g_i of a [`VaryingGrid`].
//!
//! **Characteristics in travel time.** Along both families dx/ds = μ(x), so one row step
//! x_{i−1} → x_i takes s = Δ_i = T_μ(x_i) − T_μ(x_{i−1}). Along α, T_μ(x) + T_λ(ξ) is
//! constant; along β, T_μ(x) − T_μ(ξ) is. Traced back from (x_i, ξ_j):
//!
//! * α lands on row i−1 where T_λ(ξ) = T_λ(ξ_j) + Δ_i, or, when that is past the row's end,
//!   on the diagonal where T_μ(x_d) + T_λ(x_d) = T_μ(x_i) + T_λ(ξ_j) (the travel-time identity);
//! * β lands on row i−1 where T_μ(ξ) = T_μ(ξ_j) − Δ_i, or, when that is negative, on ξ = 0 at
//!   T_μ(x_b) = T_μ(x_i) − T_μ(ξ_j), where β = qλ(0)/μ(0) α(x_b, 0).
//!
//! Values at a foot are quadratic Lagrange interpolants in the travel-time variable itself
//! (T_λ on a row for α, T_μ for β, T_μ + T_λ on the diagonal, T_μ on the column ξ = 0), whose
//! nodes come from the exact tables of [`VaryingGrid`]: no characteristic is integrated and no
//! equation is solved for a foot. Along each characteristic the right-hand side is integrated by
//! the third-order Adams–Moulton rule over the points on rows i−1 and i−2 (steps Δ_i, Δ_{i−1}),
//! by the trapezoid rule where the point on row i−2 is missing (near the diagonal and ξ = 0, and
//! from the diagonal or ξ = 0); the right-hand sides are kept per row, so a foot on a row
//! interpolates them directly; this couples α_ij and β_ij in a 2×2 system, solved in closed
//! form. The interpolation has O(h³) local errors, so the solver is second order; with constant
//! coefficients it performs the operations of [`super::march`] up to rounding.
//!
//! On the diagonal, β(x, x) solves (μ β)′ = −m2 m3/(λ+μ) (the diagonal is a β characteristic),
//! integrated by a fourth-order rule on the nodes.

use super::{Gains, Kernels};
use crate::error::{Error, Result};
use crate::grid::{check_n, Triangle};
use crate::plant::Theta;
use crate::plant::VaryingGrid;

/// Smallest pivot of a local trapezoid system that the march accepts (as in [`super::march`]).
const MIN_PIVOT: f64 = 1e-3;

/// Inverse Lagrange denominators for the node triples (t_k, t_{k+1}, t_{k+2}).
fn denominators(t: &[f64]) -> Vec<[f64; 3]> {
    t.windows(3)
        .map(|w| {
            [
                1.0 / ((w[0] - w[1]) * (w[0] - w[2])),
                1.0 / ((w[1] - w[0]) * (w[1] - w[2])),
                1.0 / ((w[2] - w[0]) * (w[2] - w[1])),
            ]
        })
        .collect()
}

/// Quadratic (or, on two nodes, linear) interpolation weights at one point.
#[derive(Debug, Clone, Copy, Default)]
struct Stencil {
    k: usize,
    w: [f64; 3],
}

impl Stencil {
    /// Quadratic through t[k..k+3] at `at`.
    #[inline]
    fn quadratic(t: &[f64], den: &[[f64; 3]], k: usize, at: f64) -> Self {
        let (d0, d1, d2) = (at - t[k], at - t[k + 1], at - t[k + 2]);
        let inv = den[k];
        Self {
            k,
            w: [d1 * d2 * inv[0], d0 * d2 * inv[1], d0 * d1 * inv[2]],
        }
    }

    /// Linear through t[k], t[k+1] (for rows with two points).
    #[inline]
    fn linear(t: &[f64], k: usize, at: f64) -> Self {
        let u = (at - t[k]) / (t[k + 1] - t[k]);
        Self {
            k,
            w: [1.0 - u, u, 0.0],
        }
    }

    /// Quadratic when `last` ≥ 2 (nodes clamped into 0..=last), linear when `last` = 1.
    #[inline]
    fn on(t: &[f64], den: &[[f64; 3]], k: usize, last: usize, at: f64) -> Self {
        if last >= 2 {
            Self::quadratic(t, den, k.min(last - 2), at)
        } else {
            Self::linear(t, 0, at)
        }
    }

    /// Σ w v[k..k+3]; `v` must have at least k+3 entries (callers pass N+1-long buffers,
    /// where the third weight is zero for a linear stencil).
    #[inline]
    fn at(&self, v: &[f64]) -> f64 {
        let k = self.k;
        self.w[0] * v[k] + self.w[1] * v[k + 1] + self.w[2] * v[k + 2]
    }
}

/// Coefficient tables of one solve, on the nodes x_k.
#[derive(Debug, Clone, Default)]
struct Tables {
    /// λ′ + m1.
    a: Vec<f64>,
    m2: Vec<f64>,
    m3: Vec<f64>,
    m4: Vec<f64>,
    /// m4 − μ′.
    b: Vec<f64>,
    /// α(x, x) = −m3/(λ+μ).
    alpha_diag: Vec<f64>,
    /// β(x, x).
    beta_diag: Vec<f64>,
    /// Scratch for the diagonal integral.
    scratch: Vec<f64>,
}

/// A characteristic's foot: step s, kernel values and the source coefficients there.
#[derive(Debug, Clone, Copy)]
struct Foot {
    s: f64,
    alpha: f64,
    beta: f64,
    /// The right-hand side there: for α, (λ′ + m1 − m4(x_foot)) α + m3 β; for β,
    /// m2 α + (m4 − m4(x_foot) − μ′) β.
    f: f64,
}

/// Where one characteristic of a point starts: on the previous row (`on_row`), else on the
/// diagonal (α) or on ξ = 0 (β); the interpolation there and the step s from it. Depends on
/// the grid alone.
#[derive(Debug, Clone, Copy, Default)]
struct FootPlan {
    st: Stencil,
    s: f64,
    on_row: bool,
}

/// The feet of both characteristics of one point and their points on row i−2, if any.
#[derive(Debug, Clone, Copy, Default)]
struct PointPlan {
    alpha: FootPlan,
    beta: FootPlan,
    alpha2: Option<Stencil>,
    beta2: Option<Stencil>,
}

/// The plans of every point, kept when they fit in [`PLAN_BYTES`] (they depend on the grid
/// alone, so each solve only does the θ-dependent arithmetic), else one row's, recomputed as
/// the march reaches it.
#[derive(Debug, Clone)]
enum Plans {
    /// Row i (i ≥ 1) at `(i − 1) i / 2 ..` (i points).
    Full(Vec<PointPlan>),
    /// A buffer for the current row.
    Row(Vec<PointPlan>),
}

impl Default for Plans {
    fn default() -> Self {
        Plans::Row(Vec::new())
    }
}

/// Largest memory of the kept plans (about 48 000 points, N ≈ 300).
const PLAN_BYTES: usize = 8 << 20;

impl Plans {
    /// The plans of row i's points.
    fn row<'a>(&'a mut self, solver: &VaryingSolver, i: usize) -> &'a [PointPlan] {
        match self {
            Plans::Full(v) => {
                let o = (i - 1) * i / 2;
                &v[o..o + i]
            }
            Plans::Row(buf) => {
                solver.plan_row(i, buf);
                &buf[..i]
            }
        }
    }
}

/// Right-hand-side rows of the march.
#[derive(Debug, Clone)]
struct RhsRows {
    prev2_a: Vec<f64>,
    prev2_b: Vec<f64>,
    prev_a: Vec<f64>,
    prev_b: Vec<f64>,
    cur_a: Vec<f64>,
    cur_b: Vec<f64>,
}

/// Reusable workspace for one known varying plant on one grid: after
/// [`VaryingSolver::new`] no solve allocates.
#[derive(Debug, Clone)]
pub struct VaryingSolver {
    grid: VaryingGrid,
    /// T_μ + T_λ on the nodes (the diagonal's travel-time coordinate).
    t_diag: Vec<f64>,
    den_lambda: Vec<[f64; 3]>,
    den_mu: Vec<[f64; 3]>,
    den_diag: Vec<[f64; 3]>,
    tables: Tables,
    /// Right-hand sides along α and β, (λ′ + m1 − m4(x_i)) α + m3 β and
    /// m2 α + (m4 − m4(x_i) − μ′) β, on rows i−2, i−1, i.
    rhs: Box<RhsRows>,
    prev_alpha: Vec<f64>,
    prev_beta: Vec<f64>,
    cur_alpha: Vec<f64>,
    cur_beta: Vec<f64>,
    /// α(x_k, 0), k ≤ current row.
    col0: Vec<f64>,
    /// The feet of the characteristics.
    plans: Plans,
}

/// ∫₀^{x_k} f for node values f (k = 0..=N), fourth order: each cell by the cubic through
/// four neighbouring nodes (one-sided at the ends), the trapezoid rule when N < 3.
fn cumulative_integral(f: &[f64], out: &mut [f64]) {
    let n = f.len() - 1;
    let h = 1.0 / n as f64;
    out[0] = 0.0;
    for k in 0..n {
        let cell = if n < 3 {
            0.5 * (f[k] + f[k + 1])
        } else if k == 0 {
            (9.0 * f[0] + 19.0 * f[1] - 5.0 * f[2] + f[3]) / 24.0
        } else if k == n - 1 {
            (f[n - 3] - 5.0 * f[n - 2] + 19.0 * f[n - 1] + 9.0 * f[n]) / 24.0
        } else {
            (-f[k - 1] + 13.0 * f[k] + 13.0 * f[k + 1] - f[k + 2]) / 24.0
        };
        out[k + 1] = out[k] + h * cell;
    }
}

impl VaryingSolver {
    /// Workspace for the known plant `grid` (λ, μ, q, shapes g_i on N ≥ 2 intervals).
    pub fn new(grid: VaryingGrid) -> Result<Self> {
        let n = check_n(grid.n)?;
        let t_diag: Vec<f64> = grid
            .t_mu
            .iter()
            .zip(&grid.t_lambda)
            .map(|(a, b)| a + b)
            .collect();
        let z = vec![0.0; n + 1];
        let tables = Tables {
            a: z.clone(),
            m2: z.clone(),
            m3: z.clone(),
            m4: z.clone(),
            b: z.clone(),
            alpha_diag: z.clone(),
            beta_diag: z.clone(),
            scratch: z.clone(),
        };
        Ok(Self {
            den_lambda: denominators(&grid.t_lambda),
            den_mu: denominators(&grid.t_mu),
            den_diag: denominators(&t_diag),
            t_diag,
            grid,
            tables,
            rhs: Box::new(RhsRows {
                prev2_a: z.clone(),
                prev2_b: z.clone(),
                prev_a: z.clone(),
                prev_b: z.clone(),
                cur_a: z.clone(),
                cur_b: z.clone(),
            }),
            prev_alpha: z.clone(),
            prev_beta: z.clone(),
            cur_alpha: z.clone(),
            cur_beta: z.clone(),
            col0: z,
            plans: Plans::Row(vec![PointPlan::default(); n]),
        }
        .with_plans())
    }

    /// Keep every point's plans when they fit in [`PLAN_BYTES`].
    fn with_plans(mut self) -> Self {
        let n = self.grid.n;
        let points = n * (n + 1) / 2;
        if points * std::mem::size_of::<PointPlan>() <= PLAN_BYTES {
            let mut full = vec![PointPlan::default(); points];
            for i in 1..=n {
                let o = (i - 1) * i / 2;
                self.plan_row(i, &mut full[o..o + i]);
            }
            self.plans = Plans::Full(full);
        }
        self
    }

    /// Intervals per side.
    pub fn n(&self) -> usize {
        self.grid.n
    }

    /// The known plant on the grid.
    pub fn grid(&self) -> &VaryingGrid {
        &self.grid
    }

    /// The gains α(1, ·), β(1, ·) for m_i = θ_i g_i into `out`, O(N) memory, no allocation.
    pub fn gains(&mut self, theta: &Theta, out: &mut Gains) -> Result<()> {
        out.check_len(self.grid.n)?;
        self.march(theta, |_, _, _| {})?;
        out.alpha.copy_from_slice(&self.cur_alpha);
        out.beta.copy_from_slice(&self.cur_beta);
        Ok(())
    }

    /// The gains as [`VaryingSolver::gains`], and max |α|, max |β| over the triangle.
    pub fn gains_and_max_abs(&mut self, theta: &Theta, out: &mut Gains) -> Result<(f64, f64)> {
        out.check_len(self.grid.n)?;
        let (mut a_max, mut b_max) = (0.0_f64, 0.0_f64);
        self.march(theta, |_, a, b| {
            a_max = a.iter().fold(a_max, |m, v| m.max(v.abs()));
            b_max = b.iter().fold(b_max, |m, v| m.max(v.abs()));
        })?;
        out.alpha.copy_from_slice(&self.cur_alpha);
        out.beta.copy_from_slice(&self.cur_beta);
        Ok((a_max, b_max))
    }

    /// Both kernels on the whole triangle into `out` (which must have `out.n == N`).
    pub fn kernels(&mut self, theta: &Theta, out: &mut Kernels) -> Result<()> {
        let n = self.grid.n;
        let len = Triangle { n }.len();
        if out.n != n || out.alpha.len() != len || out.beta.len() != len {
            return Err(Error::LengthMismatch {
                what: "kernels",
                expected: len,
                got: out.alpha.len(),
            });
        }
        self.march(theta, |i, a, b| {
            let s = Triangle::row_start(i);
            out.alpha[s..=s + i].copy_from_slice(a);
            out.beta[s..=s + i].copy_from_slice(b);
        })
    }

    /// Fill the coefficient tables for θ.
    fn fill_tables(&mut self, theta: &Theta) {
        let g = &self.grid;
        let t = &mut self.tables;
        for k in 0..=g.n {
            let m = [0, 1, 2, 3].map(|i| theta[i] * g.shape[i][k]);
            t.a[k] = g.dlambda[k] + m[0];
            t.m2[k] = m[1];
            t.m3[k] = m[2];
            t.m4[k] = m[3];
            t.b[k] = m[3] - g.dmu[k];
            t.alpha_diag[k] = -m[2] / (g.lambda[k] + g.mu[k]);
            t.scratch[k] = m[1] * m[2] / (g.lambda[k] + g.mu[k]);
        }
        // μ β_d = μ(0) β_d(0) − ∫₀ˣ m2 m3/(λ+μ), β_d(0) = q λ(0)/μ(0) α(0, 0).
        cumulative_integral(&t.scratch, &mut t.beta_diag);
        let r = g.q * g.lambda[0] / g.mu[0];
        let start = g.mu[0] * r * t.alpha_diag[0];
        for k in 0..=g.n {
            t.beta_diag[k] = (start - t.beta_diag[k]) / g.mu[k];
        }
    }

    /// March rows 0..=N, calling `on_row(i, α_i, β_i)` on each; row N stays in `cur_*`.
    fn march(
        &mut self,
        theta: &Theta,
        mut on_row: impl FnMut(usize, &[f64], &[f64]),
    ) -> Result<()> {
        if let Some((i, v)) = theta.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(Error::InvalidParameter {
                name: format!("m{}", i + 1),
                value: *v,
                reason: "must be finite",
            });
        }
        self.fill_tables(theta);
        let n = self.grid.n;
        for buf in [
            &mut self.rhs.prev2_a,
            &mut self.rhs.prev2_b,
            &mut self.rhs.prev_a,
            &mut self.rhs.prev_b,
            &mut self.rhs.cur_a,
            &mut self.rhs.cur_b,
            &mut self.prev_alpha,
            &mut self.prev_beta,
            &mut self.cur_alpha,
            &mut self.cur_beta,
        ] {
            buf.fill(0.0);
        }
        self.cur_alpha[0] = self.tables.alpha_diag[0];
        self.cur_beta[0] = self.tables.beta_diag[0];
        self.col0[0] = self.cur_alpha[0];
        self.rhs_row(0);
        on_row(0, &self.cur_alpha[..1], &self.cur_beta[..1]);
        let mut plans = std::mem::take(&mut self.plans);
        let rows = self.rows(&mut plans, on_row);
        self.plans = plans;
        rows?;
        if self
            .cur_alpha
            .iter()
            .chain(&self.cur_beta)
            .all(|v| v.is_finite())
        {
            Ok(())
        } else {
            Err(Error::KernelOverflow { n })
        }
    }

    /// Rows 1..=N of the march, with the feet from `plans`.
    fn rows(
        &mut self,
        plans: &mut Plans,
        mut on_row: impl FnMut(usize, &[f64], &[f64]),
    ) -> Result<()> {
        for i in 1..=self.grid.n {
            // prev2 ← prev, prev ← cur; the old prev2 becomes the new cur.
            let f = &mut *self.rhs;
            std::mem::swap(&mut f.prev2_a, &mut f.prev_a);
            std::mem::swap(&mut f.prev2_b, &mut f.prev_b);
            std::mem::swap(&mut f.prev_a, &mut f.cur_a);
            std::mem::swap(&mut f.prev_b, &mut f.cur_b);
            std::mem::swap(&mut self.prev_alpha, &mut self.cur_alpha);
            std::mem::swap(&mut self.prev_beta, &mut self.cur_beta);
            let p = plans.row(self, i);
            self.row(i, p)?;
            self.rhs_row(i);
            on_row(i, &self.cur_alpha[..=i], &self.cur_beta[..=i]);
        }
        Ok(())
    }

    /// Where the α characteristic of (x_i, ξ_j) starts, with `ka`, `kd` the row and diagonal
    /// search pointers.
    #[inline]
    fn alpha_plan(&self, i: usize, j: usize, ka: &mut usize, kd: &mut usize) -> FootPlan {
        let g = &self.grid;
        let last = i - 1;
        let delta = g.t_mu[i] - g.t_mu[last];
        let tl = &g.t_lambda;
        let target = tl[j] + delta;
        if last >= 2 && target <= tl[last] + 1e-9 * (tl[last] - tl[last - 1]) {
            while *ka + 1 < last && tl[*ka + 1] <= target {
                *ka += 1;
            }
            let st = Stencil::quadratic(tl, &self.den_lambda, (*ka).min(last - 2), target);
            return FootPlan {
                st,
                s: delta,
                on_row: true,
            };
        }
        // Reaches the diagonal first: T_μ(x_d) + T_λ(x_d) = T_μ(x_i) + T_λ(ξ_j).
        let td = &self.t_diag;
        let target = g.t_mu[i] + tl[j];
        *kd = (*kd).max(j);
        while *kd + 1 < i && td[*kd + 1] <= target {
            *kd += 1;
        }
        let st = Stencil::on(td, &self.den_diag, *kd, i, target);
        FootPlan {
            st,
            s: g.t_mu[i] - st.at(&g.t_mu),
            on_row: false,
        }
    }

    /// The α-foot's values from its plan.
    #[inline]
    fn alpha_foot(&self, p: &FootPlan) -> Foot {
        let st = &p.st;
        if p.on_row {
            return Foot {
                s: p.s,
                alpha: st.at(&self.prev_alpha),
                beta: 0.0,
                f: st.at(&self.rhs.prev_a),
            };
        }
        let t = &self.tables;
        let (alpha, beta) = (st.at(&t.alpha_diag), st.at(&t.beta_diag));
        Foot {
            s: p.s,
            alpha,
            beta,
            f: (st.at(&t.a) - st.at(&t.m4)) * alpha + st.at(&t.m3) * beta,
        }
    }

    /// Where the β characteristic of (x_i, ξ_j), j ≥ 1, starts, with `kb` the row search
    /// pointer.
    #[inline]
    fn beta_plan(&self, i: usize, j: usize, kb: &mut usize) -> FootPlan {
        let g = &self.grid;
        let last = i - 1;
        let tm = &g.t_mu;
        let delta = tm[i] - tm[last];
        let target = tm[j] - delta;
        if target >= -1e-9 * tm[1] {
            let target = target.max(0.0);
            while *kb + 1 < last && tm[*kb + 1] <= target {
                *kb += 1;
            }
            return FootPlan {
                st: Stencil::on(tm, &self.den_mu, *kb, last, target),
                s: delta,
                on_row: true,
            };
        }
        // Starts on ξ = 0 at T_μ(x_b) = T_μ(x_i) − T_μ(ξ_j), between rows i−1 and i.
        let target = tm[i] - tm[j];
        let st = if i >= 2 {
            Stencil::quadratic(tm, &self.den_mu, i - 2, target)
        } else {
            Stencil::linear(tm, 0, target)
        };
        FootPlan {
            st,
            s: tm[j],
            on_row: false,
        }
    }

    /// The β-foot's values from its plan; α(x_i, 0) must be in `col0[i]`.
    #[inline]
    fn beta_foot(&self, p: &FootPlan) -> Foot {
        let st = &p.st;
        if p.on_row {
            return Foot {
                s: p.s,
                alpha: 0.0,
                beta: st.at(&self.prev_beta),
                f: st.at(&self.rhs.prev_b),
            };
        }
        let g = &self.grid;
        let t = &self.tables;
        let alpha = st.at(&self.col0);
        let r = g.q * g.lambda[0] / g.mu[0];
        let beta = r * alpha;
        Foot {
            s: p.s,
            alpha,
            beta,
            f: t.m2[0] * alpha + (t.b[0] - st.at(&t.m4)) * beta,
        }
    }

    /// The α characteristic's point on row i−2 (i ≥ 4), when it lies on that row:
    /// T_λ(ξ) = T_λ(ξ_j) + Δ_i + Δ_{i−1}; `ka` is the row search pointer.
    #[inline]
    fn alpha_second(&self, i: usize, j: usize, ka: &mut usize) -> Option<Stencil> {
        if i < 4 {
            return None;
        }
        let g = &self.grid;
        let last = i - 2;
        let tl = &g.t_lambda;
        let target = tl[j] + (g.t_mu[i] - g.t_mu[last]);
        if target > tl[last] + 1e-9 * (tl[last] - tl[last - 1]) {
            return None;
        }
        while *ka + 1 < last && tl[*ka + 1] <= target {
            *ka += 1;
        }
        Some(Stencil::quadratic(
            tl,
            &self.den_lambda,
            (*ka).min(last - 2),
            target,
        ))
    }

    /// The β characteristic's point on row i−2 (i ≥ 3), when it lies on that row:
    /// T_μ(ξ) = T_μ(ξ_j) − Δ_i − Δ_{i−1} ≥ 0; `kb` is the row search pointer.
    #[inline]
    fn beta_second(&self, i: usize, j: usize, kb: &mut usize) -> Option<Stencil> {
        if i < 3 {
            return None;
        }
        let g = &self.grid;
        let last = i - 2;
        let tm = &g.t_mu;
        let target = tm[j] - (tm[i] - tm[last]);
        if target < -1e-9 * tm[1] {
            return None;
        }
        let target = target.max(0.0);
        while *kb + 1 < last && tm[*kb + 1] <= target {
            *kb += 1;
        }
        Some(Stencil::on(tm, &self.den_mu, *kb, last, target))
    }

    /// The plans of row i's points j = 0..i (β's only for j ≥ 1) into `out[..i]`.
    fn plan_row(&self, i: usize, out: &mut [PointPlan]) {
        let (mut ka, mut kd, mut kb) = (0, 0, 0);
        let (mut ka2, mut kb2) = (0, 0);
        for (j, p) in out[..i].iter_mut().enumerate() {
            p.alpha = self.alpha_plan(i, j, &mut ka, &mut kd);
            p.alpha2 = self.alpha_second(i, j, &mut ka2);
            if j >= 1 {
                p.beta = self.beta_plan(i, j, &mut kb);
                p.beta2 = self.beta_second(i, j, &mut kb2);
            }
        }
    }

    /// The right-hand sides along α and β on row i (in `cur_*`) into `rhs.cur_*`.
    fn rhs_row(&mut self, i: usize) {
        let t = &self.tables;
        let m4x = t.m4[i];
        let f = &mut *self.rhs;
        for l in 0..=i {
            let (a, b) = (self.cur_alpha[l], self.cur_beta[l]);
            f.cur_a[l] = (t.a[l] - m4x) * a + t.m3[l] * b;
            f.cur_b[l] = t.m2[l] * a + (t.b[l] - m4x) * b;
        }
    }

    /// Row i from rows i−1 and i−2 (in `prev_*`, `prev2_*`) into `cur_*`, with the row's
    /// plans (`plans[j]` for the point j).
    ///
    /// Along each characteristic, with the step s1 = Δ_i from row i−1 and s2 = Δ_{i−1} from
    /// row i−2, the integral of the right-hand side F over [0, s1] is the Adams–Moulton rule
    /// w0 F_ij + w1 F(row i−1) + w2 F(row i−2) of the quadratic through the three points,
    /// when the characteristic's point on row i−2 exists; the trapezoid rule otherwise (and
    /// from the diagonal or from ξ = 0).
    fn row(&mut self, i: usize, plans: &[PointPlan]) -> Result<()> {
        let r = self.grid.q * self.grid.lambda[0] / self.grid.mu[0];
        let m4x = self.tables.m4[i];
        let s1 = self.grid.t_mu[i] - self.grid.t_mu[i - 1];
        let s2 = if i >= 2 {
            self.grid.t_mu[i - 1] - self.grid.t_mu[i - 2]
        } else {
            s1
        };
        let am = [
            s1 * (2.0 * s1 + 3.0 * s2) / (6.0 * (s1 + s2)),
            s1 * (s1 + 3.0 * s2) / (6.0 * s2),
            -s1 * s1 * s1 / (6.0 * s2 * (s1 + s2)),
        ];
        // (implicit weight, explicit part) of one characteristic: Adams–Moulton when the
        // foot is on row i−1 and the second point exists, the trapezoid otherwise.
        let rule = |f: &Foot, on_row: bool, second: Option<f64>| match second {
            Some(f2) if on_row => (am[0], f.alpha + am[1] * f.f + am[2] * f2),
            _ => (0.5 * f.s, f.alpha + 0.5 * f.s * f.f),
        };
        let rule_beta = |f: &Foot, on_row: bool, second: Option<f64>| match second {
            Some(f2) if on_row => (am[0], f.beta + am[1] * f.f + am[2] * f2),
            _ => (0.5 * f.s, f.beta + 0.5 * f.s * f.f),
        };

        // ξ = 0: β = r α, α from its rule.
        let p = &plans[0];
        let f = self.alpha_foot(&p.alpha);
        let second = p.alpha2.map(|st| st.at(&self.rhs.prev2_a));
        let (wa, a0) = rule(&f, p.alpha.on_row, second);
        let pivot = 1.0 - wa * (self.tables.a[0] - m4x) - wa * self.tables.m3[0] * r;
        if pivot.is_nan() || pivot < MIN_PIVOT {
            return Err(self.pivot_error(pivot, i));
        }
        let alpha0 = a0 / pivot;
        self.cur_alpha[0] = alpha0;
        self.cur_beta[0] = r * alpha0;
        self.col0[i] = alpha0;

        for (j, p) in plans.iter().enumerate().take(i).skip(1) {
            let fa = self.alpha_foot(&p.alpha);
            let fb = self.beta_foot(&p.beta);
            let sa = p.alpha2.map(|st| st.at(&self.rhs.prev2_a));
            let sb = p.beta2.map(|st| st.at(&self.rhs.prev2_b));
            let (ha, a0) = rule(&fa, p.alpha.on_row, sa);
            let (hb, b0) = rule_beta(&fb, p.beta.on_row, sb);
            let t = &self.tables;
            let c1 = ha * (t.a[j] - m4x);
            let c2 = ha * t.m3[j];
            let d1 = hb * t.m2[j];
            let d2 = hb * (t.b[j] - m4x);
            let det = (1.0 - c1) * (1.0 - d2) - c2 * d1;
            if det.is_nan() || det < MIN_PIVOT {
                return Err(self.pivot_error(det, i));
            }
            let inv = 1.0 / det;
            self.cur_alpha[j] = (a0 * (1.0 - d2) + c2 * b0) * inv;
            self.cur_beta[j] = (b0 * (1.0 - c1) + d1 * a0) * inv;
        }
        self.cur_alpha[i] = self.tables.alpha_diag[i];
        self.cur_beta[i] = self.tables.beta_diag[i];
        Ok(())
    }
}

impl VaryingSolver {
    /// A pivot below [`MIN_PIVOT`] at row i: the error names the smallest N at which a lower
    /// bound of every pivot passes. Every step is s ≤ σh with σ = N max_i Δ_i, so with
    /// A = max|λ′ + m1| + max|m4|, B = max|m4 − μ′| + max|m4|, the pivots are at least
    /// 1 − (σh/2)(A + B) − (σh/2)² max|m2| max|m3| inside and 1 − (σh/2)(A + max|m3| r) on ξ = 0.
    #[cold]
    #[inline(never)]
    fn pivot_error(&self, pivot: f64, i: usize) -> Error {
        let g = &self.grid;
        let t = &self.tables;
        let n = g.n;
        let max_abs = |v: &[f64]| v.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        let sigma = n as f64
            * (1..=n)
                .map(|k| g.t_mu[k] - g.t_mu[k - 1])
                .fold(0.0, f64::max);
        let half = 0.5 * sigma;
        let m4 = max_abs(&t.m4);
        let (a, b) = (max_abs(&t.a) + m4, max_abs(&t.b) + m4);
        let r = (g.q * g.lambda[0] / g.mu[0]).abs();
        let name = "det of the local trapezoid system (varying coefficients)";
        let bounds = [
            (
                half * (a + b),
                half * half * max_abs(&t.m2) * max_abs(&t.m3),
            ),
            (half * (a + max_abs(&t.m3) * r), 0.0),
        ];
        let checks = bounds.map(|(lin, quad)| (name, lin, quad));
        if let Err(Error::GridTooCoarse { remedy, .. }) = super::march::check_pivots(&checks, n) {
            return Error::GridTooCoarse {
                pivot: name,
                value: pivot,
                n,
                remedy: format!("first failing at x = {}; {remedy}", i as f64 / n as f64),
            };
        }
        Error::GridTooCoarse {
            pivot: name,
            value: pivot,
            n,
            remedy: format!(
                "first failing at x = {}; use a finer grid",
                i as f64 / n as f64
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::{Coefficient, VaryingPlant};

    /// The kept plans and the plans made row by row give the same bits, on a plant whose
    /// characteristics reach rows, the diagonal and ξ = 0.
    #[test]
    fn kept_and_per_row_plans_give_the_same_kernels() {
        let e = |s: &str| Coefficient::Expression(s.into());
        let plant = VaryingPlant {
            lambda: e("2*x + 1"),
            mu: e("exp(2*x) + 2"),
            q: -0.7,
            m: [
                e("1 + x"),
                e("-2*x"),
                e("sin(3*x)"),
                Coefficient::Constant(0.5),
            ],
            ..VaryingPlant::default()
        };
        let fns = plant.compile().unwrap();
        for n in [3, 4, 7, 40] {
            let grid = VaryingGrid::actual(&fns, n).unwrap();
            let mut kept = VaryingSolver::new(grid.clone()).unwrap();
            assert!(matches!(kept.plans, Plans::Full(_)), "N = {n}");
            let mut per_row = VaryingSolver::new(grid).unwrap();
            per_row.plans = Plans::Row(vec![PointPlan::default(); n]);
            let (mut a, mut b) = (Kernels::zeros(n), Kernels::zeros(n));
            kept.kernels(&[1.0; 4], &mut a).unwrap();
            per_row.kernels(&[1.0; 4], &mut b).unwrap();
            assert_eq!(a.alpha, b.alpha, "N = {n}");
            assert_eq!(a.beta, b.beta, "N = {n}");
            // A second solve with other θ reuses the plans.
            kept.kernels(&[-0.5, 2.0, 0.3, 1.0], &mut a).unwrap();
            per_row.kernels(&[-0.5, 2.0, 0.3, 1.0], &mut b).unwrap();
            assert_eq!(a.alpha, b.alpha, "N = {n}");
        }
    }
}
