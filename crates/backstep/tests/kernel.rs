//! Accuracy of the marching kernel solver: convergence order, closed form, PDE residual.

use backstep::kernel::closed_form::{alpha_m2_zero, beta_m2_zero};
use backstep::kernel::inverse::inverse_kernels;
use backstep::{solve_gains, solve_kernels, Kernels, PlantParams};

/// The catalog of test plants: the paper's case, λ ≠ μ both ways, a strongly coupled one.
fn cases() -> Vec<(&'static str, PlantParams)> {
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

/// Values of a kernel on the points of the coarse grid `n0`, read off a grid `n = k·n0`.
fn on_coarse(k: &Kernels, n0: usize, alpha: bool) -> Vec<f64> {
    let r = k.n / n0;
    let mut v = Vec::new();
    for i in 0..=n0 {
        for j in 0..=i {
            v.push(if alpha {
                k.alpha_at(i * r, j * r)
            } else {
                k.beta_at(i * r, j * r)
            });
        }
    }
    v
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Observed order log2(|K_N − K_2N| / |K_2N − K_4N|) on the coarse points, for α, β, α_I, β_I.
fn observed_orders(p: &PlantParams, n0: usize) -> [f64; 4] {
    let ks: Vec<Kernels> = [n0, 2 * n0, 4 * n0]
        .iter()
        .map(|&n| solve_kernels(p, n).unwrap())
        .collect();
    let inv: Vec<Kernels> = ks.iter().map(|k| inverse_kernels(k).unwrap()).collect();
    let order = |set: &[Kernels], alpha: bool| {
        let v: Vec<Vec<f64>> = set.iter().map(|k| on_coarse(k, n0, alpha)).collect();
        (max_diff(&v[0], &v[1]) / max_diff(&v[1], &v[2])).log2()
    };
    [
        order(&ks, true),
        order(&ks, false),
        order(&inv, true),
        order(&inv, false),
    ]
}

#[test]
fn kernels_and_inverse_kernels_converge_at_second_order() {
    for (name, p) in cases() {
        let orders = observed_orders(&p, 40);
        eprintln!("{name}: orders α β α_I β_I = {orders:.3?}");
        for (what, o) in ["alpha", "beta", "alpha_I", "beta_I"].iter().zip(orders) {
            assert!(
                o >= 1.8,
                "{name}: observed order of {what} = {o:.3}, expected ≥ 2"
            );
        }
    }
}

#[test]
fn kernel_matches_closed_form_when_m2_is_zero() {
    for p in [
        PlantParams::new(1.0, 1.0, 1.0, [0.4, 0.0, 1.0, 0.8]).unwrap(),
        PlantParams::new(2.0, 0.7, -0.5, [-1.0, 0.0, 2.5, 1.5]).unwrap(),
        PlantParams::new(0.6, 1.5, 1.3, [3.0, 0.0, -3.5, -2.0]).unwrap(),
    ] {
        let err = |n: usize| {
            let k = solve_kernels(&p, n).unwrap();
            let h = 1.0 / n as f64;
            let mut e: f64 = 0.0;
            for i in 0..=n {
                for j in 0..=i {
                    let (x, xi) = (i as f64 * h, j as f64 * h);
                    e = e
                        .max((k.alpha_at(i, j) - alpha_m2_zero(&p, x, xi)).abs())
                        .max((k.beta_at(i, j) - beta_m2_zero(&p, x, xi)).abs());
                }
            }
            e
        };
        let (e1, e2, e3) = (err(25), err(50), err(100));
        let (o1, o2) = ((e1 / e2).log2(), (e2 / e3).log2());
        eprintln!("m2 = 0, {p:?}: errors {e1:.2e} {e2:.2e} {e3:.2e}, orders {o1:.3} {o2:.3}");
        assert!(e3 < 1e-3, "error at N = 100 is {e3:e}");
        assert!(o2 >= 1.8, "observed order {o2}");
    }
}

/// Discrete residuals of the Goursat problem, evaluated with second-order central differences
/// at interior points (x, ξ) = cell centres of the coarse grid, must shrink like h².
#[test]
fn discrete_kernels_satisfy_the_pde_and_boundary_conditions_to_second_order() {
    for (name, p) in cases() {
        let [m1, m2, m3, m4] = p.m;
        let residual = |n: usize| {
            let k = solve_kernels(&p, n).unwrap();
            let h = 1.0 / n as f64;
            // PDE residual on the 2×2 cell (i, j)…(i+1, j+1) with j + 1 ≤ i (cell inside the
            // triangle), at its centre, using the four corners (box scheme, O(h²)).
            let mut r_pde: f64 = 0.0;
            for i in 1..n {
                for j in 0..i {
                    let a = |di: usize, dj: usize| k.alpha_at(i + di, j + dj);
                    let b = |di: usize, dj: usize| k.beta_at(i + di, j + dj);
                    let ax = (a(1, 0) + a(1, 1) - a(0, 0) - a(0, 1)) / (2.0 * h);
                    let axi = (a(0, 1) + a(1, 1) - a(0, 0) - a(1, 0)) / (2.0 * h);
                    let bx = (b(1, 0) + b(1, 1) - b(0, 0) - b(0, 1)) / (2.0 * h);
                    let bxi = (b(0, 1) + b(1, 1) - b(0, 0) - b(1, 0)) / (2.0 * h);
                    let am = 0.25 * (a(0, 0) + a(0, 1) + a(1, 0) + a(1, 1));
                    let bm = 0.25 * (b(0, 0) + b(0, 1) + b(1, 0) + b(1, 1));
                    let ra = p.mu * ax - p.lambda * axi - (m1 - m4) * am - m3 * bm;
                    let rb = p.mu * bx + p.mu * bxi - m2 * am;
                    r_pde = r_pde.max(ra.abs()).max(rb.abs());
                }
            }
            let mut r_bc: f64 = 0.0;
            for i in 0..=n {
                r_bc = r_bc
                    .max((k.beta_at(i, 0) - p.q * p.lambda / p.mu * k.alpha_at(i, 0)).abs())
                    .max((k.alpha_at(i, i) + m3 / (p.lambda + p.mu)).abs());
            }
            (r_pde, r_bc)
        };
        let (r1, bc1) = residual(160);
        let (r2, bc2) = residual(320);
        let order = (r1 / r2).log2();
        eprintln!(
            "{name}: PDE residual {r1:.2e} → {r2:.2e} (order {order:.2}), BC {bc1:.1e} {bc2:.1e}"
        );
        assert!(order > 1.8, "{name}: residual order {order}");
        assert!(
            bc1 < 1e-12 && bc2 < 1e-12,
            "{name}: boundary conditions violated"
        );
    }
}

#[test]
fn inverse_kernels_invert_the_transformation() {
    // With the inverse kernels, the composition of the Volterra maps is the identity:
    // α_I(x,ξ) − α(x,ξ) − ∫_ξ^x β(x,s) α_I(s,ξ) ds = 0 is built in; check the other identity
    // β_I − β − ∫ β_I(x,s) β(s,ξ) ds = 0 (the resolvent commutes), which is not.
    for (name, p) in cases() {
        let defect = |n: usize| {
            let k = solve_kernels(&p, n).unwrap();
            let inv = inverse_kernels(&k).unwrap();
            let scale = inv.beta.iter().fold(0.0_f64, |a, b| a.max(b.abs()));
            let h = 1.0 / n as f64;
            let mut d: f64 = 0.0;
            for i in 0..=n {
                for j in 0..i {
                    let f = |s: usize| inv.beta_at(i, s) * k.beta_at(s, j);
                    let integral: f64 =
                        h * (0.5 * f(j) + (j + 1..i).map(f).sum::<f64>() + 0.5 * f(i));
                    d = d.max((inv.beta_at(i, j) - k.beta_at(i, j) - integral).abs());
                }
            }
            d / scale
        };
        let (d1, d2) = (defect(40), defect(80));
        eprintln!("{name}: relative resolvent defect {d1:.2e} → {d2:.2e}");
        assert!((d1 / d2).log2() > 1.8 && d2 < 1e-2, "{name}");
    }
}

#[test]
fn gains_and_max_abs_track_the_triangle_maxima_in_o_n_memory() {
    let max_abs = |v: &[f64]| v.iter().fold(0.0_f64, |a, b| a.max(b.abs()));
    for (name, p) in cases() {
        let n = 37;
        let full = solve_kernels(&p, n).unwrap();
        let mut solver = backstep::KernelSolver::new(n).unwrap();
        let mut g = backstep::Gains::zeros(n);
        let (a, b) = solver.gains_and_max_abs(&p, &mut g).unwrap();
        assert_eq!(g, full.gains(), "{name}");
        assert_eq!(a, max_abs(&full.alpha), "{name}");
        assert_eq!(b, max_abs(&full.beta), "{name}");
    }
}

/// Couplings or reflections far too strong for the grid get an error that names the pivot
/// (with q when q is the cause) and the N that would work, never a wrong "singular" claim.
#[test]
fn too_coarse_grids_name_the_pivot_and_the_grid_that_works() {
    // Beyond the largest grid the advice says so instead of naming an N that is refused.
    let p = PlantParams::new(1.0, 1.0, 1.0, [1e6, 0.0, 1e6, 0.0]).unwrap();
    let e = solve_gains(&p, 50).unwrap_err().to_string();
    assert!(e.contains("beyond the largest grid N = 100000"), "{e}");
    let p = PlantParams::new(1.0, 1.0, 1.0, [2e3, 0.0, 2e3, 0.0]).unwrap();
    let e = solve_gains(&p, 50).unwrap_err().to_string();
    assert!(
        e.contains("grid too coarse") && e.contains("use N ≥"),
        "{e}"
    );
    let needed: usize = e.rsplit("N ≥ ").next().unwrap().parse().unwrap();
    assert!(solve_gains(&p, needed - 1).is_err());
    // At the suggested N the pivots pass (the march may still overflow for such couplings).
    let at = solve_gains(&p, needed).map_err(|e| e.to_string());
    assert!(
        at.is_ok() || !at.as_ref().unwrap_err().contains("pivot"),
        "{at:?}"
    );

    let p = PlantParams::new(1.0, 1.0, 1e300, [0.4, 0.6, 1.0, 0.8]).unwrap();
    let e = solve_gains(&p, 50).unwrap_err().to_string();
    assert!(e.contains("q λ m3"), "{e}");
    assert!(e.contains("far too large"), "{e}");
}

#[test]
fn grid_sizes_beyond_the_limits_are_refused_with_the_memory_they_need() {
    let e = backstep::KernelSolver::new(200_000)
        .unwrap_err()
        .to_string();
    assert!(e.contains("N ≤ 100000"), "{e}");
    let e = backstep::grid::check_triangle(50_000)
        .unwrap_err()
        .to_string();
    assert!(e.contains("20.0 GB") && e.contains("N ≤ 23168"), "{e}");
    assert!(backstep::grid::check_triangle(23_168).is_ok());
    assert!(backstep::KernelSolver::new(1).is_err());
}

#[test]
fn gains_mode_equals_last_row_of_full_mode() {
    for (_, p) in cases() {
        for n in [2, 3, 7, 50] {
            // On very coarse grids strong couplings are rejected; both modes must agree on that.
            match (solve_kernels(&p, n), solve_gains(&p, n)) {
                (Ok(full), Ok(g)) => assert_eq!(g, full.gains()),
                (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
                (a, b) => panic!("modes disagree at n = {n}: {a:?} vs {b:?}"),
            }
        }
    }
}
