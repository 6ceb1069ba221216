//! `backstep simulate` with the actuator's hold, saturation and rate limit: the summary's
//! `actuator` object, and the one-line refusals of settings the loop cannot take.

mod common;

use common::{assert_ok, backstep, scratch};
use serde_json::Value;

/// The exact law on the paper's plant (dt = 0.005) to T = 1 with `extra`.
fn summary(dir: &std::path::Path, name: &str, extra: &[&str]) -> Value {
    let out_dir = dir.join(name);
    let mut args = vec![
        "simulate",
        "--controller",
        "exact",
        "--t-final",
        "1",
        "--out",
        out_dir.to_str().unwrap(),
    ];
    args.extend(extra);
    let out = backstep(&args);
    assert_ok(&out);
    serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn the_summary_reports_what_the_actuator_did() {
    let dir = scratch("actuator-summary");
    // Without settings: every one of the 201 steps is an event, dt apart.
    let a = &summary(&dir, "ideal", &[])["actuator"];
    assert_eq!(a["events"], 201);
    assert_eq!(a["min_event_interval"], 0.005);
    assert_eq!(
        (a["delay"].as_f64(), a["hold"].as_f64()),
        (Some(0.0), Some(0.0))
    );
    assert_eq!(a["saturated_fraction"], 0.0);
    // A hold of 4 steps: updates at t = 0, 0.02, …, 1.
    let s = summary(&dir, "hold", &["--hold", "0.02"]);
    let a = &s["actuator"];
    assert_eq!(a["events"], 51);
    assert_eq!(a["min_event_interval"], 0.02);
    assert_eq!(a["hold"], 0.02);
    assert_eq!(s["config"]["actuator"]["hold"], 0.02);
    // |U(0)| = 3.17 on the paper's plant: a bound of 1 is active, and so is a rate of 10.
    let a = &summary(
        &dir,
        "bounded",
        &["--saturation", "1", "--rate-limit", "10"],
    )["actuator"];
    let (sat, rate) = (
        a["saturated_fraction"].as_f64().unwrap(),
        a["rate_limited_fraction"].as_f64().unwrap(),
    );
    assert!(sat > 0.0 && sat <= 1.0 && rate > 0.0 && rate <= 1.0, "{a}");
}

#[test]
fn holds_that_are_not_whole_steps_and_bad_bounds_are_refused_in_one_line() {
    for (flag, value, says) in [
        ("--hold", "0.004", "at least one control step"),
        ("--hold", "0.0075", "whole number of control steps"),
        ("--hold", "-1", "finite number ≥ 0"),
        ("--saturation", "0", "finite number > 0"),
        ("--rate-limit", "-2", "finite number > 0"),
    ] {
        let out = backstep(&["simulate", "--controller", "exact", flag, value]);
        assert_eq!(out.status.code(), Some(1), "{flag} {value}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(says), "{flag} {value}: {err}");
    }
}

#[test]
fn a_delayed_measurement_slows_output_feedback_and_state_feedback_refuses_it() {
    let dir = scratch("actuator-sensor-delay");
    let run = |delay: &str| -> Value {
        let out_dir = dir.join(delay);
        let out = backstep(&[
            "simulate",
            "--controller",
            "output-feedback",
            "--t-final",
            "4",
            "--sensor-delay",
            delay,
            "--out",
            out_dir.to_str().unwrap(),
        ]);
        assert_ok(&out);
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap())
            .unwrap()
    };
    let (prompt, late) = (run("0"), run("0.05"));
    assert_eq!(late["actuator"]["sensor_delay"], 0.05);
    let rate = |s: &Value| s["growth_rate"].as_f64().unwrap();
    // Still converging, more slowly than with the measurement on time.
    assert!(
        rate(&late) < 0.0 && rate(&late) > rate(&prompt),
        "{} {}",
        rate(&late),
        rate(&prompt)
    );
    let out = backstep(&[
        "simulate",
        "--controller",
        "exact",
        "--sensor-delay",
        "0.01",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("--sensor-delay 0.01 is only read by the output-feedback controllers"),
        "{err}"
    );
}

#[test]
fn the_event_trigger_reports_its_updates_and_draws_them() {
    let dir = scratch("actuator-event");
    let s = summary(&dir, "event", &["--trigger", "event", "--plots"]);
    let a = &s["actuator"];
    assert_eq!(a["trigger"], "event");
    // T = 1 of the paper's run with the default trigger: far fewer updates than the 201
    // steps, none closer than 0.02.
    let events = a["events"].as_u64().unwrap();
    assert!((5..=30).contains(&events), "{a}");
    assert!(a["min_event_interval"].as_f64().unwrap() >= 0.02, "{a}");
    for figure in ["actuator.png", "growth.png"] {
        assert!(dir.join("event").join(figure).is_file(), "{figure}");
    }
    let out = backstep(&[
        "simulate",
        "--controller",
        "exact",
        "--trigger",
        "event",
        "--hold",
        "0.02",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("exclude each other"), "{err}");
}
