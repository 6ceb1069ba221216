//! `backstep simulate --plots`: every figure is written, as a PNG and an SVG, and the timing
//! report names every part of the command's time.

mod common;

use std::path::Path;

use common::{backstep, scratch};

const PNG_SIGNATURE: &[u8] = b"\x89PNG\r\n\x1a\n";

/// The figures of every run.
const COMMON: [&str; 8] = [
    "psi",
    "psi_full",
    "psi_surface",
    "phi",
    "phi_full",
    "phi_surface",
    "norm",
    "control",
];
/// Added by adaptive runs.
const ADAPTIVE: [&str; 3] = ["m_hat", "gains_alpha", "gains_beta"];
/// Added by neural runs.
const NEURAL: [&str; 9] = [
    "guard",
    "guard_norm",
    "kernel_error",
    "kernel_alpha",
    "kernel_alpha_hat",
    "kernel_alpha_err",
    "kernel_beta",
    "kernel_beta_hat",
    "kernel_beta_err",
];

/// Run `simulate --plots` into a fresh folder; its stdout.
fn simulate(dir: &Path, controller: &str) -> String {
    let dir = dir.to_str().unwrap();
    let out = backstep(&[
        "simulate",
        "--controller",
        controller,
        "--plots",
        "--out",
        dir,
    ]);
    assert!(
        out.status.success(),
        "{controller}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// Each expected figure exists as a PNG (by its signature) and an SVG; no other figure does.
fn assert_figures(dir: &Path, expected: &[&str]) {
    for stem in expected {
        let png = std::fs::read(dir.join(format!("{stem}.png")))
            .unwrap_or_else(|e| panic!("{stem}.png: {e}"));
        assert!(png.starts_with(PNG_SIGNATURE), "{stem}.png is not a PNG");
        assert!(png.len() > 5_000, "{stem}.png is nearly empty");
        let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg")))
            .unwrap_or_else(|e| panic!("{stem}.svg: {e}"));
        assert!(svg.starts_with("<svg"), "{stem}.svg is not an SVG");
        assert!(svg.trim_end().ends_with("</svg>"), "{stem}.svg is cut off");
    }
    let mut written: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| {
            let name = e.unwrap().file_name().into_string().unwrap();
            name.strip_suffix(".png").map(str::to_string)
        })
        .collect();
    written.sort();
    let mut want: Vec<String> = expected.iter().map(|s| s.to_string()).collect();
    want.sort();
    assert_eq!(written, want);
}

#[test]
fn adaptive_neural_plots_write_every_figure_and_time_every_part() {
    let dir = scratch("neural");
    let stdout = simulate(&dir, "adaptive-neural");
    let all: Vec<&str> = COMMON
        .iter()
        .chain(&ADAPTIVE)
        .chain(&NEURAL)
        .copied()
        .collect();
    assert_figures(&dir, &all);
    // Heat maps carry a colour bar, no "colour: value / …" in the title.
    let svg = std::fs::read_to_string(dir.join("kernel_alpha.svg")).unwrap();
    assert!(!svg.contains("colour: value"));
    // The time line names each part; the first line keeps its keys.
    let first = stdout.lines().next().unwrap();
    assert!(
        first.contains("kernel time") && first.contains("wall"),
        "{first}"
    );
    let time = stdout
        .lines()
        .find(|l| l.starts_with("time: "))
        .unwrap_or_else(|| panic!("no time line in {stdout}"));
    for part in [
        "setup",
        "run",
        "kernel-error evaluation",
        "files",
        "figures",
        "total",
    ] {
        assert!(time.contains(part), "{part} missing from {time}");
    }
    assert!(stdout.lines().last().unwrap().starts_with("wrote "));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let (wall, run, eval) = (
        v["wall_seconds"].as_f64().unwrap(),
        v["run_seconds"].as_f64().unwrap(),
        v["evaluation_seconds"].as_f64().unwrap(),
    );
    assert!(
        run > 0.0 && eval > 0.0 && wall >= run + eval - 1e-3,
        "{wall} {run} {eval}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn exact_plots_write_the_state_figures_only() {
    let dir = scratch("exact");
    let stdout = simulate(&dir, "exact");
    assert_figures(&dir, &COMMON);
    let time = stdout.lines().find(|l| l.starts_with("time: ")).unwrap();
    assert!(
        time.contains("figures") && !time.contains("evaluation"),
        "{time}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert!(v["run_seconds"].as_f64().unwrap() > 0.0);
    assert!(v.get("evaluation_seconds").is_none());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn without_plots_no_figure_is_written() {
    let dir = scratch("none");
    let out = backstep(&[
        "simulate",
        "--controller",
        "exact",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let stdout = String::from_utf8(out.stdout).unwrap();
    let time = stdout.lines().find(|l| l.starts_with("time: ")).unwrap();
    assert!(!time.contains("figures"), "{time}");
    assert_figures(&dir, &[]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn output_feedback_plots_show_the_estimation_error_beside_the_state() {
    let dir = scratch("output-feedback");
    simulate(&dir, "output-feedback");
    assert_figures(&dir, &COMMON);
    let svg = std::fs::read_to_string(dir.join("norm.svg")).unwrap();
    assert!(
        svg.contains("estimation error") && svg.contains("anti-collocated sensor"),
        "the norm figure names the estimation error and the sensor"
    );
    let curves = svg.lines().filter(|l| l.starts_with("<polyline")).count();
    let exact = scratch("output-feedback-exact");
    simulate(&exact, "exact");
    let svg_exact = std::fs::read_to_string(exact.join("norm.svg")).unwrap();
    assert!(!svg_exact.contains("estimation error"));
    let curves_exact = svg_exact
        .lines()
        .filter(|l| l.starts_with("<polyline"))
        .count();
    assert!(curves > curves_exact, "{curves} vs {curves_exact}");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&exact);
}
