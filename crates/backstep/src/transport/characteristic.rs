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
    for (j, foot) in adv.feet.iter().enumerate() {
        out[j] = match *foot {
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
}
