//! The independent reference values (`data/reference/kernels_independent.json`: bivariate
//! Taylor series in double-double arithmetic, see `examples/reference_independent.rs` and
//! `data/reference/README.md`) against the Richardson values of `kernels.json` and against the
//! marching solver.

use backstep::{solve_kernels, PlantParams};
use serde_json::Value;

fn load(name: &str) -> Value {
    let path = format!("{}/../../data/reference/{name}", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn cases(doc: &Value) -> Vec<(PlantParams, Vec<Value>)> {
    doc["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let p: PlantParams = serde_json::from_value(c["params"].clone()).unwrap();
            (p, c["values"].as_array().unwrap().clone())
        })
        .collect()
}

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("missing {key} in {v}"))
}

/// Round-off of the N = 1600 march, which the Richardson uncertainties of `kernels.json` leave
/// out (they only measure the discretisation error), relative to max(1, |K|). Observed: 1.3e-13.
const RICHARDSON_ROUNDOFF: f64 = 1e-12;

#[test]
fn independent_values_agree_with_richardson_values_within_their_uncertainties() {
    let (rich, ind) = (load("kernels.json"), load("kernels_independent.json"));
    let (rich, ind) = (cases(&rich), cases(&ind));
    assert_eq!(rich.len(), 7);
    assert_eq!(ind.len(), rich.len());
    for ((pr, vr), (pi, vi)) in rich.iter().zip(&ind) {
        assert_eq!(pr, pi, "the two files hold different plants");
        assert_eq!(vr.len(), 15);
        assert_eq!(vi.len(), vr.len());
        let (mut worst_abs, mut worst_rel, mut worst_ratio) = (0.0f64, 0.0f64, 0.0f64);
        for (a, b) in vr.iter().zip(vi) {
            assert_eq!((num(a, "x"), num(a, "xi")), (num(b, "x"), num(b, "xi")));
            for name in ["alpha", "beta"] {
                let unc = format!("{name}_uncertainty");
                let (r, v) = (num(a, name), num(b, name));
                let (ur, ui) = (num(a, &unc), num(b, &unc));
                let diff = (r - v).abs();
                let tol = ur + ui + RICHARDSON_ROUNDOFF * v.abs().max(1.0);
                assert!(
                    diff <= tol,
                    "{pr:?} at {a}: |Richardson − independent| = {diff:e} > {tol:e}"
                );
                worst_abs = worst_abs.max(diff);
                worst_rel = worst_rel.max(diff / v.abs().max(1.0));
                if ur > 1e-10 {
                    worst_ratio = worst_ratio.max(diff / ur);
                }
            }
        }
        eprintln!(
            "λ = {}, μ = {}, m = {:?}: max |R − I| = {worst_abs:.2e} (relative {worst_rel:.2e}), \
             max |R − I| / u_R = {worst_ratio:.3} where u_R > 1e-10",
            pr.lambda, pr.mu, pr.m
        );
        // Beyond round-off the Richardson values are good to 1e-7 relative.
        assert!(worst_rel < 1e-7, "relative disagreement {worst_rel:e}");
    }
}

#[test]
fn independent_values_carry_uncertainties_near_round_off() {
    for (p, values) in cases(&load("kernels_independent.json")) {
        for v in &values {
            for name in ["alpha", "beta"] {
                let u = num(v, &format!("{name}_uncertainty"));
                assert!(
                    u > 0.0 && u < 1e-14 * num(v, name).abs().max(1.0),
                    "{p:?} at {v}: uncertainty {u:e}"
                );
            }
        }
    }
}

/// max |K_N − K_ref| / max(1, |K_ref|) over the stored points, α and β together.
fn relative_error(p: &PlantParams, values: &[Value], n: usize) -> f64 {
    let k = solve_kernels(p, n).unwrap();
    let mut e: f64 = 0.0;
    for v in values {
        let i = (num(v, "x") * n as f64).round() as usize;
        let j = (num(v, "xi") * n as f64).round() as usize;
        for (got, name) in [(k.alpha_at(i, j), "alpha"), (k.beta_at(i, j), "beta")] {
            let r = num(v, name);
            e = e.max((got - r).abs() / r.abs().max(1.0));
        }
    }
    e
}

/// Per plant (in file order), the constant c of the bound max-relative-error ≤ c h²: the measured
/// e·N² (0.0002, 0.070, 0.0008, 0.029, 0.11, 10.2, 0.60 at N = 100; smaller or equal at
/// N = 200, where the four plants with λ = μ and the one with λ/μ = 17/6 converge at order
/// about 3) rounded up by about 1.5×.
const C_BOUND: [f64; 7] = [0.0004, 0.11, 0.0013, 0.045, 0.17, 16.0, 0.9];

#[test]
fn marching_solver_error_is_bounded_by_c_h_squared_and_observed_order_is_two() {
    let cases = cases(&load("kernels_independent.json"));
    assert_eq!(cases.len(), C_BOUND.len());
    for ((p, values), c) in cases.iter().zip(C_BOUND) {
        let (e1, e2) = (
            relative_error(p, values, 100),
            relative_error(p, values, 200),
        );
        let order = (e1 / e2).log2();
        eprintln!(
            "λ = {}, μ = {}, m = {:?}: error {e1:.3e} (N = 100), {e2:.3e} (N = 200), \
             e·N² = {:.4}, {:.4}, observed order {order:.3}",
            p.lambda,
            p.mu,
            p.m,
            e1 * 1e4,
            e2 * 4e4
        );
        for (n, e) in [(100.0, e1), (200.0, e2)] {
            assert!(
                e <= c / (n * n),
                "{p:?}: error {e:e} at N = {n} above {c} h²"
            );
        }
        assert!(
            order >= 1.9,
            "{p:?}: observed order {order} (errors {e1:e}, {e2:e})"
        );
    }
}
