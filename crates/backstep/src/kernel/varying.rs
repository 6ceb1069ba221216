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
use crate::simd::Lanes;

/// Smallest pivot of a local trapezoid system that the march accepts (as in [`super::march`]).
const MIN_PIVOT: f64 = 1e-3;

/// Inverse Lagrange denominators of the node triples (t_k, t_{k+1}, t_{k+2}), one array per
/// node of the triple (k = 0..N−2), so that a run of stencils reads each with unit stride.
type Den = [Vec<f64>; 3];

fn denominators(t: &[f64]) -> Den {
    let w = || t.windows(3);
    [
        w().map(|w| 1.0 / ((w[0] - w[1]) * (w[0] - w[2]))).collect(),
        w().map(|w| 1.0 / ((w[1] - w[0]) * (w[1] - w[2]))).collect(),
        w().map(|w| 1.0 / ((w[2] - w[0]) * (w[2] - w[1]))).collect(),
    ]
}

/// Quadratic Lagrange weights at `at` of the nodes `t` with inverse denominators `inv`.
#[inline(always)]
fn weights(at: f64, t: [f64; 3], inv: [f64; 3]) -> [f64; 3] {
    let (d0, d1, d2) = (at - t[0], at - t[1], at - t[2]);
    [d1 * d2 * inv[0], d0 * d2 * inv[1], d0 * d1 * inv[2]]
}

/// Σ w v.
#[inline(always)]
fn dot(w: [f64; 3], v: [f64; 3]) -> f64 {
    w[0] * v[0] + w[1] * v[1] + w[2] * v[2]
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
    fn quadratic(t: &[f64], den: &Den, k: usize, at: f64) -> Self {
        Self {
            k,
            w: weights(
                at,
                [t[k], t[k + 1], t[k + 2]],
                [den[0][k], den[1][k], den[2][k]],
            ),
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
    fn on(t: &[f64], den: &Den, k: usize, last: usize, at: f64) -> Self {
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
        dot(self.w, [v[k], v[k + 1], v[k + 2]])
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

/// A stretch j0..j1 of a row whose points have both feet on row i−1 and both second points
/// on row i−2, on quadratic stencils based at k = j + off (α's foot, its second point, β's
/// foot, its second point): each solve recomputes their weights from the travel-time tables
/// in one loop the compiler vectorises ([`RunRow`]), with the operations of a point's plan.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Run {
    j0: usize,
    j1: usize,
    off: [isize; 4],
}

/// One point with its feet, or a run of points.
#[derive(Debug, Clone, Copy)]
enum Segment {
    Point(usize, PointPlan),
    Run(Run),
}

/// Shortest run taken by the vectorised loop; shorter stretches go point by point.
const MIN_RUN: usize = 8;

/// Memory beyond which no further row's segments are kept (about 180 000 points outside runs,
/// which takes speeds far apart on a fine grid); the rows after it are planned again as the
/// march reaches them.
const PLAN_BYTES: usize = 32 << 20;

/// The segments of rows 1..=N, each row's in the order of j. They depend on the grid alone, so
/// each solve only does the θ-dependent arithmetic, for the rows kept within a given memory.
#[derive(Debug, Clone, Default)]
struct Plans {
    /// Row i ≤ K = `row_end.len() − 1` has the segments
    /// `segments[row_end[i − 1]..row_end[i]]`.
    segments: Vec<Segment>,
    row_end: Vec<usize>,
    /// The current row's segments, for rows after K.
    row: Vec<Segment>,
    /// Whether stretches of points go into runs.
    runs: bool,
    /// Scratch: the plans of a row's points.
    points: Vec<PointPlan>,
}

impl Plans {
    /// The plans of `solver`'s grid, with runs when `runs` (else point by point); rows are
    /// kept while the kept ones take at most `max_bytes`.
    fn new(solver: &VaryingSolver, runs: bool, max_bytes: usize) -> Self {
        let n = solver.grid.n;
        let mut plans = Plans {
            segments: Vec::new(),
            row_end: vec![0],
            row: Vec::with_capacity(n),
            runs,
            points: vec![PointPlan::default(); n],
        };
        for i in 1..=n {
            if plans.segments.len() * std::mem::size_of::<Segment>() > max_bytes {
                break;
            }
            Self::push_row(solver, i, runs, &mut plans.points, &mut plans.segments);
            plans.row_end.push(plans.segments.len());
        }
        plans
    }

    /// Append row i's segments to `out`, with `row` as scratch for its points' plans.
    fn push_row(
        solver: &VaryingSolver,
        i: usize,
        runs: bool,
        row: &mut [PointPlan],
        out: &mut Vec<Segment>,
    ) {
        solver.plan_row(i, row);
        let off = |j: usize| runs.then(|| run_offsets(i, j, &row[j])).flatten();
        let mut j = 0;
        while j < i {
            if let Some(o) = off(j) {
                let j1 = (j + 1..i).find(|&l| off(l) != Some(o)).unwrap_or(i);
                if j1 - j >= MIN_RUN {
                    out.push(Segment::Run(Run { j0: j, j1, off: o }));
                    j = j1;
                    continue;
                }
            }
            out.push(Segment::Point(j, row[j]));
            j += 1;
        }
    }

    /// Whether row i's segments are kept.
    fn kept(&self, i: usize) -> bool {
        i < self.row_end.len()
    }

    /// Row i's segments (made now for a row that is not kept; without allocating, as a row has
    /// at most N segments).
    fn row<'a>(&'a mut self, solver: &VaryingSolver, i: usize) -> &'a [Segment] {
        if self.kept(i) {
            return &self.segments[self.row_end[i - 1]..self.row_end[i]];
        }
        self.row.clear();
        Self::push_row(solver, i, self.runs, &mut self.points, &mut self.row);
        &self.row
    }
}

/// The stencil offsets k − j of point j of row i when it can join a run: both feet on row
/// i−1, both second points on row i−2, all four stencils quadratic (i ≥ 4).
fn run_offsets(i: usize, j: usize, p: &PointPlan) -> Option<[isize; 4]> {
    if i < 4 || j == 0 || !p.alpha.on_row || !p.beta.on_row {
        return None;
    }
    let ks = [p.alpha.st.k, p.alpha2?.k, p.beta.st.k, p.beta2?.k];
    Some(ks.map(|k| k as isize - j as isize))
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
    den_lambda: Den,
    den_mu: Den,
    den_diag: Den,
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
        let mut solver = Self {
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
            plans: Plans::default(),
        };
        solver.plans = Plans::new(&solver, true, PLAN_BYTES);
        Ok(solver)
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
        self.march(theta, Lanes::Detect, |_, _, _| {})?;
        out.alpha.copy_from_slice(&self.cur_alpha);
        out.beta.copy_from_slice(&self.cur_beta);
        Ok(())
    }

    /// The gains as [`VaryingSolver::gains`], and max |α|, max |β| over the triangle.
    pub fn gains_and_max_abs(&mut self, theta: &Theta, out: &mut Gains) -> Result<(f64, f64)> {
        out.check_len(self.grid.n)?;
        let (mut a_max, mut b_max) = (0.0_f64, 0.0_f64);
        self.march(theta, Lanes::Detect, |_, a, b| {
            a_max = a.iter().fold(a_max, |m, v| m.max(v.abs()));
            b_max = b.iter().fold(b_max, |m, v| m.max(v.abs()));
        })?;
        out.alpha.copy_from_slice(&self.cur_alpha);
        out.beta.copy_from_slice(&self.cur_beta);
        Ok((a_max, b_max))
    }

    /// Both kernels on the whole triangle into `out` (which must have `out.n == N`).
    pub fn kernels(&mut self, theta: &Theta, out: &mut Kernels) -> Result<()> {
        self.kernels_with(theta, out, Lanes::Detect)
    }

    /// [`VaryingSolver::kernels`] on the given lanes.
    fn kernels_with(&mut self, theta: &Theta, out: &mut Kernels, lanes: Lanes) -> Result<()> {
        let n = self.grid.n;
        let len = Triangle { n }.len();
        if out.n != n || out.alpha.len() != len || out.beta.len() != len {
            return Err(Error::LengthMismatch {
                what: "kernels",
                expected: len,
                got: out.alpha.len(),
            });
        }
        self.march(theta, lanes, |i, a, b| {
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
        lanes: Lanes,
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
        self.rhs_at(0, 0);
        on_row(0, &self.cur_alpha[..1], &self.cur_beta[..1]);
        let mut plans = std::mem::take(&mut self.plans);
        let rows = self.rows(&mut plans, lanes, on_row);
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

    /// Rows 1..=N of the march, with the feet from `plans`, on the given lanes: as compiled
    /// and inside an AVX twin ([`VaryingSolver::rows_avx`]), with the rows inlined into one
    /// loop (at N = 50 the gains measured 21.1 → 18.7 µs against the runs alone with AVX).
    fn rows(
        &mut self,
        plans: &mut Plans,
        lanes: Lanes,
        on_row: impl FnMut(usize, &[f64], &[f64]),
    ) -> Result<()> {
        if lanes.avx() {
            // SAFETY: the processor supports AVX (`Lanes::avx`, false off x86-64).
            #[cfg(target_arch = "x86_64")]
            return unsafe { self.rows_avx(plans, on_row) };
        }
        self.rows_portable(plans, on_row)
    }

    /// [`VaryingSolver::rows_portable`] with AVX enabled (the same operations, so the same
    /// bits).
    ///
    /// # Safety
    ///
    /// The processor must support AVX.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn rows_avx(
        &mut self,
        plans: &mut Plans,
        on_row: impl FnMut(usize, &[f64], &[f64]),
    ) -> Result<()> {
        self.rows_portable(plans, on_row)
    }

    /// The loop of [`VaryingSolver::rows`].
    #[inline(always)]
    fn rows_portable(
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
            self.row(i, plans.row(self, i))?;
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
    #[inline(always)]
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
    #[inline(always)]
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

    /// The right-hand sides ([`rhs`]) at point l of row i (in `cur_*`) into `rhs.cur_*`.
    #[inline(always)]
    fn rhs_at(&mut self, i: usize, l: usize) {
        let t = &self.tables;
        (self.rhs.cur_a[l], self.rhs.cur_b[l]) =
            rhs(t.local(l), t.m4[i], self.cur_alpha[l], self.cur_beta[l]);
    }

    /// Row i from rows i−1 and i−2 (in `prev_*`, `prev2_*`) into `cur_*`, with the row's
    /// segments.
    ///
    /// Along each characteristic, with the step s1 = Δ_i from row i−1 and s2 = Δ_{i−1} from
    /// row i−2, the integral of the right-hand side F over [0, s1] is the Adams–Moulton rule
    /// w0 F_ij + w1 F(row i−1) + w2 F(row i−2) of the quadratic through the three points,
    /// when the characteristic's point on row i−2 exists; the trapezoid rule otherwise (and
    /// from the diagonal or from ξ = 0).
    #[inline(always)]
    fn row(&mut self, i: usize, segments: &[Segment]) -> Result<()> {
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

        for seg in segments {
            let (j, p) = match *seg {
                Segment::Point(j, ref p) => (j, p),
                Segment::Run(run) => {
                    let rows = RunRow {
                        t_lambda: &self.grid.t_lambda,
                        t_mu: &self.grid.t_mu,
                        den_lambda: &self.den_lambda,
                        den_mu: &self.den_mu,
                        alpha: &self.prev_alpha,
                        beta: &self.prev_beta,
                        f_alpha: &self.rhs.prev_a,
                        f_beta: &self.rhs.prev_b,
                        f2_alpha: &self.rhs.prev2_a,
                        f2_beta: &self.rhs.prev2_b,
                        tables: &self.tables,
                        delta: [s1, self.grid.t_mu[i] - self.grid.t_mu[i - 2]],
                        am,
                        m4x,
                    };
                    let ok = rows.run_portable(
                        run,
                        &mut self.cur_alpha,
                        &mut self.cur_beta,
                        &mut self.rhs.cur_a,
                        &mut self.rhs.cur_b,
                    );
                    if !ok {
                        let t = &self.tables;
                        let bad = (run.j0..run.j1)
                            .map(|j| local_system([am[0]; 2], t.local(j), m4x).1)
                            .find(|d| d.is_nan() || *d < MIN_PIVOT);
                        return Err(self.pivot_error(bad.unwrap_or(f64::NAN), i));
                    }
                    continue;
                }
            };
            if j == 0 {
                // ξ = 0: β = r α, α from its rule.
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
                self.rhs_at(i, 0);
                continue;
            }
            let fa = self.alpha_foot(&p.alpha);
            let fb = self.beta_foot(&p.beta);
            let sa = p.alpha2.map(|st| st.at(&self.rhs.prev2_a));
            let sb = p.beta2.map(|st| st.at(&self.rhs.prev2_b));
            let (ha, a0) = rule(&fa, p.alpha.on_row, sa);
            let (hb, b0) = rule_beta(&fb, p.beta.on_row, sb);
            let (sys, det) = local_system([ha, hb], self.tables.local(j), m4x);
            if det.is_nan() || det < MIN_PIVOT {
                return Err(self.pivot_error(det, i));
            }
            (self.cur_alpha[j], self.cur_beta[j]) = solve_local(sys, det, a0, b0);
            self.rhs_at(i, j);
        }
        self.cur_alpha[i] = self.tables.alpha_diag[i];
        self.cur_beta[i] = self.tables.beta_diag[i];
        self.rhs_at(i, i);
        Ok(())
    }
}

impl Tables {
    /// The coefficients at ξ_j of a point's local system and right-hand sides:
    /// [λ′ + m1, m3, m2, m4 − μ′].
    #[inline(always)]
    fn local(&self, j: usize) -> [f64; 4] {
        [self.a[j], self.m3[j], self.m2[j], self.b[j]]
    }
}

/// The local 2×2 system of a point of row i with implicit weights h = (h_α, h_β) and the
/// coefficients [`Tables::local`] at its ξ: c1 = h_α (λ′ + m1 − m4(x_i)), c2 = h_α m3,
/// d1 = h_β m2, d2 = h_β (m4 − μ′ − m4(x_i)), and the determinant (1 − c1)(1 − d2) − c2 d1.
#[inline(always)]
fn local_system(h: [f64; 2], [a, m3, m2, b]: [f64; 4], m4x: f64) -> ([f64; 4], f64) {
    let (c1, c2) = (h[0] * (a - m4x), h[0] * m3);
    let (d1, d2) = (h[1] * m2, h[1] * (b - m4x));
    ([c1, c2, d1, d2], (1.0 - c1) * (1.0 - d2) - c2 * d1)
}

/// α, β from the local system α = a0 + c1 α + c2 β, β = b0 + d1 α + d2 β with determinant
/// `det`, by Cramer's rule.
#[inline(always)]
fn solve_local([c1, c2, d1, d2]: [f64; 4], det: f64, a0: f64, b0: f64) -> (f64, f64) {
    let inv = 1.0 / det;
    (
        (a0 * (1.0 - d2) + c2 * b0) * inv,
        (b0 * (1.0 - c1) + d1 * a0) * inv,
    )
}

/// The right-hand sides along α and β at a point of row i with the coefficients
/// [`Tables::local`]: (λ′ + m1 − m4(x_i)) α + m3 β and m2 α + (m4 − μ′ − m4(x_i)) β.
#[inline(always)]
fn rhs([a, m3, m2, b]: [f64; 4], m4x: f64, alpha: f64, beta: f64) -> (f64, f64) {
    ((a - m4x) * alpha + m3 * beta, m2 * alpha + (b - m4x) * beta)
}

/// What a run of row i reads: the travel-time tables, rows i−1 and i−2, the coefficients.
struct RunRow<'a> {
    t_lambda: &'a [f64],
    t_mu: &'a [f64],
    den_lambda: &'a Den,
    den_mu: &'a Den,
    /// α, β on row i−1.
    alpha: &'a [f64],
    beta: &'a [f64],
    /// The right-hand sides along α and β on row i−1 and on row i−2.
    f_alpha: &'a [f64],
    f_beta: &'a [f64],
    f2_alpha: &'a [f64],
    f2_beta: &'a [f64],
    tables: &'a Tables,
    /// T_μ(x_i) − T_μ(x_{i−1}), T_μ(x_i) − T_μ(x_{i−2}).
    delta: [f64; 2],
    /// The Adams–Moulton weights of the row.
    am: [f64; 3],
    /// m4(x_i).
    m4x: f64,
}

/// Three slices of `len` values from k, k+1, k+2.
#[inline(always)]
fn three(v: &[f64], k: usize, len: usize) -> [&[f64]; 3] {
    [
        &v[k..k + len],
        &v[k + 1..k + 1 + len],
        &v[k + 2..k + 2 + len],
    ]
}

/// The `len` inverse denominators from k.
#[inline(always)]
fn den_from(den: &Den, k: usize, len: usize) -> [&[f64]; 3] {
    [
        &den[0][k..k + len],
        &den[1][k..k + len],
        &den[2][k..k + len],
    ]
}

/// Entry t of three slices.
#[inline(always)]
fn at3(v: &[&[f64]; 3], t: usize) -> [f64; 3] {
    [v[0][t], v[1][t], v[2][t]]
}

impl RunRow<'_> {
    /// α, β and the right-hand sides along both ([`rhs`]) at the run's points, with the
    /// operations of [`VaryingSolver::row`] for a point with both feet on row i−1 and both
    /// second points, into row i's α, β and right-hand sides; false when a local system's
    /// determinant is below [`MIN_PIVOT`] or NaN. The four outputs are parameters of their own,
    /// so that the compiler knows nothing else reaches them (no checks for overlap in the
    /// loops).
    #[inline(always)]
    fn run_portable(
        &self,
        run: Run,
        alpha_out: &mut [f64],
        beta_out: &mut [f64],
        f_alpha_out: &mut [f64],
        f_beta_out: &mut [f64],
    ) -> bool {
        let (j0, len) = (run.j0, run.j1 - run.j0);
        let k = run.off.map(|o| j0.wrapping_add_signed(o));
        let (tl, tm) = (self.t_lambda, self.t_mu);
        let (tl_j, tm_j) = (&tl[j0..j0 + len], &tm[j0..j0 + len]);
        let (node_a, den_a) = (three(tl, k[0], len), den_from(self.den_lambda, k[0], len));
        let (alpha, f_a) = (three(self.alpha, k[0], len), three(self.f_alpha, k[0], len));
        let (node_a2, den_a2) = (three(tl, k[1], len), den_from(self.den_lambda, k[1], len));
        let f2_a = three(self.f2_alpha, k[1], len);
        let (node_b, den_b) = (three(tm, k[2], len), den_from(self.den_mu, k[2], len));
        let (beta, f_b) = (three(self.beta, k[2], len), three(self.f_beta, k[2], len));
        let (node_b2, den_b2) = (three(tm, k[3], len), den_from(self.den_mu, k[3], len));
        let f2_b = three(self.f2_beta, k[3], len);
        let t = self.tables;
        let (a, m2) = (&t.a[j0..j0 + len], &t.m2[j0..j0 + len]);
        let (m3, b) = (&t.m3[j0..j0 + len], &t.b[j0..j0 + len]);
        let cur_alpha = &mut alpha_out[j0..j0 + len];
        let cur_beta = &mut beta_out[j0..j0 + len];
        let f_alpha = &mut f_alpha_out[j0..j0 + len];
        let f_beta = &mut f_beta_out[j0..j0 + len];
        let ([d_1, d_2], am, m4x) = (self.delta, self.am, self.m4x);
        let mut bad = false;
        for l in 0..len {
            let w = weights(tl_j[l] + d_1, at3(&node_a, l), at3(&den_a, l));
            let w2 = weights(tl_j[l] + d_2, at3(&node_a2, l), at3(&den_a2, l));
            let a0 = dot(w, at3(&alpha, l))
                + am[1] * dot(w, at3(&f_a, l))
                + am[2] * dot(w2, at3(&f2_a, l));
            let w = weights((tm_j[l] - d_1).max(0.0), at3(&node_b, l), at3(&den_b, l));
            let w2 = weights((tm_j[l] - d_2).max(0.0), at3(&node_b2, l), at3(&den_b2, l));
            let b0 = dot(w, at3(&beta, l))
                + am[1] * dot(w, at3(&f_b, l))
                + am[2] * dot(w2, at3(&f2_b, l));
            let (sys, det) = local_system([am[0]; 2], [a[l], m3[l], m2[l], b[l]], m4x);
            (cur_alpha[l], cur_beta[l]) = solve_local(sys, det, a0, b0);
            bad |= det.is_nan() | (det < MIN_PIVOT);
        }
        // A second pass: in the loop above the right-hand sides kept it from vectorising.
        for l in 0..len {
            let local = [a[l], m3[l], m2[l], b[l]];
            (f_alpha[l], f_beta[l]) = rhs(local, m4x, cur_alpha[l], cur_beta[l]);
        }
        !bad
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

    /// The runs give the bits of the same points marched one by one, with AVX or without, on
    /// plants whose characteristics reach rows, the diagonal and ξ = 0, with λ/μ from about
    /// 0.1 to 6 (stencils shifted by a fraction of a node up to several nodes), and with
    /// m2 = 0.
    #[test]
    fn runs_give_the_bits_of_the_points_one_by_one() {
        let e = |s: &str| Coefficient::Expression(s.into());
        let m = |m2: Coefficient| [e("1 + x"), m2, e("sin(3*x)"), Coefficient::Constant(0.5)];
        let plants = [
            (e("2*x + 1"), e("exp(2*x) + 2"), e("-2*x")),
            (e("5 + x"), e("1 + x*x"), e("-2*x")),
            (e("0.4 + x"), e("3 - x"), Coefficient::Constant(0.0)),
        ];
        for (lambda, mu, m2) in plants {
            let plant = VaryingPlant {
                lambda,
                mu,
                q: -0.7,
                m: m(m2),
                ..VaryingPlant::default()
            };
            let fns = plant.compile().unwrap();
            for n in [3, 4, 7, 40, 150] {
                let grid = VaryingGrid::actual(&fns, n).unwrap();
                let mut runs = VaryingSolver::new(grid.clone()).unwrap();
                assert!(runs.plans.kept(n));
                let mut points = VaryingSolver::new(grid.clone()).unwrap();
                points.plans = Plans::new(&points, false, PLAN_BYTES);
                // The same runs with row 1 kept and the rest made row by row, as beyond
                // PLAN_BYTES.
                let mut per_row = VaryingSolver::new(grid).unwrap();
                per_row.plans = Plans::new(&per_row, true, 0);
                assert!(per_row.plans.kept(1) && !per_row.plans.kept(2));
                let in_runs: usize = runs
                    .plans
                    .segments
                    .iter()
                    .map(|s| match s {
                        Segment::Run(r) => r.j1 - r.j0,
                        Segment::Point(..) => 0,
                    })
                    .sum();
                if n == 150 {
                    // Most points run in the vectorised loop (the test would compare nothing
                    // otherwise).
                    assert!(in_runs > n * n / 4, "{in_runs} points in runs at N = {n}");
                }
                for theta in [[1.0; 4], [-0.5, 2.0, 0.3, 1.0]] {
                    let (mut a, mut b) = (Kernels::zeros(n), Kernels::zeros(n));
                    runs.kernels(&theta, &mut a).unwrap();
                    points.kernels(&theta, &mut b).unwrap();
                    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&a.alpha), bits(&b.alpha), "N = {n}, θ = {theta:?}");
                    assert_eq!(bits(&a.beta), bits(&b.beta), "N = {n}, θ = {theta:?}");
                    per_row.kernels(&theta, &mut b).unwrap();
                    assert_eq!(bits(&a.alpha), bits(&b.alpha), "N = {n}, θ = {theta:?}");
                    assert_eq!(bits(&a.beta), bits(&b.beta), "N = {n}, θ = {theta:?}");
                    // The march with AVX gives the bits of the march on baseline registers.
                    points
                        .kernels_with(&theta, &mut b, Lanes::Portable)
                        .unwrap();
                    assert_eq!(bits(&a.alpha), bits(&b.alpha), "N = {n}, θ = {theta:?}");
                    assert_eq!(bits(&a.beta), bits(&b.beta), "N = {n}, θ = {theta:?}");
                }
            }
        }
    }
}
