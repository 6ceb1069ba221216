//! Accuracy of the kernel solver for coefficients that vary in x: agreement with the constant
//! solver, the travel-time identity, the target-system identity, convergence order.

use backstep::kernel::{solve_varying_kernels, VaryingSolver};
use backstep::plant::{Coefficient, VaryingGrid, VaryingPlant};
use backstep::{solve_kernels, Error, Kernels, PlantParams};

fn expr(s: &str) -> Coefficient {
    Coefficient::Expression(s.into())
}

/// Three varying plants: a sloped channel (linear speeds, varying m), speeds only, and
/// λ = μ varying with a strongly varying m4.
fn varying_cases() -> Vec<(&'static str, VaryingPlant)> {
    vec![
        (
            "channel",
            VaryingPlant {
                lambda: expr("1.5 + 0.5*x"),
                mu: expr("1 - 0.4*x"),
                q: 0.8,
                m: [
                    expr("0.5"),
                    expr("1 + x"),
                    expr("-0.8*cos(x)"),
                    expr("0.3*x"),
                ],
                ..VaryingPlant::default()
            },
        ),
        (
            "speeds",
            VaryingPlant {
                lambda: expr("exp(0.5*x)"),
                mu: expr("2 + sin(3*x)"),
                ..VaryingPlant::default()
            },
        ),
        (
            "m4",
            VaryingPlant {
                lambda: expr("1 + 0.3*sin(2*x)"),
                mu: expr("1 + 0.3*sin(2*x)"),
                q: -0.7,
                m: [
                    expr("1 - x"),
                    expr("-1.5*x^2"),
                    expr("2*exp(-x)"),
                    expr("3*cos(4*x)"),
                ],
                ..VaryingPlant::default()
            },
        ),
    ]
}

/// The constant catalog of tests/kernel.rs.
fn constant_cases() -> Vec<(&'static str, PlantParams)> {
    vec![
        ("paper", PlantParams::paper()),
        (
            "lambda_gt_mu",
            PlantParams::new(1.7, 0.6, 0.8, [1.5, -2.0, 3.0, -1.0]).unwrap(),
        ),
        (
            "lambda_lt_mu",
            PlantParams::new(0.5, 1.3, -1.2, [-3.0, 2.5, -2.0, 4.0]).unwrap(),
        ),
        (
            "strong",
            PlantParams::new(1.0, 1.0, 1.0, [4.0, -4.0, 4.0, -4.0]).unwrap(),
        ),
    ]
}

/// The general marcher, forced, for the true couplings of `p` (θ = 1).
fn varying_kernels(p: &VaryingPlant, n: usize) -> Kernels {
    let mut solver =
        VaryingSolver::new(VaryingGrid::actual(&p.compile().unwrap(), n).unwrap()).unwrap();
    let mut k = Kernels::zeros(n);
    solver.kernels(&[1.0; 4], &mut k).unwrap();
    k
}

fn max_abs(k: &Kernels) -> f64 {
    k.alpha
        .iter()
        .chain(&k.beta)
        .fold(0.0, |a, b| a.max(b.abs()))
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Values of both kernels on the points of the coarse grid `n0`, read off a grid `n = k·n0`.
fn on_coarse(k: &Kernels, n0: usize) -> Vec<f64> {
    let r = k.n / n0;
    let mut v = Vec::new();
    for i in 0..=n0 {
        for j in 0..=i {
            v.push(k.alpha_at(i * r, j * r));
            v.push(k.beta_at(i * r, j * r));
        }
    }
    v
}

#[test]
fn general_marcher_with_constant_coefficients_agrees_with_the_constant_solver_to_rounding() {
    for (name, p) in constant_cases() {
        for n in [16, 50, 201] {
            let grid = VaryingGrid::constant(&p.known(), p.m, n).unwrap();
            let mut solver = VaryingSolver::new(grid).unwrap();
            let mut k = Kernels::zeros(n);
            solver.kernels(&[1.0; 4], &mut k).unwrap();
            let reference = solve_kernels(&p, n).unwrap();
            let d = max_diff(&k.alpha, &reference.alpha).max(max_diff(&k.beta, &reference.beta));
            let rel = d / max_abs(&reference);
            eprintln!("{name}, N = {n}: max |general − constant| / max|K| = {rel:.2e}");
            assert!(rel < 1e-12, "{name}, N = {n}: {rel:.2e}");
            // θ scales the shapes: shapes m with θ = 1 equal shapes 1 with θ = m.
            let grid = VaryingGrid::constant(&p.known(), [1.0; 4], n).unwrap();
            let mut solver = VaryingSolver::new(grid).unwrap();
            let mut k2 = Kernels::zeros(n);
            solver.kernels(&p.m, &mut k2).unwrap();
            assert!(max_diff(&k.alpha, &k2.alpha) <= 1e-12 * max_abs(&k));
        }
    }
    // Constant coefficients written as expressions take the same road.
    let g = VaryingPlant {
        lambda: expr("1.7"),
        mu: expr("0.6"),
        q: 0.8,
        m: [expr("1.5"), expr("-2"), expr("3"), expr("-1")],
        ..VaryingPlant::default()
    };
    let reference = solve_kernels(&constant_cases()[1].1, 64).unwrap();
    let k = varying_kernels(&g, 64);
    assert!(max_diff(&k.alpha, &reference.alpha) < 1e-12 * max_abs(&reference));
}

/// Along α characteristics dx/ds = μ(x), dξ/ds = −λ(ξ) the sum T_μ(x) + T_λ(ξ) is constant, and
/// s = T_μ(x) − T_μ(x₀): checked by integrating the characteristic with RK4 (10⁴ steps) from
/// diagonal points and reading T off the grid tables (closed forms for λ = 1.5 + 0.5x,
/// μ = 1 − 0.4x: T_λ = 2 ln(1 + x/3), T_μ = −2.5 ln(1 − 0.4x)).
#[test]
fn travel_time_identity_holds_along_alpha_characteristics() {
    let p = &varying_cases()[0].1;
    let f = p.compile().unwrap();
    let n = 64;
    let grid = VaryingGrid::actual(&f, n).unwrap();
    let t_lambda = |x: f64| 2.0 * (1.0 + x / 3.0).ln();
    let t_mu = |x: f64| -2.5 * (1.0 - 0.4 * x).ln();
    let mut table_err: f64 = 0.0;
    for k in 0..=n {
        let x = k as f64 / n as f64;
        table_err = table_err
            .max((grid.t_lambda[k] - t_lambda(x)).abs())
            .max((grid.t_mu[k] - t_mu(x)).abs());
    }
    let mut identity_err: f64 = 0.0;
    for x0 in [0.0, 0.1, 0.3] {
        // Forward from (x0, x0) until x reaches 1 or ξ reaches 0.
        let rhs = |y: [f64; 2]| [f.mu.eval(y[0]), -f.lambda.eval(y[1])];
        let mut y = [x0, x0];
        let ds = 1e-4;
        let mut s = 0.0;
        while y[0] < 1.0 - 2.0 * ds && y[1] > 2.0 * ds {
            let k1 = rhs(y);
            let k2 = rhs([y[0] + 0.5 * ds * k1[0], y[1] + 0.5 * ds * k1[1]]);
            let k3 = rhs([y[0] + 0.5 * ds * k2[0], y[1] + 0.5 * ds * k2[1]]);
            let k4 = rhs([y[0] + ds * k3[0], y[1] + ds * k3[1]]);
            for c in 0..2 {
                y[c] += ds / 6.0 * (k1[c] + 2.0 * k2[c] + 2.0 * k3[c] + k4[c]);
            }
            s += ds;
            let invariant = t_mu(y[0]) + t_lambda(y[1]) - (t_mu(x0) + t_lambda(x0));
            identity_err = identity_err
                .max(invariant.abs())
                .max((s - (t_mu(y[0]) - t_mu(x0))).abs());
        }
    }
    eprintln!("travel times: table error {table_err:.2e}, identity error {identity_err:.2e}");
    assert!(table_err < 1e-12, "{table_err:.2e}");
    assert!(identity_err < 1e-12, "{identity_err:.2e}");
    let t_f = p.finite_time().unwrap();
    assert!((t_f - t_lambda(1.0) - t_mu(1.0)).abs() < 1e-12);
}

/// The transformation maps the plant to h_t − μ(x) h_x = m4(x) h for every state with
/// ψ(0) = q φ(0): with h = φ − ∫αψ − ∫βφ, h_t from the plant's right-hand side (ψ_t, φ_t in
/// closed form) and h_x by central differences, the residual must vanish at second order.
#[test]
fn transformation_maps_the_plant_to_the_target_system_at_second_order() {
    for (name, p) in varying_cases() {
        let f = p.compile().unwrap();
        let q = p.q;
        let phi = |x: f64| (3.0 * x).cos() + x * x;
        let dphi = |x: f64| -3.0 * (3.0 * x).sin() + 2.0 * x;
        let psi = |x: f64| q + (2.0 * x).sin() + 0.5 * x;
        let dpsi = |x: f64| 2.0 * (2.0 * x).cos() + 0.5;
        let m = |i: usize, x: f64| f.coupling(i, x);
        let psi_t = |x: f64| -f.lambda.eval(x) * dpsi(x) + m(0, x) * psi(x) + m(1, x) * phi(x);
        let phi_t = |x: f64| f.mu.eval(x) * dphi(x) + m(2, x) * psi(x) + m(3, x) * phi(x);
        let residual = |n: usize| {
            let k = varying_kernels(&p, n);
            let xs: Vec<f64> = (0..=n).map(|j| j as f64 / n as f64).collect();
            let dx = 1.0 / n as f64;
            let trap = |i: usize, g: &dyn Fn(usize) -> f64| -> f64 {
                if i == 0 {
                    return 0.0;
                }
                dx * ((1..i).map(g).sum::<f64>() + 0.5 * (g(0) + g(i)))
            };
            let h: Vec<f64> = (0..=n)
                .map(|i| {
                    phi(xs[i])
                        - trap(i, &|j| {
                            k.alpha_at(i, j) * psi(xs[j]) + k.beta_at(i, j) * phi(xs[j])
                        })
                })
                .collect();
            let mut r: f64 = 0.0;
            for i in 1..n {
                let x = xs[i];
                let h_t = phi_t(x)
                    - trap(i, &|j| {
                        k.alpha_at(i, j) * psi_t(xs[j]) + k.beta_at(i, j) * phi_t(xs[j])
                    });
                let h_x = (h[i + 1] - h[i - 1]) / (2.0 * dx);
                r = r.max((h_t - f.mu.eval(x) * h_x - m(3, x) * h[i]).abs());
            }
            r
        };
        let r: Vec<f64> = [40, 80, 160].iter().map(|&n| residual(n)).collect();
        let orders = [(r[0] / r[1]).log2(), (r[1] / r[2]).log2()];
        eprintln!(
            "{name}: target residual {:.2e} {:.2e} {:.2e}, orders {orders:.2?}",
            r[0], r[1], r[2]
        );
        assert!(orders[1] > 1.8, "{name}: residual order {orders:?}");
    }
}

#[test]
fn varying_kernels_converge_at_second_order() {
    for (name, p) in varying_cases() {
        let n0 = 40;
        let v: Vec<Vec<f64>> = [n0, 2 * n0, 4 * n0, 8 * n0]
            .iter()
            .map(|&n| on_coarse(&varying_kernels(&p, n), n0))
            .collect();
        let e: Vec<f64> = (0..3).map(|i| max_diff(&v[i], &v[i + 1])).collect();
        let orders = [(e[0] / e[1]).log2(), (e[1] / e[2]).log2()];
        eprintln!(
            "{name}: |K_N − K_2N| {:.2e} {:.2e} {:.2e}, orders {orders:.3?}",
            e[0], e[1], e[2]
        );
        assert!(orders[1] >= 1.8, "{name}: {orders:?}");
    }
}

/// Error at N = 400 against the Richardson extrapolation (4 K_1600 − K_800)/3 on the coarse
/// points of N = 400, relative to max |K|.
fn error_at_400(k400: &Kernels, k800: &Kernels, k1600: &Kernels) -> f64 {
    let a = on_coarse(k400, 400);
    let b = on_coarse(k800, 400);
    let c = on_coarse(k1600, 400);
    let reference: Vec<f64> = b.iter().zip(&c).map(|(b, c)| (4.0 * c - b) / 3.0).collect();
    let scale = reference.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    max_diff(&a, &reference) / scale
}

/// The accuracy aim, error ≤ 10⁻⁴ of max |K| at N = 400, holds on the varying plants (whose
/// λ/μ ranges over [0.43, 3.3]), for constant λ/μ ∈ {1/4, 1/2, 2, 3, 4} with strong couplings
/// (3.3·10⁻⁵, 1.8·10⁻⁵, 1.3·10⁻⁶, 3.2·10⁻⁶, 6.4·10⁻⁶), and for λ = 3, μ = 1 with the strong
/// reflection q = 2 (β(x, 0) = 6 α(x, 0); 1.3·10⁻⁵). Both solvers do the same arithmetic, so
/// their errors coincide.
#[test]
fn kernel_error_at_n_400_meets_the_aim_for_lambda_over_mu_from_a_quarter_to_4() {
    let mut plants: Vec<PlantParams> = [0.25, 0.5, 2.0, 3.0, 4.0]
        .iter()
        .map(|&kappa| PlantParams::new(kappa, 1.0, 0.8, [1.5, -2.0, 3.0, -1.0]).unwrap())
        .collect();
    plants.push(PlantParams::new(3.0, 1.0, 2.0, [0.5, -1.5, 2.5, 1.0]).unwrap());
    for p in plants {
        let ks: Vec<Kernels> = [400, 800, 1600]
            .iter()
            .map(|&n| solve_kernels(&p, n).unwrap())
            .collect();
        let g = VaryingPlant {
            lambda: expr(&format!("{} + 0*x", p.lambda)),
            ..VaryingPlant::from(p)
        };
        let gs: Vec<Kernels> = [400, 800, 1600]
            .iter()
            .map(|&n| varying_kernels(&g, n))
            .collect();
        let (e, e_general) = (
            error_at_400(&ks[0], &ks[1], &ks[2]),
            error_at_400(&gs[0], &gs[1], &gs[2]),
        );
        let (kappa, q) = (p.lambda / p.mu, p.q);
        eprintln!(
            "λ/μ = {kappa}, q = {q}: error at N = 400, constant solver {e:.2e}, varying march {e_general:.2e}"
        );
        assert!((e - e_general).abs() < 1e-6 * e);
        assert!(e < 1e-4, "λ/μ = {kappa}, q = {q}: {e:.2e}");
    }
    for (name, p) in varying_cases() {
        let ks: Vec<Kernels> = [400, 800, 1600]
            .iter()
            .map(|&n| varying_kernels(&p, n))
            .collect();
        let e = error_at_400(&ks[0], &ks[1], &ks[2]);
        eprintln!("{name}: varying solver error {e:.2e}");
        assert!(e < 1e-5, "{name}: {e:.2e}");
    }
    // The public entry point takes the same road.
    let p = &varying_cases()[0].1;
    assert_eq!(
        solve_varying_kernels(p, 40).unwrap(),
        varying_kernels(p, 40)
    );
}

#[test]
fn too_coarse_grids_are_refused_with_a_grid_that_works() {
    let p = VaryingPlant {
        lambda: expr("1 + x"),
        m: [expr("60*(1 + x)"), 0.0.into(), expr("40"), 0.0.into()],
        ..VaryingPlant::default()
    };
    let e = solve_varying_kernels(&p, 10).unwrap_err();
    let text = e.to_string();
    eprintln!("{text}");
    let Error::GridTooCoarse { remedy, .. } = e else {
        panic!("{text}")
    };
    let n: usize = remedy.rsplit(' ').next().unwrap().parse().unwrap();
    let k = solve_varying_kernels(&p, n).unwrap();
    assert!(k.alpha.iter().all(|v| v.is_finite()));
}
