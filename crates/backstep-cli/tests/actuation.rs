//! `backstep margin`, and `backstep simulate` with a reflecting plant and an input delay:
//! pure transport (λ = μ = 1, m = 0, q = 1, τ = 2), ρ = 0.6, δ = 0.01.

mod common;

use common::{assert_ok, backstep, scratch};
use serde_json::Value;

const TRANSPORT: [&str; 6] = ["--lambda", "1", "--mu", "1", "--q", "1"];

fn margin(extra: &[&str]) -> Value {
    let mut args = vec!["margin"];
    args.extend(TRANSPORT);
    args.extend(extra);
    args.extend(["--format", "json"]);
    let out = backstep(&args);
    assert_ok(&out);
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn margin_reports_the_abscissa_the_robustness_and_why_there_is_no_margin() {
    // The root of e^{−2σ}(0.6 + 0.6 e^{−0.01σ}) = 1 (the rightmost roots, θ = π), solved here
    // by bisection as the reference.
    let (mut lo, mut hi) = (0.0_f64, 0.2_f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        let g = (-2.0 * mid).exp() * (0.6 + 0.6 * (-0.01 * mid).exp());
        if g > 1.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let v = margin(&["--reflection", "0.6", "--input-delay", "0.01"]);
    let s = v["spectral_abscissa"].as_f64().unwrap();
    assert!((s - lo).abs() < 1e-3, "{s} vs {lo}");
    assert!(s > 0.0);
    assert_eq!(v["delay_robust"], false);
    assert!(v["delay_margin"].is_null());
    assert!(
        v["note"].as_str().unwrap().contains("no delay margin"),
        "{v}"
    );
    // Without --input-delay: the limit δ → 0, ln 1.2 / 2.
    let v = margin(&["--reflection", "0.6"]);
    let limit = v["spectral_abscissa"].as_f64().unwrap();
    assert!((limit - 1.2_f64.ln() / 2.0).abs() < 1e-12, "{limit}");
    // Keeping ρ̃ = 0.3: γ = 0.9, robust for every delay.
    let v = margin(&[
        "--reflection",
        "0.6",
        "--keep-reflection",
        "0.3",
        "--input-delay",
        "0.01",
    ]);
    assert_eq!(v["delay_robust"], true);
    assert!(v["spectral_abscissa"].as_f64().unwrap() < 0.0);
    assert!(v["note"].as_str().unwrap().contains("every delay"), "{v}");
}

fn simulate(dir: &std::path::Path, rho_tilde: &str) -> Value {
    let mut args = vec!["simulate", "--controller", "exact"];
    args.extend(TRANSPORT);
    args.extend([
        "--m",
        "0,0,0,0",
        "--n",
        "200",
        "--dt",
        "0.005",
        "--t-final",
        "20",
        "--scheme",
        "upwind",
        "--reflection",
        "0.6",
        "--keep-reflection",
        rho_tilde,
        "--input-delay",
        "0.01",
        "--out",
    ]);
    let out_dir = dir.join(rho_tilde);
    args.push(out_dir.to_str().unwrap());
    let out = backstep(&args);
    assert_ok(&out);
    serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn the_runs_growth_rate_has_the_sign_of_the_margins_abscissa() {
    let dir = scratch("actuation-growth");
    for rho_tilde in ["0", "0.3"] {
        let summary = simulate(&dir, rho_tilde);
        let fit = summary["growth_rate"].as_f64().unwrap();
        assert_eq!(summary["growth_window"], serde_json::json!([10.0, 20.0]));
        let root = margin(&[
            "--reflection",
            "0.6",
            "--keep-reflection",
            rho_tilde,
            "--input-delay",
            "0.01",
        ])["spectral_abscissa"]
            .as_f64()
            .unwrap();
        assert_eq!(
            fit > 0.0,
            root > 0.0,
            "ρ̃ = {rho_tilde}: fit {fit}, root {root}"
        );
        assert_eq!(summary["config"]["sim"]["plant"]["reflection"], 0.6);
        assert_eq!(summary["config"]["actuator"]["delay"], 0.01);
    }
}

#[test]
fn controllers_that_do_not_know_the_reflection_refuse_it_in_one_line() {
    let out = backstep(&[
        "simulate",
        "--controller",
        "adaptive",
        "--reflection",
        "0.5",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("--reflection 0.5") || err.contains("--reflection = 0.5"),
        "{err}"
    );
    let out = backstep(&[
        "simulate",
        "--controller",
        "open-loop",
        "--keep-reflection",
        "0.3",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--keep-reflection") && err.contains("--controller exact"),
        "{err}"
    );
    let out = backstep(&["simulate", "--controller", "exact", "--input-delay", "-0.1"]);
    assert_eq!(out.status.code(), Some(1));
    let nm = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../experiments/nm-paper.toml"
    );
    let out = backstep(&["simulate", "--config", nm, "--input-delay", "0.01"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("n + m system does not take them"), "{err}");
}

#[test]
fn a_model_reports_the_reflection_its_outlet_actuation_implies() {
    let root = env!("CARGO_MANIFEST_DIR");
    let run = |config: &str, extra: &[&str]| -> Value {
        let path = format!("{root}/../../experiments/{config}");
        let mut args = vec!["margin", "--config", &path, "--format", "json"];
        args.extend(extra);
        let out = backstep(&args);
        assert_ok(&out);
        serde_json::from_slice(&out.stdout).unwrap()
    };
    // The road holds the outlet flow: ρ = v*/(v* − ρ* p'(ρ*)) = 10/(10 − 30); q = −2 at the
    // inlet, so γ = 2 |q ρ| = 2 and τ = 75 s.
    let v = run("traffic-arz.toml", &[]);
    let rho = v["reflection"].as_f64().unwrap();
    assert!((rho + 0.5).abs() < 1e-7, "{v}");
    assert!((v["gamma"].as_f64().unwrap() - 2.0).abs() < 1e-6, "{v}");
    assert_eq!(v["delay_robust"], false);
    let note = v["note"].as_str().unwrap();
    assert!(
        note.starts_with("the outlet's physical value held"),
        "{note}"
    );
    // The gate holds its discharge: ρ = −(1 + Fr)/(1 − Fr) at the gate's Froude number 0.68.
    let v = run("channel-saint-venant.toml", &[]);
    let rho = v["reflection"].as_f64().unwrap();
    assert!(rho < -5.0 && rho > -5.5, "{v}");
    // A given --reflection replaces the implied one.
    let v = run("traffic-arz.toml", &["--reflection", "0"]);
    assert_eq!(v["gamma"].as_f64().unwrap(), 0.0);
    assert!(!v["note"].as_str().unwrap().contains("outlet"), "{v}");
}
