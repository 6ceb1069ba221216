//! Time stepping of one transport equation with a source,
//!
//! ```text
//! u_t + c u_x = s(x, t),   u = g(t) on the inflow boundary (x = 0 if c > 0, x = 1 if c < 0),
//! ```
//!
//! on the uniform grid x_j = j/N with step dt. Two schemes:
//!
//! * [`Scheme::Characteristic`] (default): semi-Lagrangian. The characteristic through x_j at
//!   t + dt is traced back to x_j − c dt, where u and s are interpolated by 4-point (cubic)
//!   Lagrange; the source is integrated by the trapezoidal rule along the characteristic.
//!   Characteristics that enter through the boundary start from g, linear in time over the step.
//!   Stable for any |c| dt/dx, exact for u ≡ polynomial of degree ≤ 3 and s = 0.
//! * [`Scheme::Upwind`]: first-order upwind differences with an explicit Euler source, as in
//!   the finite-difference method of the literature; requires |c| dt/dx ≤ 1.

mod characteristic;
mod upwind;

pub use characteristic::{AtFeet, Forced, Unforced};

use serde::{Deserialize, Serialize};

use crate::error::{positive, Error, Result};

/// Which transport scheme to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scheme {
    /// Semi-Lagrangian characteristic shift with cubic interpolation (default).
    #[default]
    Characteristic,
    /// First-order upwind finite differences (needs CFL ≤ 1).
    Upwind,
}

impl std::str::FromStr for Scheme {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "characteristic" => Ok(Self::Characteristic),
            "upwind" => Ok(Self::Upwind),
            _ => Err(format!(
                "unknown scheme '{s}' (expected characteristic or upwind)"
            )),
        }
    }
}

/// Largest CFL number of an internal step that needs no distance from the nodes: below it every
/// step interpolates (see [`substeps`]).
pub const MAX_SUBSTEP_CFL: f64 = 0.5;

/// How close to a whole number of cells the CFL number of an internal step above
/// [`MAX_SUBSTEP_CFL`] may come: its fractional part stays in [1/4, 3/4].
pub const MIN_CFL_FRACTION: f64 = 0.25;

/// Largest CFL number of an internal step above [`MAX_SUBSTEP_CFL`].
///
/// A characteristic that enters through the inflow boundary during a step starts from data
/// linear in time over the step, so the reflection ψ(0) = q φ(0) is followed only at the
/// step's ends; over too many cells, or too long a distance ([`MAX_TRAVEL`]), that error keeps
/// the closed loop from converging. Exact backstepping at N = 1000, dt = 0.05 reached 10⁻⁶ up
/// to CFL 3.6 and stalled from CFL 4.2 on; at N = 50, dt = 0.05 one step of CFL 2.5 left
/// 7.5·10⁻⁴ where five of CFL ½ left 4.2·10⁻⁶.
pub const MAX_CFL: f64 = 2.5;

/// Longest distance |c| h a characteristic travels in an internal step above
/// [`MAX_SUBSTEP_CFL`]: that of the bundled run's control step (c dt = 0.005).
pub const MAX_TRAVEL: f64 = 0.005;

/// Fewest intervals a transport scheme runs on.
pub const MIN_INTERVALS: usize = 4;

/// Internal steps per control step dt for the constant speeds `speeds` on N intervals.
///
/// At an integer CFL number the characteristic step is an exact shift and, with couplings that
/// act point by point, the grid splits into sub-lattices that never exchange values; the single
/// boundary input cannot steer their differences, which then grow at the open-loop rate. A step
/// whose feet fall at least a quarter cell from the nodes interpolates, which couples
/// neighbouring nodes as strongly as a step of CFL number ¼ to ½ does. The characteristic
/// scheme therefore takes the fewest steps s ≥ 1 for which each speed's ν = |c| dt N / s is at
/// most ½, or is at most [`MAX_CFL`] with a fractional part in [¼, ¾] and a travel |c| dt / s
/// of at most [`MAX_TRAVEL`]; s = ⌈max ν / ½⌉ always qualifies. The upwind scheme takes one
/// step (it needs CFL ≤ 1).
pub fn substeps(speeds: &[f64], n: usize, dt: f64, scheme: Scheme) -> usize {
    let max_speed = speeds.iter().fold(0.0_f64, |a, c| a.max(c.abs()));
    let most = substeps_varying(max_speed, n, dt, scheme);
    let apart = |c: f64, h: f64| {
        let nu = c.abs() * h * n as f64;
        let f = nu - nu.floor();
        nu <= MAX_SUBSTEP_CFL
            || (nu <= MAX_CFL + 1e-9
                && c.abs() * h <= MAX_TRAVEL + 1e-12
                && (MIN_CFL_FRACTION - 1e-9..=1.0 - MIN_CFL_FRACTION + 1e-9).contains(&f))
    };
    (1..most)
        .find(|&s| speeds.iter().all(|&c| apart(c, dt / s as f64)))
        .unwrap_or(most)
}

/// Internal steps per control step for speeds that vary in x, up to `max_speed`: ⌈ν / ½⌉ with
/// ν = max_speed dt N, so that every step interpolates wherever its feet fall (the upwind
/// scheme takes one).
pub fn substeps_varying(max_speed: f64, n: usize, dt: f64, scheme: Scheme) -> usize {
    match scheme {
        Scheme::Upwind => 1,
        Scheme::Characteristic => {
            let cfl = max_speed * dt * n as f64;
            ((cfl / MAX_SUBSTEP_CFL) - 1e-9).ceil().max(1.0) as usize
        }
    }
}

/// Where the characteristic through a grid point at t + dt comes from.
#[derive(Debug, Clone, Copy)]
enum Foot {
    /// Inside the domain at t: cubic interpolation on nodes `start..start + 4`.
    Interior { start: usize, w: [f64; 4] },
    /// Through the inflow boundary, a time `tau ∈ [0, dt)` before t + dt.
    Inflow { tau: f64 },
}

/// One transport operator `u_t + c u_x = s` on a fixed grid and time step.
#[derive(Debug, Clone)]
pub struct Advection {
    n: usize,
    speed: f64,
    dt: f64,
    scheme: Scheme,
    feet: Vec<Foot>,
    /// The feet of `feet` that form one shifted stencil, for the vectorised loop.
    shifted: Option<Box<characteristic::Shifted>>,
    /// |c(x_j)| dt/dx per node for the upwind scheme with a speed that varies in x.
    nu: Option<Vec<f64>>,
}

impl Advection {
    /// Operator for signed speed `c` (c > 0: rightwards, inflow at x = 0; c < 0: leftwards,
    /// inflow at x = 1) on N intervals with step dt. Errors for c = 0, dt ≤ 0, N < 4 for the
    /// characteristic scheme, or CFL > 1 for the upwind scheme.
    pub fn new(speed: f64, n: usize, dt: f64, scheme: Scheme) -> Result<Self> {
        if !(speed.is_finite() && speed != 0.0) {
            return Err(Error::InvalidParameter {
                name: "speed".into(),
                value: speed,
                reason: "must be finite and non-zero",
            });
        }
        positive("dt", dt)?;
        if n < MIN_INTERVALS {
            return Err(Error::InvalidGrid {
                name: "n",
                value: n,
                reason: "the transport schemes need at least 4 intervals",
            });
        }
        let dx = 1.0 / n as f64;
        let cfl = speed.abs() * dt / dx;
        if scheme == Scheme::Upwind && cfl > 1.0 + 1e-12 {
            return Err(Error::UnstableTimeStep {
                cfl,
                speed: speed.abs(),
                dx,
                dt,
            });
        }
        let feet: Vec<Foot> = (0..=n)
            .map(|j| characteristic::foot(j, n, speed, dt))
            .collect();
        Ok(Self {
            n,
            speed,
            dt,
            scheme,
            shifted: characteristic::Shifted::find(&feet).map(Box::new),
            feet,
            nu: None,
        })
    }

    /// Operator for a speed that varies in x, |c(x_j)| = `speeds[j]` > 0, with travel times
    /// `travel[j]` = ∫₀^{x_j} dy/|c(y)| (see [`crate::plant::VaryingGrid`]), moving rightwards
    /// (inflow at x = 0) or leftwards. The characteristic scheme traces the feet in travel
    /// time; the upwind scheme uses the node speeds and needs CFL ≤ 1 for the largest one.
    pub fn varying(
        speeds: &[f64],
        travel: &[f64],
        rightwards: bool,
        dt: f64,
        scheme: Scheme,
    ) -> Result<Self> {
        let n = speeds.len().saturating_sub(1);
        crate::grid::check_grid_len(n, &[("speeds", speeds), ("travel times", travel)])?;
        let max = speeds.iter().fold(0.0_f64, |a, &b| a.max(b));
        let sign = if rightwards { 1.0 } else { -1.0 };
        // Validates dt, N and (upwind) the CFL number of the largest speed.
        let mut adv = Self::new(sign * max, n, dt, scheme)?;
        if let Some(v) = speeds.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
            return Err(Error::InvalidParameter {
                name: "speed".into(),
                value: *v,
                reason: "must be finite and > 0 at every node",
            });
        }
        adv.feet = (0..=n)
            .map(|j| characteristic::foot_varying(j, travel, rightwards, dt))
            .collect();
        adv.shifted = characteristic::Shifted::find(&adv.feet).map(Box::new);
        adv.nu = Some(speeds.iter().map(|c| c * dt * n as f64).collect());
        Ok(adv)
    }

    /// Index of the inflow boundary node.
    pub fn inflow_node(&self) -> usize {
        if self.speed > 0.0 {
            0
        } else {
            self.n
        }
    }

    /// Advance one step: `u_old` at t → `out` at t + dt.
    ///
    /// `s_old`, `s_new`: source on the grid at t and t + dt (the upwind scheme uses `s_old`
    /// only); `g_old`, `g_new`: inflow boundary values at t and t + dt.
    pub fn step(
        &self,
        u_old: &[f64],
        s_old: &[f64],
        s_new: &[f64],
        g_old: f64,
        g_new: f64,
        out: &mut [f64],
    ) {
        self.check_buffers(&[u_old, s_old, s_new, out]);
        match self.scheme {
            Scheme::Characteristic => {
                characteristic::step(self, u_old, s_old, s_new, g_old, g_new, out)
            }
            Scheme::Upwind => upwind::step(self, u_old, s_old, g_new, out),
        }
    }

    /// [`Advection::step`] with `s_new` = `s_old` (the predictor of Heun's method), keeping
    /// u and s interpolated at the feet in `feet` for [`Advection::correct`]. Characteristic
    /// scheme only.
    pub fn predict(
        &self,
        u_old: &[f64],
        s_old: &[f64],
        g: (f64, f64),
        out: &mut [f64],
        feet: &mut AtFeet,
    ) {
        self.check_buffers(&[u_old, s_old, out, &feet.u, &feet.s]);
        assert_eq!(
            self.scheme,
            Scheme::Characteristic,
            "predict needs the characteristic scheme"
        );
        characteristic::predict(self, u_old, s_old, g, out, feet);
    }

    /// [`Advection::step`] of the u_old and s_old of the last [`Advection::predict`] into
    /// `feet`, with the source `s_new` at t + dt: the same bits, without interpolating again.
    pub fn correct(
        &self,
        feet: &AtFeet,
        s_old: &[f64],
        s_new: &[f64],
        g: (f64, f64),
        out: &mut [f64],
    ) {
        self.check_buffers(&[s_old, s_new, out, &feet.u, &feet.s]);
        assert_eq!(
            self.scheme,
            Scheme::Characteristic,
            "correct needs the characteristic scheme"
        );
        characteristic::correct(self, feet, s_old, s_new, g, out);
    }

    /// [`Advection::step`] of two states with sources and of a third without one (s ≡ 0),
    /// all on this operator: the same bits as three steps (the sourceless one's as with zero
    /// arrays), in one pass that reads each interpolation weight once (the three swapping
    /// filters of one direction).
    pub fn step_fused(&self, forced: [Forced<'_>; 2], unforced: Unforced<'_>) {
        for f in &forced {
            self.check_buffers(&[f.u_old, f.s_old, f.s_new, f.out]);
        }
        self.check_buffers(&[unforced.u_old, unforced.out]);
        match self.scheme {
            Scheme::Characteristic => characteristic::fused(self, forced, unforced),
            Scheme::Upwind => {
                for f in forced {
                    self.step(f.u_old, f.s_old, f.s_new, f.g.0, f.g.1, f.out);
                }
                upwind::unforced(self, unforced.u_old, unforced.g.1, unforced.out);
            }
        }
    }

    fn check_buffers(&self, buffers: &[&[f64]]) {
        assert!(
            buffers.iter().all(|b| b.len() == self.n + 1),
            "transport buffers must have N + 1 entries"
        );
    }
}

#[cfg(test)]
mod tests;
