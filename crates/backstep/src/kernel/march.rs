//! Marching solver of the kernel Goursat problem, second order or better.
//!
//! Row x_i depends on rows x_{i−1} and x_{i−2} only, so the solver marches in x at O(N²) cost:
//!
//! * β follows the diagonal direction: from (x_{i−2}, ξ_{j−2}) and (x_{i−1}, ξ_{j−1}) to
//!   (x_i, ξ_j), the third-order Adams–Moulton rule for μ dβ/dx = m2 α,
//!   `β_ij = β_{i−1,j−1} + h m2/(12μ) (5 α_ij + 8 α_{i−1,j−1} − α_{i−2,j−2})`; the trapezoid
//!   from (x_{i−1}, 0) at j = 1, and `β_i0 = qλ/μ α_i0`.
//! * α follows (μ, −λ): traced back by s = h/μ it lands on row i−1 at ξ_j + (λ/μ) h, and by 2s
//!   on row i−2 at ξ_j + 2(λ/μ) h, where the right-hand side F = (m1−m4) α + m3 β is
//!   interpolated quadratically. Adams–Moulton along the characteristic,
//!   `α_ij = α_f + s/12 (5 F_ij + 8 F_f − F_ff)`, couples α_ij and β_ij; the 2×2 local system
//!   is solved in closed form. Where the point on row i−2 is missing (near the diagonal, rows
//!   ≤ 3) the trapezoid `α_ij = α_f + s/2 (F_ij + F_f)` takes its place, and near the diagonal
//!   (and on rows 1, 2) the characteristic is traced to ξ = x instead, where
//!   α = −m3/(λ+μ) and β is known in closed form
//!   ([`beta_diagonal`](super::closed_form::beta_diagonal)).
//!
//! The quadrature along both characteristics is third order; the quadratic interpolation of
//! the feet has O(h³) local errors, so the solver is second order in general and third order
//! when λ/μ and 2λ/μ are integers (the feet are nodes, as for λ = μ).
//!
use super::{Gains, Kernels};
use crate::error::{Error, Result};
use crate::grid::{all_finite, check_n, Triangle};
use crate::plant::PlantParams;
use crate::simd::Lanes;

/// Reusable workspace: after [`KernelSolver::new`] no solve allocates.
#[derive(Debug, Clone)]
pub struct KernelSolver {
    n: usize,
    rows: Box<Rows>,
    feet: Feet,
}

/// The feet of the points outside the band (j and [`Foot`]) for the speeds of `key`: rows
/// 1..starts.len() − 1 kept while they take at most [`FEET_BYTES`], the later ones found
/// again per solve in `scratch`.
#[derive(Debug, Clone, Default)]
struct Feet {
    key: Option<(u64, u64)>,
    feet: Vec<(usize, Foot)>,
    /// Row i's feet are `feet[starts[i]..starts[i + 1]]`.
    starts: Vec<usize>,
    scratch: Vec<(usize, Foot)>,
}

/// Largest memory of the kept feet: 8 MiB, all rows up to N = 10⁴ for λ/μ ≤ 3 (80 bytes a
/// point, about 2λ/μ + 4 points a row).
const FEET_BYTES: usize = 8 << 20;

impl Feet {
    /// Keep the feet of the rows of N intervals for the speeds of `co` within `bytes`, unless
    /// they are kept.
    fn prepare(&mut self, co: &Coeffs, n: usize, bytes: usize) {
        let key = Some((co.params.lambda.to_bits(), co.params.mu.to_bits()));
        if self.key == key {
            return;
        }
        self.key = key;
        self.feet.clear();
        self.starts.clear();
        self.starts.extend([0, 0]);
        let limit = bytes / std::mem::size_of::<(usize, Foot)>();
        for i in 1..=n {
            let start = self.feet.len();
            self.feet.extend(co.row_feet(i));
            if self.feet.len() > limit {
                self.feet.truncate(start);
                break;
            }
            self.starts.push(self.feet.len());
        }
    }

    /// The feet of row i (after [`Feet::prepare`] with the same speeds).
    #[inline]
    fn row(&mut self, co: &Coeffs, i: usize) -> &[(usize, Foot)] {
        if i + 1 < self.starts.len() {
            return &self.feet[self.starts[i]..self.starts[i + 1]];
        }
        self.scratch.clear();
        self.scratch.extend(co.row_feet(i));
        &self.scratch
    }
}

/// Row buffers of the march (boxed, so that the solver stays small beside other solvers).
#[derive(Debug, Clone)]
struct Rows {
    prev2_alpha: Vec<f64>,
    prev_alpha: Vec<f64>,
    prev_beta: Vec<f64>,
    cur_alpha: Vec<f64>,
    cur_beta: Vec<f64>,
    /// F = (m1 − m4) α + m3 β, the right-hand side along α, on rows i−2, i−1, i.
    prev2_f: Vec<f64>,
    prev_f: Vec<f64>,
    cur_f: Vec<f64>,
}

/// Rows i−1 (α, β, F, length i) and i−2 (α, F, length i−1; empty for i ≤ 1) to read and
/// row i (α, β, F, length i+1) to write.
type RowsAt<'a> = ([&'a [f64]; 3], [&'a [f64]; 2], [&'a mut [f64]; 3]);

/// Where a march keeps its rows: row i is written while rows i−1 and i−2 are read.
trait RowStore {
    /// The rows around row i; called for i = 0, 1, …, N in turn.
    fn rows(&mut self, i: usize) -> RowsAt<'_>;
}

impl RowStore for Rows {
    /// Three rolling row buffers: prev2 ← prev, prev ← cur, and the old prev2 becomes cur.
    #[inline(always)]
    fn rows(&mut self, i: usize) -> RowsAt<'_> {
        if i > 0 {
            std::mem::swap(&mut self.prev2_alpha, &mut self.prev_alpha);
            std::mem::swap(&mut self.prev_alpha, &mut self.cur_alpha);
            std::mem::swap(&mut self.prev_beta, &mut self.cur_beta);
            std::mem::swap(&mut self.prev2_f, &mut self.prev_f);
            std::mem::swap(&mut self.prev_f, &mut self.cur_f);
        }
        let i2 = i.saturating_sub(1);
        (
            [
                &self.prev_alpha[..i],
                &self.prev_beta[..i],
                &self.prev_f[..i],
            ],
            [&self.prev2_alpha[..i2], &self.prev2_f[..i2]],
            [
                &mut self.cur_alpha[..=i],
                &mut self.cur_beta[..=i],
                &mut self.cur_f[..=i],
            ],
        )
    }
}

/// The whole triangle as the rows' store (α, β packed by row), with F in rolling buffers.
struct TriangleRows<'a> {
    alpha: &'a mut [f64],
    beta: &'a mut [f64],
    f: &'a mut Rows,
}

impl RowStore for TriangleRows<'_> {
    fn rows(&mut self, i: usize) -> RowsAt<'_> {
        let f = &mut *self.f;
        if i > 0 {
            std::mem::swap(&mut f.prev2_f, &mut f.prev_f);
            std::mem::swap(&mut f.prev_f, &mut f.cur_f);
        }
        let s = Triangle::row_start(i);
        let (pa, ca) = self.alpha.split_at_mut(s);
        let (pb, cb) = self.beta.split_at_mut(s);
        let p0 = if i >= 1 {
            Triangle::row_start(i - 1)
        } else {
            0
        };
        let p2 = if i >= 2 {
            Triangle::row_start(i - 2)
        } else {
            0
        };
        let i2 = i.saturating_sub(1);
        (
            [&pa[p0..], &pb[p0..], &f.prev_f[..i]],
            [&pa[p2..p2 + i2], &f.prev2_f[..i2]],
            [&mut ca[..=i], &mut cb[..=i], &mut f.cur_f[..=i]],
        )
    }
}

/// Per-solve constants of the march.
struct Coeffs {
    h: f64,
    /// λ/μ: the ξ-shift of the α characteristic per row, in cells.
    kappa: f64,
    /// qλ/μ.
    r: f64,
    /// −m3/(λ+μ), the diagonal value of α.
    alpha_diag: f64,
    /// qλ/μ as [`Coeffs::beta_diagonal`] rounds it ((qλ)/μ, not q(λ/μ) as `r`).
    q_lambda_mu: f64,
    /// h/(2μ) as the trapezoid from row i−1 rounds it ((0.5h)/μ).
    half_row: f64,
    /// m1 − m4.
    c: f64,
    m3: f64,
    /// h m2 / (2μ): the β trapezoid factor.
    d: f64,
    /// h m2 / (12μ): the β Adams–Moulton factor.
    e: f64,
    /// s/12 for the row step s = h/μ: the α Adams–Moulton factor.
    g: f64,
    /// 1/(1 − 5g(c + 5 m3 e)): the interior pivot.
    inv_den: f64,
    /// 5 g m3.
    g5m3: f64,
    /// c + m3 dd for the β relations β = b0 + dd α at j = 0, 1 and beyond (dd = r, d, 5e).
    cd: [f64; 3],
    /// The pivots 1 − 5g (c + m3 dd) of Adams–Moulton and 1 − h/(2μ) (c + m3 dd) of the
    /// trapezoid from row i−1 at j = 0, 1 and beyond.
    den_am: [f64; 3],
    den_trap: [f64; 3],
    /// Quadratic interpolation offsets ⌊κ⌋, ⌊2κ⌋ and weights at their fractional parts for the
    /// interior band (feet on rows i−1 and i−2).
    k0: usize,
    w: [f64; 3],
    k2: usize,
    w2: [f64; 3],
    /// κ and 2κ are integers: every foot of the band is a node.
    on_nodes: bool,
    params: PlantParams,
}

/// Smallest pivot of a local trapezoid or Adams–Moulton system that the march accepts.
const MIN_PIVOT: f64 = 1e-3;

/// Largest N suggested as a remedy for a too-coarse grid.
const MAX_SUGGESTED_N: usize = 100_000_000;

/// The pivot 1 − a h − b h² (h = 1/N).
fn pivot_at(a: f64, b: f64, n: usize) -> f64 {
    let h = 1.0 / n as f64;
    1.0 - a * h - b * h * h
}

/// The first N ≥ `n` at which the pivot 1 − a h − b h² passes (it tends to 1 as N grows), by
/// doubling and bisection; `None` when no N up to [`MAX_SUGGESTED_N`] does.
fn first_passing(a: f64, b: f64, n: usize) -> Option<usize> {
    let passes = |n: usize| pivot_at(a, b, n) >= MIN_PIVOT;
    let mut hi = n.max(1);
    while !passes(hi) {
        if hi >= MAX_SUGGESTED_N {
            return None;
        }
        hi = (2 * hi).min(MAX_SUGGESTED_N);
    }
    let mut lo = n;
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if passes(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi)
}

/// Check the pivots 1 − a h − b h² (h = 1/N) of the local trapezoid solves; name the first that
/// fails and the smallest N at which all of them pass.
pub(super) fn check_pivots(checks: &[(&'static str, f64, f64)], n: usize) -> Result<()> {
    let failing: Vec<&(&'static str, f64, f64)> = checks
        .iter()
        .filter(|(_, a, b)| pivot_at(*a, *b, n).is_nan() || pivot_at(*a, *b, n) < MIN_PIVOT)
        .collect();
    let Some(&&(pivot, a, b)) = failing.first() else {
        return Ok(());
    };
    let need = failing
        .iter()
        .map(|(_, a, b)| first_passing(*a, *b, n))
        .collect::<Option<Vec<usize>>>()
        .and_then(|v| v.into_iter().max());
    let remedy = match need {
        None => format!(
            "no grid up to N = {MAX_SUGGESTED_N} is fine enough: the coefficients are far too large"
        ),
        Some(hi) if hi > crate::grid::MAX_N => format!(
            "it would pass only from N = {hi}, beyond the largest grid N = {}: these coefficients need a finer grid than any this tool solves on",
            crate::grid::MAX_N
        ),
        Some(hi) => format!("use N ≥ {hi}"),
    };
    Err(Error::GridTooCoarse {
        pivot,
        value: pivot_at(a, b, n),
        n,
        remedy,
    })
}

/// Where the α characteristic of a point outside the uniform band finds its values.
#[derive(Debug, Clone, Copy)]
enum Foot {
    /// Stencils k..k+2 on row i−1 and k2..k2+2 on row i−2 with their weights: Adams–Moulton.
    Both {
        k: usize,
        w: [f64; 3],
        k2: usize,
        w2: [f64; 3],
    },
    /// Only row i−1 reaches (stencil k..k+2): the trapezoid.
    Prev { k: usize, w: [f64; 3] },
    /// The diagonal, at x_d after s = 2 `half`: the trapezoid from α = −m3/(λ+μ).
    Diagonal { x_d: f64, half: f64 },
}

/// w0 v0 + w1 v1 + w2 v2 for the three nodes `v` of a stencil.
#[inline(always)]
fn interpolate(w: [f64; 3], v: &[f64]) -> f64 {
    w[0] * v[0] + w[1] * v[1] + w[2] * v[2]
}

/// Lagrange weights on nodes 0, 1, 2 at t.
#[inline]
fn quad_weights(t: f64) -> [f64; 3] {
    [
        0.5 * (t - 1.0) * (t - 2.0),
        -t * (t - 2.0),
        0.5 * t * (t - 1.0),
    ]
}

impl Coeffs {
    fn new(p: &PlantParams, n: usize) -> Result<Self> {
        let p = p.check()?;
        let [m1, m2, m3, m4] = p.m;
        let h = 1.0 / n as f64;
        let kappa = p.lambda / p.mu;
        let s = h / p.mu;
        let c = m1 - m4;
        let d = h * m2 / (2.0 * p.mu);
        let e = h * m2 / (12.0 * p.mu);
        let g = s / 12.0;
        let den = 1.0 - 5.0 * g * (c + 5.0 * m3 * e);
        let r = p.q * kappa;
        let half_row = 0.5 * h / p.mu;
        let cd = [r, d, 5.0 * e].map(|dd| c + m3 * dd);
        // κ within 1e-9 of an integer lands on a grid point.
        let k0f = (kappa + 1e-9).floor();
        let t = (kappa - k0f).max(0.0);
        let k2f = (2.0 * kappa + 1e-9).floor();
        let t2 = (2.0 * kappa - k2f).max(0.0);
        let coeffs = Self {
            h,
            kappa,
            r,
            alpha_diag: -m3 / (p.lambda + p.mu),
            q_lambda_mu: p.q * p.lambda / p.mu,
            half_row,
            c,
            m3,
            d,
            e,
            g,
            inv_den: 1.0 / den,
            g5m3: 5.0 * g * m3,
            cd,
            den_am: cd.map(|cd| 1.0 - 5.0 * g * cd),
            den_trap: cd.map(|cd| 1.0 - half_row * cd),
            k0: k0f as usize,
            w: quad_weights(t),
            k2: k2f as usize,
            w2: quad_weights(t2),
            on_nodes: t == 0.0 && t2 == 0.0,
            params: p,
        };
        // Pivots 1 − a h − b h² of every local solve: α by the trapezoid (a = c/(2μ)) or by
        // Adams–Moulton (a = 5c/(12μ)), β by the trapezoid (d), Adams–Moulton (5e) or the
        // boundary relation (r). The diagonal-foot solves use s ≤ h/μ, where the pivot is no
        // smaller.
        let mu2 = p.mu * p.mu;
        let checks = [
            (
                "1 − h(m1−m4)/(2μ) − h² m2 m3/(4μ²)",
                c / (2.0 * p.mu),
                m2 * m3 / (4.0 * mu2),
            ),
            (
                "1 − h(m1−m4)/(2μ) − h q λ m3/(2μ²)",
                (c + m3 * coeffs.r) / (2.0 * p.mu),
                0.0,
            ),
            (
                "1 − h(m1−m4)/(2μ) − 5h² m2 m3/(24μ²)",
                c / (2.0 * p.mu),
                5.0 * m2 * m3 / (24.0 * mu2),
            ),
            (
                "1 − 5h(m1−m4)/(12μ) − 25h² m2 m3/(144μ²)",
                5.0 * c / (12.0 * p.mu),
                25.0 * m2 * m3 / (144.0 * mu2),
            ),
            (
                "1 − 5h(m1−m4)/(12μ) − 5h² m2 m3/(24μ²)",
                5.0 * c / (12.0 * p.mu),
                5.0 * m2 * m3 / (24.0 * mu2),
            ),
            (
                "1 − 5h(m1−m4)/(12μ) − 5h q λ m3/(12μ²)",
                5.0 * (c + m3 * coeffs.r) / (12.0 * p.mu),
                0.0,
            ),
        ];
        check_pivots(&checks, n)?;
        debug_assert!(den >= MIN_PIVOT);
        Ok(coeffs)
    }

    /// The β relation β_ij = b0 + dd α_ij at (x_i, ξ_j): the boundary condition at j = 0, the
    /// trapezoid from (x_{i−1}, 0) at j = 1, Adams–Moulton over (x_{i−2}, ξ_{j−2}),
    /// (x_{i−1}, ξ_{j−1}) beyond.
    #[inline(always)]
    fn beta_relation(&self, j: usize, pa: &[f64], pb: &[f64], ppa: &[f64]) -> (f64, f64) {
        match j {
            0 => (0.0, self.r),
            1 => (pb[0] + self.d * pa[0], self.d),
            _ => (
                pb[j - 1] + self.e * (8.0 * pa[j - 1] - ppa[j - 2]),
                5.0 * self.e,
            ),
        }
    }

    /// Where the α characteristic through (x_i, ξ_j), j < i, outside the uniform band finds
    /// its values: what of the point does not depend on m.
    fn foot(&self, i: usize, j: usize) -> Foot {
        let p1 = j as f64 + self.kappa;
        let last = i - 1;
        // Rows 1 and 2 have too few points for a quadratic stencil; there the diagonal is
        // at most 2h/(λ+μ) away, so trace straight to it.
        if last >= 2 && p1 <= last as f64 + 1e-9 {
            // p1, p2 > 0: truncation is ⌊·⌋ (without the call that baseline x86-64 makes for
            // `floor`).
            let k = (p1 as usize).min(last - 2);
            let w = quad_weights(p1 - k as f64);
            let p2 = j as f64 + 2.0 * self.kappa;
            if i >= 4 && p2 <= (i - 2) as f64 + 1e-9 {
                let k2 = (p2 as usize).min(i - 4);
                Foot::Both {
                    k,
                    w,
                    k2,
                    w2: quad_weights(p2 - k2 as f64),
                }
            } else {
                Foot::Prev { k, w }
            }
        } else {
            // The characteristic reaches the diagonal first, at s = (x_i − ξ_j)/(λ + μ).
            let pp = &self.params;
            let s = (i - j) as f64 * self.h / (pp.lambda + pp.mu);
            Foot::Diagonal {
                x_d: i as f64 * self.h - pp.mu * s,
                half: 0.5 * s,
            }
        }
    }

    /// One point (x_i, ξ_j), j < i, outside the uniform band, with its `foot`: (α, β,
    /// F = cα + m3β). Row i−1 is in `pa`, `pb`, `pf` (length i), row i−2 in `ppa`, `ppf`
    /// (length i−1; empty for i = 1).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn point(
        &self,
        j: usize,
        foot: Foot,
        pa: &[f64],
        pb: &[f64],
        pf: &[f64],
        ppa: &[f64],
        ppf: &[f64],
    ) -> (f64, f64, f64) {
        let (b0, dd) = self.beta_relation(j, pa, pb, ppa);
        let a = match foot {
            Foot::Both { k, w, k2, w2 } => {
                // Adams–Moulton over the feet on rows i−1 and i−2.
                let (af, f1) = (interpolate(w, &pa[k..k + 3]), interpolate(w, &pf[k..k + 3]));
                let f2 = interpolate(w2, &ppf[k2..k2 + 3]);
                (af + self.g * (8.0 * f1 - f2) + self.g5m3 * b0) / self.den_am[j.min(2)]
            }
            Foot::Prev { k, w } => {
                let (af, f1) = (interpolate(w, &pa[k..k + 3]), interpolate(w, &pf[k..k + 3]));
                (af + self.half_row * (f1 + self.m3 * b0)) / self.den_trap[j.min(2)]
            }
            Foot::Diagonal { x_d, half } => {
                let af = self.alpha_diag;
                let f1 = self.c * af + self.m3 * self.beta_diagonal(x_d);
                (af + half * (f1 + self.m3 * b0)) / (1.0 - half * self.cd[j.min(2)])
            }
        };
        let b = b0 + dd * a;
        (a, b, self.c * a + self.m3 * b)
    }

    /// [`super::closed_form::beta_diagonal`] at x, with its two quotients that do not depend
    /// on x kept from [`Coeffs::new`] (the same operations, so the same bits).
    #[inline(always)]
    fn beta_diagonal(&self, x: f64) -> f64 {
        let p = &self.params;
        self.alpha_diag * (self.q_lambda_mu + p.m[1] * x / p.mu)
    }

    /// Row 0: the single point (0, 0).
    fn row0(&self, ca: &mut [f64], cb: &mut [f64], cf: &mut [f64]) {
        ca[0] = self.alpha_diag;
        cb[0] = self.r * self.alpha_diag;
        cf[0] = self.c * ca[0] + self.m3 * cb[0];
    }

    /// The last j of row i's uniform band (below 2: no band).
    fn band_end(&self, i: usize) -> usize {
        let reach = if self.on_nodes { 0 } else { 2 };
        if i >= 4 {
            (i - 1)
                .saturating_sub(self.k0 + reach)
                .min((i - 2).saturating_sub(self.k2 + reach))
        } else {
            0
        }
    }

    /// The points j of row i outside its band (ξ = 0, ξ_1 and those near the diagonal), each
    /// with its foot.
    fn row_feet(&self, i: usize) -> impl Iterator<Item = (usize, Foot)> + '_ {
        let off_band = (0..i.min(2)).chain(self.band_end(i).max(1) + 1..i);
        off_band.map(move |j| (j, self.foot(i, j)))
    }

    /// Fill row i (`ca`, `cb`, `cf`: α, β, F, length i+1) from rows i−1 and i−2 (`prev`:
    /// α, β, F of row i−1, length i, and α, F of row i−2, length i−1, empty for i = 1).
    ///
    /// The row's three outputs are parameters of their own: a mutable reference parameter
    /// tells the compiler that nothing else reaches its memory, so the band's loop runs
    /// without checks for overlap (an array of them does not; at N = 50 the gains measured
    /// 5–20 % faster without the checks).
    #[inline(always)]
    fn row(
        &self,
        i: usize,
        prev: [&[f64]; 5],
        ca: &mut [f64],
        cb: &mut [f64],
        cf: &mut [f64],
        feet: &[(usize, Foot)],
    ) {
        let [pa, pb, pf, ppa, ppf] = prev;
        debug_assert!(i >= 1 && pa.len() == i && ca.len() == i + 1);
        let x_i = i as f64 * self.h;
        ca[i] = self.alpha_diag;
        cb[i] = self.beta_diagonal(x_i);
        cf[i] = self.c * ca[i] + self.m3 * cb[i];

        // Interior band, j = 2..=band_end: uniform stencils j + k0 .. j + k0 + 2 ≤ i − 1 on
        // row i−1 and j + k2 .. j + k2 + 2 ≤ i − 2 on row i−2 (a single node each when κ
        // and 2κ are integers).
        let band_end = self.band_end(i);
        let (c, m3, e, g, inv_den) = (self.c, self.m3, self.e, self.g, self.inv_den);
        let (e5, g5m3) = (5.0 * e, self.g5m3);
        if band_end >= 2 {
            // j = 2..=band_end as t = 0..l on slices of length l (no bounds checks inside).
            let l = band_end - 1;
            let (k0, k2) = (2 + self.k0, 2 + self.k2);
            let (ca, cb, cf) = (&mut ca[2..][..l], &mut cb[2..][..l], &mut cf[2..][..l]);
            let (pam, pbm, ppam) = (&pa[1..][..l], &pb[1..][..l], &ppa[..l]);
            if self.on_nodes {
                let (a1, f1, f2) = (&pa[k0..][..l], &pf[k0..][..l], &ppf[k2..][..l]);
                for t in 0..l {
                    let b0 = pbm[t] + e * (8.0 * pam[t] - ppam[t]);
                    let a = (a1[t] + g * (8.0 * f1[t] - f2[t]) + g5m3 * b0) * inv_den;
                    let b = b0 + e5 * a;
                    ca[t] = a;
                    cb[t] = b;
                    cf[t] = c * a + m3 * b;
                }
            } else {
                let [w0, w1, w2] = self.w;
                let [v0, v1, v2] = self.w2;
                let (a0, a1, a2) = (&pa[k0..][..l], &pa[k0 + 1..][..l], &pa[k0 + 2..][..l]);
                let (f0, f1, f2) = (&pf[k0..][..l], &pf[k0 + 1..][..l], &pf[k0 + 2..][..l]);
                let (h0, h1, h2) = (&ppf[k2..][..l], &ppf[k2 + 1..][..l], &ppf[k2 + 2..][..l]);
                for t in 0..l {
                    let af = w0 * a0[t] + w1 * a1[t] + w2 * a2[t];
                    let ff = w0 * f0[t] + w1 * f1[t] + w2 * f2[t];
                    let fff = v0 * h0[t] + v1 * h1[t] + v2 * h2[t];
                    let b0 = pbm[t] + e * (8.0 * pam[t] - ppam[t]);
                    let a = (af + g * (8.0 * ff - fff) + g5m3 * b0) * inv_den;
                    let b = b0 + e5 * a;
                    ca[t] = a;
                    cb[t] = b;
                    cf[t] = c * a + m3 * b;
                }
            }
        }
        // ξ = 0, ξ_1 and the points near the diagonal: clamped stencils, the trapezoid or the
        // diagonal foot.
        for &(j, foot) in feet {
            let (a, b, f) = self.point(j, foot, pa, pb, pf, ppa, ppf);
            ca[j] = a;
            cb[j] = b;
            cf[j] = f;
        }
    }
}

impl KernelSolver {
    /// Workspace for grids of N intervals per side (N ≥ 2).
    pub fn new(n: usize) -> Result<Self> {
        check_n(n)?;
        let row = || vec![0.0; n + 1];
        Ok(Self {
            n,
            rows: Box::new(Rows {
                prev2_alpha: row(),
                prev_alpha: row(),
                prev_beta: row(),
                cur_alpha: row(),
                cur_beta: row(),
                prev2_f: row(),
                prev_f: row(),
                cur_f: row(),
            }),
            feet: Feet::default(),
        })
    }

    /// Intervals per side.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Gains α(1, ·), β(1, ·) into `out` (length N+1 each), O(N) memory, no allocation.
    pub fn gains(&mut self, params: &PlantParams, out: &mut Gains) -> Result<()> {
        out.check_len(self.n)?;
        self.march_rows(params, |_, _| {})?;
        self.last_row(out)
    }

    /// The gains as [`KernelSolver::gains`], and max |α|, max |β| over the whole triangle,
    /// tracked during the march: O(N) memory.
    pub fn gains_and_max_abs(
        &mut self,
        params: &PlantParams,
        out: &mut Gains,
    ) -> Result<(f64, f64)> {
        out.check_len(self.n)?;
        let (mut a_max, mut b_max) = (0.0_f64, 0.0_f64);
        let on_row = |a: &[f64], b: &[f64]| {
            a_max = a.iter().fold(a_max, |m, v| m.max(v.abs()));
            b_max = b.iter().fold(b_max, |m, v| m.max(v.abs()));
        };
        self.march_rows(params, on_row)?;
        self.last_row(out)?;
        Ok((a_max, b_max))
    }

    /// Both kernels on the whole triangle into `out` (which must have `out.n == N`).
    pub fn kernels(&mut self, params: &PlantParams, out: &mut Kernels) -> Result<()> {
        self.kernels_with(params, out, Lanes::Detect)
    }

    /// [`KernelSolver::kernels`] on the given lanes.
    fn kernels_with(
        &mut self,
        params: &PlantParams,
        out: &mut Kernels,
        lanes: Lanes,
    ) -> Result<()> {
        let len = Triangle { n: self.n }.len();
        if out.n != self.n || out.alpha.len() != len || out.beta.len() != len {
            return Err(Error::LengthMismatch {
                what: "kernels",
                expected: len,
                got: out.alpha.len(),
            });
        }
        let Self { n, rows, feet } = self;
        let mut store = TriangleRows {
            alpha: &mut out.alpha,
            beta: &mut out.beta,
            f: rows,
        };
        // Each row checked while it is in cache (a scan of the whole triangle afterwards
        // read it back from memory: at N = 1000 a third of the solve).
        let mut finite = true;
        march(params, *n, &mut store, feet, lanes, |a, b| {
            finite &= all_finite(a) & all_finite(b);
        })?;
        if finite {
            Ok(())
        } else {
            Err(Error::KernelOverflow { n: *n })
        }
    }

    /// March rows 0..=N in the row buffers (row N stays in `rows.cur_*`), calling
    /// `on_row(α_i, β_i)` on each.
    fn march_rows(
        &mut self,
        params: &PlantParams,
        on_row: impl FnMut(&[f64], &[f64]),
    ) -> Result<()> {
        let Self { n, rows, feet } = self;
        march(params, *n, &mut **rows, feet, Lanes::Detect, on_row)
    }

    /// Row N of the last march into `out`, checked finite.
    fn last_row(&self, out: &mut Gains) -> Result<()> {
        out.alpha.copy_from_slice(&self.rows.cur_alpha);
        out.beta.copy_from_slice(&self.rows.cur_beta);
        finite_or_overflow(&out.alpha, &out.beta, self.n)
    }
}

/// March rows 0..=N of the plant `params` on N intervals in `store`, calling
/// `on_row(α_i, β_i)` on each, on the given lanes.
fn march(
    params: &PlantParams,
    n: usize,
    store: &mut impl RowStore,
    feet: &mut Feet,
    lanes: Lanes,
    on_row: impl FnMut(&[f64], &[f64]),
) -> Result<()> {
    let co = Coeffs::new(params, n)?;
    feet.prepare(&co, n, FEET_BYTES);
    if lanes.avx() {
        // SAFETY: the processor supports AVX (`Lanes::avx`, false off x86-64).
        #[cfg(target_arch = "x86_64")]
        unsafe {
            march_avx(&co, n, store, feet, on_row)
        };
    } else {
        march_portable(&co, n, store, feet, on_row);
    }
    Ok(())
}

/// The rows of [`march`], compiled as they are and inside the AVX twin [`march_avx`], with
/// the rows inlined into one loop: the coefficients stay in registers from row to row, and
/// short rows get the wide lanes too (at N = 50 the gains measured 4.8 → 3.4 µs against
/// AVX rows from 64 points on, called one by one).
#[inline(always)]
fn march_portable(
    co: &Coeffs,
    n: usize,
    store: &mut impl RowStore,
    feet: &mut Feet,
    mut on_row: impl FnMut(&[f64], &[f64]),
) {
    let (_, _, [ca, cb, cf]) = store.rows(0);
    co.row0(ca, cb, cf);
    on_row(ca, cb);
    for i in 1..=n {
        let ([pa, pb, pf], [ppa, ppf], [ca, cb, cf]) = store.rows(i);
        co.row(i, [pa, pb, pf, ppa, ppf], ca, cb, cf, feet.row(co, i));
        on_row(ca, cb);
    }
}

/// [`march_portable`] with AVX enabled (the same operations, so the same bits).
///
/// # Safety
///
/// The processor must support AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn march_avx(
    co: &Coeffs,
    n: usize,
    store: &mut impl RowStore,
    feet: &mut Feet,
    on_row: impl FnMut(&[f64], &[f64]),
) {
    march_portable(co, n, store, feet, on_row)
}

fn finite_or_overflow(a: &[f64], b: &[f64], n: usize) -> Result<()> {
    if all_finite(a) && all_finite(b) {
        Ok(())
    } else {
        Err(Error::KernelOverflow { n })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The feet kept for every row, for some rows (the rest found again per row) or for none
    /// give the same bits, for feet on nodes (λ = μ), between them (λ/μ = 17/6, 1/3) and far
    /// from the diagonal (λ/μ = 50).
    #[test]
    fn kept_feet_and_feet_found_per_row_give_the_same_bits() {
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for (lambda, mu, n) in [
            (1.0, 1.0, 90),
            (17.0, 6.0, 90),
            (1.0, 3.0, 90),
            (50.0, 1.0, 400),
        ] {
            let p = PlantParams::new(lambda, mu, 0.7, [0.4, -0.6, 1.0, 0.8]).unwrap();
            let mut want = Kernels::zeros(n);
            let mut solver = KernelSolver::new(n).unwrap();
            solver.kernels(&p, &mut want).unwrap();
            let kept = solver.feet.starts.len() - 1;
            assert_eq!(kept, n + 1, "all rows kept for λ/μ = {lambda}/{mu}");
            for bytes in [0, 2000, 20_000] {
                let co = Coeffs::new(&p, n).unwrap();
                let mut solver = KernelSolver::new(n).unwrap();
                solver.feet.prepare(&co, n, bytes);
                assert!(solver.feet.starts.len() - 1 < kept);
                let mut got = Kernels::zeros(n);
                solver.kernels(&p, &mut got).unwrap();
                let what = format!("λ/μ = {lambda}/{mu}, {bytes} bytes");
                assert_eq!(bits(&got.alpha), bits(&want.alpha), "α, {what}");
                assert_eq!(bits(&got.beta), bits(&want.beta), "β, {what}");
            }
        }
    }

    /// Couplings whose pivots pass but whose kernels grow past f64 (α grows like e^{(m1−m4)s}
    /// along its characteristic: m1 = 1190 at N = 600 overflows, half of it reaches 10¹³³) are
    /// an overflow error, not infinities, from the gains and from the whole triangle, on either
    /// lanes.
    #[test]
    fn kernels_past_f64_are_an_overflow_error() {
        let n = 600;
        let p = PlantParams::new(1.0, 1.0, 1.0, [1190.0, 0.5, 1.0, 0.0]).unwrap();
        let mut solver = KernelSolver::new(n).unwrap();
        let overflow = |r: Result<()>| matches!(r, Err(Error::KernelOverflow { n: 600 }));
        assert!(overflow(solver.gains(&p, &mut Gains::zeros(n))));
        for lanes in [Lanes::Detect, Lanes::Portable] {
            assert!(overflow(solver.kernels_with(
                &p,
                &mut Kernels::zeros(n),
                lanes
            )));
        }
        // Half the coupling stays finite.
        let p = PlantParams::new(1.0, 1.0, 1.0, [595.0, 0.5, 1.0, 0.0]).unwrap();
        assert!(solver.kernels(&p, &mut Kernels::zeros(n)).is_ok());
    }

    /// The march with AVX gives the portable march's bits: the whole triangle marched on
    /// baseline x86-64 registers is the solver's, for feet on nodes (λ = μ) and between them
    /// (λ/μ = 17/6), on rows short and long.
    #[test]
    fn avx_rows_give_the_portable_rows_bits() {
        let n = 104;
        for (lambda, mu) in [(1.0, 1.0), (17.0, 6.0)] {
            let p = PlantParams::new(lambda, mu, 0.7, [0.4, -0.6, 1.0, 0.8]).unwrap();
            let mut want = Kernels::zeros(n);
            KernelSolver::new(n)
                .unwrap()
                .kernels(&p, &mut want)
                .unwrap();
            let mut portable = Kernels::zeros(n);
            KernelSolver::new(n)
                .unwrap()
                .kernels_with(&p, &mut portable, Lanes::Portable)
                .unwrap();
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(&portable.alpha),
                bits(&want.alpha),
                "α for λ/μ = {lambda}/{mu}"
            );
            assert_eq!(
                bits(&portable.beta),
                bits(&want.beta),
                "β for λ/μ = {lambda}/{mu}"
            );
        }
    }
}
