//! Second-order marching solver of the kernel Goursat problem.
//!
//! Row x_i depends on row x_{i−1} only, so the solver marches in x at O(N²) cost:
//!
//! * β follows the diagonal direction: from (x_{i−1}, ξ_{j−1}) to (x_i, ξ_j),
//!   `β_ij = β_{i−1,j−1} + h m2/(2μ) (α_ij + α_{i−1,j−1})` (trapezoid), and `β_i0 = qλ/μ α_i0`.
//! * α follows (μ, −λ): traced back by s = h/μ it lands on row i−1 at ξ_j + (λ/μ) h, where it
//!   is interpolated quadratically; near the diagonal (and on rows 1, 2) it is traced to ξ = x
//!   instead, where
//!   α = −m3/(λ+μ) and β is known in closed form ([`beta_diagonal`]). The trapezoid rule along
//!   the characteristic, `α_ij = α_f + s/2 [(m1−m4)(α_ij + α_f) + m3 (β_ij + β_f)]`, couples α_ij
//!   and β_ij; the 2×2 local system is solved in closed form.
//!
//! Local errors are O(h³) (trapezoid and quadratic interpolation), so the solver is second order.

use super::closed_form::beta_diagonal;
use super::{Gains, Kernels};
use crate::error::{Error, Result};
use crate::grid::{check_n, Triangle};
use crate::plant::PlantParams;

/// Reusable workspace: after [`KernelSolver::new`] no solve allocates.
#[derive(Debug, Clone)]
pub struct KernelSolver {
    n: usize,
    prev_alpha: Vec<f64>,
    prev_beta: Vec<f64>,
    cur_alpha: Vec<f64>,
    cur_beta: Vec<f64>,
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
    /// m1 − m4.
    c: f64,
    m3: f64,
    /// h m2 / (2μ): the β trapezoid factor.
    d: f64,
    /// Row-foot step s = h/μ: c s/2, m3 s/2 and 1/(1 − c s/2 − m3 s/2 · d).
    c1: f64,
    c2: f64,
    inv_den: f64,
    /// Quadratic interpolation offset ⌊κ⌋ and weights at t = κ − ⌊κ⌋ for the interior band.
    k0: usize,
    w: [f64; 3],
    params: PlantParams,
}

/// Smallest pivot 1 − c1 − c2 d of a local trapezoid system that the march accepts.
const MIN_PIVOT: f64 = 1e-3;

/// Largest N suggested as a remedy for a too-coarse grid.
const MAX_SUGGESTED_N: usize = 100_000_000;

/// Check the pivot 1 − a h − b h² (h = 1/N) of a local trapezoid solve; name the smallest N
/// at which it passes when it does not.
pub(super) fn check_pivot(pivot: &'static str, a: f64, b: f64, n: usize) -> Result<()> {
    let value_at = |n: usize| {
        let h = 1.0 / n as f64;
        1.0 - a * h - b * h * h
    };
    let value = value_at(n);
    if value >= MIN_PIVOT {
        return Ok(());
    }
    // The pivot tends to 1 as N grows; find the first N that passes by doubling + bisection.
    let mut hi = n.max(1);
    while value_at(hi).is_nan() || value_at(hi) < MIN_PIVOT {
        if hi >= MAX_SUGGESTED_N {
            return Err(Error::GridTooCoarse {
                pivot,
                value,
                n,
                remedy: format!(
                    "no grid up to N = {MAX_SUGGESTED_N} is fine enough: the coefficients are far too large"
                ),
            });
        }
        hi = (2 * hi).min(MAX_SUGGESTED_N);
    }
    let mut lo = n;
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if value_at(mid) >= MIN_PIVOT {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Err(Error::GridTooCoarse {
        pivot,
        value,
        n,
        remedy: format!("use N ≥ {hi}"),
    })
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
        let c1 = 0.5 * s * c;
        let c2 = 0.5 * s * m3;
        let den = 1.0 - c1 - c2 * d;
        // κ within 1e-9 of an integer lands on a grid point.
        let k0f = (kappa + 1e-9).floor();
        let t = (kappa - k0f).max(0.0);
        let coeffs = Self {
            h,
            kappa,
            r: p.q * kappa,
            alpha_diag: -m3 / (p.lambda + p.mu),
            c,
            m3,
            d,
            c1,
            c2,
            inv_den: 1.0 / den,
            k0: k0f as usize,
            w: quad_weights(t),
            params: p,
        };
        // The interior solves; the j = 0 solve uses d → r; the diagonal-foot solves use
        // s ≤ h/μ, where the pivot is no smaller.
        let a = c / (2.0 * p.mu);
        check_pivot(
            "1 − h(m1−m4)/(2μ) − h² m2 m3/(4μ²)",
            a,
            m2 * m3 / (4.0 * p.mu * p.mu),
            n,
        )?;
        check_pivot(
            "1 − h(m1−m4)/(2μ) − h q λ m3/(2μ²)",
            a + m3 * coeffs.r / (2.0 * p.mu),
            0.0,
            n,
        )?;
        debug_assert!(den >= MIN_PIVOT);
        Ok(coeffs)
    }

    /// Solve the 2×2 trapezoid system for (α_ij, β_ij) given the α-foot (step s, values
    /// α_f, β_f) and the β relation β = b0 + d α.
    #[inline]
    fn local(&self, s: f64, alpha_f: f64, beta_f: f64, b0: f64, d: f64) -> (f64, f64) {
        let c1 = 0.5 * s * self.c;
        let c2 = 0.5 * s * self.m3;
        let a0 = alpha_f * (1.0 + c1) + c2 * beta_f;
        let a = (a0 + c2 * b0) / (1.0 - c1 - c2 * d);
        (a, b0 + d * a)
    }

    /// α-foot of (x_i, ξ_j), j < i: (s, α_f, β_f), with row i−1 in `pa`, `pb` (length i).
    #[inline]
    fn foot(&self, i: usize, j: usize, pa: &[f64], pb: &[f64]) -> (f64, f64, f64) {
        let p = j as f64 + self.kappa;
        let last = i - 1;
        // Rows 1 and 2 have too few points for a quadratic stencil; there the diagonal is
        // at most 2h/(λ+μ) away, so trace straight to it.
        if last >= 2 && p <= last as f64 + 1e-9 {
            let s = self.h / self.params.mu;
            let k = (p.floor() as usize).min(last - 2);
            let w = quad_weights(p - k as f64);
            let af = w[0] * pa[k] + w[1] * pa[k + 1] + w[2] * pa[k + 2];
            let bf = w[0] * pb[k] + w[1] * pb[k + 1] + w[2] * pb[k + 2];
            (s, af, bf)
        } else {
            // The characteristic reaches the diagonal first, at s = (x_i − ξ_j)/(λ + μ).
            let pp = &self.params;
            let s = (i - j) as f64 * self.h / (pp.lambda + pp.mu);
            let x_d = i as f64 * self.h - pp.mu * s;
            (s, self.alpha_diag, beta_diagonal(pp, x_d))
        }
    }

    /// Row 0: the single point (0, 0).
    fn row0(&self, ca: &mut [f64], cb: &mut [f64]) {
        ca[0] = self.alpha_diag;
        cb[0] = self.r * self.alpha_diag;
    }

    /// Fill row i (`ca`, `cb`, length i+1) from row i−1 (`pa`, `pb`, length i).
    fn row(&self, i: usize, pa: &[f64], pb: &[f64], ca: &mut [f64], cb: &mut [f64]) {
        debug_assert!(i >= 1 && pa.len() == i && ca.len() == i + 1);
        let x_i = i as f64 * self.h;
        ca[i] = self.alpha_diag;
        cb[i] = beta_diagonal(&self.params, x_i);

        // ξ = 0: β = r α.
        let (s, af, bf) = self.foot(i, 0, pa, pb);
        let (a, b) = self.local(s, af, bf, 0.0, self.r);
        ca[0] = a;
        cb[0] = b;

        // Interior band: uniform stencil j + k0 .. j + k0 + 2 ≤ i − 1.
        let band_end = (i - 1).saturating_sub(self.k0 + 2);
        if band_end >= 1 {
            let [w0, w1, w2] = self.w;
            let (c1, c2, d, inv_den) = (self.c1, self.c2, self.d, self.inv_den);
            let k0 = self.k0;
            let na = &pa[1 + k0..];
            let nb = &pb[1 + k0..];
            for j in 1..=band_end {
                let q = j - 1;
                let af = w0 * na[q] + w1 * na[q + 1] + w2 * na[q + 2];
                let bf = w0 * nb[q] + w1 * nb[q + 1] + w2 * nb[q + 2];
                let b0 = pb[q] + d * pa[q];
                let a = (af * (1.0 + c1) + c2 * bf + c2 * b0) * inv_den;
                ca[j] = a;
                cb[j] = b0 + d * a;
            }
        }
        // Near the diagonal: clamped stencil or diagonal foot.
        for j in (band_end + 1).max(1)..i {
            let (s, af, bf) = self.foot(i, j, pa, pb);
            let b0 = pb[j - 1] + self.d * pa[j - 1];
            let (a, b) = self.local(s, af, bf, b0, self.d);
            ca[j] = a;
            cb[j] = b;
        }
    }
}

impl KernelSolver {
    /// Workspace for grids of N intervals per side (N ≥ 2).
    pub fn new(n: usize) -> Result<Self> {
        check_n(n)?;
        Ok(Self {
            n,
            prev_alpha: vec![0.0; n + 1],
            prev_beta: vec![0.0; n + 1],
            cur_alpha: vec![0.0; n + 1],
            cur_beta: vec![0.0; n + 1],
        })
    }

    /// Intervals per side.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Gains α(1, ·), β(1, ·) into `out` (length N+1 each), O(N) memory, no allocation.
    pub fn gains(&mut self, params: &PlantParams, out: &mut Gains) -> Result<()> {
        self.march_rows(params, out, |_, _| {})
    }

    /// The gains as [`KernelSolver::gains`], and max |α|, max |β| over the whole triangle,
    /// tracked during the march: O(N) memory.
    pub fn gains_and_max_abs(
        &mut self,
        params: &PlantParams,
        out: &mut Gains,
    ) -> Result<(f64, f64)> {
        let (mut a_max, mut b_max) = (0.0_f64, 0.0_f64);
        self.march_rows(params, out, |a, b| {
            a_max = a.iter().fold(a_max, |m, v| m.max(v.abs()));
            b_max = b.iter().fold(b_max, |m, v| m.max(v.abs()));
        })?;
        Ok((a_max, b_max))
    }

    /// March rows 0..=N in two row buffers, calling `on_row(α_i, β_i)` on each; the last row
    /// goes into `out`.
    fn march_rows(
        &mut self,
        params: &PlantParams,
        out: &mut Gains,
        mut on_row: impl FnMut(&[f64], &[f64]),
    ) -> Result<()> {
        out.check_len(self.n)?;
        let co = Coeffs::new(params, self.n)?;
        co.row0(&mut self.cur_alpha[..1], &mut self.cur_beta[..1]);
        on_row(&self.cur_alpha[..1], &self.cur_beta[..1]);
        for i in 1..=self.n {
            std::mem::swap(&mut self.prev_alpha, &mut self.cur_alpha);
            std::mem::swap(&mut self.prev_beta, &mut self.cur_beta);
            co.row(
                i,
                &self.prev_alpha[..i],
                &self.prev_beta[..i],
                &mut self.cur_alpha[..=i],
                &mut self.cur_beta[..=i],
            );
            on_row(&self.cur_alpha[..=i], &self.cur_beta[..=i]);
        }
        out.alpha.copy_from_slice(&self.cur_alpha);
        out.beta.copy_from_slice(&self.cur_beta);
        finite_or_overflow(&out.alpha, &out.beta, self.n)
    }

    /// Both kernels on the whole triangle into `out` (which must have `out.n == N`).
    pub fn kernels(&mut self, params: &PlantParams, out: &mut Kernels) -> Result<()> {
        let len = Triangle { n: self.n }.len();
        if out.n != self.n || out.alpha.len() != len || out.beta.len() != len {
            return Err(Error::LengthMismatch {
                what: "kernels",
                expected: len,
                got: out.alpha.len(),
            });
        }
        let co = Coeffs::new(params, self.n)?;
        co.row0(&mut out.alpha[..1], &mut out.beta[..1]);
        for i in 1..=self.n {
            let s = Triangle::row_start(i);
            let (pa, ca) = out.alpha.split_at_mut(s);
            let (pb, cb) = out.beta.split_at_mut(s);
            let p0 = Triangle::row_start(i - 1);
            co.row(i, &pa[p0..], &pb[p0..], &mut ca[..=i], &mut cb[..=i]);
        }
        finite_or_overflow(&out.alpha, &out.beta, self.n)
    }
}

fn finite_or_overflow(a: &[f64], b: &[f64], n: usize) -> Result<()> {
    if a.iter().chain(b).all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Error::KernelOverflow { n })
    }
}
