//! The varying test plant of the observer and output-feedback tests.

use backstep::plant::{Coefficient, VaryingPlant};

fn expr(s: &str) -> Coefficient {
    Coefficient::Expression(s.into())
}

/// A plant with every coefficient varying: λ = 2x + 1, μ = e^{2x} + 2, m1 = m3 = 2(x + 1),
/// m2 = 2(cosh x + 1), m4 = 0, q = 2/3.
pub fn varying() -> VaryingPlant {
    VaryingPlant {
        lambda: expr("2*x + 1"),
        mu: expr("exp(2*x) + 2"),
        q: 2.0 / 3.0,
        m: [
            expr("2*(x + 1)"),
            expr("2*(cosh(x) + 1)"),
            expr("2*(x + 1)"),
            Coefficient::Constant(0.0),
        ],
        ..VaryingPlant::default()
    }
}
