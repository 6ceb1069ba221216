use super::march::{Design, Forcing, KernelSolver, NmKernels};
use crate::system::System;

pub(crate) fn system(toml_text: &str) -> System {
    System::from_toml(toml_text).unwrap()
}

/// A manufactured row: W_e(x, ξ) = sin(c1 x + c2 ξ + c3) + 0.3 x ξ with constants per (i, e).
struct Manufactured<'a> {
    system: &'a System,
}

impl Manufactured<'_> {
    fn c(&self, i: usize, e: usize) -> (f64, f64, f64) {
        let t = (i * 7 + e * 3) as f64;
        (
            0.7 + 0.3 * (t * 0.9).sin(),
            -0.5 + 0.4 * (t * 1.3).cos(),
            0.2 * t,
        )
    }
    fn value(&self, i: usize, e: usize, x: f64, xi: f64) -> f64 {
        let (c1, c2, c3) = self.c(i, e);
        (c1 * x + c2 * xi + c3).sin() + 0.3 * x * xi
    }
    fn dx(&self, i: usize, e: usize, x: f64, xi: f64) -> f64 {
        let (c1, c2, c3) = self.c(i, e);
        c1 * (c1 * x + c2 * xi + c3).cos() + 0.3 * xi
    }
    fn dxi(&self, i: usize, e: usize, x: f64, xi: f64) -> f64 {
        let (c1, c2, c3) = self.c(i, e);
        c2 * (c1 * x + c2 * xi + c3).cos() + 0.3 * x
    }
    /// The system's own right-hand side (A W)_e without forcing.
    fn a_w(&self, i: usize, e: usize, x: f64, xi: f64) -> f64 {
        let s = self.system;
        let (n, m) = (s.n(), s.m());
        let mut v = 0.0;
        if e < n {
            for f in 0..n {
                v += self.value(i, f, x, xi) * s.sigma_pp().at(f, e, xi);
            }
            for j in 0..m {
                v += self.value(i, n + j, x, xi) * s.sigma_mp().at(j, e, xi);
            }
        } else {
            let jj = e - n;
            for f in 0..n {
                v += self.value(i, f, x, xi) * s.sigma_pm().at(f, jj, xi);
            }
            for j in 0..m {
                v += self.value(i, n + j, x, xi) * s.sigma_mm().at(j, jj, xi);
            }
        }
        v - s.sigma_mm().at(i, i, x) * self.value(i, e, x, xi)
    }
    fn slope(&self, i: usize, e: usize) -> f64 {
        let s = self.system;
        let n = s.n();
        if e < n {
            -s.lambda()[e] / s.mu()[i]
        } else {
            s.mu()[e - n] / s.mu()[i]
        }
    }
}

impl Forcing for Manufactured<'_> {
    fn source(&self, i: usize, e: usize, x: f64, xi: f64) -> f64 {
        let mu = self.system.mu()[i];
        let lhs = mu * (self.dx(i, e, x, xi) + self.slope(i, e) * self.dxi(i, e, x, xi));
        lhs - self.a_w(i, e, x, xi)
    }
    fn diagonal(&self, i: usize, e: usize, x: f64) -> f64 {
        let s = self.system;
        let (n, lambda, mu) = (s.n(), s.lambda(), s.mu());
        let data = if e < n {
            -s.sigma_mp().at(i, e, x) / (lambda[e] + mu[i])
        } else {
            -s.sigma_mm().at(i, e - n, x) / (mu[i] - mu[e - n])
        };
        self.value(i, e, x, x) - data
    }
    fn origin(&self, i: usize, e: usize, x: f64) -> f64 {
        let s = self.system;
        let (n, m) = (s.n(), s.m());
        let j = e - n;
        let mut data = 0.0;
        for l in 0..n {
            data += s.lambda()[l] * s.q0()[l * m + j] / s.mu()[j] * self.value(i, l, x, 0.0);
        }
        self.value(i, e, x, 0.0) - data
    }
    fn at_one(&self, i: usize, e: usize, xi: f64) -> f64 {
        self.value(i, e, 1.0, xi)
    }
}

/// Largest error of every entry against the manufactured solution on the whole triangle.
fn manufactured_error(system: &System, nn: usize, design: Design) -> f64 {
    let mms = Manufactured { system };
    let kernels = KernelSolver::new(system, nn)
        .unwrap()
        .with_design(design)
        .solve_with(Some(&mms))
        .unwrap();
    let (n, m) = (system.n(), system.m());
    let mut err = 0.0f64;
    for i in 0..m {
        for e in 0..n + m {
            for k in 0..=nn {
                for j in 0..=k {
                    let (x, xi) = (k as f64 / nn as f64, j as f64 / nn as f64);
                    let got = if e < n {
                        kernels.k_at(i, e, k, j)
                    } else {
                        kernels.l_at(i, e - n, k, j)
                    };
                    err = err.max((got - mms.value(i, e, x, xi)).abs());
                }
            }
        }
    }
    err
}

/// The bundled 2 + 2 example (`experiments/nm-2plus2.toml`).
const TWO_PLUS_TWO: &str = include_str!("../../../../experiments/nm-2plus2.toml");

/// The bundled 1 + 3 example (`experiments/nm-1plus3.toml`).
const ONE_PLUS_THREE: &str = include_str!("../../../../experiments/nm-1plus3.toml");

fn observed_orders(errors: &[f64]) -> Vec<f64> {
    errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
}

#[test]
fn manufactured_kernels_converge_at_second_order() {
    let cases = [
        (TWO_PLUS_TWO, Design::Classical),
        (ONE_PLUS_THREE, Design::Classical),
        (TWO_PLUS_TWO, Design::MinimumTime),
        (ONE_PLUS_THREE, Design::MinimumTime),
    ];
    for (text, design) in cases {
        let s = system(text);
        let errors: Vec<f64> = [32, 64, 128]
            .iter()
            .map(|&nn| manufactured_error(&s, nn, design))
            .collect();
        let orders = observed_orders(&errors);
        eprintln!(
            "manufactured {design:?} n = {}, m = {}: errors {errors:?}, orders {orders:.2?}",
            s.n(),
            s.m()
        );
        assert!(errors[2] < 1e-3, "{errors:?}");
        for o in orders {
            assert!((1.8..2.6).contains(&o), "order {o} (errors {errors:?})");
        }
    }
}

/// The distance of (x, ξ) from the row's jump lines, in ξ.
fn distance_to_lines(s: &System, i: usize, x: f64, xi: f64) -> f64 {
    let mu = s.mu();
    let mut d = f64::INFINITY;
    for j in 0..s.m() {
        let r = mu[j] / mu[i];
        if j > i {
            d = d.min((xi - r * x).abs());
        } else if j < i {
            d = d.min((xi - (1.0 - r) - r * x).abs());
        }
    }
    d
}

/// Largest and mean absolute difference of two solves on the coarse one's nodes at least
/// `gap` from every jump line.
fn difference_away_from_lines(a: &NmKernels, b: &NmKernels, s: &System, gap: f64) -> (f64, f64) {
    let (n, m, na, nb) = (s.n(), s.m(), a.intervals(), b.intervals());
    let ratio = nb / na;
    let (mut diff, mut sum, mut count) = (0.0f64, 0.0, 0usize);
    for i in 0..m {
        for k in 0..=na {
            for j in 0..=k {
                let (x, xi) = (k as f64 / na as f64, j as f64 / na as f64);
                if distance_to_lines(s, i, x, xi) < gap {
                    continue;
                }
                for l in 0..n {
                    let d = a.k_at(i, l, k, j) - b.k_at(i, l, k * ratio, j * ratio);
                    diff = diff.max(d.abs());
                    sum += d.abs();
                    count += 1;
                }
                for jj in 0..m {
                    let d = a.l_at(i, jj, k, j) - b.l_at(i, jj, k * ratio, j * ratio);
                    diff = diff.max(d.abs());
                    sum += d.abs();
                    count += 1;
                }
            }
        }
    }
    (diff, sum / count as f64)
}

#[test]
fn kernels_with_jumps_converge_at_second_order_away_from_the_lines() {
    // (plant, whether the largest difference is held to the order too): in the 1 + 3 plant
    // two jump lines cross inside the triangle, and the characteristics through the crossing
    // carry a spike that converges at first order in the largest difference; the mean is
    // second order.
    for (text, max_norm) in [(TWO_PLUS_TWO, true), (ONE_PLUS_THREE, false)] {
        let s = system(text);
        let solve = |nn| KernelSolver::new(&s, nn).unwrap().solve().unwrap();
        let ks: Vec<NmKernels> = [40, 80, 160, 320, 640].into_iter().map(solve).collect();
        let diffs: Vec<(f64, f64)> = ks
            .windows(2)
            .map(|w| difference_away_from_lines(&w[0], &w[1], &s, 0.05))
            .collect();
        let max: Vec<f64> = diffs.iter().map(|d| d.0).collect();
        let mean: Vec<f64> = diffs.iter().map(|d| d.1).collect();
        let (max_orders, mean_orders) = (observed_orders(&max), observed_orders(&mean));
        eprintln!(
            "self-convergence n = {}, m = {}: largest {max:?} orders {max_orders:.2?}; mean {mean:?} orders {mean_orders:.2?}",
            s.n(),
            s.m()
        );
        for o in &mean_orders[1..] {
            assert!((1.7..2.8).contains(o), "mean order {o} ({mean:?})");
        }
        if max_norm {
            for o in &max_orders[1..] {
                assert!((1.7..2.8).contains(o), "largest order {o} ({max:?})");
            }
        }
    }
}

#[test]
fn minimum_time_kernels_meet_the_origin_condition_where_the_target_must_not_couple() {
    // G_ij(x) = μ_j L_ij(x, 0) − Σ_ℓ λ_ℓ K_iℓ(x, 0) (Q0)_ℓj vanishes for x ≥ 1 − μ_i/μ_j in the
    // minimum-time design, and not in the classical one (free values 0).
    let s = system(TWO_PLUS_TWO);
    let nn = 128;
    let g = |design| {
        let kernels = KernelSolver::new(&s, nn)
            .unwrap()
            .with_design(design)
            .solve()
            .unwrap();
        let (lambda, mu, q0) = (s.lambda(), s.mu(), s.q0());
        let (i, j) = (1, 0);
        let x0 = 1.0 - mu[i] / mu[j];
        let mut largest = 0.0f64;
        for k in (x0 * nn as f64).ceil() as usize + 1..=nn {
            let mut g = mu[j] * kernels.l_at(i, j, k, 0);
            for l in 0..s.n() {
                g -= lambda[l] * kernels.k_at(i, l, k, 0) * q0[l * s.m() + j];
            }
            largest = largest.max(g.abs());
        }
        largest
    };
    let (classical, minimum_time) = (g(Design::Classical), g(Design::MinimumTime));
    assert!(classical > 0.1, "{classical}");
    assert!(minimum_time < 1e-12, "{minimum_time}");
}

/// A 2 + 2 plant with constant couplings (the bundled one varies in x).
const TWO_PLUS_TWO_CONSTANT: &str = "[system]
lambda = [1.8, 1.125]
mu = [2.0, 1.25]
sigma_pp = [[0.05, -0.4], [0.46, 0.2]]
sigma_pm = [[0.32, 0.5], [-0.28, 0.3]]
sigma_mp = [[0.48, -0.39], [0.17, 0.45]]
sigma_mm = [[0.43, -0.13], [-0.42, 0.3]]
q0 = [[0.19, 0.49], [-0.07, 0.37]]
";

/// A 1 + 3 plant whose speed ratios 1.5 and 0.5 put feet half-way between nodes, where the
/// stencil the march takes is left to rounding.
const HALF_WAY: &str = "[system]
lambda = [1.8]
mu = [2.0, 1.5, 1.0]
sigma_pp = [[0.05]]
sigma_pm = [[0.32, 0.5, -0.2]]
sigma_mp = [[0.48], [0.17], [-0.3]]
sigma_mm = [[0.43, -0.13, 0.2], [-0.42, 0.3, 0.1], [0.25, -0.35, 0.15]]
q0 = [[0.19, 0.49, -0.3]]
";

#[test]
fn regular_points_give_the_numbers_of_points_compiled_one_by_one() {
    // The fast path marches the points away from lines and boundaries as runs with one
    // stencil; every other point carries its own compiled rule. Both must give the same
    // kernels to the sweeps' tolerance, for constant and varying couplings, feet half-way
    // between nodes, both designs, grids with and without the lines on nodes.
    for text in [
        TWO_PLUS_TWO_CONSTANT,
        TWO_PLUS_TWO,
        ONE_PLUS_THREE,
        HALF_WAY,
    ] {
        let s = system(text);
        for design in [Design::Classical, Design::MinimumTime] {
            for nn in [40, 97] {
                let solver = KernelSolver::new(&s, nn).unwrap().with_design(design);
                let fast = solver.solve().unwrap();
                let one_by_one = solver.clone().without_fast_path().solve().unwrap();
                let (mut diff, mut scale) = (0.0f64, 0.0f64);
                for i in 0..s.m() {
                    let entries = (0..s.n())
                        .map(|l| (fast.k(i, l), one_by_one.k(i, l)))
                        .chain((0..s.m()).map(|j| (fast.l(i, j), one_by_one.l(i, j))));
                    for (a, b) in entries {
                        for (a, b) in a.iter().zip(b) {
                            diff = diff.max((a - b).abs());
                            scale = scale.max(b.abs());
                        }
                    }
                }
                assert!(
                    diff <= 1e-13 * scale,
                    "n + m = {} + {}, {design:?}, N = {nn}: {diff:e} (scale {scale})",
                    s.n(),
                    s.m()
                );
            }
        }
    }
}
