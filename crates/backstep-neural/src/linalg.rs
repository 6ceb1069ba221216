//! Small dense linear algebra on `f64` slices: dot products, matrix–vector products, RMS,
//! thin QR.

/// Σ a_k b_k over the common length, with eight independent accumulators.
#[inline]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    // Eight independent accumulators over exact chunks: no bounds checks, and enough
    // parallel chains to hide the add latency, without reassociation flags.
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail = tail(ca.remainder(), cb.remainder());
    let mut acc = [0.0f64; 8];
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            acc[l] += x[l] * y[l];
        }
    }
    tree(acc, tail)
}

/// A matrix entry of [`matvec`]: `f64`, or `f32` (the trained weights, stored at half the
/// memory traffic) widened exactly to `f64` on load.
pub trait Entry: Copy + Into<f64> {
    /// True for `f32`.
    const SINGLE: bool;
}

impl Entry for f64 {
    const SINGLE: bool = false;
}

impl Entry for f32 {
    const SINGLE: bool = true;
}

/// Σ_l a_l x_l with eight fused multiply-add accumulators (one rounding each, IEEE 754
/// `fusedMultiplyAdd`) over exact chunks, then the fixed reduction tree and the plain tail.
/// The AVX2+FMA variant of [`matvec`] computes the same accumulators lane for lane.
#[inline(always)]
fn dot_fma<W: Entry>(a: &[W], x: &[f64]) -> f64 {
    let (ca, cx) = (a.chunks_exact(8), x.chunks_exact(8));
    let tail = tail(ca.remainder(), cx.remainder());
    let mut acc = [0.0f64; 8];
    for (w, v) in ca.zip(cx) {
        for l in 0..8 {
            acc[l] = w[l].into().mul_add(v[l], acc[l]);
        }
    }
    tree(acc, tail)
}

#[inline(always)]
fn matvec_portable<W: Entry>(a: &[W], cols: usize, x: &[f64], y: &mut [f64]) {
    for (row, y_o) in a.chunks_exact(cols).zip(y.iter_mut()) {
        *y_o = dot_fma(row, &x[..cols]);
    }
}

/// [`matvec_portable`] with AVX2 and FMA intrinsics: the accumulators 0–3 and 4–7 of
/// [`dot_fma`] in two 4-wide registers, so each lane performs exactly the scalar sequence of
/// operations. Four rows are interleaved so that eight independent chains hide the FMA
/// latency.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn matvec_avx2_fma<W: Entry>(a: &[W], cols: usize, x: &[f64], y: &mut [f64]) {
    use std::arch::x86_64::{
        __m256d, _mm256_add_pd, _mm256_cvtps_pd, _mm256_fmadd_pd, _mm256_hadd_pd, _mm256_loadu_pd,
        _mm256_permute2f128_pd, _mm256_permute4x64_pd, _mm256_setzero_pd, _mm256_storeu_pd,
        _mm_loadu_ps,
    };
    /// Four entries from `p`, widened to f64.
    ///
    /// SAFETY: `p` must point to 4 readable entries of type `W`.
    #[inline(always)]
    unsafe fn load4<W: Entry>(p: *const W) -> __m256d {
        unsafe {
            if W::SINGLE {
                _mm256_cvtps_pd(_mm_loadu_ps(p.cast()))
            } else {
                _mm256_loadu_pd(p.cast())
            }
        }
    }
    const R: usize = 4;
    let x = &x[..cols];
    let body = cols - cols % 8;
    let rows = y.len().min(a.len() / cols);
    let mut o = 0;
    while o + R <= rows {
        let block = &a[o * cols..(o + R) * cols];
        let mut lo = [_mm256_setzero_pd(); R];
        let mut hi = [_mm256_setzero_pd(); R];
        for c in (0..body).step_by(8) {
            // SAFETY: c + 8 ≤ body ≤ cols, so x[c..c + 8] and every row's [c..c + 8] exist.
            unsafe {
                let xp = x.as_ptr().add(c);
                let (x_lo, x_hi) = (_mm256_loadu_pd(xp), _mm256_loadu_pd(xp.add(4)));
                for r in 0..R {
                    let wp = block.as_ptr().add(r * cols + c);
                    lo[r] = _mm256_fmadd_pd(load4(wp), x_lo, lo[r]);
                    hi[r] = _mm256_fmadd_pd(load4(wp.add(4)), x_hi, hi[r]);
                }
            }
        }
        // The tree of `dot_fma` for the four rows at once. Row r holds a0..a3 in lo[r] and
        // a4..a7 in hi[r]; hadd and the permutes pair them as the tree does (a sum of two
        // terms is the same in either order), so every lane ends with its row's value:
        // [a0+a1, a4+a5, a2+a3, a6+a7] → [a0+a1, a2+a3, a4+a5, a6+a7] per row, then
        // [(a0+a1)+(a2+a3), (a4+a5)+(a6+a7)] for two rows at a time, then one lane per row.
        let pairs = |r: usize| _mm256_permute4x64_pd::<0b11_01_10_00>(_mm256_hadd_pd(lo[r], hi[r]));
        let t01 = _mm256_hadd_pd(pairs(0), pairs(1));
        let t23 = _mm256_hadd_pd(pairs(2), pairs(3));
        let sum = _mm256_add_pd(
            _mm256_permute2f128_pd::<0x20>(t01, t23),
            _mm256_permute2f128_pd::<0x31>(t01, t23),
        );
        let tail: [f64; R] =
            std::array::from_fn(|r| tail(&block[r * cols + body..(r + 1) * cols], &x[body..]));
        // SAFETY: `tail` holds R = 4 f64 and o + 4 ≤ rows ≤ y.len().
        unsafe {
            let y4 = _mm256_add_pd(sum, _mm256_loadu_pd(tail.as_ptr()));
            _mm256_storeu_pd(y.as_mut_ptr().add(o), y4);
        }
        o += R;
    }
    matvec_portable(&a[o * cols..], cols, x, &mut y[o..]);
}

/// y_o = Σ_i A_oi x_i for the row-major matrix `a` with `cols` columns, one row per entry of
/// `y` (rows beyond `y.len()` are ignored; `x` has at least `cols` entries), accumulated
/// with fused multiply-adds.
///
/// On x86-64 CPUs with AVX2 and FMA (detected at run time; the build needs no target flags)
/// the loop runs on 4-wide registers, four rows at a time. The results are bit-identical to
/// the portable loop: only the lanes change, not the operations or their order.
pub fn matvec<W: Entry>(a: &[W], cols: usize, x: &[f64], y: &mut [f64]) {
    if cols == 0 {
        y.fill(0.0);
        return;
    }
    if cols < 8 {
        // No chunk of eight: the sum of [`dot_fma`] is the tree of zeros plus the tail.
        for (row, y_o) in a.chunks_exact(cols).zip(y.iter_mut()) {
            *y_o = tree([0.0; 8], tail(row, x));
        }
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports AVX2 and FMA, the only requirements of `matvec_avx2_fma`.
        unsafe { matvec_avx2_fma(a, cols, x, y) };
        return;
    }
    matvec_portable(a, cols, x, y);
}

/// The tail of [`dot`] and [`dot_fma`]: Σ w_l x_l over the entries after the last chunk of
/// eight, in order.
#[inline(always)]
fn tail<W: Entry>(w: &[W], x: &[f64]) -> f64 {
    w.iter().zip(x).map(|(&w, v)| w.into() * v).sum()
}

/// The sum of [`dot`] and [`dot_fma`] from their eight accumulators and their tail.
#[inline(always)]
fn tree(acc: [f64; 8], tail: f64) -> f64 {
    ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7])) + tail
}

/// `s` if it is finite and > 0, else 1 (a safe divisor).
pub fn positive_or_one(s: f64) -> f64 {
    if s > 0.0 && s.is_finite() {
        s
    } else {
        1.0
    }
}

/// Root mean square of `v`, or 1 where that is 0 or not finite (a safe divisor).
pub fn rms(v: &[f64]) -> f64 {
    positive_or_one((dot(v, v) / v.len().max(1) as f64).sqrt())
}

/// Thin QR factorisation of the matrix with columns `cols` by modified Gram–Schmidt with one
/// re-orthogonalisation pass: (columns of Q, R as rows). A column dependent on the earlier
/// ones (to 1e-10 of its norm) gets a zero Q column and R_jj ≈ 0.
pub fn thin_qr(cols: Vec<Vec<f64>>) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let k = cols.len();
    let mut r = vec![vec![0.0; k]; k];
    let mut q: Vec<Vec<f64>> = Vec::with_capacity(k);
    for (j, mut v) in cols.into_iter().enumerate() {
        let norm0 = dot(&v, &v).sqrt();
        for _pass in 0..2 {
            for (i, qi) in q.iter().enumerate() {
                let d = dot(qi, &v);
                r[i][j] += d;
                v.iter_mut().zip(qi).for_each(|(vv, qv)| *vv -= d * qv);
            }
        }
        let norm = dot(&v, &v).sqrt();
        r[j][j] = norm;
        if norm > 1e-10 * norm0 {
            v.iter_mut().for_each(|vv| *vv /= norm);
        } else {
            v.fill(0.0);
        }
        q.push(v);
    }
    (q, r)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Q from [`thin_qr`] is orthonormal and Q R reproduces the matrix.
    #[test]
    fn thin_qr_factorises() {
        let cols: Vec<Vec<f64>> = (0..4)
            .map(|j| {
                (0..9)
                    .map(|i| ((i * 7 + j * 3) % 5) as f64 + 0.1 * j as f64)
                    .collect()
            })
            .collect();
        let (q, r) = thin_qr(cols.clone());
        for a in 0..4 {
            for b in 0..4 {
                let expect = if a == b { 1.0 } else { 0.0 };
                assert!((dot(&q[a], &q[b]) - expect).abs() < 1e-12);
            }
            for i in 0..9 {
                let qr: f64 = (0..=a).map(|k| q[k][i] * r[k][a]).sum();
                assert!((qr - cols[a][i]).abs() < 1e-12);
            }
        }
    }

    /// The dispatched product (AVX2+FMA where the CPU has it) gives the bits of the portable
    /// loop, for f64 and f32 matrices, widths with and without a tail and row counts that are
    /// not multiples of the 4-row block; both agree with the naive sum to rounding.
    #[test]
    fn matvec_variants_agree_bit_for_bit() {
        for (rows, cols) in [
            (1, 1),
            (3, 7),
            (4, 8),
            (9, 19),
            (130, 128),
            (51, 64),
            (102, 24),
        ] {
            let a: Vec<f64> = (0..rows * cols)
                .map(|k| ((k * 37 % 101) as f64 - 50.0) / 7.0)
                .collect();
            let a32: Vec<f32> = a.iter().map(|&v| v as f32).collect();
            let x: Vec<f64> = (0..cols).map(|i| (i as f64 * 0.37).sin()).collect();
            let (mut y, mut y_ref) = (vec![0.0; rows], vec![0.0; rows]);
            matvec(&a, cols, &x, &mut y);
            matvec_portable(&a, cols, &x, &mut y_ref);
            assert_eq!(y, y_ref, "f64 {rows}×{cols}");
            matvec(&a32, cols, &x, &mut y);
            matvec_portable(&a32, cols, &x, &mut y_ref);
            assert_eq!(y, y_ref, "f32 {rows}×{cols}");
            for (o, &y_o) in y.iter().enumerate() {
                let naive: f64 = (0..cols).map(|i| a32[o * cols + i] as f64 * x[i]).sum();
                assert!(
                    (y_o - naive).abs() <= 1e-12 * (1.0 + naive.abs()),
                    "{y_o} vs {naive}"
                );
            }
        }
    }

    #[test]
    fn dot_matches_the_naive_sum_and_rms_is_safe() {
        let a: Vec<f64> = (0..19).map(|i| i as f64 * 0.5).collect();
        let b: Vec<f64> = (0..19).map(|i| 1.0 - i as f64).collect();
        let naive: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
        assert!((dot(&a, &b) - naive).abs() < 1e-12);
        assert_eq!(rms(&[]), 1.0);
        assert_eq!(rms(&[0.0, 0.0]), 1.0);
        assert_eq!(rms(&[3.0, 3.0]), 3.0);
    }
}
