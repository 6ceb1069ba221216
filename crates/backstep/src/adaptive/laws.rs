//! Normalised gradient update laws with projection (docs/model.md#update-laws-and-projection):
//!
//! ```text
//! m̂1' = P{ ρ1 ∫ n1 ê / (1 + ‖n1‖² + ‖n2‖² + ‖n3‖²) }
//! m̂2' = P{ ρ2 ∫ n2 ê / (1 + ‖n1‖² + ‖n2‖² + ‖n3‖²) }
//! m̂3' = P{ ρ3 [ ∫ z1 τ̂ / (1 + ‖z1‖² + ‖z2‖²) + z1(0) τ̂(0) / (1 + z1(0)² + z2(0)²) ] }
//! m̂4' = P{ ρ4 [ ∫ z2 τ̂ / (1 + ‖z1‖² + ‖z2‖²) + z2(0) τ̂(0) / (1 + z1(0)² + z2(0)²) ] }
//! ```
//!
//! with ê = ψ − ψ̂, τ̂ = φ − φ̂, and P setting θ_i to 0 when |m̂_i| ≥ m̄_i and θ_i m̂_i ≥ 0.

use super::filters::Filters;
use crate::grid::inners;
use crate::plant::Theta;

/// Projection P of one update θ_i at m̂_i with bound m̄_i.
pub fn project(theta: f64, m_hat: f64, m_bar: f64) -> f64 {
    if m_hat.abs() >= m_bar && theta * m_hat >= 0.0 {
        0.0
    } else {
        theta
    }
}

/// The projected update rates m̂' from the filters and the prediction errors ê, τ̂.
pub fn update_rates(
    f: &Filters,
    e_hat: &[f64],
    tau_hat: &[f64],
    m_hat: &Theta,
    rho: &Theta,
    m_bar: &Theta,
) -> Theta {
    let [n1n1, n2n2, n3n3, z1z1, z2z2, n1e, n2e, z1t, z2t] = inners([
        (&f.n1, &f.n1),
        (&f.n2, &f.n2),
        (&f.n3, &f.n3),
        (&f.z1, &f.z1),
        (&f.z2, &f.z2),
        (&f.n1, e_hat),
        (&f.n2, e_hat),
        (&f.z1, tau_hat),
        (&f.z2, tau_hat),
    ]);
    let norm_n = 1.0 + n1n1 + n2n2 + n3n3;
    let norm_z = 1.0 + z1z1 + z2z2;
    let norm_z0 = 1.0 + f.z1[0] * f.z1[0] + f.z2[0] * f.z2[0];
    let theta = [
        rho[0] * n1e / norm_n,
        rho[1] * n2e / norm_n,
        rho[2] * (z1t / norm_z + f.z1[0] * tau_hat[0] / norm_z0),
        rho[3] * (z2t / norm_z + f.z2[0] * tau_hat[0] / norm_z0),
    ];
    std::array::from_fn(|i| project(theta[i], m_hat[i], m_bar[i]))
}

#[cfg(test)]
mod tests {
    use super::project;

    #[test]
    fn projection_stops_only_outward_updates_at_the_bound() {
        assert_eq!(project(1.0, 4.0, 4.0), 0.0);
        assert_eq!(project(-1.0, -4.0, 4.0), 0.0);
        assert_eq!(project(-1.0, 4.0, 4.0), -1.0);
        assert_eq!(project(1.0, 3.9, 4.0), 1.0);
    }
}
