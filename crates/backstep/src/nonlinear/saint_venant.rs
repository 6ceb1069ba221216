//! The Saint-Venant equations of an open channel of unit width, in conserved variables
//! U = (H, Q = HV):
//!
//! ```text
//! H_t + Q_x = 0,
//! Q_t + (Q²/H + g H²/2)_x = g H S_b(x) − C_f V|V|,
//! ```
//!
//! with depth H, velocity V, discharge per unit width Q, gravity g, bed slope S_b(x) and the
//! quadratic bed friction C_f V|V| (dimensionless C_f; the friction slope is S_f = C_f V|V|/(gH)).
//! In subcritical flow one condition is set at each end: the inflow discharge at x = 0 and
//! the discharge through the gate at x = L (the actuator).
//! The eigenvalues are V ∓ √(gH).

use super::fv::{BalanceLaw, Side, State};
use super::plant::Model;
use crate::plant::{Coefficient, VaryingPlant};
use serde::{Deserialize, Serialize};

use crate::error::{finite, positive, Error, Result};

/// Depth below which a cell counts as dry (velocity 0).
pub const DRY: f64 = 1e-10;

/// A channel of unit width: gravity, friction and a steady state H*(x) = h0 + (h1 − h0) x/L
/// carrying the discharge q, on the bed slope that makes it steady,
///
/// ```text
/// S_b(x) = S_f + H*′ (1 − Fr²),   S_f = C_f V*|V*| / (g H*),   Fr² = V*² / (g H*),   V* = q/H*,
/// ```
///
/// (the steady momentum balance (1 − Fr²) H*′ = S_b − S_f). `Default` is the sloped channel of
/// `experiments/varying.toml` in SI units: depth 2 m falling to 1.4 m over 2 km, q = 0.4 √(g h0) h0
/// ≈ 3.54 m²/s (1.77 m/s at the inflow, Froude number 0.40 rising to 0.68), C_f = 0.003, a bed
/// slope rising from 2.3·10⁻⁴ to 1.2·10⁻³: the scales of an irrigation canal reach.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SaintVenant {
    /// Gravitational acceleration g > 0 (m/s²).
    pub g: f64,
    /// Friction coefficient C_f ≥ 0 (dimensionless).
    pub c_f: f64,
    /// Length L > 0 (m).
    pub length: f64,
    /// Equilibrium depth h0 > 0 at x = 0 (m).
    pub h0: f64,
    /// Equilibrium depth h1 > 0 at x = L (m).
    pub h1: f64,
    /// Equilibrium discharge per unit width q ≥ 0 (m²/s), subcritical on the whole reach.
    pub q: f64,
}

impl Default for SaintVenant {
    fn default() -> Self {
        let (g, h0) = (9.81, 2.0);
        Self {
            g,
            c_f: 0.003,
            length: 2000.0,
            h0,
            h1: 0.7 * h0,
            q: 0.4 * (g * h0).sqrt() * h0,
        }
    }
}

impl SaintVenant {
    /// A frictionless channel at rest on a flat bed of length 1 (the shallow-water equations).
    pub fn frictionless(g: f64) -> Self {
        Self {
            g,
            c_f: 0.0,
            length: 1.0,
            h0: 1.0,
            h1: 1.0,
            q: 0.0,
        }
    }

    /// Validate: positive g, L, depths, C_f ≥ 0, q ≥ 0 and subcritical equilibrium flow.
    pub fn check(self) -> Result<Self> {
        positive("g", self.g)?;
        positive("length", self.length)?;
        positive("h0", self.h0)?;
        positive("h1", self.h1)?;
        finite("c_f", self.c_f)?;
        finite("q", self.q)?;
        if self.c_f < 0.0 || self.q < 0.0 {
            return Err(Error::InvalidParameter {
                name: if self.c_f < 0.0 { "c_f" } else { "q" }.into(),
                value: self.c_f.min(self.q),
                reason: "must be at least 0",
            });
        }
        let fr = self.froude(self.h0.min(self.h1));
        if fr >= 1.0 {
            return Err(Error::InvalidParameter {
                name: "q".into(),
                value: self.q,
                reason: "makes the equilibrium supercritical (Froude number ≥ 1) somewhere: the channel needs one wave each way",
            });
        }
        Ok(self)
    }

    /// The equilibrium depth H*(x).
    pub fn depth(&self, x: f64) -> f64 {
        self.h0 + (self.h1 - self.h0) * x / self.length
    }

    /// H*′, constant.
    pub fn depth_slope(&self) -> f64 {
        (self.h1 - self.h0) / self.length
    }

    /// The Froude number V*/√(gH*) of the equilibrium at depth h.
    pub fn froude(&self, h: f64) -> f64 {
        self.q / (h * (self.g * h).sqrt())
    }

    /// The bed slope S_b(x) that keeps H* steady.
    pub fn bed_slope(&self, x: f64) -> f64 {
        let h = self.depth(x);
        let v = self.q / h;
        let fr2 = self.froude(h).powi(2);
        self.c_f * v * v.abs() / (self.g * h) + self.depth_slope() * (1.0 - fr2)
    }

    /// The velocity Q/H (0 in a dry cell).
    pub fn velocity(u: State) -> f64 {
        if u[0] > DRY {
            u[1] / u[0]
        } else {
            0.0
        }
    }

    /// The wave celerity √(gH).
    pub fn celerity(&self, h: f64) -> f64 {
        (self.g * h.max(0.0)).sqrt()
    }
}

impl BalanceLaw for SaintVenant {
    fn flux(&self, u: State) -> State {
        let v = Self::velocity(u);
        [u[0] * v, u[0] * v * v + 0.5 * self.g * u[0] * u[0]]
    }

    fn eigenvalues(&self, u: State) -> [f64; 2] {
        let (v, c) = (Self::velocity(u), self.celerity(u[0]));
        [v - c, v + c]
    }

    fn source(&self, x: f64, u: State) -> State {
        let v = Self::velocity(u);
        [
            0.0,
            self.g * u[0] * self.bed_slope(x) - self.c_f * v * v.abs(),
        ]
    }

    /// Depth H ≥ 0 (a dry cell is a state), both variables finite.
    fn outside_domain(&self, u: State) -> Option<String> {
        let [h, q] = u;
        if !(h.is_finite() && q.is_finite()) {
            return Some(format!("the state (H, Q) = ({h}, {q}) is not finite"));
        }
        (h < 0.0).then(|| format!("depth H = {h:.6} m is negative"))
    }

    /// Einfeldt's bounds (HLLE, positively conservative: Einfeldt, Munz, Roe and Sjögreen,
    /// J. Comput. Phys. 92, 1991) from the states and their Roe average, widened to the front
    /// speed of a dry side (Toro §10.3): V_L + 2c_L when the right side is dry, V_R − 2c_R when
    /// the left one is.
    fn wave_speeds(&self, l: State, r: State) -> (f64, f64) {
        let (vl, cl) = (Self::velocity(l), self.celerity(l[0]));
        let (vr, cr) = (Self::velocity(r), self.celerity(r[0]));
        let (sl, sr) = (l[0].max(0.0).sqrt(), r[0].max(0.0).sqrt());
        let (mut lo, mut hi) = ((vl - cl).min(vr - cr), (vl + cl).max(vr + cr));
        if sl + sr > 0.0 {
            let v = (sl * vl + sr * vr) / (sl + sr);
            let c = self.celerity(0.5 * (l[0] + r[0]));
            lo = lo.min(v - c);
            hi = hi.max(v + c);
        }
        if r[0] <= DRY {
            hi = hi.max(vl + 2.0 * cl);
        }
        if l[0] <= DRY {
            lo = lo.min(vr - 2.0 * cr);
        }
        (lo, hi)
    }

    /// Depth and velocity: a nearly dry face keeps a bounded velocity.
    fn reconstructed(&self, u: State) -> State {
        [u[0], Self::velocity(u)]
    }

    fn conserved(&self, w: State) -> State {
        [w[0], w[0] * w[1]]
    }

    fn reflect(&self, u: State) -> State {
        [u[0], -u[1]]
    }

    /// A prescribed discharge Q (m²/s) of subcritical flow: the depth that carries the
    /// outgoing Riemann invariant of the interior cell, V − 2c at the inflow (x = 0),
    /// V + 2c at the outflow (x = L), together with Q.
    fn prescribed(&self, side: Side, interior: State, q: f64) -> Result<State> {
        let (v, c) = (Self::velocity(interior), self.celerity(interior[0]));
        let h = match side {
            Side::Left => self.depth_with_invariant(q, v - 2.0 * c, -1.0, "inflow discharge")?,
            Side::Right => self.depth_with_invariant(q, v + 2.0 * c, 1.0, "gate discharge")?,
        };
        Ok([h, q])
    }
}

impl SaintVenant {
    /// The subcritical depth H > H_c = (Q²/g)^{1/3} with Q/H + 2σ√(gH) = r (σ = ±1), by
    /// bisection: on H > H_c the left side is monotone in H.
    fn depth_with_invariant(&self, q: f64, r: f64, sigma: f64, name: &str) -> Result<f64> {
        let f = |h: f64| q / h + sigma * 2.0 * (self.g * h).sqrt() - r;
        let hc = (q * q / self.g).cbrt().max(DRY);
        let (mut lo, mut hi) = (hc, hc.max(1.0));
        // Grow the bracket until f changes sign (f is monotone above H_c).
        let sign_lo = f(lo).signum();
        let mut tries = 0;
        while f(hi).signum() == sign_lo {
            hi *= 2.0;
            tries += 1;
            if tries > 200 || !hi.is_finite() {
                return Err(Error::InvalidParameter {
                    name: name.into(),
                    value: q,
                    reason: "no subcritical depth carries this discharge with the flow next to it: the flow there is no longer subcritical",
                });
            }
        }
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if f(mid).signum() == sign_lo {
                lo = mid;
            } else {
                hi = mid;
            }
            if hi - lo <= 1e-15 * hi {
                break;
            }
        }
        Ok(0.5 * (lo + hi))
    }
}

/// The Riemann variables are the deviations of the Riemann invariants R± = V ± 2√(gH), scaled
/// by the inflow velocity V*(0):
///
/// ```text
/// ψ = (R₊ − R₊*(x))/V*(0)  (carried at V + √(gH)),   φ = (R₋ − R₋*(x))/V*(0)  (at V − √(gH)).
/// ```
///
/// Linearised about the steady state, with c = √(gH*), k = √(g/H*) and ′ = d/dx
/// (docs/nonlinear.md#saint-venant), they obey the plant with λ = (V* + c)/L, μ = (c − V*)/L,
/// q = −(c − V*)/(c + V*) at x = 0 (the inflow discharge held) and couplings of the form
/// m_i = A_i H*⁻² + B_i H*^{−1/2} + C_i H*^{−7/2}:
///
/// ```text
/// A = q H*′ (¾, ¼, ¼, ¾) − C_f q,   B = √g H*′ (−¾, −¼, ¼, ¾),   C = C_f q² / (2√g) (1, −1, 1, −1).
/// ```
impl Model for SaintVenant {
    fn length(&self) -> f64 {
        self.length
    }

    fn equilibrium(&self, x: f64) -> State {
        [self.depth(x), self.q]
    }

    fn inflow(&self) -> f64 {
        self.q
    }

    fn outflow(&self) -> f64 {
        self.q
    }

    fn riemann_about(&self, u: State, reference: State) -> [f64; 2] {
        let (r, e) = (self.invariants(u), self.invariants(reference));
        let s = self.velocity_scale();
        [(r[0] - e[0]) / s, (r[1] - e[1]) / s]
    }

    /// The gate discharge H V at the state with R₊ of the last cell and R₋ that of the
    /// reference plus V*(0) φ.
    fn actuation(&self, interior: State, phi: f64, reference: State) -> f64 {
        let r_plus = self.invariants(interior)[0];
        let r_minus = self.invariants(reference)[1] + self.velocity_scale() * phi;
        let c = (0.25 * (r_plus - r_minus)).max(0.0);
        let v = 0.5 * (r_plus + r_minus);
        c * c / self.g * v
    }

    /// A depth wave H*(x)(1 + s) at the discharge q.
    fn perturbed(&self, x: f64, s: f64) -> State {
        [self.depth(x) * (1.0 + s), self.q]
    }

    fn physical(&self, u: State) -> [f64; 2] {
        u
    }

    /// Subcritical flow, H > 0 and |V| < √(gH): one wave each way.
    fn outside_regime(&self, u: State) -> Option<String> {
        let (h, q) = (u[0], u[1]);
        if h <= DRY {
            return Some(format!(
                "depth H = {h:.6} m is dry (the channel needs H > 0)"
            ));
        }
        let froude = Self::velocity(u).abs() / self.celerity(h);
        (froude >= 1.0).then(|| {
            format!(
                "depth H = {h:.4} m with discharge Q = {q:.4} m²/s is supercritical (Froude number {froude:.3} ≥ 1)"
            )
        })
    }

    fn linearization(&self) -> Result<VaryingPlant> {
        let s = self.check()?;
        if s.q <= 0.0 {
            return Err(Error::InvalidParameter {
                name: "q".into(),
                value: s.q,
                reason: "must be positive: the linearisation is about a flowing channel",
            });
        }
        let num = |v: f64| format!("({v:e})");
        let h = format!("({} + {}*x)", num(s.h0), num(s.h1 - s.h0));
        let (g, q, dh, cf) = (s.g, s.q, s.depth_slope(), s.c_f);
        let l = num(s.length);
        let lambda = format!("({}/{h} + sqrt({}*{h}))/{l}", num(q), num(g));
        let mu = format!("(sqrt({}*{h}) - {}/{h})/{l}", num(g), num(q));
        let c = cf * q * q / (2.0 * g.sqrt());
        let coupling = |a: f64, b: f64, c: f64| {
            Coefficient::Expression(format!(
                "{}*{h}^(-2) + {}*{h}^(-0.5) + {}*{h}^(-3.5)",
                num(a),
                num(b),
                num(c)
            ))
        };
        let sg = g.sqrt();
        let (v0, c0) = (q / s.h0, (g * s.h0).sqrt());
        Ok(VaryingPlant {
            lambda: Coefficient::Expression(lambda),
            mu: Coefficient::Expression(mu),
            q: -(c0 - v0) / (c0 + v0),
            m: [
                coupling(0.75 * q * dh - cf * q, -0.75 * sg * dh, c),
                coupling(0.25 * q * dh - cf * q, -0.25 * sg * dh, -c),
                coupling(0.25 * q * dh - cf * q, 0.25 * sg * dh, c),
                coupling(0.75 * q * dh - cf * q, 0.75 * sg * dh, -c),
            ],
            ..VaryingPlant::default()
        })
    }
}

impl SaintVenant {
    /// The Riemann invariants (V + 2√(gH), V − 2√(gH)).
    pub fn invariants(&self, u: State) -> [f64; 2] {
        let (v, c) = (Self::velocity(u), self.celerity(u[0]));
        [v + 2.0 * c, v - 2.0 * c]
    }

    /// The scale of ψ and φ: the inflow velocity V*(0) (or √(g h0) with no flow).
    fn velocity_scale(&self) -> f64 {
        if self.q > 0.0 {
            self.q / self.h0
        } else {
            (self.g * self.h0).sqrt()
        }
    }
}
