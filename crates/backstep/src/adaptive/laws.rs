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
    let [n1n1, n2n2, n3n3, z1z1, z2z2, n1e, n2e, z1t, z2t] = inners(
        [&f.n1, &f.n2, &f.n3, &f.z1, &f.z2, e_hat, tau_hat],
        LAW_PAIRS,
    );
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

/// The laws' nine inner products as pairs of the seven grid vectors [n1, n2, n3, z1, z2, ê, τ̂]
/// ([`inners`] reads each vector once): ∫ n1², ∫ n2², ∫ n3², ∫ z1², ∫ z2², ∫ n1 ê, ∫ n2 ê,
/// ∫ z1 τ̂, ∫ z2 τ̂.
const LAW_PAIRS: [(usize, usize); 9] = [
    (0, 0),
    (1, 1),
    (2, 2),
    (3, 3),
    (4, 4),
    (0, 5),
    (1, 5),
    (3, 6),
    (4, 6),
];

#[cfg(test)]
mod tests {
    use super::{project, LAW_PAIRS};
    use crate::grid::{inner_unchecked, inners};

    /// Each of the nine sums has the bits of its own inner product, signed zeros included.
    #[test]
    fn the_laws_inner_products_give_the_bits_of_one_at_a_time() {
        let v: Vec<Vec<f64>> = (0..7)
            .map(|k| {
                (0..=53)
                    .map(|j| ((0.3 + k as f64) * j as f64).sin() * 10f64.powi(k - 3))
                    .collect()
            })
            .collect();
        let zero = vec![-0.0; 54];
        for e in [&v[5], &zero] {
            let [n1, n2, n3, z1, z2, _, t] = std::array::from_fn(|k| &v[k][..]);
            let got = inners([n1, n2, n3, z1, z2, e, t], LAW_PAIRS);
            let pairs = [(n1, n1), (n2, n2), (n3, n3), (z1, z1), (z2, z2)];
            let more = [(n1, &e[..]), (n2, e), (z1, t), (z2, t)];
            for (k, (f, g)) in pairs.into_iter().chain(more).enumerate() {
                assert_eq!(
                    got[k].to_bits(),
                    inner_unchecked(f, g).to_bits(),
                    "pair {k}"
                );
            }
        }
    }

    #[test]
    fn projection_stops_only_outward_updates_at_the_bound() {
        assert_eq!(project(1.0, 4.0, 4.0), 0.0);
        assert_eq!(project(-1.0, -4.0, 4.0), 0.0);
        assert_eq!(project(-1.0, 4.0, 4.0), -1.0);
        assert_eq!(project(1.0, 3.9, 4.0), 1.0);
    }
}
