//! The march of one kernel row along its characteristics (see the module above for the
//! geometry).
//!
//! No rule of the march depends on the values, so each row compiles its two passes once per
//! solve ([`PassPlan`]): runs of regular points, each entry one grid row along its
//! characteristic from one stencil with the point system's inverse shared, and the other
//! points (near ξ = 0, the diagonal and the jump and kink lines) with their rules as linear
//! forms over the row's values. The sweeps between the two directions only evaluate them.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::system::System;

/// Largest grid the solver accepts (memory is (n + m)·m·(N+1)(N+2)/2 values, twice, and the
/// compiled passes, O(N) points of them).
pub const MAX_N: usize = 8192;

/// Relative change below which the sweeps between the two directions of a row stop.
const SWEEP_TOLERANCE: f64 = 1e-14;

/// Most sweeps of one row before [`Error::NotConverged`].
const MAX_SWEEPS: usize = 400;

/// Distance (in ξ) within which a point counts as lying on a jump line (it then takes the
/// limit from the diagonal's side).
const ON_LINE: f64 = 1e-11;

/// A foot whose side of its entry's own jump line has fewer nodes than this on its row (near
/// the corner where the line leaves) starts its step on the boundary its characteristic comes
/// from instead.
const SHORT: isize = 3;

/// Index of grid point (x_k, ξ_j), j ≤ k, in a packed triangle.
#[inline]
fn tri(k: usize, j: usize) -> usize {
    k * (k + 1) / 2 + j
}

/// The kernels of an n + m system on the triangle grid x_k = k/N, ξ_j = j/N, j ≤ k, each
/// entry packed row by row (row k holds ξ_0..ξ_k).
#[derive(Debug, Clone)]
pub struct NmKernels {
    n: usize,
    m: usize,
    intervals: usize,
    /// K_iℓ at index i·n + ℓ.
    k: Vec<Vec<f64>>,
    /// L_ij at index i·m + j.
    l: Vec<Vec<f64>>,
}

impl NmKernels {
    /// n (columns of K).
    pub fn n(&self) -> usize {
        self.n
    }

    /// m (rows of K and L).
    pub fn m(&self) -> usize {
        self.m
    }

    /// N, the intervals of the grid.
    pub fn intervals(&self) -> usize {
        self.intervals
    }

    /// K_iℓ on the packed triangle (indices from 0).
    pub fn k(&self, i: usize, l: usize) -> &[f64] {
        &self.k[i * self.n + l]
    }

    /// L_ij on the packed triangle (indices from 0).
    pub fn l(&self, i: usize, j: usize) -> &[f64] {
        &self.l[i * self.m + j]
    }

    /// K_iℓ(x_k, ξ_j).
    pub fn k_at(&self, i: usize, l: usize, k: usize, j: usize) -> f64 {
        self.k(i, l)[tri(k, j)]
    }

    /// L_ij(x_k, ξ_j').
    pub fn l_at(&self, i: usize, j: usize, k: usize, jj: usize) -> f64 {
        self.l(i, j)[tri(k, jj)]
    }

    /// The gains K_iℓ(1, ξ_0..ξ_N).
    pub fn k_row(&self, i: usize, l: usize) -> &[f64] {
        let nn = self.intervals;
        &self.k(i, l)[tri(nn, 0)..]
    }

    /// The gains L_ij(1, ξ_0..ξ_N).
    pub fn l_row(&self, i: usize, j: usize) -> &[f64] {
        let nn = self.intervals;
        &self.l(i, j)[tri(nn, 0)..]
    }

    /// The gains, the row x = 1 of every entry.
    pub fn gains(&self) -> Gains {
        let (n, m) = (self.n, self.m);
        Gains {
            n,
            m,
            intervals: self.intervals,
            k: (0..m * n)
                .map(|e| self.k_row(e / n, e % n).to_vec())
                .collect(),
            l: (0..m * m)
                .map(|e| self.l_row(e / m, e % m).to_vec())
                .collect(),
        }
    }

    /// Row k (ξ_0..ξ_k) of a packed triangle.
    pub fn triangle_row(tri_values: &[f64], k: usize) -> &[f64] {
        &tri_values[tri(k, 0)..tri(k, k) + 1]
    }
}

/// The gains K_iℓ(1, ξ_k), L_ij(1, ξ_k) of a feedback on the grid ξ_k = k/N: the row x = 1
/// of the kernels, from the solver ([`NmKernels::gains`]) or from an operator.
#[derive(Debug, Clone, PartialEq)]
pub struct Gains {
    /// n (columns of K).
    pub n: usize,
    /// m (rows of K and L).
    pub m: usize,
    /// N, the intervals of the grid.
    pub intervals: usize,
    /// K_iℓ(1, ξ_0..ξ_N) at index i·n + ℓ.
    pub k: Vec<Vec<f64>>,
    /// L_ij(1, ξ_0..ξ_N) at index i·m + j.
    pub l: Vec<Vec<f64>>,
}

impl Gains {
    /// All gains zero.
    pub fn zeros(n: usize, m: usize, intervals: usize) -> Self {
        Gains {
            n,
            m,
            intervals,
            k: vec![vec![0.0; intervals + 1]; m * n],
            l: vec![vec![0.0; intervals + 1]; m * m],
        }
    }

    /// The rows K_11, …, K_mn, L_11, …, L_mm one after the other.
    pub fn rows(&self) -> impl Iterator<Item = &Vec<f64>> {
        self.k.iter().chain(&self.l)
    }

    /// The rows, mutable, in the order of [`Self::rows`].
    pub fn rows_mut(&mut self) -> impl Iterator<Item = &mut Vec<f64>> {
        self.k.iter_mut().chain(&mut self.l)
    }

    /// [`Error::NonFinite`] naming the first gain that is not finite.
    pub fn check_finite(&self) -> Result<()> {
        for (name, rows, cols) in [("K", &self.k, self.n), ("L", &self.l, self.m)] {
            for (idx, row) in rows.iter().enumerate() {
                if let Some(p) = row.iter().position(|g| !g.is_finite()) {
                    return Err(Error::NonFinite {
                        what: format!("gain {name}_{}{}(1, ξ)", idx / cols + 1, idx % cols + 1),
                        detail: format!(" at ξ = {}", p as f64 / self.intervals as f64),
                    });
                }
            }
        }
        Ok(())
    }
}

/// Extra data of a kernel problem beside the system's: a forcing of each entry's equation and
/// offsets of its boundary data. Used to march manufactured solutions; the kernels of a system
/// have none.
pub(crate) trait Forcing: Sync {
    /// F_e(x, ξ), added to the right-hand side of entry e of row i.
    fn source(&self, i: usize, e: usize, x: f64, xi: f64) -> f64;
    /// Added to the diagonal data of entry e of row i at x.
    fn diagonal(&self, i: usize, e: usize, x: f64) -> f64;
    /// Added to the condition on ξ = 0 of entry e of row i at x.
    fn origin(&self, i: usize, e: usize, x: f64) -> f64;
    /// Added to the free value on x = 1 of entry e of row i at ξ.
    fn at_one(&self, i: usize, e: usize, xi: f64) -> f64;
}

/// Which kernels: the free values of L_ij (j < i) decide the target system's coupling G.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Design {
    /// L_ij(1, ξ) = l_ij(ξ), the system's free values (default 0): the target reaches zero
    /// at t_F = max_ℓ 1/λ_ℓ + Σ_j 1/μ_j.
    #[default]
    Classical,
    /// L_ij (j < i) meets the condition on ξ = 0 below the characteristic through (1, 1),
    /// so G_ij(x) = 0 for x ≥ 1 − μ_i/μ_j: the target reaches zero at 1/μ_m and the plant at
    /// t_min = max_ℓ 1/λ_ℓ + 1/μ_m. The free values are then outputs, not inputs.
    MinimumTime,
}

/// The numerical kernel solver of an n + m system on N intervals.
#[derive(Debug, Clone)]
pub struct KernelSolver {
    system: System,
    intervals: usize,
    design: Design,
    fast_path: bool,
}

impl KernelSolver {
    /// A solver on N intervals, 2 ≤ N ≤ [`MAX_N`].
    pub fn new(system: &System, intervals: usize) -> Result<Self> {
        if !(2..=MAX_N).contains(&intervals) {
            return Err(Error::InvalidParameter {
                name: "n".into(),
                value: intervals as f64,
                reason: format!("the kernel grid needs 2 ≤ n ≤ {MAX_N} intervals"),
            });
        }
        // A row's values are addressed by 32-bit slots: 2 (n + m) values per grid point.
        let points = (intervals + 1) * (intervals + 2) / 2;
        let p = system.n() + system.m();
        if p > 64 || 2 * p * points + p + 1 > u32::MAX as usize {
            return Err(Error::InvalidParameter {
                name: "n".into(),
                value: intervals as f64,
                reason: format!(
                    "the kernels of n + m = {p} states on {intervals} intervals are too large for the solver"
                ),
            });
        }
        Ok(KernelSolver {
            system: system.clone(),
            intervals,
            design: Design::Classical,
            fast_path: true,
        })
    }

    /// The same solver for the kernels of `design`.
    pub fn with_design(mut self, design: Design) -> Self {
        self.design = design;
        self
    }

    /// The same solver with every grid point compiled on its own (no regular fast path):
    /// the reference the fast path is tested against.
    #[cfg(test)]
    pub(crate) fn without_fast_path(mut self) -> Self {
        self.fast_path = false;
        self
    }

    /// The design solved for.
    pub fn design(&self) -> Design {
        self.design
    }

    /// N.
    pub fn intervals(&self) -> usize {
        self.intervals
    }

    /// The system.
    pub fn system(&self) -> &System {
        &self.system
    }

    /// Solve every row of (K, L).
    pub fn solve(&self) -> Result<NmKernels> {
        self.solve_with(None)
    }

    pub(crate) fn solve_with(&self, forcing: Option<&dyn Forcing>) -> Result<NmKernels> {
        let (n, m) = (self.system.n(), self.system.m());
        let mut k = Vec::with_capacity(m * n);
        let mut l = Vec::with_capacity(m * m);
        // The rows are independent systems: one task each.
        let rows: Vec<Vec<Vec<f64>>> = (0..m)
            .into_par_iter()
            .map(|i| {
                Row::new(
                    &self.system,
                    self.intervals,
                    i,
                    forcing,
                    self.design,
                    self.fast_path,
                )
                .solve()
            })
            .collect::<Result<_>>()?;
        for mut w in rows {
            let lw = w.split_off(n);
            k.extend(w);
            l.extend(lw);
        }
        for (name, values) in [("K", &k), ("L", &l)] {
            // v·0 is NaN exactly when v is not finite; four lanes so that the sums vectorise.
            let mut lanes = [0.0f64; 4];
            for chunk in values.iter().flat_map(|v| v.chunks(4)) {
                for (l, v) in lanes.iter_mut().zip(chunk) {
                    *l += v * 0.0;
                }
            }
            if lanes.iter().any(|l| l.is_nan()) {
                return Err(Error::NonFinite {
                    what: format!("kernel {name}"),
                    detail: String::new(),
                });
            }
        }
        Ok(NmKernels {
            n,
            m,
            intervals: self.intervals,
            k,
            l,
        })
    }
}
/// A term of a linear form over a row's values: `coefficient · values[slot]`.
type Term = (u32, f64);

/// How an entry of the current group is found at a grid point. The known part of its equation
/// is a linear form over the row's values, pushed to the plan's terms beside the rule.
#[derive(Debug, Clone, Copy)]
enum Rule {
    /// A known value (diagonal data, free value on x = 1): w_e = form.
    Fixed,
    /// The condition on ξ = 0: w_e − Σ_ℓ c_ℓ K_iℓ = form.
    Origin,
    /// Along the characteristic, w_e(P) − c S_e(P) = form with c = dx (1 − ω0)/μ_i, the form
    /// being w(F) + (dx ω0/μ_i) S(F) (trapezoidal rule from the foot F).
    Char { c: f64 },
}

/// A line ξ = c0 + c1 x (x ≥ x0) across which entry `entry` has a kink (it is continuous):
/// [∂ξ w] = per_jump · J_line(x0) · growth[k] at row k, upper minus lower.
struct KinkLine {
    c0: f64,
    c1: f64,
    entry: usize,
    /// The jump line whose end on ξ = 0 starts this kink.
    line: usize,
    x0: f64,
    per_jump: f64,
    growth: Vec<f64>,
}

/// The weights of the quadratic through (0, v0), (1, v1), (2, v2) at u.
#[inline]
fn quadratic_weights(u: f64) -> [f64; 3] {
    [
        0.5 * (u - 1.0) * (u - 2.0),
        -u * (u - 2.0),
        0.5 * u * (u - 1.0),
    ]
}

/// The nodes and weights of the interpolation (or extrapolation) at t (grid units) along
/// ξ = 0 from the nodes (last − 2, 0), (last − 1, 0), (last, 0) (fewer where last < 2).
fn along_origin(last: usize, t: f64) -> ([usize; 3], [f64; 3], usize) {
    match last {
        0 => ([0; 3], [1.0, 0.0, 0.0], 1),
        1 => ([0, 1, 0], [1.0 - t, t, 0.0], 2),
        _ => (
            [last - 2, last - 1, last],
            quadratic_weights(t - (last - 2) as f64),
            3,
        ),
    }
}

/// A line ξ = c0 + c1 x along which entry `owner` jumps (a characteristic of that entry).
/// The jump (upper, diagonal side, minus lower limit) at grid row x_k is J0 · profile[k]; J0
/// is a value of the row (fixed by the data, or recomputed from the solution).
struct JumpLine {
    c0: f64,
    c1: f64,
    owner: usize,
    profile: Vec<f64>,
    /// J0 from the data, or, for a minimum-time line (whose two sides meet at ξ = 0 with
    /// values the march computes), the linear form of the values that gives it.
    j0: f64,
    from_solution: Option<Vec<Term>>,
}

/// One pass over the triangle compiled into the order it runs: runs of regular points (every
/// entry of the group one grid row along its characteristic, away from boundaries and lines)
/// and the other points with their rules as linear forms and the inverse of their system.
#[derive(Default)]
struct PassPlan {
    forward: bool,
    items: Vec<Item>,
    /// The groups met (entries solved for together) and, for constant coefficients, the
    /// inverse of the regular point system I − (dx/2μ_i) A_GG of each.
    groups: Vec<Group>,
    /// Per entry: the first node of the regular stencil relative to ξ_j, and its weights;
    /// then the same one node lower (taken by half-way feet that round down).
    template: Vec<[(isize, [f64; 3]); 2]>,
    /// The other points.
    nodes: Vec<PlanNode>,
    terms: Vec<Term>,
    /// End of each group entry's terms, per point (in the order of `nodes`).
    row_ends: Vec<u32>,
    inverses: Vec<f64>,
    /// The last point systems compiled, with where their inverses start.
    recent_systems: Vec<(Vec<f64>, u32)>,
}

struct Group {
    mask: u64,
    entries: Vec<usize>,
    in_group: Vec<bool>,
    inverse: Vec<f64>,
    /// For constant coefficients, row r: the coefficients A_ef of the entries f outside the
    /// group in the right-hand side of entry e = entries[r] (zero inside).
    outside: Vec<f64>,
}

#[derive(Clone, Copy)]
enum Item {
    /// Regular points (k, j) for j in j0..j1, all with group `group`; the entries whose bit
    /// is set in `variant` take their second stencil.
    Run {
        k: u32,
        j0: u32,
        j1: u32,
        group: u16,
        variant: u64,
    },
    /// `nodes[index]`.
    Node(u32),
}

struct PlanNode {
    k: u32,
    j: u32,
    group: u16,
    /// Index of the first of its terms, of its row ends and of its inverse.
    terms: u32,
    row_ends: u32,
    inverse: u32,
}

/// Half-width (grid cells) of the band around a line within which points are compiled one by
/// one rather than as regular points. A foot's stencil spans 1.5 cells on either side of it
/// and the march corrects for lines within a further cell, so 2.5 would do.
const BAND: f64 = 3.0;

/// How far (grid cells) a regular foot stays from the ends of its row: the stencil's first
/// node is at least 0.5 cells below the foot, its last 1.5 cells above it.
const END_BAND: (f64, f64) = (1.0, 2.0);

/// How many of the last distinct point systems a pass's compilation keeps to share inverses.
const RECENT_SYSTEMS: usize = 8;
/// One row i of (K, L): its p = n + m entries e (K_iℓ for e = ℓ < n, L_ij for e = n + j).
struct Row<'a> {
    system: &'a System,
    forcing: Option<&'a dyn Forcing>,
    i: usize,
    n: usize,
    p: usize,
    nn: usize,
    h: f64,
    /// μ_i, the coefficient of ∂x in every entry's equation.
    a: f64,
    /// dξ/dx of each entry's characteristic.
    slope: Vec<f64>,
    /// Entries marched from x = 1 (L_ij, j < i).
    backward: Vec<bool>,
    /// Whether those entries meet the ξ = 0 condition below their line ([`Design::MinimumTime`]).
    minimum_time: bool,
    /// The lines along which an entry jumps.
    lines: Vec<JumpLine>,
    /// The lines along which an entry fed from ξ = 0 has a kink: the characteristics leaving
    /// the points where a jump line of an entry marched from x = 1 meets ξ = 0.
    kinks: Vec<KinkLine>,
    /// The jump line of each entry's own values (L_ij, j ≠ i).
    own_line: Vec<Option<(f64, f64)>>,
    /// Â(ξ_j) (p×p each; one matrix when the couplings are constant): row e holds the
    /// coefficients of entry e's right-hand side.
    a_hat: Vec<f64>,
    a_constant: bool,
    /// d_i(x_k) = σ⁻⁻_ii(x_k).
    d: Vec<f64>,
    /// The ξ = 0 condition's coefficients c_jℓ = λ_ℓ (Q0)_ℓj / μ_j (m×n).
    origin_c: Vec<f64>,
    /// A = Â − d_i I when the coefficients are constant (p×p, row e: entry e's right-hand
    /// side).
    a_full: Vec<f64>,
    /// The forcing F_e at every grid point (index t·p + e), when there is one.
    forcing_table: Option<Vec<f64>>,
    /// Whether regular points take the fast path (else every point is compiled on its own).
    fast_path: bool,
    /// Grid points of the triangle.
    len: usize,
    /// The values: w_e on the triangle at 2e·len, S_e = (A w)_e + F_e (its right-hand side)
    /// at (2e + 1)·len; after them `one` holds 1 (the slot of constants) and `one + 1 + q`
    /// the J0 of jump line q.
    one: usize,
    values: Vec<f64>,
}

impl<'a> Row<'a> {
    fn new(
        system: &'a System,
        nn: usize,
        i: usize,
        forcing: Option<&'a dyn Forcing>,
        design: Design,
        fast_path: bool,
    ) -> Self {
        let (n, m) = (system.n(), system.m());
        let p = n + m;
        let (lambda, mu) = (system.lambda(), system.mu());
        let a = mu[i];
        let slope: Vec<f64> = (0..p)
            .map(|e| if e < n { -lambda[e] / a } else { mu[e - n] / a })
            .collect();
        let backward = (0..p).map(|e| e >= n && e - n < i).collect();
        let own_line: Vec<Option<(f64, f64)>> = (0..p)
            .map(|e| {
                let j = e.checked_sub(n)?;
                let s = mu[j] / a;
                match j.cmp(&i) {
                    std::cmp::Ordering::Greater => Some((0.0, s)),
                    std::cmp::Ordering::Less => Some((1.0 - s, s)),
                    std::cmp::Ordering::Equal => None,
                }
            })
            .collect();
        let h = 1.0 / nn as f64;
        let a_constant = system.is_constant() && forcing.is_none();
        let columns = if a_constant { 1 } else { nn + 1 };
        let mut a_hat = vec![0.0; columns * p * p];
        for c in 0..columns {
            let xi = c as f64 * h;
            let (pp, pm) = (system.sigma_pp().eval(xi), system.sigma_pm().eval(xi));
            let (mp, mm) = (system.sigma_mp().eval(xi), system.sigma_mm().eval(xi));
            let block = &mut a_hat[c * p * p..(c + 1) * p * p];
            for e in 0..p {
                for f in 0..p {
                    // Entry e's right-hand side: (K Σ⁺⁺ + L Σ⁻⁺)_{iℓ} for e = ℓ < n,
                    // (K Σ⁺⁻ + L Σ⁻⁻)_{ij} for e = n + j.
                    block[e * p + f] = match (e < n, f < n) {
                        (true, true) => pp[f * n + e],
                        (true, false) => mp[(f - n) * n + e],
                        (false, true) => pm[f * m + (e - n)],
                        (false, false) => mm[(f - n) * m + (e - n)],
                    };
                }
            }
        }
        let d = (0..=nn)
            .map(|k| system.sigma_mm().at(i, i, k as f64 * h))
            .collect();
        let q0 = system.q0();
        let mut origin_c = vec![0.0; m * n];
        for j in 0..m {
            for l in 0..n {
                origin_c[j * n + l] = lambda[l] * q0[l * m + j] / mu[j];
            }
        }
        let len = tri(nn, nn) + 1;
        let forcing_table = forcing.map(|f| {
            let mut table = vec![0.0; len * p];
            for k in 0..=nn {
                for j in 0..=k {
                    for e in 0..p {
                        table[tri(k, j) * p + e] = f.source(i, e, k as f64 * h, j as f64 * h);
                    }
                }
            }
            table
        });
        let mut row = Row {
            system,
            forcing,
            i,
            n,
            p,
            nn,
            h,
            a,
            slope,
            backward,
            minimum_time: design == Design::MinimumTime,
            lines: Vec::new(),
            kinks: Vec::new(),
            own_line,
            a_hat,
            a_constant,
            d,
            origin_c,
            a_full: Vec::new(),
            forcing_table,
            fast_path,
            len,
            one: 2 * p * len,
            values: Vec::new(),
        };
        row.lines = (0..p)
            .filter_map(|e| Some((e, row.own_line[e]?)))
            .map(|(e, c)| row.jump_line(e, c))
            .collect();
        row.kinks = row.kink_lines();
        if a_constant {
            row.a_full = (0..p * p)
                .map(|q| row.coefficient(0, 0, q / p, q % p))
                .collect();
        }
        row.values = vec![0.0; row.one + 1 + row.lines.len()];
        row.values[row.one] = 1.0;
        for q in 0..row.lines.len() {
            row.values[row.one + 1 + q] = row.lines[q].j0;
        }
        row
    }

    #[inline]
    fn w_slot(&self, e: usize, t: usize) -> u32 {
        (2 * e * self.len + t) as u32
    }

    #[inline]
    fn s_slot(&self, e: usize, t: usize) -> u32 {
        ((2 * e + 1) * self.len + t) as u32
    }

    #[inline]
    fn jump_slot(&self, q: usize) -> u32 {
        (self.one + 1 + q) as u32
    }

    /// Push a constant to a form.
    #[inline]
    fn push_const(&self, out: &mut Vec<Term>, v: f64) {
        if v != 0.0 {
            out.push((self.one as u32, v));
        }
    }

    fn kink_lines(&self) -> Vec<KinkLine> {
        let (n, h, nn) = (self.n, self.h, self.nn);
        let mm = self.system.sigma_mm();
        let mut kinks = Vec::new();
        for (b, line) in self.lines.iter().enumerate() {
            if !self.backward[line.owner] {
                continue;
            }
            let x0 = -line.c0 / line.c1;
            let s_b = self.slope[line.owner];
            for f in n..self.p {
                let fed_from_origin = !self.backward[f]
                    || (self.minimum_time
                        && f != line.owner
                        && x0 >= -self.own_line[f].map_or(0.0, |c| c.0 / c.1));
                if !fed_from_origin {
                    continue;
                }
                let jf = f - n;
                let mut d_per_jump = 0.0;
                for l in 0..n {
                    let kappa =
                        self.a_hat_at(l, line.owner, 0.0) / (self.a * (self.slope[l] - s_b));
                    d_per_jump += self.origin_c[jf * n + l] * (-s_b * kappa);
                }
                let s_f = self.slope[f];
                let rate =
                    |x: f64| (mm.at(jf, jf, s_f * (x - x0)) - mm.at(self.i, self.i, x)) / self.a;
                let mut growth = vec![0.0; nn + 1];
                let mut integral = 0.0;
                let mut previous = x0;
                for (k, g) in growth.iter_mut().enumerate() {
                    let x = k as f64 * h;
                    if x <= x0 {
                        continue;
                    }
                    let mid = 0.5 * (previous + x);
                    integral += (x - previous) / 6.0 * (rate(previous) + 4.0 * rate(mid) + rate(x));
                    previous = x;
                    *g = integral.exp();
                }
                kinks.push(KinkLine {
                    c0: -s_f * x0,
                    c1: s_f,
                    entry: f,
                    line: b,
                    x0,
                    per_jump: -d_per_jump / s_f,
                    growth,
                });
            }
        }
        kinks
    }

    /// The jump line of entry e (an L_ij, j ≠ i) with its jump J = upper − lower limit at each
    /// grid row. The other entries are continuous across the line, so μ_i dJ/dx =
    /// (σ⁻⁻_jj(ξ) − σ⁻⁻_ii(x)) J along it, from the mismatch of the data at the line's end:
    /// the diagonal's value against the ξ = 0 condition at the origin (j > i), against the free
    /// value at (1, 1) (j < i).
    /// The jump line of entry e (an L_ij, j ≠ i) with its jump J = upper − lower limit at each
    /// grid row. The other entries are continuous across the line, so μ_i dJ/dx =
    /// (σ⁻⁻_jj(ξ) − σ⁻⁻_ii(x)) J along it, from the mismatch of the data at the line's end:
    /// the diagonal's value against the ξ = 0 condition at the origin (j > i), against the free
    /// value at (1, 1) (j < i). A minimum-time line (j < i) starts where it meets ξ = 0, at
    /// x0 = 1 − μ_i/μ_j, from the diagonal side's value there (extrapolated along ξ = 0 from
    /// below x0) against the ξ = 0 condition on K(x0, 0) (interpolated): a linear form of the
    /// solution, recomputed after every pass from x = 1.
    fn jump_line(&self, e: usize, c: (f64, f64)) -> JumpLine {
        let (n, i, nn, h) = (self.n, self.i, self.nn, self.h);
        let j = e - n;
        let mm = self.system.sigma_mm();
        let rate = |x: f64| (mm.at(j, j, c.0 + c.1 * x) - mm.at(i, i, x)) / self.a;
        // ∫ rate over each row interval by Simpson's rule on four sub-intervals.
        let mut integral = vec![0.0; nn + 1];
        for k in 1..=nn {
            let (x0, hh) = ((k - 1) as f64 * h, h / 4.0);
            let f: Vec<f64> = (0..5).map(|q| rate(x0 + q as f64 * hh)).collect();
            let step = hh / 3.0 * (f[0] + 4.0 * f[1] + 2.0 * f[2] + 4.0 * f[3] + f[4]);
            integral[k] = integral[k - 1] + step;
        }
        let (j0, profile, from_solution) = if j < i && self.minimum_time {
            let x0 = -c.0 / c.1;
            let mut form = Vec::new();
            // Diagonal side: the nodes (k, 0) with x_k ≤ x0, the last three.
            let last = ((x0 + ON_LINE) / h).floor() as usize;
            let (nodes, weights, len) = along_origin(last.min(nn), x0 / h);
            for q in 0..len {
                form.push((self.w_slot(e, tri(nodes[q], 0)), weights[q]));
            }
            let offset = self.forcing.map_or(0.0, |f| f.origin(i, e, x0));
            self.push_const(&mut form, -offset);
            let k0 = ((x0 / h).round() as usize).clamp(1, nn - 1) - 1;
            let (nodes, weights, len) = along_origin(k0 + 2, x0 / h);
            for l in 0..n {
                let c_l = self.origin_c[j * n + l];
                for q in 0..len {
                    form.push((self.w_slot(l, tri(nodes[q], 0)), -c_l * weights[q]));
                }
            }
            let t = (x0 / h).clamp(0.0, nn as f64);
            let k0 = (t.floor() as usize).min(nn - 1);
            let i0 = integral[k0] + (t - k0 as f64) * (integral[k0 + 1] - integral[k0]);
            let profile = integral.iter().map(|g| (g - i0).exp()).collect();
            (0.0, profile, Some(form))
        } else if j > i {
            let mut origin = self.forcing.map_or(0.0, |f| f.origin(i, e, 0.0));
            for l in 0..n {
                origin += self.origin_c[j * n + l] * self.diagonal(l, 0.0);
            }
            let j0 = self.diagonal(e, 0.0) - origin;
            (j0, integral.iter().map(|g| g.exp()).collect(), None)
        } else {
            let free = self.system.free().at(i, j, 1.0)
                + self.forcing.map_or(0.0, |f| f.at_one(i, e, 1.0));
            let j1 = self.diagonal(e, 1.0) - free;
            let profile = integral.iter().map(|g| (g - integral[nn]).exp()).collect();
            (j1, profile, None)
        };
        JumpLine {
            c0: c.0,
            c1: c.1,
            owner: e,
            profile,
            j0,
            from_solution,
        }
    }

    /// The J0 of the minimum-time lines from the current values.
    fn refresh_jumps(&mut self) {
        for q in 0..self.lines.len() {
            if let Some(form) = &self.lines[q].from_solution {
                let j0 = evaluate(form, &self.values);
                let slot = self.jump_slot(q) as usize;
                self.values[slot] = j0;
            }
        }
    }

    /// The diagonal data of entry e at x (not for L_ii).
    fn diagonal(&self, e: usize, x: f64) -> f64 {
        let (i, n) = (self.i, self.n);
        let (lambda, mu) = (self.system.lambda(), self.system.mu());
        let value = if e < n {
            -self.system.sigma_mp().at(i, e, x) / (lambda[e] + mu[i])
        } else {
            let j = e - n;
            -self.system.sigma_mm().at(i, j, x) / (mu[i] - mu[j])
        };
        value + self.forcing.map_or(0.0, |f| f.diagonal(i, e, x))
    }

    /// Whether (x, ξ) lies on the diagonal's side of jump line `c` (or on it).
    #[inline]
    fn upper(&self, c: (f64, f64), x: f64, xi: f64) -> bool {
        xi - c.0 - c.1 * x >= -ON_LINE
    }

    /// Nodes lo..=hi of grid row r on the same side as ξ of each of `lines` (empty: lo > hi).
    fn segment<'l>(
        &self,
        r: usize,
        xi: f64,
        lines: impl IntoIterator<Item = &'l (f64, f64)>,
    ) -> (isize, isize) {
        let (mut lo, mut hi) = (0isize, r as isize);
        let x = r as f64 * self.h;
        for &c in lines {
            let xc = c.0 + c.1 * x;
            let first_upper = ceil_nonnegative((xc - ON_LINE) / self.h);
            if self.upper(c, x, xi) {
                lo = lo.max(first_upper);
            } else {
                hi = hi.min(first_upper - 1);
            }
        }
        (lo, hi)
    }

    /// Push `sw` times the value and `ss` times the right-hand side of entry e at (x_r, ξ),
    /// interpolated on row r from nodes on ξ's side of the entry's own jump line. Across the
    /// other lines the entry is continuous with a known kink and its right-hand side jumps by
    /// a known amount: both are taken out of the nodes' values before the (quadratic)
    /// interpolation and put back at ξ (terms in the lines' J0).
    fn foot(&self, e: usize, r: usize, xi: f64, sw: f64, ss: f64, out: &mut Vec<Term>) {
        let base = tri(r, 0);
        let t = xi / self.h;
        let (lo, hi) = match self.own_line[e] {
            None => (0, r as isize),
            Some(c) => match self.segment(r, xi, std::iter::once(&c)) {
                (lo, hi) if lo > hi => (0, r as isize),
                side => side,
            },
        };
        let stencil: &[usize] = &match hi - lo {
            0 => [lo as usize; 3],
            1 => [lo as usize, hi as usize, hi as usize],
            _ => {
                let j0 = ((t + 0.5) as isize - 1).clamp(lo, hi - 2) as usize;
                [j0, j0 + 1, j0 + 2]
            }
        };
        let len = ((hi - lo + 1) as usize).min(3);
        let u = t - stencil[0] as f64;
        let weights = match len {
            1 => [1.0, 0.0, 0.0],
            2 => [1.0 - u, u, 0.0],
            _ => quadratic_weights(u),
        };
        for q in 0..len {
            out.push((self.w_slot(e, base + stencil[q]), sw * weights[q]));
            out.push((self.s_slot(e, base + stencil[q]), ss * weights[q]));
        }
        let x = r as f64 * self.h;
        let (span_lo, span_hi) = (stencil[0] as f64 * self.h, stencil[len - 1] as f64 * self.h);
        let (lo_c, hi_c) = (span_lo.min(xi), span_hi.max(xi));
        for (q_line, line) in self.lines.iter().enumerate() {
            if line.owner == e {
                continue;
            }
            let xc = line.c0 + line.c1 * x;
            if xc < lo_c - self.h || xc > hi_c + self.h {
                continue;
            }
            let a_fe = self.a_hat_at(e, line.owner, xc);
            // Per unit J0: the jump of the right-hand side and the kink of the value.
            let s_jump = a_fe * line.profile[r];
            let kink = s_jump / (self.a * (self.slope[e] - self.slope[line.owner]));
            let c = (line.c0, line.c1);
            let mut coefficient = 0.0;
            for q in 0..len {
                let xq = stencil[q] as f64 * self.h;
                if self.upper(c, x, xq) {
                    coefficient -= weights[q] * (sw * kink * (xq - xc) + ss * s_jump);
                }
            }
            if self.upper(c, x, xi) {
                coefficient += sw * kink * (xi - xc) + ss * s_jump;
            }
            if coefficient != 0.0 {
                out.push((self.jump_slot(q_line), coefficient));
            }
        }
        for kl in &self.kinks {
            if kl.entry != e || x <= kl.x0 {
                continue;
            }
            let xc = kl.c0 + kl.c1 * x;
            if xc < lo_c - self.h || xc > hi_c + self.h {
                continue;
            }
            let kink = kl.per_jump * self.profile_at(kl.line, kl.x0) * kl.growth[r];
            let c = (kl.c0, kl.c1);
            let mut coefficient = 0.0;
            for q in 0..len {
                let xq = stencil[q] as f64 * self.h;
                if self.upper(c, x, xq) {
                    coefficient -= weights[q] * sw * kink * (xq - xc);
                }
            }
            if self.upper(c, x, xi) {
                coefficient += sw * kink * (xi - xc);
            }
            if coefficient != 0.0 {
                out.push((self.jump_slot(kl.line), coefficient));
            }
        }
    }

    /// The jump profile of line `q` at x, interpolated between grid rows.
    fn profile_at(&self, q: usize, x: f64) -> f64 {
        let profile = &self.lines[q].profile;
        let t = (x / self.h).clamp(0.0, self.nn as f64);
        let k0 = (t as usize).min(self.nn - 1);
        profile[k0] + (t - k0 as f64) * (profile[k0 + 1] - profile[k0])
    }

    /// Â(ξ)_{fe}, the coefficient of entry e in entry f's right-hand side, at any ξ.
    fn a_hat_at(&self, f: usize, e: usize, xi: f64) -> f64 {
        let p = self.p;
        if self.a_constant {
            return self.a_hat[f * p + e];
        }
        let (n, sys) = (self.n, self.system);
        match (f < n, e < n) {
            (true, true) => sys.sigma_pp().at(e, f, xi),
            (true, false) => sys.sigma_mp().at(e - n, f, xi),
            (false, true) => sys.sigma_pm().at(e, f - n, xi),
            (false, false) => sys.sigma_mm().at(e - n, f - n, xi),
        }
    }

    /// Whether the foot of entry e on row r at ξ has fewer than [`SHORT`] nodes on its side of
    /// the entry's own jump line (the step then starts on the boundary the side is fed from).
    fn short_side(&self, e: usize, r: usize, xi: f64) -> bool {
        match self.own_line[e] {
            None => false,
            Some(c) => {
                let (lo, hi) = self.segment(r, xi, std::iter::once(&c));
                hi - lo + 1 < SHORT
            }
        }
    }

    /// A step of entry e to (x, ξ) from the diagonal, where its characteristic leaves it at
    /// x_s = (ξ − s x)/(1 − s); the right-hand side there interpolated along the diagonal.
    fn step_from_diagonal(&self, e: usize, x: f64, xi: f64, out: &mut Vec<Term>) -> Rule {
        let s = self.slope[e];
        let xs = (xi - s * x) / (1.0 - s);
        let t = (xs / self.h).clamp(0.0, self.nn as f64);
        let k0 = (t.floor() as usize).min(self.nn - 1);
        let u = t - k0 as f64;
        let (d0, d1) = (tri(k0, k0), tri(k0 + 1, k0 + 1));
        let dx = x - xs;
        let omega0 = self.foot_weight(xs, xs, x, xi);
        let ss = dx * omega0 / self.a;
        self.push_const(out, self.diagonal(e, xs));
        out.push((self.s_slot(e, d0), ss * (1.0 - u)));
        out.push((self.s_slot(e, d1), ss * u));
        Rule::Char {
            c: dx * (1.0 - omega0) / self.a,
        }
    }

    /// A step of entry e (an L_ij, j ≥ i) to (x, ξ) from ξ = 0, where its characteristic
    /// leaves it at x_s = x − ξ/s: the value from the condition there on K(x_s, 0), K and
    /// the right-hand side interpolated along ξ = 0 (rows up to k, whose ξ = 0 point is done).
    fn step_from_origin(&self, e: usize, x: f64, xi: f64, out: &mut Vec<Term>) -> Rule {
        let (n, h) = (self.n, self.h);
        let xs = x - xi / self.slope[e];
        let t = (xs / h).max(0.0);
        let k0 = (t.floor() as usize).min(self.nn - 1);
        let u = t - k0 as f64;
        let (o0, o1) = (tri(k0, 0), tri(k0 + 1, 0));
        let dx = x - xs;
        let omega0 = self.foot_weight(xs, 0.0, x, xi);
        let ss = dx * omega0 / self.a;
        let jj = e - n;
        self.push_const(out, self.forcing.map_or(0.0, |f| f.origin(self.i, e, xs)));
        for l in 0..n {
            let c_l = self.origin_c[jj * n + l];
            out.push((self.w_slot(l, o0), c_l * (1.0 - u)));
            out.push((self.w_slot(l, o1), c_l * u));
        }
        out.push((self.s_slot(e, o0), ss * (1.0 - u)));
        out.push((self.s_slot(e, o1), ss * u));
        Rule::Char {
            c: dx * (1.0 - omega0) / self.a,
        }
    }

    /// The weight ω0 of the foot's end of a step from (xf, ξf) to (xp, ξp): 1/2, or the
    /// fraction of the step before the jump lines it crosses.
    fn foot_weight(&self, xf: f64, xif: f64, xp: f64, xip: f64) -> f64 {
        let (mut sum, mut count) = (0.0, 0usize);
        for line in &self.lines {
            let c = (line.c0, line.c1);
            if self.upper(c, xf, xif) != self.upper(c, xp, xip) {
                let gf = xif - c.0 - c.1 * xf;
                let gp = xip - c.0 - c.1 * xp;
                sum += (gf / (gf - gp)).clamp(0.0, 1.0);
                count += 1;
            }
        }
        if count == 0 {
            0.5
        } else {
            sum / count as f64
        }
    }

    /// How entry e of the group marched towards x = 1 is found at (k, j).
    fn forward_update(&self, e: usize, k: usize, j: usize, out: &mut Vec<Term>) -> Rule {
        let (n, h) = (self.n, self.h);
        let (x, xi) = (k as f64 * h, j as f64 * h);
        let is_l = e >= n;
        let diagonal_entry = is_l && e - n == self.i;
        if is_l && j == 0 && (diagonal_entry || k > 0) {
            let offset = self.forcing.map_or(0.0, |f| f.origin(self.i, e, x));
            self.push_const(out, offset);
            return Rule::Origin;
        }
        if j == k && !diagonal_entry {
            self.push_const(out, self.diagonal(e, x));
            return Rule::Fixed;
        }
        let s = self.slope[e];
        let xif = xi - s * h;
        let xr = x - h;
        if xif > xr + ON_LINE {
            // The characteristic leaves the diagonal between rows k − 1 and k.
            return self.step_from_diagonal(e, x, xi, out);
        }
        if xif < -ON_LINE {
            // A minimum-time L_ij (j < i), steeper than the diagonal, left ξ = 0 in this row.
            return self.step_from_origin(e, x, xi, out);
        }
        let xif = xif.max(0.0);
        if self.short_side(e, k - 1, xif) {
            let from_origin = match self.own_line[e] {
                None => e >= self.n,
                Some(c) => !self.upper(c, xr, xif),
            };
            return if from_origin {
                self.step_from_origin(e, x, xi, out)
            } else {
                self.step_from_diagonal(e, x, xi, out)
            };
        }
        let omega0 = self.foot_weight(xr, xif, x, xi);
        self.foot(e, k - 1, xif, 1.0, h * omega0 / self.a, out);
        Rule::Char {
            c: h * (1.0 - omega0) / self.a,
        }
    }

    /// How entry e of the group marched from x = 1 is found at (k, j).
    fn backward_update(&self, e: usize, k: usize, j: usize, out: &mut Vec<Term>) -> Rule {
        let (h, nn) = (self.h, self.nn);
        let (x, xi) = (k as f64 * h, j as f64 * h);
        if j == k {
            self.push_const(out, self.diagonal(e, x));
            return Rule::Fixed;
        }
        if k == nn {
            let free = self.system.free().at(self.i, e - self.n, xi);
            self.push_const(
                out,
                free + self.forcing.map_or(0.0, |f| f.at_one(self.i, e, xi)),
            );
            return Rule::Fixed;
        }
        let s = self.slope[e];
        let xif = xi + s * h;
        let xr = x + h;
        if xif > xr + ON_LINE {
            return self.step_from_diagonal(e, x, xi, out);
        }
        if self.short_side(e, k + 1, xif) {
            let c = self.own_line[e].expect("an entry marched from x = 1 has a jump line");
            if self.upper(c, xr, xif) {
                return self.step_from_diagonal(e, x, xi, out);
            }
        }
        let omega0 = self.foot_weight(xr, xif, x, xi);
        self.foot(e, k + 1, xif, 1.0, -h * omega0 / self.a, out);
        Rule::Char {
            c: -h * (1.0 - omega0) / self.a,
        }
    }

    /// A(x_k, ξ_j)_{ef} = Â(ξ_j)_{ef} − δ_ef d_i(x_k).
    #[inline]
    fn coefficient(&self, k: usize, j: usize, e: usize, f: usize) -> f64 {
        let p = self.p;
        let c = if self.a_constant { 0 } else { j };
        let v = self.a_hat[c * p * p + e * p + f];
        if e == f {
            v - self.d[k]
        } else {
            v
        }
    }

    /// Whether entry e at (x_k, ξ_j) is marched towards x = 1: K, L_ij for j ≥ i, and for
    /// the minimum-time design L_ij (j < i) below its line.
    fn marched_forward(&self, e: usize, k: usize, j: usize) -> bool {
        if !self.backward[e] {
            return true;
        }
        let c = self.own_line[e].expect("an entry marched from x = 1 has a jump line");
        self.minimum_time && !self.upper(c, k as f64 * self.h, j as f64 * self.h)
    }

    /// The entries that a pass may solve for somewhere.
    fn pass_entries(&self, forward: bool) -> Vec<usize> {
        (0..self.p)
            .filter(|&e| {
                if forward {
                    !self.backward[e] || self.minimum_time
                } else {
                    self.backward[e]
                }
            })
            .collect()
    }

    /// Mark in `regular[j]` the points ξ_j of grid row k at which every entry of `entries`
    /// is one regular step: its foot (at ξ_j + shift on the next row of the pass) lies
    /// [`END_BAND`] cells inside that row, and no jump or kink line passes within [`BAND`]
    /// cells of the point, of the foot or between them. Then the step is the trapezoidal rule from
    /// the quadratic through the template's three nodes, with ω = 1/2 and no correction.
    fn regular_points(&self, k: usize, forward: bool, entries: &[usize], regular: &mut Vec<bool>) {
        regular.clear();
        regular.resize(k + 1, false);
        if (forward && k == 0) || (!forward && k == self.nn) {
            return;
        }
        let r = if forward { k - 1 } else { k + 1 } as f64;
        let sign = if forward { -1.0 } else { 1.0 };
        let (mut lo, mut hi) = (1.0f64, k as f64 - 1.0);
        for &e in entries {
            let shift = sign * self.slope[e];
            lo = lo.max(END_BAND.0 - shift);
            hi = hi.min(r - END_BAND.1 - shift);
        }
        if lo > hi {
            return;
        }
        regular[lo.ceil() as usize..=hi.floor() as usize].fill(true);
        let (x, xr) = (k as f64 * self.h, r * self.h);
        let lines = self.lines.iter().map(|l| (l.c0, l.c1));
        let kinks = self.kinks.iter().map(|l| (l.c0, l.c1));
        for (c0, c1) in lines.chain(kinks) {
            for &e in entries {
                let shift = sign * self.slope[e];
                let a = (c0 + c1 * x) / self.h;
                let b = (c0 + c1 * xr) / self.h - shift;
                let from = (a.min(b) - BAND).max(0.0).ceil();
                let to = (a.max(b) + BAND).min(k as f64).floor();
                if from <= to {
                    regular[from as usize..=to as usize].fill(false);
                }
            }
        }
    }

    /// Compile the pass towards x = 1 (`forward`) or back from it.
    fn plan(&self, forward: bool) -> Result<PassPlan> {
        let p = self.p;
        let mut plan = PassPlan {
            forward,
            ..PassPlan::default()
        };
        // About a dozen points per grid row and line are compiled one by one, with a few
        // terms per entry; reserving for them keeps the vectors from being copied as they grow.
        let per_row = 8 + 12 * (self.lines.len() + self.kinks.len());
        plan.nodes.reserve(per_row * (self.nn + 1));
        plan.items.reserve(2 * per_row * (self.nn + 1));
        plan.row_ends.reserve(per_row * (self.nn + 1) * p);
        plan.terms.reserve(per_row * (self.nn + 1) * p * 8);
        let entries = self.pass_entries(forward);
        if entries.is_empty() {
            return Ok(plan);
        }
        // The regular stencil of each entry: nodes d, d + 1, d + 2 of the foot's row relative
        // to ξ_j, chosen as the march chooses them (the nearest node in the middle). Where the
        // foot sits half-way between two nodes (a half-integer shift) the choice is left to
        // the rounding of each point's foot, so such an entry has a second stencil, d − 1, and
        // each point takes the one the march would take.
        let sign = if forward { -1.0 } else { 1.0 };
        let fast = self.fast_path;
        let mut ambiguous = vec![false; p];
        plan.template = (0..p)
            .map(|e| {
                let shift = sign * self.slope[e];
                let frac = 0.5 + shift - (0.5 + shift).floor();
                let nearest = if (1e-9..=1.0 - 1e-9).contains(&frac) {
                    (0.5 + shift).floor()
                } else {
                    ambiguous[e] = true;
                    (0.5 + shift).round()
                };
                let d = nearest - 1.0;
                [
                    (d as isize, quadratic_weights(shift - d)),
                    (d as isize - 1, quadratic_weights(shift - d + 1.0)),
                ]
            })
            .collect();
        let fixed_group: Vec<usize> = (0..p).filter(|&e| self.backward[e] != forward).collect();
        let mut regular = Vec::new();
        let mut group = fixed_group.clone();
        let mut scratch = Vec::new();
        let rows: Box<dyn Iterator<Item = usize>> = if forward {
            Box::new(0..=self.nn)
        } else {
            Box::new((0..=self.nn).rev())
        };
        for k in rows {
            if fast {
                self.regular_points(k, forward, &entries, &mut regular);
            } else {
                regular.clear();
                regular.resize(k + 1, false);
            }
            // The diagonal point first: the steps that leave the diagonal inside this row
            // read its right-hand side.
            for j in std::iter::once(k).chain(0..k) {
                if self.minimum_time {
                    group.clear();
                    group.extend((0..p).filter(|&e| self.marched_forward(e, k, j) == forward));
                }
                if group.is_empty() {
                    continue;
                }
                let gid = plan.group_id(&group, p);
                // The stencil each half-way entry takes at this point, as its foot rounds.
                let mut variant = 0u64;
                if regular[j] {
                    for &e in group.iter().filter(|&&e| ambiguous[e]) {
                        let (xi, s) = (j as f64 * self.h, self.slope[e]);
                        let xif = if forward {
                            (xi - s * self.h).max(0.0)
                        } else {
                            xi + s * self.h
                        };
                        let d = ((xif / self.h + 0.5) as isize - 1) - j as isize;
                        if d == plan.template[e][1].0 {
                            variant |= 1 << e;
                        } else if d != plan.template[e][0].0 {
                            regular[j] = false;
                        }
                    }
                }
                if regular[j] {
                    if self.a_constant && plan.groups[gid].inverse.is_empty() {
                        let c = sign * -0.5 * self.h / self.a;
                        let g = group.len();
                        scratch.clear();
                        scratch.resize(g * g, 0.0);
                        for (r, &e) in group.iter().enumerate() {
                            for (q, &f) in group.iter().enumerate() {
                                let delta = if r == q { 1.0 } else { 0.0 };
                                scratch[r * g + q] = delta - c * self.coefficient(k, j, e, f);
                            }
                        }
                        let mut inverse = Vec::new();
                        invert(&mut scratch, g, &mut inverse)?;
                        let group = &mut plan.groups[gid];
                        group.inverse = inverse;
                        // Constant coefficients: the same at every point.
                        group.outside = vec![0.0; g * p];
                        for (r, &e) in group.entries.iter().enumerate() {
                            for f in (0..p).filter(|&f| !group.in_group[f]) {
                                group.outside[r * p + f] = self.coefficient(k, j, e, f);
                            }
                        }
                    }
                    let (k32, j32, g16) = (k as u32, j as u32, gid as u16);
                    match plan.items.last_mut() {
                        Some(Item::Run {
                            k,
                            j1,
                            group,
                            variant: v,
                            ..
                        }) if *k == k32 && *j1 == j32 && *group == g16 && *v == variant => *j1 += 1,
                        _ => plan.items.push(Item::Run {
                            k: k32,
                            j0: j32,
                            j1: j32 + 1,
                            group: g16,
                            variant,
                        }),
                    }
                } else {
                    self.plan_node(k, j, gid, &mut plan, &mut scratch)?;
                    plan.items.push(Item::Node(plan.nodes.len() as u32 - 1));
                }
            }
        }
        Ok(plan)
    }

    /// Compile the point (k, j): each entry's rule as a row of the point system with its known
    /// part as a linear form, and the system's inverse.
    fn plan_node(
        &self,
        k: usize,
        j: usize,
        gid: usize,
        plan: &mut PassPlan,
        mat: &mut Vec<f64>,
    ) -> Result<()> {
        let (p, n) = (self.p, self.n);
        let t = tri(k, j);
        let PassPlan {
            forward,
            groups,
            nodes,
            terms,
            row_ends,
            inverses,
            recent_systems,
            ..
        } = plan;
        let group = &groups[gid];
        let g = group.entries.len();
        let position = |e: usize| group.entries.iter().position(|&f| f == e).unwrap_or(0);
        let node = PlanNode {
            k: k as u32,
            j: j as u32,
            group: gid as u16,
            terms: terms.len() as u32,
            row_ends: row_ends.len() as u32,
            inverse: 0,
        };
        mat.clear();
        mat.resize(g * g, 0.0);
        for (r, &e) in group.entries.iter().enumerate() {
            mat[r * g + r] = 1.0;
            let rule = if *forward {
                self.forward_update(e, k, j, terms)
            } else {
                self.backward_update(e, k, j, terms)
            };
            match rule {
                Rule::Fixed => {}
                Rule::Origin => {
                    let jj = e - n;
                    for l in 0..n {
                        let c_l = self.origin_c[jj * n + l];
                        if group.in_group[l] {
                            mat[r * g + position(l)] -= c_l;
                        } else {
                            terms.push((self.w_slot(l, t), c_l));
                        }
                    }
                }
                Rule::Char { c } => {
                    if let Some(table) = &self.forcing_table {
                        self.push_const(terms, c * table[t * p + e]);
                    }
                    for f in 0..p {
                        let coefficient = self.coefficient(k, j, e, f);
                        if group.in_group[f] {
                            mat[r * g + position(f)] -= c * coefficient;
                        } else if coefficient != 0.0 {
                            terms.push((self.w_slot(f, t), c * coefficient));
                        }
                    }
                }
            }
            row_ends.push(terms.len() as u32);
        }
        // Points with the same system (most of them: the same rules, ω = 1/2) share its inverse;
        // the last few systems met are kept.
        let same = |(m, _): &&(Vec<f64>, u32)| {
            m.len() == mat.len()
                && m.iter()
                    .zip(mat.iter())
                    .all(|(a, b)| a.to_bits() == b.to_bits())
        };
        let inverse = match recent_systems.iter().find(same) {
            Some(&(_, start)) => start,
            None => {
                let start = inverses.len() as u32;
                let system = mat.clone();
                invert(mat, g, inverses)?;
                if recent_systems.len() == RECENT_SYSTEMS {
                    recent_systems.remove(0);
                }
                recent_systems.push((system, start));
                start
            }
        };
        nodes.push(PlanNode { inverse, ..node });
        Ok(())
    }

    /// S_e = (A w)_e + F_e at grid point (k, j) from its values, for the entries of a group
    /// just solved there (the other group's right-hand sides are read only by its own pass,
    /// which refreshes them as it solves).
    #[inline]
    fn refresh_rhs(&mut self, k: usize, j: usize, entries: &[usize]) {
        let (p, t, len) = (self.p, tri(k, j), self.len);
        for &e in entries {
            let v = if self.a_constant {
                let a = &self.a_full[e * p..(e + 1) * p];
                a.iter()
                    .enumerate()
                    .map(|(f, a)| a * self.values[2 * f * len + t])
                    .sum()
            } else {
                let mut v = self.forcing_table.as_ref().map_or(0.0, |f| f[t * p + e]);
                for f in 0..p {
                    v += self.coefficient(k, j, e, f) * self.values[2 * f * len + t];
                }
                v
            };
            self.values[(2 * e + 1) * len + t] = v;
        }
    }

    /// Run a compiled pass; the largest change of a value.
    fn run(&mut self, plan: &PassPlan, scratch: &mut Scratch) -> Result<f64> {
        let mut change = 0.0f64;
        for item in &plan.items {
            let c = match *item {
                Item::Node(q) => self.run_node(plan, &plan.nodes[q as usize], &mut scratch.rhs),
                Item::Run {
                    k,
                    j0,
                    j1,
                    group,
                    variant,
                } => {
                    let (k, js) = (k as usize, j0 as usize..j1 as usize);
                    let group = &plan.groups[group as usize];
                    if self.a_constant {
                        self.run_regular(plan, k, js, group, variant, scratch)
                    } else {
                        self.run_regular_varying(plan, k, js, group, variant, scratch)?
                    }
                }
            };
            // A NaN change is kept (f64::max would drop it).
            if c.is_nan() || c > change {
                change = c;
            }
        }
        Ok(change)
    }

    /// One compiled point; the largest change of its group.
    fn run_node(&mut self, plan: &PassPlan, node: &PlanNode, rhs: &mut [f64]) -> f64 {
        let group = &plan.groups[node.group as usize];
        let g = group.entries.len();
        let ends = &plan.row_ends[node.row_ends as usize..node.row_ends as usize + g];
        let mut start = node.terms as usize;
        for (r, &end) in ends.iter().enumerate() {
            rhs[r] = evaluate(&plan.terms[start..end as usize], &self.values);
            start = end as usize;
        }
        let inverse = &plan.inverses[node.inverse as usize..node.inverse as usize + g * g];
        let (k, j) = (node.k as usize, node.j as usize);
        let t = tri(k, j);
        let mut change = 0.0f64;
        for (r, &e) in group.entries.iter().enumerate() {
            let row = &inverse[r * g..(r + 1) * g];
            let v: f64 = row.iter().zip(&rhs[..g]).map(|(a, b)| a * b).sum();
            let slot = 2 * e * self.len + t;
            change = change.max((v - self.values[slot]).abs());
            self.values[slot] = v;
        }
        self.refresh_rhs(k, j, &group.entries);
        change
    }

    /// Regular points (k, j), j in `js`, constant coefficients: each entry of the group one
    /// grid row along its characteristic from the template's stencil, the trapezoidal rule
    /// with ω = 1/2:
    /// (I − c A_GG) w_G(P) = w(F) + c (S(F) + A_G,rest w_rest(P)), c = dx/(2μ_i).
    /// Column by column over the run (the points of a run read only the row before).
    fn run_regular(
        &mut self,
        plan: &PassPlan,
        k: usize,
        js: std::ops::Range<usize>,
        group: &Group,
        variant: u64,
        scratch: &mut Scratch,
    ) -> f64 {
        let (p, len, nn) = (self.p, self.len, self.nn);
        let (foot_row, dx) = if plan.forward {
            (k - 1, self.h)
        } else {
            (k + 1, -self.h)
        };
        let c = 0.5 * dx / self.a;
        let g = group.entries.len();
        let count = js.len();
        let t0 = tri(k, js.start);
        let values = &mut self.values;
        for (r, &e) in group.entries.iter().enumerate() {
            let (d, w) = plan.template[e][(variant >> e & 1) as usize];
            let f0 = (tri(foot_row, 0) as isize + js.start as isize + d) as usize;
            let wf = &values[2 * e * len + f0..][..count + 2];
            let sf = &values[(2 * e + 1) * len + f0..][..count + 2];
            let rhs = &mut scratch.rhs[r * (nn + 1)..][..count];
            for (q, out) in rhs.iter_mut().enumerate() {
                let w0 = w[0] * wf[q] + w[1] * wf[q + 1] + w[2] * wf[q + 2];
                let s0 = w[0] * sf[q] + w[1] * sf[q + 1] + w[2] * sf[q + 2];
                *out = w0 + c * s0;
            }
            for f in 0..p {
                let a = c * group.outside[r * p + f];
                if a != 0.0 {
                    let wp = &values[2 * f * len + t0..][..count];
                    for (out, w) in rhs.iter_mut().zip(wp) {
                        *out += a * w;
                    }
                }
            }
        }
        for r in 0..g {
            let inverse = &group.inverse[r * g..(r + 1) * g];
            let (rhs, solved) = (&scratch.rhs, &mut scratch.solved[r * (nn + 1)..][..count]);
            for (q, &m) in inverse.iter().enumerate() {
                let b = &rhs[q * (nn + 1)..][..count];
                if q == 0 {
                    for (out, b) in solved.iter_mut().zip(b) {
                        *out = m * b;
                    }
                } else {
                    for (out, b) in solved.iter_mut().zip(b) {
                        *out += m * b;
                    }
                }
            }
        }
        // The largest change, by comparisons that vectorise; their sum carries a NaN.
        let (mut change, mut sum) = (0.0f64, 0.0f64);
        for (r, &e) in group.entries.iter().enumerate() {
            let target = &mut values[2 * e * len + t0..][..count];
            let solved = &scratch.solved[r * (nn + 1)..][..count];
            let (mut lanes, mut sums) = ([0.0f64; 4], [0.0f64; 4]);
            let whole = count - count % 4;
            let (head, tail) = target.split_at_mut(whole);
            for (old, new) in head.chunks_exact_mut(4).zip(solved.chunks_exact(4)) {
                for l in 0..4 {
                    let d = (new[l] - old[l]).abs();
                    lanes[l] = if d > lanes[l] { d } else { lanes[l] };
                    sums[l] += d;
                    old[l] = new[l];
                }
            }
            for (old, &new) in tail.iter_mut().zip(&solved[whole..]) {
                let d = (new - *old).abs();
                lanes[0] = if d > lanes[0] { d } else { lanes[0] };
                sums[0] += d;
                *old = new;
            }
            sum += sums.iter().sum::<f64>();
            change = lanes.iter().fold(change, |c, &l| if l > c { l } else { c });
        }
        if sum.is_nan() {
            change = f64::NAN;
        }
        // S_e = Σ_f A_ef w_f over the run, written in place: w_f for f ≤ e lies before S_e,
        // for f > e after it.
        for &e in &group.entries {
            let (before, after) = values.split_at_mut((2 * e + 1) * len);
            let (s_e, after) = after.split_at_mut(len);
            let s = &mut s_e[t0..][..count];
            let mut first = true;
            for f in 0..p {
                let a = self.a_full[e * p + f];
                if a == 0.0 {
                    continue;
                }
                let wp = if f <= e {
                    &before[2 * f * len + t0..][..count]
                } else {
                    &after[(2 * (f - e) - 2) * len + t0..][..count]
                };
                if first {
                    for (out, w) in s.iter_mut().zip(wp) {
                        *out = a * w;
                    }
                    first = false;
                } else {
                    for (out, w) in s.iter_mut().zip(wp) {
                        *out += a * w;
                    }
                }
            }
            if first {
                s.fill(0.0);
            }
        }
        change
    }

    /// [`Row::run_regular`] for coefficients that vary (or a forcing): the point system is
    /// formed and solved at every point.
    fn run_regular_varying(
        &mut self,
        plan: &PassPlan,
        k: usize,
        js: std::ops::Range<usize>,
        group: &Group,
        variant: u64,
        scratch: &mut Scratch,
    ) -> Result<f64> {
        let (p, len) = (self.p, self.len);
        let (foot_row, dx) = if plan.forward {
            (k - 1, self.h)
        } else {
            (k + 1, -self.h)
        };
        let c = 0.5 * dx / self.a;
        let foot_base = tri(foot_row, 0) as isize;
        let g = group.entries.len();
        let (mat, rhs) = (&mut scratch.mat, &mut scratch.rhs);
        let mut change = 0.0f64;
        for j in js {
            let t = tri(k, j);
            for (r, &e) in group.entries.iter().enumerate() {
                let (d, w) = plan.template[e][(variant >> e & 1) as usize];
                let f0 = (foot_base + j as isize + d) as usize;
                let v = &self.values;
                let (wf, sf) = (2 * e * len + f0, (2 * e + 1) * len + f0);
                let w0 = w[0] * v[wf] + w[1] * v[wf + 1] + w[2] * v[wf + 2];
                let s0 = w[0] * v[sf] + w[1] * v[sf + 1] + w[2] * v[sf + 2];
                let mut known = self.forcing_table.as_ref().map_or(0.0, |f| f[t * p + e]);
                for f in (0..p).filter(|&f| !group.in_group[f]) {
                    known += self.coefficient(k, j, e, f) * v[2 * f * len + t];
                }
                rhs[r] = w0 + c * (s0 + known);
                for (q, &f) in group.entries.iter().enumerate() {
                    let delta = if r == q { 1.0 } else { 0.0 };
                    mat[r * g + q] = delta - c * self.coefficient(k, j, e, f);
                }
            }
            solve_dense(&mut mat[..g * g], &mut rhs[..g], g)?;
            for (r, &e) in group.entries.iter().enumerate() {
                let slot = 2 * e * len + t;
                change = change.max((rhs[r] - self.values[slot]).abs());
                self.values[slot] = rhs[r];
            }
            self.refresh_rhs(k, j, &group.entries);
        }
        Ok(change)
    }

    /// March the row: one pass towards x = 1, then passes back and forth until they settle.
    fn solve(mut self) -> Result<Vec<Vec<f64>>> {
        let mut scratch = Scratch::new(self.p, self.nn);
        let sweeping = self.backward.iter().any(|&b| b);
        // The two passes compile independently (the other core may be free).
        let (forward, backward) = if sweeping {
            let (f, b) = rayon::join(|| self.plan(true), || self.plan(false));
            (f?, Some(b?))
        } else {
            (self.plan(true)?, None)
        };
        self.run(&forward, &mut scratch)?;
        if let Some(backward) = backward {
            let mut sweeps = 0;
            loop {
                let change_b = self.run(&backward, &mut scratch)?;
                self.refresh_jumps();
                let change_f = self.run(&forward, &mut scratch)?;
                sweeps += 1;
                let change = change_b.max(change_f) / self.scale();
                if !change.is_finite() {
                    return Err(Error::NonFinite {
                        what: "kernel L".into(),
                        detail: format!(" in row {} after {sweeps} sweeps", self.i + 1),
                    });
                }
                if change <= SWEEP_TOLERANCE {
                    break;
                }
                if sweeps >= MAX_SWEEPS {
                    return Err(Error::NotConverged { sweeps, change });
                }
            }
        }
        let (p, len) = (self.p, self.len);
        Ok((0..p)
            .map(|e| self.values[2 * e * len..(2 * e + 1) * len].to_vec())
            .collect())
    }

    /// The largest value of the row (at least 1e-300).
    fn scale(&self) -> f64 {
        let mut lanes = [1e-300f64; 4];
        for e in 0..self.p {
            let w = &self.values[2 * e * self.len..(2 * e + 1) * self.len];
            for chunk in w.chunks(4) {
                for (l, v) in lanes.iter_mut().zip(chunk) {
                    *l = l.max(v.abs());
                }
            }
        }
        lanes.iter().fold(1e-300f64, |a, &l| a.max(l))
    }
}

/// Work space of the passes: the point system, and the regular runs' columns (g × (N + 1)).
struct Scratch {
    mat: Vec<f64>,
    rhs: Vec<f64>,
    solved: Vec<f64>,
}

impl Scratch {
    fn new(p: usize, nn: usize) -> Self {
        Scratch {
            mat: vec![0.0; p * p],
            rhs: vec![0.0; p * (nn + 1)],
            solved: vec![0.0; p * (nn + 1)],
        }
    }
}

impl PassPlan {
    /// The index of the group of `entries`, added if new.
    fn group_id(&mut self, entries: &[usize], p: usize) -> usize {
        let mask = entries.iter().fold(0u64, |m, &e| m | 1 << e);
        if let Some(q) = self.groups.iter().position(|g| g.mask == mask) {
            return q;
        }
        let mut in_group = vec![false; p];
        for &e in entries {
            in_group[e] = true;
        }
        self.groups.push(Group {
            mask,
            entries: entries.to_vec(),
            in_group,
            inverse: Vec::new(),
            outside: Vec::new(),
        });
        self.groups.len() - 1
    }
}

/// Σ coefficient · values[slot].
#[inline]
fn evaluate(form: &[Term], values: &[f64]) -> f64 {
    // Four partial sums, so that the additions do not wait on each other.
    let mut sums = [0.0f64; 4];
    let chunks = form.chunks_exact(4);
    let rest = chunks.remainder();
    for chunk in chunks {
        for (s, &(slot, c)) in sums.iter_mut().zip(chunk) {
            *s += c * values[slot as usize];
        }
    }
    for (s, &(slot, c)) in sums.iter_mut().zip(rest) {
        *s += c * values[slot as usize];
    }
    (sums[0] + sums[1]) + (sums[2] + sums[3])
}

/// Append the inverse of the g×g matrix `mat` to `out` (`mat` is overwritten).
fn invert(mat: &mut [f64], g: usize, out: &mut Vec<f64>) -> Result<()> {
    let start = out.len();
    out.resize(start + g * g, 0.0);
    let inverse = &mut out[start..];
    for r in 0..g {
        inverse[r * g + r] = 1.0;
    }
    // Gauss–Jordan elimination with partial pivoting on [mat | I].
    for col in 0..g {
        let pivot = (col..g)
            .max_by(|&a, &b| mat[a * g + col].abs().total_cmp(&mat[b * g + col].abs()))
            .unwrap_or(col);
        let pivot_abs = mat[pivot * g + col].abs();
        if pivot_abs.is_nan() || pivot_abs <= 1e-300 {
            return Err(Error::NonFinite {
                what: "the kernel's point system".into(),
                detail: " (singular: refine the grid)".into(),
            });
        }
        if pivot != col {
            for c in 0..g {
                mat.swap(col * g + c, pivot * g + c);
                inverse.swap(col * g + c, pivot * g + c);
            }
        }
        let inv = 1.0 / mat[col * g + col];
        for c in 0..g {
            mat[col * g + c] *= inv;
            inverse[col * g + c] *= inv;
        }
        for r in (0..g).filter(|&r| r != col) {
            let factor = mat[r * g + col];
            if factor != 0.0 {
                for c in 0..g {
                    mat[r * g + c] -= factor * mat[col * g + c];
                    inverse[r * g + c] -= factor * inverse[col * g + c];
                }
            }
        }
    }
    Ok(())
}

/// ⌈y⌉ for y ≥ 0 and 0 for y < 0, by integer conversion (f64::ceil is a library call on
/// the baseline x86-64 target, and this runs for every foot).
#[inline]
fn ceil_nonnegative(y: f64) -> isize {
    if y <= 0.0 {
        return 0;
    }
    let t = y as isize;
    if (t as f64) < y {
        t + 1
    } else {
        t
    }
}

/// Solve the dense g×g system in place (Gaussian elimination with partial pivoting); the
/// solution replaces `rhs`.
fn solve_dense(mat: &mut [f64], rhs: &mut [f64], g: usize) -> Result<()> {
    for col in 0..g {
        let pivot = (col..g)
            .max_by(|&a, &b| mat[a * g + col].abs().total_cmp(&mat[b * g + col].abs()))
            .unwrap_or(col);
        let pivot_abs = mat[pivot * g + col].abs();
        if pivot_abs.is_nan() || pivot_abs <= 1e-300 {
            return Err(Error::NonFinite {
                what: "the kernel's point system".into(),
                detail: " (singular: refine the grid)".into(),
            });
        }
        if pivot != col {
            for c in 0..g {
                mat.swap(col * g + c, pivot * g + c);
            }
            rhs.swap(col, pivot);
        }
        let inv = 1.0 / mat[col * g + col];
        for r in col + 1..g {
            let factor = mat[r * g + col] * inv;
            if factor != 0.0 {
                for c in col..g {
                    mat[r * g + c] -= factor * mat[col * g + c];
                }
                rhs[r] -= factor * rhs[col];
            }
        }
    }
    for r in (0..g).rev() {
        let mut v = rhs[r];
        for c in r + 1..g {
            v -= mat[r * g + c] * rhs[c];
        }
        rhs[r] = v / mat[r * g + r];
    }
    Ok(())
}
