//! The solver against the stored reference values (`data/reference/`, provenance there).

use backstep::{solve_kernels, PlantParams};
use serde_json::Value;

fn reference() -> Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../data/reference/kernels.json"
    );
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// max |K_N − K_ref| / max(1, |K_ref|) over the stored points, for α and β together.
fn relative_error(p: &PlantParams, values: &[Value], n: usize) -> f64 {
    let k = solve_kernels(p, n).unwrap();
    let mut e: f64 = 0.0;
    for v in values {
        let i = (v["x"].as_f64().unwrap() * n as f64).round() as usize;
        let j = (v["xi"].as_f64().unwrap() * n as f64).round() as usize;
        for (got, name) in [(k.alpha_at(i, j), "alpha"), (k.beta_at(i, j), "beta")] {
            let r = v[name].as_f64().unwrap();
            e = e.max((got - r).abs() / r.abs().max(1.0));
        }
    }
    e
}

#[test]
fn solver_matches_reference_values_at_second_order() {
    let doc = reference();
    for case in doc["cases"].as_array().unwrap() {
        let p: PlantParams = serde_json::from_value(case["params"].clone()).unwrap();
        let values = case["values"].as_array().unwrap();
        let (e1, e2) = (
            relative_error(&p, values, 100),
            relative_error(&p, values, 200),
        );
        eprintln!(
            "m = {:?}: relative error {e1:.2e} (N = 100), {e2:.2e} (N = 200)",
            p.m
        );
        assert!(e1 < 2e-2, "N = 100 error {e1:e} for {p:?}");
        // Second order: halving h divides the error by ≈ 4 (unless already at round-off).
        assert!(
            e2 < e1 / 3.0 || e2 < 1e-12,
            "N = 200 error {e2:e} vs {e1:e}"
        );
    }
}
