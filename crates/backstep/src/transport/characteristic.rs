//! Semi-Lagrangian step with cubic Lagrange interpolation (see the module docs).

use super::{Advection, Foot};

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

/// The longest stretch of interior feet whose stencils start a fixed number of nodes behind
/// their point (foot j on nodes j − `offset` .. j − `offset` + 4): for a constant speed, every
/// point away from the ends. Its weights are kept as four arrays, so that the step over it
/// reads contiguous memory and vectorises, with the same arithmetic, point for point, as
/// [`Foot::Interior`].
#[derive(Debug, Clone)]
pub(super) struct Shifted {
    first: usize,
    offset: usize,
    w: [Vec<f64>; 4],
}

/// Stretches shorter than this are left to the per-point loop.
const MIN_SHIFTED: usize = 8;

impl Shifted {
    pub(super) fn find(feet: &[Foot]) -> Option<Self> {
        let lag = |j: usize| match feet[j] {
            Foot::Interior { start, .. } if start <= j => Some(j - start),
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
            offset: lag(first)?,
            w,
        })
    }

    /// Points `first..first + len` of the step.
    pub(super) fn range(&self) -> std::ops::Range<usize> {
        self.first..self.first + self.w[0].len()
    }

    /// The step over the stretch, with AVX (four lanes) where the processor has it: the
    /// same IEEE operations in the same order per point, so the same bits either way.
    fn step(&self, dt: f64, u_old: &[f64], s_old: &[f64], s_new: &[f64], out: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the processor supports AVX, checked just above.
            unsafe { self.step_avx(dt, u_old, s_old, s_new, out) };
            return;
        }
        self.step_portable(dt, u_old, s_old, s_new, out);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn step_avx(
        &self,
        dt: f64,
        u_old: &[f64],
        s_old: &[f64],
        s_new: &[f64],
        out: &mut [f64],
    ) {
        self.step_portable(dt, u_old, s_old, s_new, out);
    }

    #[inline(always)]
    fn step_portable(&self, dt: f64, u_old: &[f64], s_old: &[f64], s_new: &[f64], out: &mut [f64]) {
        let len = self.w[0].len();
        let from = self.first - self.offset;
        let (u, s) = (&u_old[from..from + len + 3], &s_old[from..from + len + 3]);
        let (s_new, out) = (&s_new[self.first..][..len], &mut out[self.first..][..len]);
        let [w0, w1, w2, w3] = &self.w;
        let (w0, w1, w2, w3) = (&w0[..len], &w1[..len], &w2[..len], &w3[..len]);
        for k in 0..len {
            let uf = w0[k] * u[k] + w1[k] * u[k + 1] + w2[k] * u[k + 2] + w3[k] * u[k + 3];
            let sf = w0[k] * s[k] + w1[k] * s[k + 1] + w2[k] * s[k + 2] + w3[k] * s[k + 3];
            out[k] = uf + 0.5 * dt * (sf + s_new[k]);
        }
    }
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
    let dt = adv.dt;
    let b = adv.inflow_node();
    let skip = adv.shifted.as_ref().map_or(0..0, |r| r.range());
    let rest = (0..skip.start).chain(skip.end.max(skip.start)..adv.feet.len());
    for j in rest {
        out[j] = match adv.feet[j] {
            Foot::Interior { start, w } => {
                let u = &u_old[start..start + 4];
                let s = &s_old[start..start + 4];
                let uf = w[0] * u[0] + w[1] * u[1] + w[2] * u[2] + w[3] * u[3];
                let sf = w[0] * s[0] + w[1] * s[1] + w[2] * s[2] + w[3] * s[3];
                uf + 0.5 * dt * (sf + s_new[j])
            }
            Foot::Inflow { tau } => {
                // Entered at t + dt − τ; boundary data and source linear in time over the step.
                let theta = 1.0 - tau / dt;
                let g = (1.0 - theta) * g_old + theta * g_new;
                let sb = (1.0 - theta) * s_old[b] + theta * s_new[b];
                g + 0.5 * tau * (sb + s_new[j])
            }
        };
    }
    if let Some(r) = &adv.shifted {
        r.step(dt, u_old, s_old, s_new, out);
    }
}
