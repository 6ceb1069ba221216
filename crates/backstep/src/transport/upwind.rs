//! First-order upwind step: `u_j' = u_j − ν_j (u_j − u_{j∓1}) + dt s_j`, ν_j = |c(x_j)| dt/dx ≤ 1.

use super::Advection;

pub(super) fn step(adv: &Advection, u_old: &[f64], s_old: &[f64], g_new: f64, out: &mut [f64]) {
    let dt = adv.dt;
    march(adv, u_old, g_new, out, |j| dt * s_old[j]);
}

/// [`step`] with s ≡ 0: the same bits, since dt · 0 adds +0.
pub(super) fn unforced(adv: &Advection, u_old: &[f64], g_new: f64, out: &mut [f64]) {
    march(adv, u_old, g_new, out, |_| 0.0);
}

/// The step with the source term dt s_j given by `source(j)`.
#[inline(always)]
fn march(
    adv: &Advection,
    u_old: &[f64],
    g_new: f64,
    out: &mut [f64],
    source: impl Fn(usize) -> f64,
) {
    let n = adv.n;
    let nu_const = adv.speed.abs() * adv.dt * n as f64;
    let nu = |j: usize| adv.nu.as_ref().map_or(nu_const, |v| v[j]);
    if adv.speed > 0.0 {
        for j in 1..=n {
            out[j] = u_old[j] - nu(j) * (u_old[j] - u_old[j - 1]) + source(j);
        }
        out[0] = g_new;
    } else {
        for j in 0..n {
            out[j] = u_old[j] - nu(j) * (u_old[j] - u_old[j + 1]) + source(j);
        }
        out[n] = g_new;
    }
}
