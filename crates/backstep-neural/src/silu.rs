//! The SiLU activation x σ(x) = x / (1 + e^{−x}) of the plain-Rust inference, with its own
//! exponential so that a layer's activations run four to a register.
//!
//! e^a for a clamped to [−708, 708] (outside it SiLU is x or below 1e-305 in magnitude):
//!
//! ```text
//! k = round(a / ln 2)                       (ties to even)
//! r = (a − k ln2_hi) − k ln2_lo             |r| ≤ ln 2 / 2; k ln2_hi is exact (Cody–Waite)
//! e^r ≈ Σ_{j=0}^{13} r^j / j!               (Horner; truncation below 5e-18 relative)
//! e^a = e^r · 2^k                           (2^k built from its exponent bits, exact)
//! ```
//!
//! No fused multiply-add, so the portable loop and its AVX twin give the same bits on every
//! x86-64 CPU, and the result no longer depends on the platform's libm. The exponential is
//! within 1 ulp of glibc's (so within 2 of the exact value), SiLU within 3 ulp of
//! x / (1 + libm e^{−x}) (`tests`). Written here rather than taken from a SIMD crate: the
//! crates' exponentials pick their instructions at compile time (the default build is
//! baseline x86-64) or use fused multiply-adds, and neither gives one result on all CPUs.

use std::f64::consts::LOG2_E;

/// ln 2 split so that k · LN2_HI is exact for |k| < 2^21 (fdlibm's constants).
const LN2_HI: f64 = 0.6931471803691238;
const LN2_LO: f64 = 1.9082149292705877e-10;
/// 1.5 · 2^52: k + SHIFT holds the integer k in the low bits of its representation.
const SHIFT: f64 = 6755399441055744.0;
/// |a| beyond which e^a is clamped: 2^k stays a normal number.
const LIMIT: f64 = 708.0;
/// 1 / j! for j = 0..=13, correctly rounded.
const INV_FACTORIAL: [f64; 14] = [
    1.0,
    1.0,
    0.5,
    0.16666666666666666,
    0.041666666666666664,
    0.008333333333333333,
    0.001388888888888889,
    0.0001984126984126984,
    2.48015873015873e-05,
    2.7557319223985893e-06,
    2.755731922398589e-07,
    2.505210838544172e-08,
    2.08767569878681e-09,
    1.6059043836821613e-10,
];

/// e^a for a in [−708, 708] (the module docs' steps).
#[inline(always)]
fn exp_clamped(a: f64) -> f64 {
    let k = (a * LOG2_E).round_ties_even();
    let r = (a - k * LN2_HI) - k * LN2_LO;
    let mut p = INV_FACTORIAL[13];
    for &c in INV_FACTORIAL[..13].iter().rev() {
        p = p * r + c;
    }
    p * f64::from_bits((k + SHIFT).to_bits().wrapping_add(1023) << 52)
}

/// The argument of the exponential, −x clamped to [−LIMIT, LIMIT] as `minpd`/`maxpd` clamp
/// (a NaN becomes a bound; the numerator x keeps it in the result).
#[inline(always)]
fn clamp(x: f64) -> f64 {
    let a = -x;
    let a = if a < LIMIT { a } else { LIMIT };
    if a > -LIMIT {
        a
    } else {
        -LIMIT
    }
}

/// SiLU of one value.
#[inline]
pub fn silu(x: f64) -> f64 {
    x / (1.0 + exp_clamped(clamp(x)))
}

/// SiLU of every entry of `y`, in place; with AVX2 where the CPU has it (the same bits as
/// [`silu`]).
pub fn silu_in_place(y: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2, the only requirement of `silu_avx2`.
        unsafe { silu_avx2(y) };
        return;
    }
    y.iter_mut().for_each(|v| *v = silu(*v));
}

/// [`silu_in_place`] four lanes at a time: each lane performs exactly the operations of
/// [`silu`] (no fused multiply-add; `round` to nearest even, `min`/`max` as [`clamp`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn silu_avx2(y: &mut [f64]) {
    use std::arch::x86_64::{
        _mm256_add_epi64, _mm256_add_pd, _mm256_castpd_si256, _mm256_castsi256_pd, _mm256_div_pd,
        _mm256_loadu_pd, _mm256_max_pd, _mm256_min_pd, _mm256_mul_pd, _mm256_round_pd,
        _mm256_set1_epi64x, _mm256_set1_pd, _mm256_slli_epi64, _mm256_storeu_pd, _mm256_sub_pd,
        _mm256_xor_pd, _MM_FROUND_NO_EXC, _MM_FROUND_TO_NEAREST_INT,
    };
    let set = _mm256_set1_pd;
    let mut chunks = y.chunks_exact_mut(4);
    for c in &mut chunks {
        // SAFETY: `c` holds exactly four f64.
        unsafe {
            let x = _mm256_loadu_pd(c.as_ptr());
            let a = _mm256_xor_pd(x, set(-0.0));
            let a = _mm256_max_pd(_mm256_min_pd(a, set(LIMIT)), set(-LIMIT));
            let k = _mm256_round_pd::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(
                _mm256_mul_pd(a, set(LOG2_E)),
            );
            let r = _mm256_sub_pd(
                _mm256_sub_pd(a, _mm256_mul_pd(k, set(LN2_HI))),
                _mm256_mul_pd(k, set(LN2_LO)),
            );
            let mut p = set(INV_FACTORIAL[13]);
            for &coeff in INV_FACTORIAL[..13].iter().rev() {
                p = _mm256_add_pd(_mm256_mul_pd(p, r), set(coeff));
            }
            let bits = _mm256_add_epi64(
                _mm256_castpd_si256(_mm256_add_pd(k, set(SHIFT))),
                _mm256_set1_epi64x(1023),
            );
            let scale = _mm256_castsi256_pd(_mm256_slli_epi64::<52>(bits));
            let e = _mm256_mul_pd(p, scale);
            _mm256_storeu_pd(c.as_mut_ptr(), _mm256_div_pd(x, _mm256_add_pd(set(1.0), e)));
        }
    }
    chunks
        .into_remainder()
        .iter_mut()
        .for_each(|v| *v = silu(*v));
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units in the last place between two finite values of one sign.
    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    /// Points spread over [−lo, hi] with a fixed irrational step (no randomness needed).
    fn points(lo: f64, hi: f64, n: usize) -> Vec<f64> {
        (0..n)
            .map(|i| lo + (hi - lo) * ((i as f64 * 0.618_033_988_749_895) % 1.0))
            .collect()
    }

    /// The exponential is within 1 ulp of libm's (itself within 0.52 ulp of the exact value,
    /// glibc's documented bound) over the clamped range and near 0.
    #[test]
    fn exponential_is_within_one_ulp_of_libm() {
        let mut worst = 0;
        for a in points(-LIMIT, LIMIT, 200_000)
            .into_iter()
            .chain(points(-1e-3, 1e-3, 10_000))
        {
            worst = worst.max(ulps(exp_clamped(a), a.exp()));
        }
        assert!(worst <= 1, "worst {worst} ulp");
        assert_eq!(exp_clamped(0.0), 1.0);
    }

    /// SiLU against x / (1 + libm e^{−x}) within 3 ulp where the value is normal, and its
    /// limits: x itself for large x, tiny for very negative x, exact at 0, NaN kept.
    #[test]
    fn silu_matches_the_libm_formula_and_its_limits() {
        let libm = |x: f64| x / (1.0 + (-x).exp());
        let mut worst = 0;
        for x in points(-700.0, 700.0, 100_000)
            .into_iter()
            .chain(points(-20.0, 20.0, 100_000))
        {
            let (got, want) = (silu(x), libm(x));
            if want.abs() > f64::MIN_POSITIVE {
                worst = worst.max(ulps(got, want));
            }
        }
        assert!(worst <= 3, "worst {worst} ulp");
        assert_eq!(silu(0.0), 0.0);
        assert_eq!(silu(800.0), 800.0);
        assert_eq!(silu(f64::INFINITY), f64::INFINITY);
        assert!(silu(-800.0).abs() < 1e-300 && silu(-800.0) <= 0.0);
        assert_eq!(silu(f64::NEG_INFINITY), f64::NEG_INFINITY);
        assert!(silu(f64::NAN).is_nan());
    }

    /// The slice version (AVX2 where the CPU has it) gives [`silu`]'s bits, also on the
    /// remainder and the clamped and special values.
    #[test]
    fn in_place_gives_the_scalar_bits() {
        let mut x = points(-750.0, 750.0, 4001);
        x.extend([
            0.0,
            -0.0,
            1e-300,
            -1e-300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            708.0,
        ]);
        let mut y = x.clone();
        silu_in_place(&mut y);
        for (xi, yi) in x.iter().zip(&y) {
            assert_eq!(yi.to_bits(), silu(*xi).to_bits(), "x = {xi}");
        }
    }
}
