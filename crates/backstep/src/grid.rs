//! Uniform grids: the line x_j = j/N and the kernel triangle 0 ≤ ξ_j ≤ x_i ≤ 1.

use crate::error::{Error, Result};

/// Smallest number of intervals any solver accepts.
pub const MIN_N: usize = 2;

/// Largest number of intervals any solver accepts: one O(N²) kernel solve at N = 10⁵ takes
/// about 15 s on one core.
pub const MAX_N: usize = 100_000;

/// Largest memory for the two kernels on the full triangle: 4 GiB.
pub const MAX_TRIANGLE_BYTES: usize = 4 << 30;

/// Check a grid size N (intervals per side): 2 ≤ N ≤ [`MAX_N`].
pub fn check_n(n: usize) -> Result<usize> {
    if n < MIN_N {
        return Err(Error::InvalidGrid {
            name: "n",
            value: n,
            reason: "need at least 2 intervals",
        });
    }
    if n > MAX_N {
        let updates = (n as f64 + 1.0) * (n as f64 + 2.0) / 2.0;
        return Err(Error::TooLarge {
            name: "n",
            value: n as f64,
            what: "one kernel solve",
            need: format!("{updates:.1e} grid-point updates"),
            limit: format!("N ≤ {MAX_N}"),
            hint: "use a coarser grid",
        });
    }
    Ok(n)
}

/// Bytes of α and β stored on the whole triangle of N intervals: 2 · 8 · (N+1)(N+2)/2.
pub fn triangle_bytes(n: usize) -> f64 {
    8.0 * (n as f64 + 1.0) * (n as f64 + 2.0)
}

/// Check that both kernels on the full triangle of N intervals fit in [`MAX_TRIANGLE_BYTES`].
pub fn check_triangle(n: usize) -> Result<usize> {
    check_n(n)?;
    if triangle_bytes(n) > MAX_TRIANGLE_BYTES as f64 {
        let n_max = max_triangle_n();
        return Err(Error::TooLarge {
            name: "n",
            value: n as f64,
            what: "α and β on the full triangle",
            need: human_bytes(triangle_bytes(n)),
            limit: format!("{} (N ≤ {n_max})", human_bytes(MAX_TRIANGLE_BYTES as f64)),
            hint: "ask for the gains only (O(N) memory) or use a coarser grid",
        });
    }
    Ok(n)
}

/// The largest N whose full triangle passes [`check_triangle`].
pub fn max_triangle_n() -> usize {
    let mut n_max = ((MAX_TRIANGLE_BYTES as f64 / 8.0).sqrt() - 1.5).floor() as usize;
    while triangle_bytes(n_max) > MAX_TRIANGLE_BYTES as f64 {
        n_max -= 1;
    }
    n_max
}

/// A byte count for people: `320.0 GB`.
pub fn human_bytes(bytes: f64) -> String {
    let units = ["B", "kB", "MB", "GB", "TB", "PB"];
    let mut v = bytes;
    let mut u = 0;
    while v >= 1000.0 && u + 1 < units.len() {
        v /= 1000.0;
        u += 1;
    }
    if v >= 1000.0 {
        return format!("{bytes:.1e} B");
    }
    format!("{v:.1} {}", units[u])
}

/// Check that each named vector holds the N + 1 values of a grid of N intervals.
pub fn check_grid_len(n: usize, vectors: &[(&'static str, &[f64])]) -> Result<()> {
    for &(what, v) in vectors {
        if v.len() != n + 1 {
            return Err(Error::LengthMismatch {
                what,
                expected: n + 1,
                got: v.len(),
            });
        }
    }
    Ok(())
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

/// ∫₀¹ f g dx by the trapezoidal rule on the uniform grid. Lengths must match and be ≥ 2.
pub fn inner(f: &[f64], g: &[f64]) -> Result<f64> {
    if f.len() != g.len() || f.len() < 2 {
        return Err(Error::LengthMismatch {
            what: "inner product operands",
            expected: f.len().max(2),
            got: g.len(),
        });
    }
    Ok(inner_unchecked(f, g))
}

/// [`inner`] for operands known to have equal length ≥ 2 (grid vectors of one grid).
pub(crate) fn inner_unchecked(f: &[f64], g: &[f64]) -> f64 {
    debug_assert!(f.len() == g.len() && f.len() >= 2);
    let n = f.len() - 1;
    let h = 1.0 / n as f64;
    let inner: f64 = f[1..n].iter().zip(&g[1..n]).map(|(a, b)| a * b).sum();
    h * (inner + 0.5 * (f[0] * g[0] + f[n] * g[n]))
}

/// K inner products [`inner_unchecked`] of the pairs (v_p, v_q) of V grid vectors, in one pass
/// over the grid that reads each vector once, each with its bits (the sums run in the same
/// order, from the −0 that `Iterator::sum` starts from), so that the K sequential sums overlap
/// in registers instead of waiting on each other.
#[inline(always)]
pub(crate) fn inners<const V: usize, const K: usize>(
    v: [&[f64]; V],
    pairs: [(usize, usize); K],
) -> [f64; K] {
    let len = v[0].len();
    assert!(
        len >= 2,
        "inner products need a grid of at least one interval"
    );
    let v = v.map(|v| &v[..len]);
    let n = len - 1;
    let mut acc = [-0.0; K];
    for j in 1..n {
        let x: [f64; V] = std::array::from_fn(|k| v[k][j]);
        for (a, &(p, q)) in acc.iter_mut().zip(&pairs) {
            *a += x[p] * x[q];
        }
    }
    let h = 1.0 / n as f64;
    std::array::from_fn(|i| {
        let (f, g) = (v[pairs[i].0], v[pairs[i].1]);
        h * (acc[i] + 0.5 * (f[0] * g[0] + f[n] * g[n]))
    })
}

/// L² norm ‖f‖ = (∫₀¹ f² dx)^{1/2}, trapezoidal rule; 0 for fewer than two points.
pub fn l2_norm(f: &[f64]) -> f64 {
    if f.len() < 2 {
        return 0.0;
    }
    inner_unchecked(f, f).sqrt()
}

/// Whether every value of `v` is finite, as `v.iter().all(|x| x.is_finite())` but without its
/// early exit, so that the compiler vectorises the test: a value is ±∞ or NaN when its
/// exponent bits are all ones. (Over a kernel triangle at N = 1000 the early-exit scan took
/// about as long as the march.)
pub(crate) fn all_finite(v: &[f64]) -> bool {
    const EXPONENT: u64 = 0x7ff0_0000_0000_0000;
    v.iter()
        .fold(true, |ok, x| ok & (x.to_bits() & EXPONENT != EXPONENT))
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

    /// One pass over several pairs gives each pair's [`inner_unchecked`] bits, signed zeros
    /// included (a pair whose products are all −0 sums to −0 from −0, to +0 from +0).
    #[test]
    fn inners_give_the_bits_of_one_inner_product_at_a_time() {
        let f: Vec<f64> = (0..=37).map(|j| (0.37 * j as f64).sin() * 1e3).collect();
        let g: Vec<f64> = (0..=37).map(|j| (1.3 * j as f64).cos() / 7.0).collect();
        let neg: Vec<f64> = vec![-1.0; 38];
        let zero = vec![0.0; 38];
        let v = [&f[..], &g, &neg, &zero];
        let pairs = [(0, 1), (0, 0), (1, 2), (3, 2), (2, 3)];
        let got = inners(v, pairs);
        for (i, (a, b)) in pairs.into_iter().enumerate() {
            assert_eq!(
                got[i].to_bits(),
                inner_unchecked(v[a], v[b]).to_bits(),
                "pair {i}"
            );
        }
        assert_eq!(got[3].to_bits(), (-0.0_f64).to_bits());
    }

    /// [`all_finite`] agrees with `is_finite` on the special values, wherever they stand.
    #[test]
    fn all_finite_finds_every_infinity_and_nan() {
        let finite = [
            0.0,
            -0.0,
            1.0,
            -f64::MAX,
            f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            -5e-324,
        ];
        assert!(all_finite(&finite));
        assert!(all_finite(&[]));
        for bad in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN, -f64::NAN] {
            for at in 0..=finite.len() {
                let mut v = finite.to_vec();
                v.insert(at, bad);
                assert!(!all_finite(&v), "{bad} at {at}");
            }
        }
    }

    #[test]
    fn trapezoid_integrates_linear_functions_exactly() {
        let n = 7;
        let x = points(n);
        let ones = vec![1.0; n + 1];
        assert!((inner(&x, &ones).unwrap() - 0.5).abs() < 1e-15);
        assert!(inner(&x, &ones[1..]).is_err());
        assert!(inner(&[], &[]).is_err());
        let w: f64 = trapezoid_weights(n).iter().sum();
        assert!((w - 1.0).abs() < 1e-15);
        assert_eq!(Triangle { n: 3 }.len(), 10);
        assert_eq!(Triangle::index(3, 2), 8);
    }
}
