//! First-order upwind step: `u_j' = u_j − ν_j (u_j − u_{j∓1}) + dt s_j`, ν_j = |c(x_j)| dt/dx ≤ 1.

use super::Advection;

pub(super) fn step(adv: &Advection, u_old: &[f64], s_old: &[f64], g_new: f64, out: &mut [f64]) {
    let n = adv.n;
    let nu_const = adv.speed.abs() * adv.dt * n as f64;
    let nu = |j: usize| adv.nu.as_ref().map_or(nu_const, |v| v[j]);
    let dt = adv.dt;
    if adv.speed > 0.0 {
        for j in 1..=n {
            out[j] = u_old[j] - nu(j) * (u_old[j] - u_old[j - 1]) + dt * s_old[j];
        }
        out[0] = g_new;
    } else {
        for j in 0..n {
            out[j] = u_old[j] - nu(j) * (u_old[j] - u_old[j + 1]) + dt * s_old[j];
        }
        out[n] = g_new;
    }
}
