//! The varying plant: coefficients that vary in x.
//!
//! ```text
//! ψ_t + λ(x) ψ_x = m1(x) g1(x) ψ + m2(x) g2(x) φ,   ψ(0,t) = q φ(0,t)
//! φ_t − μ(x) φ_x = m3(x) g3(x) ψ + m4(x) g4(x) φ,   φ(1,t) = U(t)
//! ```
//!
//! The couplings are written as m_i · g_i: the shapes g_i (default 1) are known to the
//! controller, and when the m_i are numbers they are the constants θ_i = m_i that the adaptive
//! controller estimates. With g ≡ 1 the m_i are simply the couplings m_i(x).

use serde::{Deserialize, Serialize};

use super::coefficient::{Coefficient, CoefficientFn};
use super::{KnownPlant, PlantParams};
use crate::error::{finite, Error, Result};
use crate::plant::Theta;

/// Points x = k/4096 at which a plant's coefficients are checked (λ, μ > 0, everything finite).
pub const CHECK_POINTS: usize = 4096;

/// λ(x), μ(x), q, m_i(x) and the shapes g_i(x), each coefficient a number or an expression of x.
///
/// Unchecked as read from a file: [`VaryingPlant::compile`] validates it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VaryingPlant {
    /// Speed of ψ (rightwards), λ(x) > 0 on [0, 1]. Default 1.
    pub lambda: Coefficient,
    /// Speed of φ (leftwards), μ(x) > 0 on [0, 1]. Default 1.
    pub mu: Coefficient,
    /// Reflection at x = 0, finite. Default 1.
    pub q: f64,
    /// Couplings (m1, m2, m3, m4), finite on [0, 1]; numbers when the adaptive controller is to
    /// estimate them. Default (0.4, 0.6, 1.0, 0.8).
    pub m: [Coefficient; 4],
    /// Known shapes g_i(x) multiplying m_i, finite on [0, 1]. Default 1 each (and then not
    /// written out).
    #[serde(default = "unit_shapes", skip_serializing_if = "is_unit_shapes")]
    pub g: [Coefficient; 4],
    /// Proximal reflection ρ at the actuated end: φ(1, t) = ρ ψ(1, t) + U(t), finite. Default
    /// 0 (φ(1) = U, and then not written out). The kernels do not depend on it.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub reflection: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn unit_shapes() -> [Coefficient; 4] {
    std::array::from_fn(|_| Coefficient::Constant(1.0))
}

/// Whether every shape is the number 1.
pub(crate) fn is_unit_shapes(g: &[Coefficient; 4]) -> bool {
    g.iter().all(|c| c.as_number() == Some(1.0))
}

impl Default for VaryingPlant {
    fn default() -> Self {
        PlantParams::paper().into()
    }
}

impl From<PlantParams> for VaryingPlant {
    fn from(p: PlantParams) -> Self {
        Self {
            lambda: p.lambda.into(),
            mu: p.mu.into(),
            q: p.q,
            m: p.m.map(Coefficient::Constant),
            g: unit_shapes(),
            reflection: 0.0,
        }
    }
}

/// The compiled coefficients of a [`VaryingPlant`], checked on [`CHECK_POINTS`] points.
#[derive(Debug, Clone)]
pub struct VaryingFns {
    /// λ(x).
    pub lambda: CoefficientFn,
    /// μ(x).
    pub mu: CoefficientFn,
    /// q.
    pub q: f64,
    /// m_i(x).
    pub m: [CoefficientFn; 4],
    /// g_i(x).
    pub g: [CoefficientFn; 4],
}

thread_local! {
    static COMPILATIONS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

/// How many times [`VaryingPlant::compile`] has run on this thread (for tests that count the
/// work a run repeats).
pub fn compilations() -> usize {
    COMPILATIONS.with(|c| c.get())
}

/// A plant whose expressions were parsed and checked once ([`VaryingPlant::checked`]): the
/// text and its compiled coefficients travel together, so that the loop, its stepper and the
/// gain sources built from it compile nothing again.
#[derive(Debug, Clone)]
pub struct CheckedPlant {
    plant: VaryingPlant,
    fns: std::sync::Arc<VaryingFns>,
}

impl CheckedPlant {
    /// The plant as written.
    pub fn plant(&self) -> &VaryingPlant {
        &self.plant
    }

    /// Its compiled coefficients.
    pub fn fns(&self) -> &VaryingFns {
        &self.fns
    }
}

impl VaryingPlant {
    /// Compile and check once ([`VaryingPlant::compile`]), keeping the result.
    pub fn checked(&self) -> Result<CheckedPlant> {
        Ok(CheckedPlant {
            fns: std::sync::Arc::new(self.compile()?),
            plant: self.clone(),
        })
    }

    /// Parse every expression and check it on x = k/[`CHECK_POINTS`]: λ, μ > 0 and
    /// finite with finite derivatives, m_i and g_i finite. Errors name the coefficient and
    /// the point.
    pub fn compile(&self) -> Result<VaryingFns> {
        COMPILATIONS.with(|c| c.set(c.get() + 1));
        finite("q", self.q)?;
        finite("reflection", self.reflection)?;
        let fns = VaryingFns {
            lambda: self.lambda.compile("lambda")?,
            mu: self.mu.compile("mu")?,
            q: self.q,
            m: compile4(&self.m, "m")?,
            g: compile4(&self.g, "g")?,
        };
        let speeds = [
            ("lambda", &self.lambda, &fns.lambda),
            ("mu", &self.mu, &fns.mu),
        ];
        for k in 0..=CHECK_POINTS {
            let x = k as f64 / CHECK_POINTS as f64;
            for (name, text, f) in speeds {
                let v = f.eval(x);
                if !(v.is_finite() && v > 0.0) {
                    return Err(out_of_range(name, text, x, v, "must be finite and > 0"));
                }
                let d = f.derivative(x);
                if !d.is_finite() {
                    return Err(out_of_range(
                        name,
                        text,
                        x,
                        d,
                        "must have a finite derivative",
                    ));
                }
            }
            for (prefix, texts, f) in [("m", &self.m, &fns.m), ("g", &self.g, &fns.g)] {
                for i in 0..4 {
                    let v = f[i].eval(x);
                    if !v.is_finite() {
                        let name = format!("{prefix}{}", i + 1);
                        return Err(out_of_range(&name, &texts[i], x, v, "must be finite"));
                    }
                }
            }
        }
        let names = ["1", "2", "3", "4"];
        let mut all: Vec<(String, &Coefficient, &CoefficientFn)> = vec![
            ("lambda".into(), &self.lambda, &fns.lambda),
            ("mu".into(), &self.mu, &fns.mu),
        ];
        for (prefix, texts, f) in [("m", &self.m, &fns.m), ("g", &self.g, &fns.g)] {
            for i in 0..4 {
                all.push((format!("{prefix}{}", names[i]), &texts[i], &f[i]));
            }
        }
        for (name, text, f) in all {
            check_between_points(&name, text, f)?;
        }
        check_speed_ratio(self, &fns)?;
        Ok(fns)
    }

    /// Validate (see [`VaryingPlant::compile`]).
    pub fn check(&self) -> Result<()> {
        self.compile().map(|_| ())
    }

    /// The constant plant, when every coefficient is a number and every shape is 1.
    pub fn as_constant(&self) -> Option<PlantParams> {
        if !is_unit_shapes(&self.g) {
            return None;
        }
        let m = [0, 1, 2, 3].map(|i| self.m[i].as_number());
        Some(PlantParams {
            lambda: self.lambda.as_number()?,
            mu: self.mu.as_number()?,
            q: self.q,
            m: [m[0]?, m[1]?, m[2]?, m[3]?],
        })
    }

    /// θ = (m1, …, m4) when all four are numbers: what the adaptive controller estimates.
    pub fn theta(&self) -> Option<Theta> {
        let m = [0, 1, 2, 3].map(|i| self.m[i].as_number());
        Some([m[0]?, m[1]?, m[2]?, m[3]?])
    }

    /// The known constant part (λ, μ, q) when the speeds are numbers.
    pub fn known_constant(&self) -> Option<KnownPlant> {
        Some(KnownPlant {
            lambda: self.lambda.as_number()?,
            mu: self.mu.as_number()?,
            q: self.q,
        })
    }
}

/// A family of varying plant: the known λ(x), μ(x), q and shapes g_i(x), with the couplings
/// m_i(x) = θ_i g_i(x) for constants θ (what a data set for an operator fixes while θ varies).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VaryingFamily {
    /// λ(x) > 0.
    pub lambda: Coefficient,
    /// μ(x) > 0.
    pub mu: Coefficient,
    /// Reflection at x = 0.
    pub q: f64,
    /// Shapes g_i(x). Default 1 each.
    #[serde(default = "unit_shapes", skip_serializing_if = "is_unit_shapes")]
    pub g: [Coefficient; 4],
}

impl VaryingPlant {
    /// The family this plant belongs to (its m left out).
    pub fn family(&self) -> VaryingFamily {
        VaryingFamily {
            lambda: self.lambda.clone(),
            mu: self.mu.clone(),
            q: self.q,
            g: self.g.clone(),
        }
    }
}

impl From<KnownPlant> for VaryingFamily {
    /// The constant family: numbers λ, μ and unit shapes.
    fn from(k: KnownPlant) -> Self {
        Self {
            lambda: k.lambda.into(),
            mu: k.mu.into(),
            q: k.q,
            g: unit_shapes(),
        }
    }
}

impl VaryingFamily {
    /// The member with couplings θ_i g_i(x).
    pub fn with_theta(&self, theta: Theta) -> VaryingPlant {
        VaryingPlant {
            lambda: self.lambda.clone(),
            mu: self.mu.clone(),
            q: self.q,
            m: theta.map(Coefficient::Constant),
            g: self.g.clone(),
            reflection: 0.0,
        }
    }

    /// The constant plant λ, μ, q when every coefficient is a number and every shape is 1.
    pub fn as_constant(&self) -> Option<KnownPlant> {
        self.with_theta([0.0; 4]).as_constant().map(|p| p.known())
    }
}

impl VaryingFns {
    /// The true couplings m_i(x) g_i(x) at x.
    pub fn coupling(&self, i: usize, x: f64) -> f64 {
        self.m[i].eval(x) * self.g[i].eval(x)
    }
}

fn compile4(c: &[Coefficient; 4], prefix: &str) -> Result<[CoefficientFn; 4]> {
    let [a, b, d, e] = [0, 1, 2, 3].map(|i| c[i].compile(&format!("{prefix}{}", i + 1)));
    Ok([a?, b?, d?, e?])
}

/// A blow-up between the check points: zoom in on the largest |c| of the check points (the
/// window shrinks 16-fold per round, 40 rounds, down to 1e-50 of the interval) and refuse the
/// coefficient if |c| is not finite there or grows a millionfold beyond the points' largest.
fn check_between_points(name: &str, text: &Coefficient, f: &CoefficientFn) -> Result<()> {
    if f.constant().is_some() {
        return Ok(());
    }
    let h = 1.0 / CHECK_POINTS as f64;
    let (mut x_max, mut v_max) = (0.0, 0.0_f64);
    for k in 0..=CHECK_POINTS {
        let x = k as f64 * h;
        let v = f.eval(x).abs();
        if v > v_max {
            (x_max, v_max) = (x, v);
        }
    }
    let sampled = v_max;
    let (mut lo, mut hi) = ((x_max - h).max(0.0), (x_max + h).min(1.0));
    for _ in 0..40 {
        let step = (hi - lo) / 32.0;
        if step <= 0.0 {
            break;
        }
        let mut best = (x_max, v_max);
        for j in 0..=32 {
            let x = lo + j as f64 * step;
            let v = f.eval(x).abs();
            if !v.is_finite() || v > 1e6 * sampled.max(1.0) {
                return Err(Error::InvalidCoefficient {
                    name: name.to_string(),
                    text: text.shown(),
                    reason: format!(
                        "it has a singularity near x = {x:.6} (|{name}| reaches {v:.3e} there, while the check points saw at most {sampled:.3e})"
                    ),
                });
            }
            if v > best.1 {
                best = (x, v);
            }
        }
        (x_max, v_max) = best;
        (lo, hi) = ((x_max - step).max(0.0), (x_max + step).min(1.0));
    }
    Ok(())
}

/// Largest ratio of the speeds λ(x), μ(x) over [0, 1] that the kernel marches are run with.
pub const MAX_SPEED_RATIO: f64 = 1e8;

/// λ and μ within [`MAX_SPEED_RATIO`] of each other everywhere (checked on the check points).
/// The message blames the extreme that lies further from 1 in ratio: the speed a typo made
/// huge or tiny, not the sound one beside it.
fn check_speed_ratio(plant: &VaryingPlant, f: &VaryingFns) -> Result<()> {
    // (value, x, 0 for λ / 1 for μ) of the slowest and the fastest speed.
    let (mut lo, mut hi) = ((f64::INFINITY, 0.0, 0), (0.0_f64, 0.0, 0));
    for k in 0..=CHECK_POINTS {
        let x = k as f64 / CHECK_POINTS as f64;
        for (which, v) in [f.lambda.eval(x), f.mu.eval(x)].into_iter().enumerate() {
            if v < lo.0 {
                lo = (v, x, which);
            }
            if v > hi.0 {
                hi = (v, x, which);
            }
        }
    }
    let ratio = hi.0 / lo.0;
    if ratio <= MAX_SPEED_RATIO {
        return Ok(());
    }
    let fast_is_odd = hi.0.ln().abs() > lo.0.ln().abs();
    let (odd, other, relation) = if fast_is_odd {
        (hi, lo, "above the slowest")
    } else {
        (lo, hi, "below the fastest")
    };
    let (name, text) = [("lambda", &plant.lambda), ("mu", &plant.mu)][odd.2];
    Err(Error::InvalidCoefficient {
        name: name.into(),
        text: text.shown(),
        reason: format!(
            "its value at x = {} is {:e}, {ratio:.1e} times {relation} speed ({:e} at x = {}); the speeds must be within a factor {MAX_SPEED_RATIO:e} of each other",
            odd.1, odd.0, other.0, other.1
        ),
    })
}

fn out_of_range(name: &str, text: &Coefficient, x: f64, v: f64, reason: &str) -> Error {
    Error::InvalidCoefficient {
        name: name.to_string(),
        text: text.shown(),
        reason: format!("{reason}, but its value at x = {x} is {v}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn expr(s: &str) -> Coefficient {
        Coefficient::Expression(s.into())
    }

    /// Blow-ups between the check points and speeds far apart are named, with the point.
    #[test]
    fn singularities_between_the_check_points_are_found() {
        let p = VaryingPlant {
            m: [
                expr("1/abs(x-0.123456)"),
                0.0.into(),
                1.0.into(),
                0.0.into(),
            ],
            ..VaryingPlant::default()
        };
        let e = p.compile().unwrap_err().to_string();
        assert!(
            e.contains("m1") && e.contains("singularity near x = 0.123456"),
            "{e}"
        );
        let p = VaryingPlant {
            g: [1.0.into(), expr("1/(x - 0.7)^2"), 1.0.into(), 1.0.into()],
            ..VaryingPlant::default()
        };
        let e = p.compile().unwrap_err().to_string();
        assert!(e.contains("g2") && e.contains("near x = 0.7"), "{e}");
        // Large but smooth coefficients pass.
        let p = VaryingPlant {
            m: [expr("1e3*exp(5*x)"), 0.0.into(), 1.0.into(), 0.0.into()],
            ..VaryingPlant::default()
        };
        assert!(p.compile().is_ok());
        let p = VaryingPlant {
            lambda: expr("1e-300*(1+x)"),
            ..VaryingPlant::default()
        };
        let e = p.compile().unwrap_err().to_string();
        assert!(
            e.contains("lambda") && e.contains("the speeds must be within a factor 1e8"),
            "{e}"
        );
    }

    #[test]
    fn bad_coefficients_are_named_with_the_point() {
        let p = VaryingPlant {
            mu: expr("0.5 - x"),
            ..VaryingPlant::default()
        };
        let e = p.check().unwrap_err().to_string();
        assert!(
            e.contains("mu") && e.contains("\"0.5 - x\"") && e.contains("> 0"),
            "{e}"
        );
        let p = VaryingPlant {
            lambda: expr("1 + sqrt(x - 0.5)"),
            ..VaryingPlant::default()
        };
        let e = p.check().unwrap_err().to_string();
        assert!(e.contains("lambda") && e.contains("x = 0"), "{e}");
        let mut p = VaryingPlant::default();
        p.m[2] = expr("1/(x - 0.25)");
        let e = p.check().unwrap_err().to_string();
        assert!(e.contains("m3") && e.contains("x = 0.25"), "{e}");
        p.m[2] = expr("sin(");
        assert!(p.check().unwrap_err().to_string().contains("m3"));
        assert!(VaryingPlant::default().check().is_ok());
        assert_eq!(
            VaryingPlant::default().as_constant(),
            Some(PlantParams::paper())
        );
    }

    #[test]
    fn finite_time_is_the_sum_of_the_travel_times() {
        // ∫₀¹ dx/(1 + x) = ln 2, ∫₀¹ dx/2 = 1/2.
        let p = VaryingPlant {
            lambda: expr("1 + x"),
            mu: 2.0.into(),
            ..VaryingPlant::default()
        };
        let t = p.finite_time().unwrap();
        assert!((t - (2f64.ln() + 0.5)).abs() < 1e-10, "{t}");
    }
}
