//! A plant coefficient: a number, or an expression of x such as `"1 + 0.5*sin(3*x)"`.
//!
//! Expressions are parsed and differentiated symbolically by [exmex] (the kernel equations
//! need λ′ and μ′). In TOML and JSON a coefficient is written as a number (`mu = 1.5`) or as a
//! string (`mu = "1 + x"`), so every constant-coefficient file reads as before.

use exmex::prelude::*;
use exmex::Differentiate;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Longest expression accepted, in characters (parsing and differentiating cost grows with it).
pub const MAX_EXPRESSION_LEN: usize = 400;

/// Deepest parenthesis nesting accepted (ample for a coefficient).
pub const MAX_EXPRESSION_DEPTH: usize = 10;

/// The deepest nesting of parentheses in `text`.
fn nesting_depth(text: &str) -> usize {
    let (mut depth, mut max) = (0usize, 0usize);
    for c in text.chars() {
        match c {
            '(' => {
                depth += 1;
                max = max.max(depth);
            }
            ')' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    max
}

/// One coefficient as written by the user: a constant or an expression of `x` (unchecked;
/// [`Coefficient::compile`] validates it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Coefficient {
    /// A constant value.
    Constant(f64),
    /// An expression of `x`: `+ - * / ^`, parentheses, `pi`, numbers and `sin cos tan exp ln
    /// sqrt abs` (and exmex's other operators, `log10`, `tanh`, …, and constants `PI`, `E`).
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
            text: self.shown(),
            reason,
        };
        match self {
            Coefficient::Constant(v) if v.is_finite() => Ok(CoefficientFn::Constant(*v)),
            Coefficient::Constant(_) => Err(bad("must be finite".into())),
            Coefficient::Expression(text) => {
                if text.chars().count() > MAX_EXPRESSION_LEN {
                    return Err(bad(format!("longer than {MAX_EXPRESSION_LEN} characters")));
                }
                if nesting_depth(text) > MAX_EXPRESSION_DEPTH {
                    return Err(bad(format!(
                        "parentheses nested deeper than {MAX_EXPRESSION_DEPTH}"
                    )));
                }
                let parsed = parse_on_large_stack(text.clone())
                    .ok_or_else(|| bad("the parser thread could not run".into()))?;
                match parsed.map_err(bad)? {
                    Parsed::Constant(v) if v.is_finite() => Ok(CoefficientFn::Constant(v)),
                    Parsed::Constant(v) => Err(bad(format!("evaluates to {v}"))),
                    Parsed::OfX(f, df) => Ok(CoefficientFn::Expression { f, df }),
                }
            }
        }
    }
}

/// Step of the difference quotient for c′ where no symbolic derivative exists, on [0, 1]
/// (one-sided three-point formulas within a step of the ends).
pub const DIFF_STEP: f64 = 1e-6;

/// What parsing an expression gave.
enum Parsed {
    Constant(f64),
    OfX(Box<FlatEx<f64>>, Option<Box<FlatEx<f64>>>),
}

/// `text` as exmex reads it: each identifier `pi` as exmex's constant `PI` (an identifier is a
/// letter or `_` followed by letters, digits and `_`, so `spin` and `pi2` stay), and each
/// number with an exponent (`2.5e-3`, which exmex does not parse) as its plain decimal value.
fn normalise(text: &str) -> String {
    let chars: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let mut k = 0;
    let digit = |k: usize| chars.get(k).is_some_and(char::is_ascii_digit);
    while k < chars.len() {
        let c = chars[k];
        if c.is_alphabetic() || c == '_' {
            let start = k;
            while k < chars.len() && (chars[k].is_alphanumeric() || chars[k] == '_') {
                k += 1;
            }
            let word: String = chars[start..k].iter().collect();
            out.push_str(if word == "pi" { "PI" } else { &word });
        } else if c.is_ascii_digit() || (c == '.' && digit(k + 1)) {
            let start = k;
            while digit(k) || chars.get(k) == Some(&'.') {
                k += 1;
            }
            let mut number: String = chars[start..k].iter().collect();
            if matches!(chars.get(k), Some('e' | 'E')) {
                let sign = usize::from(matches!(chars.get(k + 1), Some('+' | '-')));
                if digit(k + 1 + sign) {
                    let mut end = k + 1 + sign;
                    while digit(end) {
                        end += 1;
                    }
                    let written: String = chars[start..end].iter().collect();
                    if let Ok(v) = written.parse::<f64>() {
                        number = format!("{v}");
                        k = end;
                    }
                }
            }
            out.push_str(&number);
        } else {
            out.push(c);
            k += 1;
        }
    }
    out
}

/// Stack of the thread that parses and differentiates: exmex recurses once per operator with
/// ~70 kB frames (a sum of 30 terms overflows a 2 MiB thread), and [`MAX_EXPRESSION_LEN`]
/// bounds the operators to ~200, far inside 64 MiB (reserved, not committed).
const PARSER_STACK: usize = 64 << 20;

/// Parse `text` and differentiate it in x on a thread with [`PARSER_STACK`]; `None` if the
/// thread could not be started or failed.
fn parse_on_large_stack(text: String) -> Option<std::result::Result<Parsed, String>> {
    let work = move || -> std::result::Result<Parsed, String> {
        // A FlatEx is ~20 kB inline; keep it on the heap.
        let f = Box::new(exmex::parse::<f64>(&normalise(&text)).map_err(|e| e.to_string())?);
        match f.var_names() {
            [] => Ok(Parsed::Constant(f.eval(&[]).map_err(|e| e.to_string())?)),
            [x] if x == "x" => {
                // exmex has no derivative of abs: then c′ by differences (CoefficientFn).
                let df = (*f).clone().partial(0).ok().map(Box::new);
                Ok(Parsed::OfX(f, df))
            }
            names => Err(format!(
                "the only variable allowed is x, found {}",
                names.join(", ")
            )),
        }
    };
    std::thread::Builder::new()
        .stack_size(PARSER_STACK)
        .spawn(work)
        .ok()?
        .join()
        .ok()
}

impl Coefficient {
    /// As written, cut to 80 characters for messages.
    pub fn shown(&self) -> String {
        let text = self.to_string();
        if text.chars().count() <= 80 {
            return text;
        }
        let head: String = text.chars().take(60).collect();
        format!("{head}… ({} characters)", text.chars().count())
    }
}

impl std::fmt::Display for Coefficient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Coefficient::Constant(v) => f.write_str(&crate::error::shown(*v)),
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
        /// c′, differentiated symbolically; `None` where exmex cannot (`abs`), and then c′ is
        /// a second-order difference with step [`DIFF_STEP`] (error ~10⁻¹⁰).
        df: Option<Box<FlatEx<f64>>>,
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
            CoefficientFn::Expression { df: Some(df), .. } => df.eval(&[x]).unwrap_or(f64::NAN),
            CoefficientFn::Expression { df: None, .. } => {
                let (f, h) = (|x: f64| self.eval(x), DIFF_STEP);
                if x - h < 0.0 {
                    (-3.0 * f(x) + 4.0 * f(x + h) - f(x + 2.0 * h)) / (2.0 * h)
                } else if x + h > 1.0 {
                    (3.0 * f(x) - 4.0 * f(x - h) + f(x - 2.0 * h)) / (2.0 * h)
                } else {
                    (f(x + h) - f(x - h)) / (2.0 * h)
                }
            }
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
        // The limits, at and beyond, on this 2 MiB test thread.
        let nested = |d: usize| format!("2 + {}x{}", "sin(".repeat(d), ")".repeat(d));
        let c = Coefficient::Expression(nested(MAX_EXPRESSION_DEPTH))
            .compile("mu")
            .unwrap();
        assert!(c.derivative(0.3).is_finite());
        let e = Coefficient::Expression(nested(MAX_EXPRESSION_DEPTH + 1)).compile("mu");
        assert!(e.unwrap_err().to_string().contains("nested deeper than 10"));
        let sum = |k: usize| format!("1{}", "+0.01*x".repeat(k));
        let long = sum((MAX_EXPRESSION_LEN - 1) / 7);
        assert!(long.len() <= MAX_EXPRESSION_LEN);
        let c = Coefficient::Expression(long).compile("lambda").unwrap();
        assert!(c.derivative(0.5) > 0.5);
        let e = Coefficient::Expression(sum(60))
            .compile("lambda")
            .unwrap_err();
        assert!(e.to_string().contains("longer than 400"), "{e}");
        let toml: Vec<Coefficient> = serde_json::from_str("[1.5, \"x^2\"]").unwrap();
        assert_eq!(toml[0], Coefficient::Constant(1.5));
        assert_eq!(toml[1], Coefficient::Expression("x^2".into()));
    }

    /// The documented syntax: `+ - * / ^`, parentheses, `x`, `pi`, numbers and
    /// `sin cos tan exp ln sqrt abs`, each against its f64 value and derivative.
    #[test]
    fn the_documented_syntax_parses_with_pi_as_the_constant() {
        use std::f64::consts::PI;
        type F = fn(f64) -> f64;
        let cases: [(&str, F, F); 9] = [
            (
                "1 + 0.5*sin(pi*x)",
                |x| 1.0 + 0.5 * (PI * x).sin(),
                |x| 0.5 * PI * (PI * x).cos(),
            ),
            (
                "cos(x) - tan(x/2)",
                |x| x.cos() - (x / 2.0).tan(),
                |x| -x.sin() - 0.5 / (x / 2.0).cos().powi(2),
            ),
            (
                "exp(-x)*ln(2 + x)",
                |x| (-x).exp() * (2.0 + x).ln(),
                |x| -(-x).exp() * (2.0 + x).ln() + (-x).exp() / (2.0 + x),
            ),
            (
                "sqrt(1 + x^2)",
                |x| (1.0 + x * x).sqrt(),
                |x| x / (1.0 + x * x).sqrt(),
            ),
            (
                "abs(x - 0.5) + 2",
                |x| (x - 0.5).abs() + 2.0,
                |x| (x - 0.5).signum(),
            ),
            (
                "(1 + x)/(2 - x)",
                |x| (1.0 + x) / (2.0 - x),
                |x| 3.0 / (2.0 - x).powi(2),
            ),
            ("2.5e-1*x^3", |x| 0.25 * x.powi(3), |x| 0.75 * x * x),
            ("pi", |_| PI, |_| 0.0),
            ("x*pi - pi/2", |x| x * PI - PI / 2.0, |_| PI),
        ];
        for (text, f, df) in cases {
            let c = Coefficient::Expression(text.into())
                .compile("lambda")
                .unwrap();
            // abs has no symbolic derivative: a difference quotient (~1e-10), also at the ends.
            let tol = if text.contains("abs") { 1e-8 } else { 1e-12 };
            for x in [0.0, 0.1, 0.3, 0.8, 1.0] {
                assert!((c.eval(x) - f(x)).abs() < 1e-13, "{text} at {x}");
                assert!((c.derivative(x) - df(x)).abs() < tol, "{text}′ at {x}");
            }
        }
        // `pi` only as a whole identifier; exponents written out.
        assert_eq!(normalise("spin(pi) + pi2 + pi_x"), "spin(PI) + pi2 + pi_x");
        assert_eq!(normalise("1e3*x + 2.5E-2 - .5e1"), "1000*x + 0.025 - 5");
    }
}
