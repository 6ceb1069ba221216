//! Semi-Lagrangian step with cubic Lagrange interpolation (see the module docs).

use super::{Advection, Foot};
use crate::simd::avx_twin;

/// Lagrange weights on nodes 0, 1, 2, 3 at position t (in cells from node 0).
fn cubic_weights(t: f64) -> [f64; 4] {
    let (a, b, c, d) = (t, t - 1.0, t - 2.0, t - 3.0);
    [
        -b * c * d / 6.0,
        a * c * d / 2.0,
        -a * b * d / 2.0,
        a * b * c / 6.0,
    ]
}

/// Foot of the characteristic through x_j at t + dt.
pub(super) fn foot(j: usize, n: usize, speed: f64, dt: f64) -> Foot {
    let dx = 1.0 / n as f64;
    let x = j as f64 * dx;
    let x_foot = x - speed * dt;
    if x_foot < -1e-12 {
        return Foot::Inflow { tau: x / speed };
    }
    if x_foot > 1.0 + 1e-12 {
        return Foot::Inflow {
            tau: (1.0 - x) / -speed,
        };
    }
    let p = (x_foot / dx).clamp(0.0, n as f64);
    let start = (p.floor() as usize).saturating_sub(1).min(n - 3);
    Foot::Interior {
        start,
        w: cubic_weights(p - start as f64),
    }
}

/// Foot of the characteristic through x_j at t + dt for a speed that varies in x, read off
/// the travel time T(x) = ∫₀ˣ dy/|c(y)| (`travel`, on the nodes): the foot lies at
/// T(x_j) ∓ dt, and values there are interpolated by cubic Lagrange in the variable T.
pub(super) fn foot_varying(j: usize, travel: &[f64], rightwards: bool, dt: f64) -> Foot {
    let n = travel.len() - 1;
    let t_foot = if rightwards {
        travel[j] - dt
    } else {
        travel[j] + dt
    };
    let tol = 1e-12 * travel[n];
    if t_foot < -tol {
        return Foot::Inflow { tau: travel[j] };
    }
    if t_foot > travel[n] + tol {
        return Foot::Inflow {
            tau: travel[n] - travel[j],
        };
    }
    let t_foot = t_foot.clamp(0.0, travel[n]);
    let p = travel.partition_point(|&t| t <= t_foot).saturating_sub(1);
    let start = p.saturating_sub(1).min(n - 3);
    let t = &travel[start..start + 4];
    let w = std::array::from_fn(|a| {
        (0..4)
            .filter(|&b| b != a)
            .map(|b| (t_foot - t[b]) / (t[a] - t[b]))
            .product()
    });
    Foot::Interior { start, w }
}

/// The longest stretch of interior feet whose stencils start a fixed number of nodes from their
/// point (foot j on nodes j + o .. j + o + 4, o < 0 behind it, o > 0 ahead of a leftward speed
/// above CFL 1): for a constant speed, every point away from the ends. Its weights are kept as
/// four arrays, so that the step over it reads contiguous memory and vectorises, with the same
/// arithmetic, point for point, as [`Foot::Interior`].
#[derive(Debug, Clone)]
pub(super) struct Shifted {
    first: usize,
    /// The first node of the first point's stencil.
    from: usize,
    w: [Vec<f64>; 4],
}

/// Stretches shorter than this are left to the per-point loop.
const MIN_SHIFTED: usize = 8;

impl Shifted {
    pub(super) fn find(feet: &[Foot]) -> Option<Self> {
        // The stencil's first node relative to the point: behind it for rightward speeds,
        // ahead of it for leftward speeds above CFL 1.
        let lag = |j: usize| match feet[j] {
            Foot::Interior { start, .. } => Some(start as isize - j as isize),
            _ => None,
        };
        let (mut best, mut first) = ((0, 0), 0);
        for j in 0..=feet.len() {
            let ends = j == feet.len() || lag(j).is_none() || lag(j) != lag(first);
            if ends {
                if lag(first).is_some() && j - first > best.1 - best.0 {
                    best = (first, j);
                }
                first = j;
            }
        }
        let (first, end) = best;
        if end - first < MIN_SHIFTED {
            return None;
        }
        let w = std::array::from_fn(|k| {
            feet[first..end]
                .iter()
                .map(|f| match f {
                    Foot::Interior { w, .. } => w[k],
                    Foot::Inflow { .. } => unreachable!("the stretch holds interior feet only"),
                })
                .collect()
        });
        Some(Self {
            first,
            from: first.checked_add_signed(lag(first)?)?,
            w,
        })
    }

    /// Points `first..first + len` of the step.
    pub(super) fn range(&self) -> std::ops::Range<usize> {
        self.first..self.first + self.w[0].len()
    }

    // The passes over the stretch, each with AVX where the processor has it (crate::simd).
    avx_twin!(step, step_avx, step_portable, (
        dt: f64,
        u_old: &[f64],
        s_old: &[f64],
        s_new: &[f64],
        out: &mut [f64],
    ));
    avx_twin!(predict, predict_avx, predict_portable, (
        dt: f64,
        u_old: &[f64],
        s_old: &[f64],
        out: &mut [f64],
        feet: &mut AtFeet,
    ));
    avx_twin!(fused, fused_avx, fused_portable, (
        dt: f64,
        forced: &mut [Forced<'_>; 2],
        unforced: &mut Unforced<'_>,
    ));

    /// The nodes the stretch reads (from `from`) and the points it writes (from
    /// `first`), as slices of its length.
    #[inline(always)]
    fn weights(&self) -> (usize, usize, [&[f64]; 4]) {
        let len = self.w[0].len();
        let [w0, w1, w2, w3] = &self.w;
        (
            len,
            self.from,
            [&w0[..len], &w1[..len], &w2[..len], &w3[..len]],
        )
    }

    #[inline(always)]
    fn step_portable(&self, dt: f64, u_old: &[f64], s_old: &[f64], s_new: &[f64], out: &mut [f64]) {
        let (len, from, [w0, w1, w2, w3]) = self.weights();
        let (u, s) = (&u_old[from..from + len + 3], &s_old[from..from + len + 3]);
        let (s_new, out) = (&s_new[self.first..][..len], &mut out[self.first..][..len]);
        for k in 0..len {
            let uf = w0[k] * u[k] + w1[k] * u[k + 1] + w2[k] * u[k + 2] + w3[k] * u[k + 3];
            let sf = w0[k] * s[k] + w1[k] * s[k + 1] + w2[k] * s[k + 2] + w3[k] * s[k + 3];
            out[k] = uf + 0.5 * dt * (sf + s_new[k]);
        }
    }

    #[inline(always)]
    fn predict_portable(
        &self,
        dt: f64,
        u_old: &[f64],
        s_old: &[f64],
        out: &mut [f64],
        feet: &mut AtFeet,
    ) {
        let (len, from, [w0, w1, w2, w3]) = self.weights();
        let (u, s) = (&u_old[from..from + len + 3], &s_old[from..from + len + 3]);
        let s_here = &s_old[self.first..][..len];
        let out = &mut out[self.first..][..len];
        let (u_feet, s_feet) = (
            &mut feet.u[self.first..][..len],
            &mut feet.s[self.first..][..len],
        );
        for k in 0..len {
            let uf = w0[k] * u[k] + w1[k] * u[k + 1] + w2[k] * u[k + 2] + w3[k] * u[k + 3];
            let sf = w0[k] * s[k] + w1[k] * s[k + 1] + w2[k] * s[k + 2] + w3[k] * s[k + 3];
            u_feet[k] = uf;
            s_feet[k] = sf;
            out[k] = uf + 0.5 * dt * (sf + s_here[k]);
        }
    }

    /// The loop of [`Shifted::step_portable`] for both forced states and that of a sourceless
    /// step (`uf + 0`, see [`unforced_at`]) for the third, in one, reading each weight once.
    #[inline(always)]
    fn fused_portable(&self, dt: f64, forced: &mut [Forced<'_>; 2], unforced: &mut Unforced<'_>) {
        let (len, from, [w0, w1, w2, w3]) = self.weights();
        let first = self.first;
        let [a, b] = forced;
        let (ua, sa) = (
            &a.u_old[from..from + len + 3],
            &a.s_old[from..from + len + 3],
        );
        let (sa_new, out_a) = (&a.s_new[first..][..len], &mut a.out[first..][..len]);
        let (ub, sb) = (
            &b.u_old[from..from + len + 3],
            &b.s_old[from..from + len + 3],
        );
        let (sb_new, out_b) = (&b.s_new[first..][..len], &mut b.out[first..][..len]);
        let uc = &unforced.u_old[from..from + len + 3];
        let out_c = &mut unforced.out[first..][..len];
        for k in 0..len {
            let (w0, w1, w2, w3) = (w0[k], w1[k], w2[k], w3[k]);
            let uf = w0 * ua[k] + w1 * ua[k + 1] + w2 * ua[k + 2] + w3 * ua[k + 3];
            let sf = w0 * sa[k] + w1 * sa[k + 1] + w2 * sa[k + 2] + w3 * sa[k + 3];
            out_a[k] = uf + 0.5 * dt * (sf + sa_new[k]);
            let uf = w0 * ub[k] + w1 * ub[k + 1] + w2 * ub[k + 2] + w3 * ub[k + 3];
            let sf = w0 * sb[k] + w1 * sb[k + 1] + w2 * sb[k + 2] + w3 * sb[k + 3];
            out_b[k] = uf + 0.5 * dt * (sf + sb_new[k]);
            let uf = w0 * uc[k] + w1 * uc[k + 1] + w2 * uc[k + 2] + w3 * uc[k + 3];
            out_c[k] = uf + 0.0;
        }
    }
}

/// u and s of the last [`Advection::predict`] interpolated at each interior foot, in the
/// order of its arithmetic, so that [`Advection::correct`] repeats none of it.
#[derive(Debug, Clone, Default)]
pub struct AtFeet {
    pub(super) u: Vec<f64>,
    pub(super) s: Vec<f64>,
}

impl AtFeet {
    /// Room for a grid of N intervals.
    pub fn new(n: usize) -> Self {
        Self {
            u: vec![0.0; n + 1],
            s: vec![0.0; n + 1],
        }
    }
}

/// u and s interpolated at an interior foot.
#[inline]
fn at_foot(start: usize, w: &[f64; 4], u_old: &[f64], s_old: &[f64]) -> (f64, f64) {
    let u = &u_old[start..start + 4];
    let s = &s_old[start..start + 4];
    let uf = w[0] * u[0] + w[1] * u[1] + w[2] * u[2] + w[3] * u[3];
    let sf = w[0] * s[0] + w[1] * s[1] + w[2] * s[2] + w[3] * s[3];
    (uf, sf)
}

/// A point whose characteristic enters through the inflow boundary at t + dt − τ: boundary
/// data and source linear in time over the step.
#[inline]
fn inflow(tau: f64, dt: f64, g: (f64, f64), s_b: (f64, f64), s_new: f64) -> f64 {
    let theta = 1.0 - tau / dt;
    let g = (1.0 - theta) * g.0 + theta * g.1;
    let sb = (1.0 - theta) * s_b.0 + theta * s_b.1;
    g + 0.5 * tau * (sb + s_new)
}

/// The points outside the vectorised stretch (near the ends), in order.
fn rest(adv: &Advection) -> impl Iterator<Item = usize> {
    let skip = adv.shifted.as_ref().map_or(0..0, |r| r.range());
    (0..skip.start).chain(skip.end.max(skip.start)..adv.feet.len())
}

pub(super) fn step(
    adv: &Advection,
    u_old: &[f64],
    s_old: &[f64],
    s_new: &[f64],
    g_old: f64,
    g_new: f64,
    out: &mut [f64],
) {
    let (dt, b) = (adv.dt, adv.inflow_node());
    for j in rest(adv) {
        out[j] = step_at(adv.feet[j], dt, b, j, u_old, (s_old, s_new), (g_old, g_new));
    }
    if let Some(r) = &adv.shifted {
        r.step(dt, u_old, s_old, s_new, out);
    }
}

/// One point j of [`step`] (b: the inflow node).
#[inline]
fn step_at(
    foot: Foot,
    dt: f64,
    b: usize,
    j: usize,
    u_old: &[f64],
    s: (&[f64], &[f64]),
    g: (f64, f64),
) -> f64 {
    match foot {
        Foot::Interior { start, w } => {
            let (uf, sf) = at_foot(start, &w, u_old, s.0);
            uf + 0.5 * dt * (sf + s.1[j])
        }
        Foot::Inflow { tau } => inflow(tau, dt, g, (s.0[b], s.1[b]), s.1[j]),
    }
}

/// [`step`] with the source at t + dt equal to the one at t, keeping the values at the feet.
pub(super) fn predict(
    adv: &Advection,
    u_old: &[f64],
    s_old: &[f64],
    g: (f64, f64),
    out: &mut [f64],
    feet: &mut AtFeet,
) {
    let (dt, b) = (adv.dt, adv.inflow_node());
    for j in rest(adv) {
        out[j] = match adv.feet[j] {
            Foot::Interior { start, w } => {
                let (uf, sf) = at_foot(start, &w, u_old, s_old);
                (feet.u[j], feet.s[j]) = (uf, sf);
                uf + 0.5 * dt * (sf + s_old[j])
            }
            Foot::Inflow { tau } => inflow(tau, dt, g, (s_old[b], s_old[b]), s_old[j]),
        };
    }
    if let Some(r) = &adv.shifted {
        r.predict(dt, u_old, s_old, out, feet);
    }
}

avx_twin! {
    /// [`step`] from the values at the feet that [`predict`] kept for the same u and s at t.
    pub(super) fn correct(
        adv: &Advection,
        feet: &AtFeet,
        s_old: &[f64],
        s_new: &[f64],
        g: (f64, f64),
        out: &mut [f64],
    ) {
        let (dt, b) = (adv.dt, adv.inflow_node());
        for j in rest(adv) {
            out[j] = match adv.feet[j] {
                Foot::Interior { .. } => feet.u[j] + 0.5 * dt * (feet.s[j] + s_new[j]),
                Foot::Inflow { tau } => inflow(tau, dt, g, (s_old[b], s_new[b]), s_new[j]),
            };
        }
        if let Some(r) = &adv.shifted {
            let range = r.range();
            let (u, s) = (&feet.u[range.clone()], &feet.s[range.clone()]);
            let (s_new, out) = (&s_new[range.clone()], &mut out[range]);
            for k in 0..out.len() {
                out[k] = u[k] + 0.5 * dt * (s[k] + s_new[k]);
            }
        }
    }
}

/// One point of a step with a source that vanishes: the same bits as with zero arrays,
/// whose terms all add up to +0 (the Lagrange weights sum to 1, so one product of each sum
/// is +0).
#[inline]
fn unforced_at(foot: Foot, dt: f64, u_old: &[f64], g: (f64, f64)) -> f64 {
    match foot {
        Foot::Interior { start, w } => {
            let u = &u_old[start..start + 4];
            (w[0] * u[0] + w[1] * u[1] + w[2] * u[2] + w[3] * u[3]) + 0.0
        }
        Foot::Inflow { tau } => {
            let theta = 1.0 - tau / dt;
            ((1.0 - theta) * g.0 + theta * g.1) + 0.0
        }
    }
}

/// A state that a fused step advances with a source: u at t, the source at t and t + dt, the
/// inflow values at t and t + dt, and where u at t + dt goes.
#[derive(Debug)]
pub struct Forced<'a> {
    /// u at t.
    pub u_old: &'a [f64],
    /// The source at t.
    pub s_old: &'a [f64],
    /// The source at t + dt.
    pub s_new: &'a [f64],
    /// Inflow values at t and t + dt.
    pub g: (f64, f64),
    /// u at t + dt.
    pub out: &'a mut [f64],
}

/// A state that a fused step advances without a source.
#[derive(Debug)]
pub struct Unforced<'a> {
    /// u at t.
    pub u_old: &'a [f64],
    /// Inflow values at t and t + dt.
    pub g: (f64, f64),
    /// u at t + dt.
    pub out: &'a mut [f64],
}

/// [`step`] of both forced states and the sourceless step of the third, in one pass over the
/// vectorised stretch: the same bits as three steps.
pub(super) fn fused(adv: &Advection, mut forced: [Forced<'_>; 2], mut unforced: Unforced<'_>) {
    let (dt, b) = (adv.dt, adv.inflow_node());
    for j in rest(adv) {
        for f in &mut forced {
            f.out[j] = step_at(adv.feet[j], dt, b, j, f.u_old, (f.s_old, f.s_new), f.g);
        }
        unforced.out[j] = unforced_at(adv.feet[j], dt, unforced.u_old, unforced.g);
    }
    if let Some(r) = &adv.shifted {
        r.fused(dt, &mut forced, &mut unforced);
    }
}
