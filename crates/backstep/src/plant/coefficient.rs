//! A plant coefficient: a number, or an expression of x such as `"1 + 0.5*sin(3*x)"`.
//!
//! Expressions are parsed and differentiated symbolically by [exmex] (the kernel equations
//! need λ′ and μ′). In TOML and JSON a coefficient is written as a number (`mu = 1.5`) or as a
//! string (`mu = "1 + x"`), so every constant-coefficient file reads as before.

use exmex::prelude::*;
use exmex::Differentiate;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// One coefficient as written by the user: a constant or an expression of `x` (unchecked;
/// [`Coefficient::compile`] validates it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Coefficient {
    /// A constant value.
    Constant(f64),
    /// An expression of `x` with exmex's operators (`+ - * / ^`, `sin`, `cos`, `exp`, `sqrt`,
    /// `log`, `tanh`, …) and constants `PI`, `E`.
    Expression(String),
}

impl From<f64> for Coefficient {
    fn from(v: f64) -> Self {
        Coefficient::Constant(v)
    }
}

impl Coefficient {
    /// The value if this is a number (an expression without `x` is not one: see
    /// [`CoefficientFn::constant`]).
    pub fn as_number(&self) -> Option<f64> {
        match self {
            Coefficient::Constant(v) => Some(*v),
            Coefficient::Expression(_) => None,
        }
    }

    /// Parse and differentiate; `name` (e.g. `mu`, `m3`) goes into the error. Fails for a
    /// parse error, a variable other than `x`, or a non-finite constant.
    pub fn compile(&self, name: &str) -> Result<CoefficientFn> {
        let bad = |reason: String| Error::InvalidCoefficient {
            name: name.to_string(),
            text: self.to_string(),
            reason,
        };
        match self {
            Coefficient::Constant(v) if v.is_finite() => Ok(CoefficientFn::Constant(*v)),
            Coefficient::Constant(_) => Err(bad("must be finite".into())),
            Coefficient::Expression(text) => {
                // A FlatEx is ~20 kB inline; keep it on the heap.
                let f = Box::new(exmex::parse::<f64>(text).map_err(|e| bad(e.to_string()))?);
                match f.var_names() {
                    [] => {
                        let v = f.eval(&[]).map_err(|e| bad(e.to_string()))?;
                        if !v.is_finite() {
                            return Err(bad(format!("evaluates to {v}")));
                        }
                        Ok(CoefficientFn::Constant(v))
                    }
                    [x] if x == "x" => {
                        let df = Box::new(
                            (*f).clone()
                                .partial(0)
                                .map_err(|e| bad(format!("cannot be differentiated in x: {e}")))?,
                        );
                        Ok(CoefficientFn::Expression { f, df })
                    }
                    names => Err(bad(format!(
                        "the only variable allowed is x, found {}",
                        names.join(", ")
                    ))),
                }
            }
        }
    }
}

impl std::fmt::Display for Coefficient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Coefficient::Constant(v) => write!(f, "{v}"),
            Coefficient::Expression(s) => write!(f, "\"{s}\""),
        }
    }
}

/// A compiled coefficient c(x) with its derivative c′(x).
#[derive(Debug, Clone)]
pub enum CoefficientFn {
    /// c(x) = value, c′ = 0.
    Constant(f64),
    /// c(x) and c′(x) from a parsed expression.
    Expression {
        /// c.
        f: Box<FlatEx<f64>>,
        /// c′, differentiated symbolically.
        df: Box<FlatEx<f64>>,
    },
}

impl CoefficientFn {
    /// The value when c does not depend on x.
    pub fn constant(&self) -> Option<f64> {
        match self {
            CoefficientFn::Constant(v) => Some(*v),
            CoefficientFn::Expression { .. } => None,
        }
    }

    /// c(x) (NaN where the expression is undefined; callers check finiteness).
    pub fn eval(&self, x: f64) -> f64 {
        match self {
            CoefficientFn::Constant(v) => *v,
            CoefficientFn::Expression { f, .. } => f.eval(&[x]).unwrap_or(f64::NAN),
        }
    }

    /// c′(x).
    pub fn derivative(&self, x: f64) -> f64 {
        match self {
            CoefficientFn::Constant(_) => 0.0,
            CoefficientFn::Expression { df, .. } => df.eval(&[x]).unwrap_or(f64::NAN),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expressions_evaluate_and_differentiate_and_bad_ones_are_named() {
        let c = Coefficient::Expression("1 + 0.5*sin(3*x)".into())
            .compile("mu")
            .unwrap();
        let x = 0.3_f64;
        assert!((c.eval(x) - (1.0 + 0.5 * (3.0 * x).sin())).abs() < 1e-15);
        assert!((c.derivative(x) - 1.5 * (3.0 * x).cos()).abs() < 1e-14);
        let k = Coefficient::Expression("2*PI".into()).compile("q").unwrap();
        assert_eq!(k.constant(), Some(2.0 * std::f64::consts::PI));
        let e = Coefficient::Expression("1 + *x".into())
            .compile("lambda")
            .unwrap_err();
        assert!(e.to_string().contains("lambda"), "{e}");
        let e = Coefficient::Expression("x + y".into())
            .compile("m2")
            .unwrap_err();
        assert!(
            e.to_string().contains("m2") && e.to_string().contains('y'),
            "{e}"
        );
        assert!(Coefficient::Constant(f64::NAN).compile("m1").is_err());
        let toml: Vec<Coefficient> = serde_json::from_str("[1.5, \"x^2\"]").unwrap();
        assert_eq!(toml[0], Coefficient::Constant(1.5));
        assert_eq!(toml[1], Coefficient::Expression("x^2".into()));
    }
}
