//! The filter double integrals of the adaptive output-feedback law as correlations with the
//! delay line of y, by real FFTs: O(N log N) a step instead of N² reads of the delay line.
//!
//! On the grid x_i = i dx, with a_i = w_i ĝ(1 − x_i) (w the trapezoidal weights) and Y(τ) the
//! measurement τ ago (linear in time between samples, zero before t = 0), the law needs
//!
//! ```text
//! A = Σ_i a_i [ Σ_{j≥i} c_ij θ̂_j P(x_i,x_j) + Σ_j w_j κ̂_j M(x_i,x_j) ],
//! P(x_i,x_j) = Y((j − i) dx/μ)/μ,    M(x_i,x_j) = q Y((N − i) dx/μ + j dx/λ),
//! ```
//!
//! c_ij the trapezoidal weights of [x_i, 1] (dx/2 at j = i and j = N, and c_NN = dx/2). The
//! delays depend on i and j through j − i and through (N − i, j) alone, so both sums are
//! correlations of weights known at this step with the one delay line:
//!
//! ```text
//! Σ_i Σ_{j≥i} a_i θ̂_j Y((j−i) dx/μ) = Σ_d C_d Y(d dx/μ),   C_d = Σ_i a_i θ̂_{i+d},  d = 0..N
//! Σ_i Σ_j a_i q w_j κ̂_j Y(...)       = Σ_m D_m Y(m h),      D_m = Σ_{s_a i' + s_b j = m} a_{N−i'} q w_j κ̂_j
//! ```
//!
//! The second holds when the delays lie on one lattice: dx/(λ dt) : dx/(μ dt) = μ : λ = s_b :
//! s_a in small integers (s_a + s_b ≤ 32; λ = μ gives 1 : 1), h = dx/(s_a μ dt) samples. C and D
//! are linear convolutions (of a reversed with θ̂, and of a on the lattice with q w κ̂), taken
//! by zero-padded real FFTs ([`realfft`]). Every delay read, the θ-sum's, the κ-sum's, η's
//! and the regressor's P(0, ·) and M(0, ·), lies on the lattice: the delay line is read
//! N (s_a + s_b) + 1 times a step (2N + 1 when λ = μ), once for the update and the law. The
//! trapezoid's ends of the θ-sum are three O(N) corrections. Where the speeds have no such
//! ratio the κ-sum stays the direct double sum and each delay is read where it falls.
//!
//! The result is the direct double sum's in another order of summation: the reordering moves
//! the last bits, and the FFT adds a rounding error of about ε log₂ L relative to Σ|a_i θ̂_j Y|
//! (L the transform's length); the unit tests compare both on random states.

use std::fmt;
use std::sync::Arc;

use realfft::num_complex::Complex;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};

use super::delay_line::DelayLine;

/// The largest s_a + s_b of a lattice the κ-sum is convolved on (its FFT is about N (s_a + s_b)
/// long).
const MAX_LATTICE: usize = 32;

/// Linear convolutions of real sequences by zero-padded real FFTs of one length.
#[derive(Clone)]
struct Convolver {
    forward: Arc<dyn RealToComplex<f64>>,
    inverse: Arc<dyn ComplexToReal<f64>>,
    input: Vec<f64>,
    scratch: Vec<Complex<f64>>,
}

impl fmt::Debug for Convolver {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Convolver")
            .field("len", &self.input.len())
            .finish_non_exhaustive()
    }
}

impl Convolver {
    /// Transforms of length `len` (a power of two).
    fn new(planner: &mut RealFftPlanner<f64>, len: usize) -> Self {
        let forward = planner.plan_fft_forward(len);
        let inverse = planner.plan_fft_inverse(len);
        let scratch =
            vec![Complex::default(); forward.get_scratch_len().max(inverse.get_scratch_len())];
        Self {
            input: forward.make_input_vec(),
            forward,
            inverse,
            scratch,
        }
    }

    /// A spectrum buffer of the right length.
    fn spectrum_vec(&self) -> Vec<Complex<f64>> {
        self.forward.make_output_vec()
    }

    /// The spectrum of `a` placed at the indices `stride · i` (zero elsewhere) into `out`.
    fn spectrum(&mut self, a: &[f64], stride: usize, out: &mut [Complex<f64>]) {
        self.input.fill(0.0);
        for (i, &v) in a.iter().enumerate() {
            self.input[stride * i] = v;
        }
        self.forward
            .process_with_scratch(&mut self.input, out, &mut self.scratch)
            .expect("buffers sized by the plan");
    }

    /// The convolution whose spectrum is `a · b` into `out` (the transform's length); `a` is
    /// left as it was, `b` is overwritten.
    fn convolve(&mut self, a: &[Complex<f64>], b: &mut [Complex<f64>], out: &mut [f64]) {
        let scale = 1.0 / self.input.len() as f64;
        for (b, a) in b.iter_mut().zip(a) {
            *b *= a * scale;
        }
        // The spectra of real sequences: the first and last bins are real.
        let last = b.len() - 1;
        b[0].im = 0.0;
        b[last].im = 0.0;
        self.inverse
            .process_with_scratch(b, out, &mut self.scratch)
            .expect("buffers sized by the plan");
    }
}

/// The lattice of the κ-sum's delays, m h samples, and its convolution when it is not the
/// θ-sum's (s_a = s_b = 1). Every delay the law and the regressor read lies on it: the θ-sum's
/// and P(0, ·)'s d dx/μ at m = s_a d, η's and M(0, ·)'s at m = s_b j and N s_a + s_b j.
#[derive(Debug, Clone)]
struct Lattice {
    s_a: usize,
    s_b: usize,
    /// The step h in samples of dt.
    h: f64,
    own: Option<Own>,
    /// Y(m h), m = 0..=N (s_a + s_b), read at `at` = (k, samples in the delay line).
    z: Vec<f64>,
    at: Option<(usize, usize)>,
}

impl Lattice {
    /// Y(m h) at sample `k` of `y`, read once for each state of the delay line.
    fn read(&mut self, y: &DelayLine, k: usize) {
        if self.at == Some((k, y.len())) {
            return;
        }
        let kf = k as f64;
        for (m, z) in self.z.iter_mut().enumerate() {
            *z = y.read(kf - m as f64 * self.h);
        }
        self.at = Some((k, y.len()));
    }
}

/// A convolution of its own length with its buffers.
#[derive(Debug, Clone)]
struct Own {
    conv: Convolver,
    a: Vec<Complex<f64>>,
    b: Vec<Complex<f64>>,
    seq: Vec<f64>,
}

/// The two filter integrals of the control law at one step (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LawIntegrals {
    /// ∫₀¹ ĝ(1 − x) (β̂ − ρ̂ν)(x) dx = A.
    pub(crate) beta: f64,
    /// ∫₀¹ κ̂(ξ) η(ξ) dξ = Σ_j q w_j κ̂_j Y(j dx/λ).
    pub(crate) eta: f64,
}

/// The filter integrals of adaptive output feedback on one grid, with their transforms
/// planned once.
#[derive(Debug, Clone)]
pub(crate) struct FilterIntegrals {
    n: usize,
    mu: f64,
    q: f64,
    /// dx/(μ dt) and dx/(λ dt): grid steps of the delays in samples.
    to_mu: f64,
    to_lambda: f64,
    w: Vec<f64>,
    /// Transforms of length ≥ 2N + 1, for the θ-sum (and the κ-sum when λ = μ).
    conv: Convolver,
    lattice: Option<Lattice>,
    /// a reversed, a_{N−i'} = w_{N−i'} ĝ(x_{i'}), and q w_j κ̂_j.
    a_rev: Vec<f64>,
    wk: Vec<f64>,
    /// Y(d dx/μ)/μ, d = 0..N.
    yp: Vec<f64>,
    spec_a: Vec<Complex<f64>>,
    spec_b: Vec<Complex<f64>>,
    seq: Vec<f64>,
}

/// The smallest s_a, s_b ≥ 1 with s_b/s_a = `ratio` to 1e-12, s_a + s_b ≤ [`MAX_LATTICE`].
fn small_ratio(ratio: f64) -> Option<(usize, usize)> {
    (1..MAX_LATTICE).find_map(|s_a| {
        let x = s_a as f64 * ratio;
        let s_b = x.round();
        (s_b >= 1.0 && (x - s_b).abs() <= 1e-12 * x && s_a + s_b as usize <= MAX_LATTICE)
            .then_some((s_a, s_b as usize))
    })
}

impl FilterIntegrals {
    /// For speeds λ, μ, boundary coefficient q, N intervals with trapezoidal weights `w`, and
    /// samples dt apart.
    pub(crate) fn new(lambda: f64, mu: f64, q: f64, w: &[f64], dt: f64) -> Self {
        let n = w.len() - 1;
        let dx = 1.0 / n as f64;
        let (to_mu, to_lambda) = (dx / (mu * dt), dx / (lambda * dt));
        let mut planner = RealFftPlanner::new();
        let conv = Convolver::new(&mut planner, (2 * n + 1).next_power_of_two());
        let lattice = small_ratio(to_lambda / to_mu).map(|(s_a, s_b)| {
            let own = (s_a, s_b) != (1, 1);
            Lattice {
                s_a,
                s_b,
                h: to_mu / s_a as f64,
                z: vec![0.0; n * (s_a + s_b) + 1],
                at: None,
                own: own.then(|| {
                    let conv =
                        Convolver::new(&mut planner, (n * (s_a + s_b) + 1).next_power_of_two());
                    Own {
                        a: conv.spectrum_vec(),
                        b: conv.spectrum_vec(),
                        seq: conv.input.clone(),
                        conv,
                    }
                }),
            }
        });
        Self {
            n,
            mu,
            q,
            to_mu,
            to_lambda,
            w: w.to_vec(),
            spec_a: conv.spectrum_vec(),
            spec_b: conv.spectrum_vec(),
            seq: conv.input.clone(),
            conv,
            lattice,
            a_rev: vec![0.0; n + 1],
            wk: vec![0.0; n + 1],
            yp: vec![0.0; n + 1],
        }
    }

    /// Y(x_j/μ) and Y(1/μ + x_j/λ), j = 0..=N, at sample `k` of `y` into `p` and `m`: the
    /// delay lines of P(0, ·) and M(0, ·).
    pub(crate) fn at_zero(&mut self, y: &DelayLine, k: usize, p: &mut [f64], m: &mut [f64]) {
        let n = self.n;
        match self.lattice.as_mut() {
            Some(l) => {
                l.read(y, k);
                for j in 0..=n {
                    p[j] = l.z[j * l.s_a];
                    m[j] = l.z[n * l.s_a + j * l.s_b];
                }
            }
            None => {
                let back = n as f64 * self.to_mu;
                for j in 0..=n {
                    p[j] = y.at(k, j as f64 * self.to_mu);
                    m[j] = y.at(k, back + j as f64 * self.to_lambda);
                }
            }
        }
    }

    /// A and ∫κ̂η at sample `k` of the delay line `y`, with the control kernel `g` and the
    /// estimates `theta`, `kappa` on the grid.
    pub(crate) fn evaluate(
        &mut self,
        y: &DelayLine,
        k: usize,
        g: &[f64],
        theta: &[f64],
        kappa: &[f64],
    ) -> LawIntegrals {
        let n = self.n;
        let dx = 1.0 / n as f64;
        for i in 0..=n {
            self.a_rev[i] = self.w[n - i] * g[i];
            self.wk[i] = self.q * self.w[i] * kappa[i];
        }
        match self.lattice.as_mut() {
            Some(l) => {
                l.read(y, k);
                for (d, v) in self.yp.iter_mut().enumerate() {
                    *v = l.z[d * l.s_a] / self.mu;
                }
            }
            None => {
                for (d, v) in self.yp.iter_mut().enumerate() {
                    *v = y.at(k, d as f64 * self.to_mu) / self.mu;
                }
            }
        }
        let (a_rev, yp) = (&self.a_rev, &self.yp);
        // The θ-sum: C_d = (a_rev ∗ θ̂)_{N+d}, then the trapezoid's ends, dx/2 at j = i and at
        // j = N (both, once, at i = j = N).
        self.conv.spectrum(a_rev, 1, &mut self.spec_a);
        self.conv.spectrum(theta, 1, &mut self.spec_b);
        self.conv
            .convolve(&self.spec_a, &mut self.spec_b, &mut self.seq);
        let c = &self.seq[n..=2 * n];
        let body: f64 = c.iter().zip(yp).map(|(c, y)| c * y).sum();
        let diagonal: f64 = (0..=n).map(|i| a_rev[n - i] * theta[i]).sum();
        let last: f64 = (0..=n).map(|i| a_rev[n - i] * yp[n - i]).sum();
        let theta_sum = dx
            * (body - 0.5 * (diagonal * yp[0] + theta[n] * last)
                + 0.5 * a_rev[0] * theta[n] * yp[0]);
        let kappa_sum = self.kappa_sum(y, k);
        let eta = match self.lattice.as_ref() {
            Some(l) => (0..=n).map(|j| self.wk[j] * l.z[j * l.s_b]).sum(),
            None => y.weighted_sum(k, 0.0, self.to_lambda, &self.wk),
        };
        LawIntegrals {
            beta: theta_sum + kappa_sum,
            eta,
        }
    }

    /// Σ_i a_i Σ_j q w_j κ̂_j Y((N − i) dx/μ + j dx/λ): on the lattice by one convolution, or
    /// directly.
    fn kappa_sum(&mut self, y: &DelayLine, k: usize) -> f64 {
        // On the lattice Y(m h) was read by `evaluate`.
        let n = self.n;
        let Some(lattice) = self.lattice.as_mut() else {
            return (0..=n)
                .map(|i| {
                    self.a_rev[n - i]
                        * y.weighted_sum(k, (n - i) as f64 * self.to_mu, self.to_lambda, &self.wk)
                })
                .sum();
        };
        let d = match lattice.own.as_mut() {
            None => {
                // λ = μ: a_rev's spectrum is the θ-sum's.
                self.conv.spectrum(&self.wk, 1, &mut self.spec_b);
                self.conv
                    .convolve(&self.spec_a, &mut self.spec_b, &mut self.seq);
                &self.seq[..]
            }
            Some(own) => {
                own.conv.spectrum(&self.a_rev, lattice.s_a, &mut own.a);
                own.conv.spectrum(&self.wk, lattice.s_b, &mut own.b);
                own.conv.convolve(&own.a, &mut own.b, &mut own.seq);
                &own.seq[..]
            }
        };
        d.iter().zip(&lattice.z).map(|(d, z)| d * z).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::trapezoid_weights;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The law's double sums as they read: for every x_i the inner integrals over the delay
    /// line, O(N²) reads.
    fn direct(
        fi: &FilterIntegrals,
        y: &DelayLine,
        k: usize,
        g: &[f64],
        theta: &[f64],
        kappa: &[f64],
    ) -> LawIntegrals {
        let n = fi.n;
        let dx = 1.0 / n as f64;
        let yp: Vec<f64> = (0..=n)
            .map(|d| y.at(k, d as f64 * fi.to_mu) / fi.mu)
            .collect();
        let wk: Vec<f64> = (0..=n).map(|j| fi.q * fi.w[j] * kappa[j]).collect();
        let mut a = 0.0;
        for i in 0..=n {
            let mut inner = 0.0;
            for j in i..=n {
                let wj = if j == i || j == n { 0.5 * dx } else { dx };
                inner += wj * theta[j] * yp[j - i];
            }
            inner += y.weighted_sum(k, (n - i) as f64 * fi.to_mu, fi.to_lambda, &wk);
            a += fi.w[i] * g[n - i] * inner;
        }
        LawIntegrals {
            beta: a,
            eta: y.weighted_sum(k, 0.0, fi.to_lambda, &wk),
        }
    }

    /// The scale Σ|a_i| Σ|w_j θ̂_j, κ̂_j| max|Y| the rounding of either order is relative to.
    fn scale(fi: &FilterIntegrals, y: &[f64], g: &[f64], theta: &[f64], kappa: &[f64]) -> f64 {
        let a: f64 =
            fi.w.iter()
                .zip(g.iter().rev())
                .map(|(w, g)| (w * g).abs())
                .sum();
        let t: f64 = (0..=fi.n)
            .map(|j| fi.w[j] * (theta[j].abs() / fi.mu + (fi.q * kappa[j]).abs()))
            .sum();
        a * t * y.iter().fold(0.0f64, |m, v| m.max(v.abs()))
    }

    /// Random (seeded) y, ĝ, θ̂, κ̂ on grids where the delays in samples are integers
    /// (dx/(μ dt) = 4), fractions (0.2), on lattices of unequal speeds (μ : λ = 1 : 4, 8 : 15)
    /// and off any lattice (μ/λ irrational); at steps inside the first t_F (delays before
    /// t = 0) and long after. The fast and the direct sums agree to 1e-13 of their scale, the
    /// reads of the lattice with those at the delays themselves to 2e-12 (|y| ≤ 3, positions
    /// within a few ulps of k).
    #[test]
    fn correlations_match_the_direct_double_sums_on_random_states() {
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        let cases = [
            // λ, μ, q, N, dt, steps taken (k)
            (1.0, 1.0, 1.0, 50, 0.005, 1000),
            (1.0, 1.0, 1.0, 50, 0.005, 250),
            (1.0, 1.0, 0.7, 1000, 0.005, 1000),
            (2.0, 0.5, -0.7, 100, 0.005, 2000),
            (1.5, 0.8, -0.6, 64, 0.003, 1500),
            (1.0, std::f64::consts::FRAC_1_SQRT_2, 1.3, 80, 0.004, 1200),
        ];
        for (lambda, mu, q, n, dt, k) in cases {
            let w = trapezoid_weights(n);
            let mut fi = FilterIntegrals::new(lambda, mu, q, &w, dt);
            let lattice = fi.lattice.as_ref().map(|l| (l.s_a, l.s_b));
            let window = ((1.0 / lambda + 1.0 / mu) / dt).ceil() as usize + 4;
            let mut y = DelayLine::new(window);
            let samples: Vec<f64> = (0..=k).map(|_| rng.gen_range(-3.0..3.0)).collect();
            for &v in &samples {
                y.push(v);
            }
            let mut field = || -> Vec<f64> { (0..=n).map(|_| rng.gen_range(-2.0..2.0)).collect() };
            let (g, theta, kappa) = (field(), field(), field());
            let fast = fi.evaluate(&y, k, &g, &theta, &kappa);
            let slow = direct(&fi, &y, k, &g, &theta, &kappa);
            let s = scale(
                &fi,
                &samples[k.saturating_sub(window)..],
                &g,
                &theta,
                &kappa,
            );
            let err = (fast.beta - slow.beta).abs() / s;
            eprintln!(
                "λ = {lambda}, μ = {mu:.4}, N = {n}, k = {k}, lattice {lattice:?}: \
                 A = {:.6e}, |fast − direct|/scale = {err:.1e}",
                slow.beta
            );
            assert!(err < 1e-13, "{err:.1e}");
            assert!(slow.beta.abs() > 1e-5 * s, "a sum that cannot tell");
            let eta_scale: f64 = fi.wk.iter().map(|v| v.abs()).sum::<f64>() * 3.0;
            assert!((fast.eta - slow.eta).abs() <= 1e-14 * eta_scale);
            // The regressor's reads of the delay line at x_j/μ and 1/μ + x_j/λ.
            let (mut p, mut m) = (vec![0.0; n + 1], vec![0.0; n + 1]);
            fi.at_zero(&y, k, &mut p, &mut m);
            for j in 0..=n {
                let back = n as f64 * fi.to_mu + j as f64 * fi.to_lambda;
                // Positions that agree to a few ulps of k, on samples up to 6 apart.
                assert!((p[j] - y.at(k, j as f64 * fi.to_mu)).abs() <= 2e-12);
                let d = (m[j] - y.at(k, back)).abs();
                assert!(
                    d <= 2e-12,
                    "j = {j}: {d:e}, at {back} samples back, k = {k}"
                );
            }
        }
    }

    #[test]
    fn speeds_in_small_integer_ratios_share_a_lattice() {
        assert_eq!(small_ratio(1.0), Some((1, 1)));
        assert_eq!(small_ratio(0.25), Some((4, 1)));
        assert_eq!(small_ratio(0.8 / 1.5), Some((15, 8)));
        assert_eq!(small_ratio(3.0), Some((1, 3)));
        assert_eq!(small_ratio(std::f64::consts::FRAC_1_SQRT_2), None);
        // 17 : 16 sums to 33.
        assert_eq!(small_ratio(16.0 / 17.0), None);
    }
}
