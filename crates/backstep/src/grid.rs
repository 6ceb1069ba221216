//! Uniform grids: the line x_j = j/N and the kernel triangle 0 ≤ ξ_j ≤ x_i ≤ 1.

use crate::error::{Error, Result};

/// Smallest number of intervals any solver accepts.
pub const MIN_N: usize = 2;

/// Check a grid size N (intervals per side): N ≥ 2.
pub fn check_n(n: usize) -> Result<usize> {
    if n < MIN_N {
        return Err(Error::InvalidGrid {
            name: "n",
            value: n,
            reason: "need at least 2 intervals",
        });
    }
    Ok(n)
}

/// Grid points x_j = j/N, j = 0..=N.
pub fn points(n: usize) -> Vec<f64> {
    (0..=n).map(|j| j as f64 / n as f64).collect()
}

/// Composite trapezoidal weights on x_0..x_N (h/2, h, …, h, h/2).
pub fn trapezoid_weights(n: usize) -> Vec<f64> {
    let h = 1.0 / n as f64;
    let mut w = vec![h; n + 1];
    w[0] = 0.5 * h;
    w[n] = 0.5 * h;
    w
}

/// ∫₀¹ f g dx by the trapezoidal rule on the uniform grid.
pub fn inner(f: &[f64], g: &[f64]) -> f64 {
    let n = f.len() - 1;
    let h = 1.0 / n as f64;
    let inner: f64 = f[1..n].iter().zip(&g[1..n]).map(|(a, b)| a * b).sum();
    h * (inner + 0.5 * (f[0] * g[0] + f[n] * g[n]))
}

/// L² norm ‖f‖ = (∫₀¹ f² dx)^{1/2}, trapezoidal rule.
pub fn l2_norm(f: &[f64]) -> f64 {
    inner(f, f).sqrt()
}

/// Packed storage of the triangle 0 ≤ j ≤ i ≤ N: row i starts at i(i+1)/2.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Triangle {
    /// Intervals per side.
    pub n: usize,
}

impl Triangle {
    /// Number of stored points, (N+1)(N+2)/2.
    pub fn len(&self) -> usize {
        (self.n + 1) * (self.n + 2) / 2
    }

    /// Always false: a triangle has at least one point.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Offset of row i (x = x_i).
    #[inline]
    pub fn row_start(i: usize) -> usize {
        i * (i + 1) / 2
    }

    /// Index of (x_i, ξ_j), j ≤ i.
    #[inline]
    pub fn index(i: usize, j: usize) -> usize {
        debug_assert!(j <= i);
        Self::row_start(i) + j
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trapezoid_integrates_linear_functions_exactly() {
        let n = 7;
        let x = points(n);
        let ones = vec![1.0; n + 1];
        assert!((inner(&x, &ones) - 0.5).abs() < 1e-15);
        let w: f64 = trapezoid_weights(n).iter().sum();
        assert!((w - 1.0).abs() < 1e-15);
        assert_eq!(Triangle { n: 3 }.len(), 10);
        assert_eq!(Triangle::index(3, 2), 8);
    }
}
