//! The Aw–Rascle–Zhang (ARZ) model of freeway traffic, in the conserved variables
//! U = (ρ, y) with y = ρ (v − V(ρ)):
//!
//! ```text
//! ρ_t + (ρ v)_x = 0,
//! y_t + (y v)_x = −y / τ,            v = y/ρ + V(ρ),
//! p(ρ) = v_m (ρ/ρ_m)^γ,   V(ρ) = v_m − p(ρ),
//! ```
//!
//! which is (v + p(ρ))_t + v (v + p(ρ))_x = (V(ρ) − v)/τ written in conservation form. The
//! eigenvalues are v − γ p(ρ) and v. In congested traffic (v − γp < 0 < v) one condition is
//! set at each end: the inflow ρv = q_in at x = 0 and the outflow ρv = q_out at x = L (the
//! actuator, a ramp meter or a speed-limit gantry at the end of the stretch).

use super::fv::{BalanceLaw, Side, State};
use super::plant::Model;
use crate::plant::{PlantParams, VaryingPlant};
use serde::{Deserialize, Serialize};

use crate::error::{positive, Error, Result};

/// The relative slack of the physical domain's bounds, for round-off of the scheme.
const DOMAIN_TOLERANCE: f64 = 1e-9;

/// A stretch of road: its speed, density and relaxation parameters and its equilibrium, in SI
/// units (m, s, vehicles). `Default` is the preset of Yu & Krstić (Automatica 2019) that
/// PDEControlGym's traffic environment uses: v_m = 40 m/s, ρ_m = 0.16 veh/m, γ = 1, τ = 60 s,
/// L = 500 m, ρ* = 0.12 veh/m (congested; v* = V(ρ*) = 10 m/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Arz {
    /// Free-flow speed v_m > 0 (m/s).
    pub v_m: f64,
    /// Jam density ρ_m > 0 (vehicles/m).
    pub rho_m: f64,
    /// Exponent γ > 0 of the traffic pressure p(ρ).
    pub gamma: f64,
    /// Relaxation time τ > 0 (s).
    pub tau: f64,
    /// Length L > 0 of the stretch (m).
    pub length: f64,
    /// Equilibrium density ρ* in (0, ρ_m) (vehicles/m); the equilibrium speed is V(ρ*).
    pub rho_star: f64,
}

impl Default for Arz {
    fn default() -> Self {
        Self {
            v_m: 40.0,
            rho_m: 0.16,
            gamma: 1.0,
            tau: 60.0,
            length: 500.0,
            rho_star: 0.12,
        }
    }
}

impl Arz {
    /// Validate: every parameter positive, and ρ* a congested equilibrium (0 < v* < γ p(ρ*),
    /// one wave each way, so that one condition is set at each end).
    pub fn check(self) -> Result<Self> {
        positive("v_m", self.v_m)?;
        positive("rho_m", self.rho_m)?;
        positive("gamma", self.gamma)?;
        positive("tau", self.tau)?;
        positive("length", self.length)?;
        positive("rho_star", self.rho_star)?;
        if self.rho_star >= self.rho_m {
            return Err(Error::InvalidParameter {
                name: "rho_star".into(),
                value: self.rho_star,
                reason: "must be below the jam density rho_m",
            });
        }
        if self.gamma * self.p(self.rho_star) <= self.v_star() {
            return Err(Error::InvalidParameter {
                name: "rho_star".into(),
                value: self.rho_star,
                reason: "is free flow (both waves run downstream): the outlet control needs congested traffic, v* < γ p(ρ*)",
            });
        }
        Ok(self)
    }

    /// The equilibrium speed v* = V(ρ*).
    pub fn v_star(&self) -> f64 {
        self.v_eq(self.rho_star)
    }

    /// The equilibrium flow q* = ρ* v*.
    pub fn q_star(&self) -> f64 {
        self.rho_star * self.v_star()
    }

    /// The traffic pressure p(ρ) = v_m (ρ/ρ_m)^γ.
    pub fn p(&self, rho: f64) -> f64 {
        self.v_m * power(rho / self.rho_m, self.gamma)
    }

    /// The equilibrium speed V(ρ) = v_m − p(ρ).
    pub fn v_eq(&self, rho: f64) -> f64 {
        self.v_m - self.p(rho)
    }

    /// The density with p(ρ) = value.
    pub fn p_inverse(&self, value: f64) -> f64 {
        self.rho_m * power(value.max(0.0) / self.v_m, 1.0 / self.gamma)
    }

    /// The speed v = y/ρ + V(ρ).
    pub fn velocity(&self, u: State) -> f64 {
        u[1] / u[0] + self.v_eq(u[0])
    }

    /// The state (ρ, y) of density ρ and speed v.
    pub fn state(&self, rho: f64, v: f64) -> State {
        [rho, rho * (v - self.v_eq(rho))]
    }

    /// The density of the congested state with w = v + p(ρ) that carries the flow ρv = q:
    /// the root of ρ (w − p(ρ)) = q above the critical density ρ_c = p⁻¹(w/(1 + γ)), where
    /// that flow is largest. A flow above the largest is clipped to it.
    pub fn congested_density(&self, w: f64, q: f64) -> f64 {
        let f = |rho: f64| rho * (w - self.p(rho));
        let rho_c = self.p_inverse(w / (1.0 + self.gamma));
        let (mut lo, mut hi) = (rho_c, self.p_inverse(w));
        if q >= f(rho_c) {
            return rho_c;
        }
        if q <= 0.0 {
            return hi;
        }
        // f falls from f(ρ_c) to 0 on [ρ_c, p⁻¹(w)].
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if f(mid) > q {
                lo = mid;
            } else {
                hi = mid;
            }
            if hi - lo <= 1e-15 * hi {
                break;
            }
        }
        0.5 * (lo + hi)
    }
}

impl BalanceLaw for Arz {
    fn flux(&self, u: State) -> State {
        let v = self.velocity(u);
        [u[0] * v, u[1] * v]
    }

    fn eigenvalues(&self, u: State) -> [f64; 2] {
        let v = self.velocity(u);
        [v - self.gamma * self.p(u[0]), v]
    }

    fn source(&self, _x: f64, u: State) -> State {
        [0.0, -u[1] / self.tau]
    }

    /// The road's states: 0 < ρ ≤ ρ_m and v ≥ 0 (traffic runs one way and stops at jam
    /// density), to a relative 10⁻⁹ for round-off.
    fn outside_domain(&self, u: State) -> Option<String> {
        let [rho, y] = u;
        if !(rho.is_finite() && y.is_finite()) {
            return Some(format!("the state (ρ, y) = ({rho}, {y}) is not finite"));
        }
        if rho <= 0.0 {
            return Some(format!("density ρ = {rho:.6} veh/m is not positive"));
        }
        if rho > self.rho_m * (1.0 + DOMAIN_TOLERANCE) {
            return Some(format!(
                "density ρ = {rho:.6} veh/m is above the jam density ρ_m = {} veh/m",
                self.rho_m
            ));
        }
        let v = self.velocity(u);
        if v < -DOMAIN_TOLERANCE * self.v_m {
            return Some(format!(
                "speed v = {v:.6} m/s is negative (traffic runs from x = 0 to x = L)"
            ));
        }
        None
    }

    /// A closed end: the same density with the speed reversed.
    fn reflect(&self, u: State) -> State {
        self.state(u[0], -self.velocity(u))
    }

    /// The flow ρv = q (vehicles/s) at an end of congested traffic. At the inflow the speed
    /// v, which leaves along v − γp < 0, is kept from the interior and ρ = q/v; at the outflow
    /// w = v + p(ρ), which leaves along v > 0, is kept and ρ is the congested root.
    fn prescribed(&self, side: Side, interior: State, q: f64) -> Result<State> {
        let v = self.velocity(interior);
        match side {
            Side::Left => {
                if v <= 0.0 {
                    return Err(Error::InvalidParameter {
                        name: "inflow".into(),
                        value: v,
                        reason: "the speed at the inlet must be positive to carry an inflow",
                    });
                }
                Ok(self.state(q / v, v))
            }
            Side::Right => {
                if q.is_nan() || q < 0.0 {
                    return Err(Error::InvalidParameter {
                        name: "outlet flow".into(),
                        value: q,
                        reason: "must be at least 0 veh/s: vehicles leave the road at x = L, none enter there",
                    });
                }
                let w = v + self.p(interior[0]);
                let rho = self.congested_density(w, q);
                Ok(self.state(rho, w - self.p(rho)))
            }
        }
    }
}

/// The Riemann variables of the linear plant are the relative deviations of the two
/// quantities the characteristics carry,
///
/// ```text
/// ψ = (w − w*)/v*,  w = v + p(ρ) (carried at speed v),   φ = (v − v*)/v* (at v − γp),
/// ```
///
/// with w* = v_m. Linearised about (ρ*, v*) on ξ = x/L (docs/nonlinear.md#arz):
///
/// ```text
/// ψ_t + (v*/L) ψ_ξ = −ψ/τ,                 ψ(0) = −((γp* − v*)/v*) φ(0)   (ρv = q* at x = 0),
/// φ_t − ((γp* − v*)/L) φ_ξ = −ψ/τ,         φ(1) = U   (the outlet flow that sets v(L)),
/// ```
///
/// so λ = v*/L, μ = (γp(ρ*) − v*)/L, q = −μ/λ and m = (−1/τ, 0, −1/τ, 0). The relaxation term
/// stays in the plant as the diagonal coupling m1 (Yu and Krstić remove it with the scaling
/// ψ ↦ e^{x/(τv*)} ψ, which turns it into the varying m3(ξ) = −e^{−Lξ/(τv*)}/τ: the same plant).
impl Model for Arz {
    fn length(&self) -> f64 {
        self.length
    }

    fn equilibrium(&self, _x: f64) -> State {
        self.state(self.rho_star, self.v_star())
    }

    fn inflow(&self) -> f64 {
        self.q_star()
    }

    fn outflow(&self) -> f64 {
        self.q_star()
    }

    fn riemann_about(&self, u: State, reference: State) -> [f64; 2] {
        let (v, v_ref, vs) = (self.velocity(u), self.velocity(reference), self.v_star());
        let w = |v: f64, rho: f64| v + self.p(rho);
        [(w(v, u[0]) - w(v_ref, reference[0])) / vs, (v - v_ref) / vs]
    }

    /// The outlet flow ρ_L v_L with v_L = v_ref + v* φ and ρ_L = p⁻¹(w − v_L), w of the last
    /// cell: the flow that makes the outlet speed v_L (at least 0).
    fn actuation(&self, interior: State, phi: f64, reference: State) -> f64 {
        let w = self.velocity(interior) + self.p(interior[0]);
        let v = (self.velocity(reference) + self.v_star() * phi).max(0.0);
        self.p_inverse(w - v) * v
    }

    /// The density wave ρ*(1 + s) at the flow q* (PDEControlGym's initial state for a sine s).
    fn perturbed(&self, _x: f64, s: f64) -> State {
        let rho = self.rho_star * (1.0 + s);
        self.state(rho, self.q_star() / rho)
    }

    fn physical(&self, u: State) -> [f64; 2] {
        [u[0], self.velocity(u)]
    }

    /// Congested traffic, v − γp(ρ) < 0 < v: one wave each way.
    fn outside_regime(&self, u: State) -> Option<String> {
        let (rho, v) = (u[0], self.velocity(u));
        let slow = v - self.gamma * self.p(rho);
        (!(slow < 0.0 && v > 0.0)).then(|| {
            format!(
                "density ρ = {rho:.6} veh/m with speed v = {v:.4} m/s is not congested traffic (v − γp(ρ) = {slow:.4} m/s must be < 0 < v)"
            )
        })
    }

    fn linearization(&self) -> Result<VaryingPlant> {
        let a = self.check()?;
        let lambda = a.v_star() / a.length;
        let mu = (a.gamma * a.p(a.rho_star) - a.v_star()) / a.length;
        let r = -1.0 / a.tau;
        Ok(PlantParams::new(lambda, mu, -mu / lambda, [r, 0.0, r, 0.0])?.into())
    }
}

/// r^γ, with γ = 1 (the default road) as r itself: the same value to the bit (pow is exact
/// where its result is representable), without the call that took 40 % of a road's step.
fn power(r: f64, gamma: f64) -> f64 {
    if gamma == 1.0 {
        r
    } else {
        general_power(r, gamma)
    }
}

/// r^γ for γ ≠ 1, out of line: the optimiser treats `powf` as free of side effects and, once
/// `power` is inlined, may compute it before the test of γ and select the result without a
/// branch (as it did in the Python extension's release build: every call paid for `pow`). A
/// call to a function of its own is not moved ahead of the branch.
#[inline(never)]
#[cold]
fn general_power(r: f64, gamma: f64) -> f64 {
    r.powf(gamma)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn road() -> Arz {
        Arz::default().check().unwrap()
    }

    #[test]
    fn the_congested_root_carries_the_flow_and_keeps_w() {
        let arz = road();
        // The preset's equilibrium: ρ* = 0.12, v* = V(ρ*) = 10, w* = 40, q* = 1.2; the
        // quadratic 250ρ² − 40ρ + 1.2 = 0 has the roots 0.12 (congested) and 0.04.
        assert!((arz.congested_density(40.0, 1.2) - 0.12).abs() < 1e-14);
        let ghost = arz
            .prescribed(Side::Right, arz.state(0.11, 12.0), 1.3)
            .unwrap();
        let v = arz.velocity(ghost);
        assert!((ghost[0] * v - 1.3).abs() < 1e-12);
        assert!((v + arz.p(ghost[0]) - (12.0 + arz.p(0.11))).abs() < 1e-12);
        // γ = 2 has no closed form: the bisection still carries the flow.
        let arz2 = Arz {
            gamma: 2.0,
            ..road()
        };
        let rho = arz2.congested_density(40.0, 1.0);
        assert!((rho * (40.0 - arz2.p(rho)) - 1.0).abs() < 1e-12);
        let inflow = arz
            .prescribed(Side::Left, arz.state(0.12, 10.0), 1.2)
            .unwrap();
        assert!((inflow[0] - 0.12).abs() < 1e-15 && inflow[1].abs() < 1e-15);
    }

    #[test]
    fn bad_parameters_are_refused() {
        let bad = |a: Arz| a.check().is_err();
        assert!(bad(Arz {
            v_m: -40.0,
            ..road()
        }));
        assert!(bad(Arz {
            rho_m: 0.0,
            ..road()
        }));
        assert!(bad(Arz {
            tau: f64::NAN,
            ..road()
        }));
        assert!(bad(Arz {
            rho_star: 0.2,
            ..road()
        }));
        // ρ* = 0.04: v* = 30 > γ p(ρ*) = 10, free flow.
        assert!(bad(Arz {
            rho_star: 0.04,
            ..road()
        }));
        let arz = road();
        assert!(arz
            .prescribed(Side::Left, arz.state(0.12, -1.0), 1.2)
            .is_err());
    }
}
