//! The `backstep` binary: output contracts and clear errors for bad input.

mod common;

use common::{assert_ok, backstep, scratch};

fn read_json(path: std::path::PathBuf) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn assert_fails_with(args: &[&str], needle: &str) {
    let out = backstep(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} should fail");
    assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
    assert!(err.contains(needle), "{args:?}: stderr was {err}");
    assert_eq!(
        err.trim().lines().count(),
        1,
        "one readable line, got {err}"
    );
}

#[test]
fn kernel_prints_the_json_contract() {
    let out = backstep(&[
        "kernel",
        "--lambda",
        "1",
        "--mu",
        "1",
        "--q",
        "1",
        "--m",
        "0.4,0.6,1.0,0.8",
        "--n",
        "20",
        "--full",
    ]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "n",
        "xi",
        "alpha_row",
        "beta_row",
        "alpha_max_abs",
        "beta_max_abs",
        "solve_seconds",
        "alpha",
        "beta",
    ] {
        assert!(v.get(key).is_some(), "missing key {key}");
    }
    assert_eq!(v["xi"].as_array().unwrap().len(), 21);
    assert_eq!(
        v["alpha"].as_array().unwrap()[20].as_array().unwrap().len(),
        21
    );
    assert_eq!(v["alpha_row"], v["alpha"][20]);
    // α(1,1) = −m3/(λ+μ).
    assert_eq!(v["alpha_row"][20].as_f64().unwrap(), -0.5);
}

#[test]
fn kernel_rejects_bad_parameters() {
    assert_fails_with(&["kernel", "--mu", "0"], "mu = 0");
    assert_fails_with(&["kernel", "--mu=-1"], "mu = -1");
    assert_fails_with(&["kernel", "--m", "nan,1,1,1"], "m1 = NaN");
    assert_fails_with(&["kernel", "--n", "1"], "n = 1");
    assert_fails_with(&["kernel", "--m", "1,2,3"], "exactly four values");
}

#[test]
fn simulate_rejects_bad_settings() {
    let dir = scratch("bad");
    let out = dir.to_str().unwrap();
    assert_fails_with(
        &[
            "simulate", "--scheme", "upwind", "--dt", "0.05", "--out", out,
        ],
        "unstable time step",
    );
    assert_fails_with(
        &["simulate", "--config", "/nonexistent/x.toml", "--out", out],
        "cannot read config",
    );
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[sim]\nn = \"fifty\"\n").unwrap();
    assert_fails_with(
        &["simulate", "--config", bad.to_str().unwrap(), "--out", out],
        "malformed config",
    );
    assert_fails_with(&["simulate", "--dt=-0.1", "--out", out], "dt = -0.1");
}

#[test]
fn simulate_writes_summary_and_trajectory() {
    let dir = scratch("sim");
    let out = backstep(&[
        "simulate",
        "--controller",
        "exact",
        "--t-final",
        "3",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_ok(&out);
    let v = read_json(dir.join("summary.json"));
    for key in [
        "controller",
        "n",
        "dt",
        "steps",
        "t",
        "norm",
        "u",
        "kernel_seconds_total",
        "wall_seconds",
    ] {
        assert!(v.get(key).is_some(), "missing key {key}");
    }
    assert_eq!(v["controller"], "exact");
    assert_eq!(v["steps"], 600);
    assert_eq!(v["norm"].as_array().unwrap().len(), 601);
    assert!(v["norm"][600].as_f64().unwrap() < 1e-2);
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    assert!(csv.starts_with("t,u,psi_norm,phi_norm,norm"));
    assert_eq!(csv.lines().count(), 602);
}

#[test]
fn the_proportional_controller_runs_from_its_table_and_at_gain_zero_is_the_open_loop() {
    let run = |name: &str, args: &[&str]| {
        let dir = scratch(name);
        let out_s = dir.display().to_string();
        let mut all = vec!["simulate", "--t-final", "2", "--out", &out_s];
        all.extend_from_slice(args);
        assert_ok(&backstep(&all));
        read_json(dir.join("summary.json"))
    };
    let files = scratch("proportional-config");
    std::fs::create_dir_all(&files).unwrap();
    let config = files.join("gain-zero.toml");
    std::fs::write(&config, "[proportional]\ngain = 0.0\n").unwrap();
    let config_s = config.display().to_string();
    let zero = run(
        "proportional-zero",
        &["--controller", "proportional", "--config", &config_s],
    );
    let open = run("proportional-open", &["--controller", "open-loop"]);
    assert_eq!(zero["controller"], "proportional");
    assert_eq!(zero["proportional_gain"], 0.0);
    for key in ["t", "norm", "u", "final_norm"] {
        assert_eq!(zero[key], open[key], "{key}");
    }
    let half = run("proportional-half", &["--controller", "proportional"]);
    assert_eq!(half["controller"], "proportional");
    assert_eq!(half["gain_source"], "none");
    assert_eq!(half["proportional_gain"], 0.5);
    assert_ne!(half["norm"], open["norm"]);
    assert_fails_with(
        &["simulate", "--controller", "proportional", "--seed", "1"],
        "--seed is only read by --controller output-feedback",
    );
    let help = backstep(&["simulate", "--help"]);
    assert!(String::from_utf8_lossy(&help.stdout).contains("- proportional:"));
}

#[test]
fn neural_gains_print_the_same_json_and_reject_a_mismatched_plant() {
    let out = backstep(&["kernel", "--source", "neural", "--n", "50"]);
    assert_ok(&out);
    let neural: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let exact: serde_json::Value =
        serde_json::from_slice(&backstep(&["kernel", "--n", "50"]).stdout).unwrap();
    for key in [
        "n",
        "xi",
        "alpha_row",
        "beta_row",
        "alpha_max_abs",
        "beta_max_abs",
        "solve_seconds",
    ] {
        assert!(neural.get(key).is_some(), "missing key {key}");
    }
    // Close to the numerical gains at the paper's parameters (bundled-model accuracy).
    let rel = |key: &str| {
        let (a, b) = (
            neural[key].as_array().unwrap(),
            exact[key].as_array().unwrap(),
        );
        let d: f64 = a
            .iter()
            .zip(b)
            .map(|(x, y)| (x.as_f64().unwrap() - y.as_f64().unwrap()).powi(2))
            .sum();
        let s: f64 = b.iter().map(|y| y.as_f64().unwrap().powi(2)).sum();
        (d / s).sqrt()
    };
    assert!(rel("alpha_row") < 0.1 && rel("beta_row") < 0.1);
    assert_fails_with(
        &["kernel", "--source", "neural", "--mu", "2"],
        "trained for mu = 1",
    );
    assert_fails_with(
        &[
            "kernel",
            "--source",
            "neural",
            "--model",
            "/nonexistent/model",
        ],
        "model not found",
    );
}

#[test]
fn adaptive_neural_paper_run_converges_and_reports_the_kernel_error() {
    let dir = scratch("neural");
    let _ = std::fs::remove_dir_all(&dir);
    let out = backstep(&[
        "simulate",
        "--controller",
        "adaptive-neural",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_ok(&out);
    let v = read_json(dir.join("summary.json"));
    assert_eq!(v["controller"], "adaptive-neural");
    assert_eq!(v["gain_source"], "neural");
    let norm = v["final_norm"].as_f64().unwrap();
    let err = v["kernel_error_mean"].as_f64().unwrap();
    eprintln!("adaptive-neural: ‖·‖(10) = {norm:.2e}, kernel error {err:.2e}");
    assert!(norm < 1e-3, "‖ψ‖+‖φ‖ at t = 10 is {norm:e}");
    // The paper reports 1.2e-3 by the error integral of docs/metrics.md (half this triangle mean).
    assert!(err > 0.0 && err < 3e-3, "kernel error {err:e}");
    let m = v["m_hat_final"].as_array().unwrap();
    assert!((m[2].as_f64().unwrap() - 1.0).abs() < 0.2);
    // The guard checked every step and never fell back; the diagnostics were thinned.
    let g = &v["guard"];
    for key in [
        "checks",
        "fallbacks",
        "max_discrepancy",
        "median_discrepancy",
        "n_coarse",
        "tolerance",
    ] {
        assert!(g[key].is_number(), "guard.{key} in {g}");
    }
    assert_eq!(g["checks"], 2001);
    assert_eq!(g["fallbacks"], 0);
    assert_eq!(g["n_coarse"], 32);
    assert_eq!(v["diagnostics"]["time_stride"], 10);
    assert_eq!(v["diagnostics"]["evaluations"], 201);
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(
        header.ends_with(",kernel_error,guard_discrepancy,fallback"),
        "{header}"
    );
    assert_eq!(csv.lines().filter(|l| l.ends_with(",none")).count(), 2001);
    assert!(!String::from_utf8_lossy(&out.stderr).contains("warning"));
}

/// A model whose output layer (the least-squares head) is scaled by 1.3: the guard falls
/// back, warns, and the run converges as with the numerical gains; `--no-guard` runs the
/// operator alone.
#[test]
fn a_perturbed_model_is_caught_by_the_guard() {
    let dir = scratch("perturbed");
    let model = dir.join("model");
    std::fs::create_dir_all(&model).unwrap();
    let bundled = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/deeponet");
    for file in ["config.json", "accuracy.json", "model.safetensors"] {
        std::fs::copy(bundled.join(file), model.join(file)).unwrap();
    }
    let bytes = std::fs::read(bundled.join("head.safetensors")).unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let tensors: Vec<(String, Vec<usize>, Vec<u8>)> = st
        .tensors()
        .into_iter()
        .map(|(name, view)| {
            let mut data = view.data().to_vec();
            if name == "weight" {
                for c in data.chunks_exact_mut(8) {
                    let v = f64::from_le_bytes(c.try_into().unwrap()) * 1.3;
                    c.copy_from_slice(&v.to_le_bytes());
                }
            }
            (name, view.shape().to_vec(), data)
        })
        .collect();
    let views: Vec<_> = tensors
        .iter()
        .map(|(n, shape, d)| {
            let view =
                safetensors::tensor::TensorView::new(safetensors::Dtype::F64, shape.clone(), d);
            (n.as_str(), view.unwrap())
        })
        .collect();
    std::fs::write(
        model.join("head.safetensors"),
        safetensors::serialize(views, None).unwrap(),
    )
    .unwrap();
    // Kept with the bundled accuracy.json the folder is refused at load (its operator misses
    // the recorded accuracy); an honest file records the damaged operator's 20 % errors.
    let err = backstep(&[
        "kernel",
        "--source",
        "neural",
        "--model",
        model.to_str().unwrap(),
    ]);
    assert!(!err.status.success());
    let text = String::from_utf8_lossy(&err.stderr);
    assert!(
        text.contains("does not reproduce the accuracy it records"),
        "{text}"
    );
    let mut acc = read_json(model.join("accuracy.json"));
    for key in ["alpha_gains", "beta_gains"] {
        acc[key]["p95"] = serde_json::json!(0.2);
        acc[key]["max"] = serde_json::json!(0.2);
    }
    std::fs::write(model.join("accuracy.json"), acc.to_string()).unwrap();
    let run = |extra: &[&str], out: &str| {
        let out_dir = dir.join(out);
        let mut args = vec![
            "simulate",
            "--controller",
            "adaptive-neural",
            "--model",
            model.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let out = backstep(&args);
        assert_ok(&out);
        (
            read_json(out_dir.join("summary.json")),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (guarded, stderr) = run(&[], "guarded");
    assert!(
        guarded["guard"]["fallbacks"].as_u64().unwrap() > 1000,
        "{}",
        guarded["guard"]
    );
    assert!(
        stderr.contains("warning: the guard used the numerical solver"),
        "{stderr}"
    );
    // The same model claiming a worst gains error of 4.757 in its accuracy.json (what a model
    // trained for 2 + 10 epochs wrote): the guard holds it to its own cap and says so.
    let mut acc = read_json(model.join("accuracy.json"));
    acc["alpha_gains"]["max"] = serde_json::json!(4.757);
    std::fs::write(model.join("accuracy.json"), acc.to_string()).unwrap();
    let (claimed, stderr) = run(&[], "claimed");
    assert!(
        stderr.contains("claims a largest gains error of 4.757"),
        "{stderr}"
    );
    assert_eq!(claimed["guard"]["tolerance"], serde_json::json!(0.1));
    assert!(claimed["guard"]["fallbacks"].as_u64().unwrap() > 1000);
    assert!(claimed["final_norm"].as_f64().unwrap() < 1e-6);
    let (bare, _) = run(&["--no-guard"], "bare");
    assert!(bare.get("guard").is_none());
    let (g, b) = (
        guarded["final_norm"].as_f64().unwrap(),
        bare["final_norm"].as_f64().unwrap(),
    );
    assert!(
        g < 1e-6 && b > 1e3 * g,
        "guarded {g:e}, operator alone {b:e}"
    );
}

#[test]
fn a_diverged_run_writes_its_trajectory_up_to_the_failure() {
    let dir = scratch("diverged");
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("bound.toml");
    std::fs::write(&config, "[sim]\ndivergence_bound = 1e3\n").unwrap();
    let out = backstep(&[
        "simulate",
        "--controller",
        "open-loop",
        "--m",
        "4,4,4,4",
        "--config",
        config.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("simulation diverged at t = "), "{err}");
    let v = read_json(dir.join("summary.json"));
    let time = v["diverged"]["time"].as_f64().unwrap();
    assert!(time > 0.0 && time < 10.0);
    let rows = std::fs::read_to_string(dir.join("trajectory.csv"))
        .unwrap()
        .lines()
        .count();
    assert!(rows > 2 && rows < 2002, "{rows} rows");
    assert_eq!(v["norm"].as_array().unwrap().len(), rows - 1);
}

#[test]
fn a_true_m_outside_the_adaptive_bound_is_warned_about() {
    let dir = scratch("outside");
    let out = backstep(&[
        "simulate",
        "--m",
        "5,0.6,1,0.8",
        "--t-final",
        "0.1",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("warning: the true m = [5.0"), "{err}");
    let v = read_json(dir.join("summary.json"));
    assert_eq!(v["m_true"][0], 5.0);
}

#[test]
fn negative_values_are_taken_in_their_natural_spelling() {
    let out = backstep(&["kernel", "--m", "-3,3.5,-2,1", "--q", "-0.7", "--n", "20"]);
    assert_ok(&out);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // α(1,1) = −m3/(λ+μ) = 1.
    assert_eq!(v["alpha_row"][20].as_f64().unwrap(), 1.0);
    let dir = scratch("negative");
    let out = backstep(&[
        "simulate",
        "--controller",
        "exact",
        "--q=-0.5",
        "--m",
        "-0.4,0.6,-1,0.8",
        "--t-final",
        "4",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_ok(&out);
    let v = read_json(dir.join("summary.json"));
    assert_eq!(v["config"]["sim"]["plant"]["q"], -0.5);
    assert!(v["final_norm"].as_f64().unwrap() < 1e-2);
}

/// `dataset --shard I/N` then `dataset merge` writes the file one unsharded run writes, byte
/// for byte, whatever the order of the shard files; a missing shard is an error.
#[test]
fn dataset_shards_merge_into_the_unsharded_file() {
    let dir = scratch("shards");
    let common = [
        "--samples",
        "41",
        "--n",
        "9",
        "--seed",
        "3",
        "--m-bar",
        "2.5",
    ];
    let file = |name: &str| dir.join(name).display().to_string();
    let mut args: Vec<String> = ["dataset"]
        .iter()
        .chain(&common)
        .map(|s| s.to_string())
        .collect();
    args.extend(["--out".into(), file("whole.safetensors")]);
    assert_ok(&backstep(&args));
    for i in 0..4 {
        let mut a = args[..args.len() - 2].to_vec();
        a.extend([
            "--shard".into(),
            format!("{i}/4"),
            "--out".into(),
            file(&format!("part{i}.safetensors")),
        ]);
        assert_ok(&backstep(&a));
    }
    let parts: Vec<String> = [3, 1, 0, 2]
        .iter()
        .map(|i| file(&format!("part{i}.safetensors")))
        .collect();
    let mut merge: Vec<String> = vec!["dataset".into(), "merge".into()];
    merge.extend(parts.iter().cloned());
    merge.extend(["--out".into(), file("merged.safetensors")]);
    assert_ok(&backstep(&merge));
    let whole = std::fs::read(dir.join("whole.safetensors")).unwrap();
    let merged = std::fs::read(dir.join("merged.safetensors")).unwrap();
    assert!(
        whole == merged,
        "merged file differs from the unsharded one"
    );
    let out = file("bad.safetensors");
    assert_fails_with(
        &["dataset", "merge", &parts[0], &parts[1], "--out", &out],
        "must be every shard",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

const VARYING: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../experiments/varying.toml"
);

#[test]
fn kernel_reads_a_varying_plant_from_a_config_file() {
    let out = backstep(&["kernel", "--config", VARYING, "--n", "40"]);
    assert_ok(&out);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "n",
        "xi",
        "alpha_row",
        "beta_row",
        "alpha_max_abs",
        "beta_max_abs",
    ] {
        assert!(v.get(key).is_some(), "missing key {key}");
    }
    assert_eq!(v["alpha_row"].as_array().unwrap().len(), 41);
    let paper = backstep(&["kernel", "--n", "40"]);
    let p: serde_json::Value = serde_json::from_slice(&paper.stdout).unwrap();
    assert_ne!(v["alpha_row"], p["alpha_row"]);
    // Without couplings both kernels vanish, whatever the speeds.
    let out = backstep(&[
        "kernel", "--config", VARYING, "--n", "10", "--m", "0,0,0,0", "--format", "csv",
    ]);
    assert_ok(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.starts_with("xi,alpha,beta\n"));
    for line in text.lines().skip(1) {
        let cols: Vec<f64> = line.split(',').map(|c| c.parse().unwrap()).collect();
        assert!(cols[1] == 0.0 && cols[2] == 0.0, "{line}");
    }
    assert_fails_with(
        &["kernel", "--config", VARYING, "--source", "neural"],
        "trained for constant coefficients, asked for lambda = ",
    );
}

const VARYING_MODEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/deeponet-varying");

/// The bundled operator of the sloped channel's family: its gains are close to the varying
/// march's, and the guarded adaptive run on experiments/varying.toml converges without a
/// fallback; the constant-coefficient model and the paper's plant are refused by it.
#[test]
fn a_family_model_serves_kernel_and_adaptive_neural_on_the_varying_plant() {
    let neural = backstep(&[
        "kernel",
        "--config",
        VARYING,
        "--source",
        "neural",
        "--model",
        VARYING_MODEL,
    ]);
    assert_ok(&neural);
    let numerical = backstep(&["kernel", "--config", VARYING]);
    let row = |out: &std::process::Output, key: &str| -> Vec<f64> {
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        v[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    for key in ["alpha_row", "beta_row"] {
        let (a, b) = (row(&neural, key), row(&numerical, key));
        let diff: f64 = a.iter().zip(&b).map(|(x, y)| (x - y).powi(2)).sum::<f64>();
        let size: f64 = b.iter().map(|y| y * y).sum::<f64>();
        let e = (diff / size).sqrt();
        eprintln!("{key}: relative L2 error of the family operator {e:.2e}");
        assert!(e < 2e-2, "{key}: relative error {e:e}");
    }

    let dir = scratch("family-neural");
    let out = backstep(&[
        "simulate",
        "--config",
        VARYING,
        "--controller",
        "adaptive-neural",
        "--model",
        VARYING_MODEL,
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_ok(&out);
    let v = read_json(dir.join("summary.json"));
    let norm = v["final_norm"].as_f64().unwrap();
    let err = v["kernel_error_mean"].as_f64().unwrap();
    eprintln!("family adaptive-neural: ‖·‖(15) = {norm:.2e}, kernel error {err:.2e}");
    assert!(norm < 1e-5, "‖ψ‖+‖φ‖ at t = 15 is {norm:e}");
    assert!(err > 0.0 && err < 1e-2, "kernel error {err:e}");
    assert_eq!(v["guard"]["checks"], 3001);
    assert_eq!(v["guard"]["fallbacks"], 0);
    assert!(!String::from_utf8_lossy(&out.stderr).contains("warning"));

    assert_fails_with(
        &[
            "simulate",
            "--controller",
            "adaptive-neural",
            "--model",
            VARYING_MODEL,
            "--t-final",
            "0.1",
        ],
        "asked for constant coefficients",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn simulate_runs_the_varying_plant_and_names_bad_coefficients() {
    let dir = scratch("varying");
    let out = backstep(&[
        "simulate",
        "--config",
        VARYING,
        "--controller",
        "adaptive",
        "--n",
        "20",
        "--dt",
        "0.01",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_ok(&out);
    let s = read_json(dir.join("summary.json"));
    assert_eq!(s["m_true"], serde_json::json!([0.2, 0.3, 0.5, 0.4]));
    assert_eq!(
        s["config"]["sim"]["plant"]["mu"],
        "sqrt(1 - 0.3*x) - 0.4/(1 - 0.3*x)"
    );
    assert!(
        s["final_norm"].as_f64().unwrap() < 1e-3,
        "{}",
        s["final_norm"]
    );
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    assert!(
        csv.starts_with("t,u,psi_norm,phi_norm,norm,kernel_seconds,m_hat1,m_hat2,m_hat3,m_hat4\n")
    );

    // Couplings that are expressions: the exact controller takes them, the adaptive one
    // (which estimates constants) refuses with the reason.
    let file = dir.join("expr.toml");
    let text = std::fs::read_to_string(VARYING).unwrap().replace(
        "m = [0.2, 0.3, 0.5, 0.4]",
        "m = [\"0.2*x\", 0.3, \"0.5 + 0.1*sin(x)\", 0.4]",
    );
    std::fs::write(&file, text).unwrap();
    let f = file.to_str().unwrap();
    let out_dir = dir.join("exact");
    assert_ok(&backstep(&[
        "simulate",
        "--config",
        f,
        "--controller",
        "exact",
        "--n",
        "20",
        "--dt",
        "0.01",
        "--out",
        out_dir.to_str().unwrap(),
    ]));
    assert_fails_with(
        &["simulate", "--config", f, "--controller", "adaptive"],
        "m as four numbers",
    );

    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "[sim.plant]\nlambda = 1.0\nmu = \"1 - 2*x\"\nq = 1.0\nm = [0.4, 0.6, 1.0, 0.8]\n",
    )
    .unwrap();
    assert_fails_with(
        &["kernel", "--config", bad.to_str().unwrap()],
        "invalid coefficient mu = \"1 - 2*x\"",
    );
    std::fs::write(
        &bad,
        "[sim.plant]\nlambda = \"1 + sin(\"\nmu = 1.0\nq = 1.0\nm = [0.4, 0.6, 1.0, 0.8]\n",
    )
    .unwrap();
    assert_fails_with(
        &["simulate", "--config", bad.to_str().unwrap()],
        "invalid coefficient lambda",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A missing argument is named on the one error line (status 2).
#[test]
fn missing_arguments_are_named() {
    for (args, needle) in [
        (
            &["dataset", "merge", "--out", "x.safetensors"][..],
            "<FILES>",
        ),
        (&["dataset", "--samples", "3"][..], "--out <OUT>"),
    ] {
        let out = backstep(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains("required arguments were not provided") && err.contains(needle),
            "{err}"
        );
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
}

#[test]
fn dataset_draws_theta_for_the_plant_family_of_a_config_file() {
    let dir = scratch("family-data");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("family.safetensors");
    let args = [
        "dataset",
        "--config",
        VARYING,
        "--samples",
        "2",
        "--n",
        "20",
        "--m-bar",
        "1",
        "--out",
        file.to_str().unwrap(),
    ];
    assert_ok(&backstep(&args));
    let data = backstep_neural::KernelDataset::load(&file).unwrap();
    let family = data.config.family.as_ref().expect("the family is recorded");
    assert_eq!(
        family.g[0],
        backstep::Coefficient::Expression("1/(1 - 0.3*x)".into())
    );
    assert_eq!(data.config.mu, 0.6);
    // Without --config, the constant data set as before (no family recorded).
    let plain = dir.join("plain.safetensors");
    assert_ok(&backstep(&[
        "dataset",
        "--samples",
        "2",
        "--n",
        "6",
        "--out",
        plain.to_str().unwrap(),
    ]));
    assert!(backstep_neural::KernelDataset::load(&plain)
        .unwrap()
        .config
        .family
        .is_none());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn kernel_observer_prints_the_injection_gains() {
    let mut rows = Vec::new();
    for sensor in ["anti-collocated", "collocated"] {
        let out = backstep(&["kernel", "--observer", sensor, "--n", "40"]);
        assert_ok(&out);
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        for key in ["n", "x", "p1", "p2", "solve_seconds"] {
            assert!(v.get(key).is_some(), "{sensor}: missing key {key}");
        }
        assert_eq!(v["n"], 40);
        assert_eq!(v["sensor"], sensor);
        for key in ["x", "p1", "p2"] {
            assert_eq!(v[key].as_array().unwrap().len(), 41, "{sensor}: {key}");
        }
        assert_eq!(v["x"][40], 1.0);
        rows.push(v["p1"].clone());
        let csv = backstep(&[
            "kernel",
            "--observer",
            sensor,
            "--n",
            "4",
            "--format",
            "csv",
        ]);
        assert_ok(&csv);
        let text = String::from_utf8_lossy(&csv.stdout);
        assert!(text.starts_with("x,p1,p2\n"), "{text}");
        assert_eq!(text.lines().count(), 6);
    }
    assert_ne!(rows[0], rows[1], "the two sensors have different gains");
    assert_fails_with(
        &["kernel", "--observer", "collocated", "--full"],
        "no --full",
    );
    // From the operator of the dual plant: close to the numerical gains for both sensors
    // (the bundled models for the paper's plant), refused for the wrong model.
    for sensor in ["anti-collocated", "collocated"] {
        let row = |extra: &[&str]| -> Vec<f64> {
            let mut args = vec!["kernel", "--observer", sensor, "--m", "1,-2,0.5,3"];
            args.extend_from_slice(extra);
            let out = backstep(&args);
            assert_ok(&out);
            let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            ["p1", "p2"]
                .iter()
                .flat_map(|k| v[*k].as_array().unwrap().clone())
                .map(|x| x.as_f64().unwrap())
                .collect()
        };
        let (neural, numerical) = (row(&["--source", "neural"]), row(&[]));
        let diff: f64 = neural
            .iter()
            .zip(&numerical)
            .map(|(a, b)| (a - b).powi(2))
            .sum();
        let size: f64 = numerical.iter().map(|b| b * b).sum();
        let e = (diff / size).sqrt();
        eprintln!("{sensor}: observer gains from the operator, relative L2 error {e:.2e}");
        assert!(e < 1e-2, "{sensor}: {e:e}");
    }
    let bundled = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/deeponet");
    assert_fails_with(
        &[
            "kernel",
            "--observer",
            "anti-collocated",
            "--source",
            "neural",
            "--model",
            bundled,
        ],
        "trained for the dual plant λ* = 1, μ* = 1, q* = 0",
    );
    assert_fails_with(
        &[
            "kernel",
            "--observer",
            "collocated",
            "--source",
            "neural",
            "--config",
            VARYING,
        ],
        "need constant coefficients",
    );
}

#[test]
fn output_feedback_writes_the_estimation_error_and_the_sensor() {
    let run = |name: &str, extra: &[&str]| {
        let dir = scratch(name);
        let mut args = vec![
            "simulate",
            "--controller",
            "output-feedback",
            "--t-final",
            "10",
            "--out",
            dir.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        assert_ok(&backstep(&args));
        let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
        (read_json(dir.join("summary.json")), csv)
    };
    let (v, csv) = run("of-default", &[]);
    assert_eq!(v["controller"], "output-feedback");
    assert_eq!(v["sensor"], "anti-collocated");
    let t = v["t"].as_array().unwrap().len();
    let e = v["estimation_error"].as_array().unwrap();
    assert_eq!(e.len(), t);
    // The observer starts from zero: the first error is the state's norm.
    assert_eq!(e[0], v["norm"][0]);
    assert!(e[t - 1].as_f64().unwrap() < 1e-6);
    assert!(v["final_norm"].as_f64().unwrap() < 1e-6);
    assert_eq!(v["config"]["observer"]["sensor"], "anti-collocated");
    assert!(csv.lines().next().unwrap().ends_with(",estimation_error"));

    let (v, _) = run("of-collocated", &["--sensor", "collocated"]);
    assert_eq!(v["sensor"], "collocated");
    assert!(v["final_norm"].as_f64().unwrap() < 1e-6);

    let noisy = ["--sensor-noise", "0.01", "--seed", "5"];
    let (a, _) = run("of-noise-a", &noisy);
    let (b, _) = run("of-noise-b", &noisy);
    let (c, _) = run("of-noise-c", &["--sensor-noise", "0.01", "--seed", "6"]);
    assert_eq!(a["norm"], b["norm"], "the same seed gives the same run");
    assert_ne!(a["norm"], c["norm"]);
    let last = a["final_norm"].as_f64().unwrap();
    assert!(last > 1e-6 && last < 0.1, "{last}");
    assert_eq!(a["config"]["observer"]["noise"], 0.01);

    // Other controllers do not write the observer's keys.
    let dir = scratch("of-exact");
    assert_ok(&backstep(&[
        "simulate",
        "--controller",
        "exact",
        "--t-final",
        "1",
        "--out",
        dir.to_str().unwrap(),
    ]));
    let v = read_json(dir.join("summary.json"));
    assert!(v.get("estimation_error").is_none() && v.get("sensor").is_none());
}

#[test]
fn adaptive_output_feedback_writes_the_canonical_estimates() {
    let run = |name: &str, extra: &[&str]| {
        let dir = scratch(name);
        let mut args = vec![
            "simulate",
            "--controller",
            "adaptive-output-feedback",
            "--t-final",
            "20",
            "--out",
            dir.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        assert_ok(&backstep(&args));
        let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
        (read_json(dir.join("summary.json")), csv)
    };
    let (v, csv) = run("aof-default", &[]);
    assert_eq!(v["controller"], "adaptive-output-feedback");
    assert_eq!(v["sensor"], "anti-collocated");
    assert_eq!(v["estimator"], "gradient");
    let t = v["t"].as_array().unwrap().len();
    for key in ["rho_hat", "prediction_error"] {
        assert_eq!(v[key].as_array().unwrap().len(), t, "{key}");
    }
    for key in ["theta_hat", "kappa_hat", "theta", "kappa"] {
        assert_eq!(v[key].as_array().unwrap().len(), 51, "{key}");
    }
    // Estimates start at ρ̂ = 1; the true ρ of the paper plant is e^{0.8}.
    assert_eq!(v["rho_hat"][0], 1.0);
    assert!((v["rho"].as_f64().unwrap() - 0.8f64.exp()).abs() < 1e-12);
    assert!(v["final_norm"].as_f64().unwrap() < 1e-3);
    assert!(v.get("m_hat_final").is_none());
    assert!(csv
        .lines()
        .next()
        .unwrap()
        .ends_with(",rho_hat,prediction_error"));

    let (ls, _) = run("aof-ls", &["--estimator", "least-squares"]);
    assert_eq!(ls["estimator"], "least-squares");
    assert_eq!(
        ls["config"]["adaptive_output"]["estimator"],
        "least-squares"
    );
    assert_ne!(ls["norm"], v["norm"]);

    let noisy = ["--sensor-noise", "0.01", "--seed", "5"];
    let (a, _) = run("aof-noise-a", &noisy);
    let (b, _) = run("aof-noise-b", &noisy);
    assert_eq!(a["norm"], b["norm"], "the same seed gives the same run");
    assert_ne!(a["norm"], v["norm"]);
}

/// The control kernel from the guarded operator: the guard's report, the warning about the
/// projection bound, figures; a wrong model folder and another μ are clear errors.
#[test]
fn adaptive_output_feedback_with_the_operator_is_guarded() {
    let dir = scratch("aof-neural");
    let out = dir.to_str().unwrap();
    let args = [
        "simulate",
        "--controller",
        "adaptive-output-feedback-neural",
        "--t-final",
        "4",
        "--plots",
        "--out",
        out,
    ];
    let o = backstep(&args);
    assert_ok(&o);
    let err = String::from_utf8_lossy(&o.stderr);
    // The default bound θ̄ of the m̄ box lies beyond the operator by design: no warning.
    assert!(!err.contains("warning"), "{err}");
    let v = read_json(dir.join("summary.json"));
    assert_eq!(v["gain_source"], "neural");
    assert_eq!(v["guard"]["checks"], v["steps"].as_u64().unwrap() + 1);
    assert_eq!(v["guard"]["fallbacks"], 0);
    assert!(v["rho_hat"].as_array().is_some());
    assert!(dir.join("theta_kappa.png").is_file());
    assert!(dir.join("guard.png").is_file(), "the guard's figure");
    // A bound set beyond the operator's training set is warned of.
    let wide = dir.join("wide.toml");
    std::fs::write(&wide, "[adaptive_output]\ntheta_bound = 100.0\n").unwrap();
    let o = backstep(&[
        "simulate",
        "--controller",
        "adaptive-output-feedback-neural",
        "--config",
        wide.to_str().unwrap(),
        "--t-final",
        "0.1",
        "--out",
        dir.join("wide").to_str().unwrap(),
    ]);
    assert_ok(&o);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("warning: the projection bound θ̄ = 100 "),
        "{err}"
    );
    let with = |extra: &[&str], needle: &str| {
        let mut a: Vec<&str> = args.to_vec();
        a.extend_from_slice(extra);
        assert_fails_with(&a, needle);
    };
    with(
        &["--mu", "2", "--allow-extrapolation"],
        "trained for mu = 1",
    );
    with(&["--model", "models/deeponet"], "control-kernel");
    with(&["--model", "no/such/folder"], "no/such/folder");
}

#[test]
fn adaptive_output_feedback_refuses_what_it_cannot_do() {
    let dir = scratch("aof-bad");
    let out = dir.to_str().unwrap();
    let aof = [
        "simulate",
        "--controller",
        "adaptive-output-feedback",
        "--out",
        out,
    ];
    let with = |extra: &[&'static str]| {
        let mut v: Vec<&str> = aof.to_vec();
        v.extend_from_slice(extra);
        v
    };
    assert_fails_with(&with(&["--q", "0"]), "q ≠ 0");
    assert_fails_with(
        &with(&["--sensor", "collocated"]),
        "--sensor is only read by --controller output-feedback",
    );
    assert_fails_with(&with(&["--config", VARYING]), "constant coefficients");
    assert_fails_with(
        &["simulate", "--estimator", "gradient", "--out", out],
        "--estimator is only read by --controller adaptive-output-feedback",
    );
    let o = backstep(&with(&["--estimator", "kalman"]));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("gradient or least-squares"), "{err}");
    assert_fails_with(&["kernel", "--canonical", "--q", "0"], "q ≠ 0");
    assert_fails_with(
        &["kernel", "--canonical", "--config", VARYING],
        "constant coefficients",
    );
}

#[test]
fn kernel_canonical_prints_theta_kappa_rho_and_g() {
    let out = backstep(&["kernel", "--canonical", "--n", "10", "--format", "csv"]);
    assert_ok(&out);
    let text = String::from_utf8(out.stdout).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("x,theta,kappa,g,rho"));
    let first: Vec<f64> = lines
        .next()
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    // θ(0) = (λ q m3 + m2 m3)/(λ + μ) = 0.8 and g(0) = −θ(0)/μ for the paper plant.
    assert!(
        (first[1] - 0.8).abs() < 1e-12 && (first[3] + 0.8).abs() < 1e-12,
        "{first:?}"
    );
    assert_eq!(text.lines().count(), 12);
    let out = backstep(&["kernel", "--canonical"]);
    assert_ok(&out);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["theta"].as_array().unwrap().len(), 51);
    assert!(v["rho"].as_f64().is_some() && v["g"].is_array() && v["kappa"].is_array());
}

#[test]
fn output_feedback_rejects_bad_observer_settings() {
    let dir = scratch("of-bad");
    let out = dir.to_str().unwrap();
    assert_fails_with(
        &[
            "simulate",
            "--controller",
            "output-feedback",
            "--sensor-noise",
            "-0.5",
            "--out",
            out,
        ],
        "observer.noise = -0.5",
    );
    assert_fails_with(
        &[
            "simulate",
            "--controller",
            "exact",
            "--sensor",
            "collocated",
            "--out",
            out,
        ],
        "--sensor is only read by --controller output-feedback",
    );
    assert_fails_with(
        &["simulate", "--seed", "3", "--out", out],
        "--seed is only read by --controller output-feedback",
    );
    for args in [
        vec![
            "simulate",
            "--controller",
            "output-feedback",
            "--sensor",
            "middle",
        ],
        vec!["kernel", "--observer", "sideways"],
    ] {
        let o = backstep(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains("unknown sensor") && err.contains("anti-collocated or collocated"),
            "{err}"
        );
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
    std::fs::create_dir_all(&dir).unwrap();
    let toml = dir.join("observer.toml");
    std::fs::write(&toml, "[observer]\nsensr = \"collocated\"\n").unwrap();
    let o = backstep(&[
        "simulate",
        "--controller",
        "output-feedback",
        "--config",
        toml.to_str().unwrap(),
        "--out",
        out,
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("sensr"), "{err}");
}

/// An output folder holds one run: a reused `--out` loses the figures of the earlier run (the
/// files its manifest lists) and keeps files the tool did not write; a setup error writes
/// nothing at all.
#[test]
fn an_output_folder_holds_one_run_and_a_setup_error_writes_nothing() {
    let dir = scratch("one-run");
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    assert_ok(&backstep(&[
        "simulate",
        "--t-final",
        "0.5",
        "--plots",
        "--out",
        o,
    ]));
    assert!(out.join("m_hat.png").exists() && out.join("manifest.json").exists());
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    assert_ok(&backstep(&[
        "simulate",
        "--controller",
        "exact",
        "--t-final",
        "0.5",
        "--out",
        o,
    ]));
    assert!(
        !out.join("m_hat.png").exists(),
        "a figure of the earlier run was left"
    );
    assert!(!out.join("psi.png").exists());
    assert!(out.join("notes.txt").exists());
    let manifest = read_json(out.join("manifest.json"));
    assert_eq!(
        manifest["files"],
        serde_json::json!(["summary.json", "trajectory.csv"])
    );
    assert_eq!(read_json(out.join("summary.json"))["controller"], "exact");
    // A first step that cannot be taken is a setup error: no summary, no trajectory.
    let fresh = dir.join("fresh");
    let f = fresh.to_str().unwrap();
    for args in [
        vec!["simulate", "--n", "2", "--plots", "--out", f],
        vec![
            "simulate",
            "--m",
            "100,100,100,100",
            "--n",
            "51",
            "--plots",
            "--out",
            f,
        ],
    ] {
        let r = backstep(&args);
        assert_eq!(r.status.code(), Some(1), "{args:?}");
        assert!(
            !fresh.exists(),
            "{args:?} wrote {:?}",
            std::fs::read_dir(&fresh).ok()
        );
    }
}

/// T/dt is rounded to whole steps: the summary's `horizon` is the time actually run, and a
/// rounding that changes it is warned about.
#[test]
fn the_horizon_actually_run_is_reported_and_rounding_is_warned_about() {
    let dir = scratch("horizon");
    let o = dir.to_str().unwrap();
    let r = backstep(&["simulate", "--t-final", "0.012", "--out", o]);
    assert_ok(&r);
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(
        stderr.contains("t_final = 0.012 is not a whole number of steps dt = 0.005: the run stops at t = 0.01 (2 steps)"),
        "{stderr}"
    );
    let s = read_json(dir.join("summary.json"));
    assert_eq!(s["t_final"], serde_json::json!(0.012));
    assert_eq!(s["horizon"], serde_json::json!(0.01));
    assert!(String::from_utf8_lossy(&r.stdout).contains("2 steps to T = 0.01"));
    let r = backstep(&["simulate", "--t-final", "0.01", "--out", o]);
    assert!(!String::from_utf8_lossy(&r.stderr).contains("warning"));
}

/// `--save-every K` keeps every K-th sample and the last in both files; long runs get a stride
/// by default that keeps the files small, and saving more than that is warned about.
#[test]
fn outputs_keep_every_kth_sample() {
    let dir = scratch("save-every");
    let o = dir.to_str().unwrap();
    assert_ok(&backstep(&["simulate", "--save-every", "300", "--out", o]));
    let s = read_json(dir.join("summary.json"));
    let t: Vec<f64> = serde_json::from_value(s["t"].clone()).unwrap();
    assert_eq!(s["save_every"], 300);
    assert_eq!(t.len(), 8, "samples 0, 300, …, 1800 and the last, 2000");
    assert_eq!((t[1], *t.last().unwrap()), (1.5, 10.0));
    assert_eq!(s["u"].as_array().unwrap().len(), 8);
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    assert_eq!(csv.lines().count(), 9);
    let r = backstep(&["simulate", "--save-every", "0", "--out", o]);
    assert_eq!(r.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&r.stderr).contains("save_every must be at least 1"));
    // 200 001 samples: every third one by default (at most 100 000); all with a warning.
    let long = [
        "simulate",
        "--controller",
        "exact",
        "--dt",
        "5e-5",
        "--out",
        o,
    ];
    assert_ok(&backstep(&long));
    assert_eq!(read_json(dir.join("summary.json"))["save_every"], 3);
    let mut all = long.to_vec();
    all.extend(["--save-every", "1"]);
    let r = backstep(&all);
    assert_ok(&r);
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(
        stderr.contains("saving 200001 of the 200001 samples writes about"),
        "{stderr}"
    );
}

const TRAFFIC: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../experiments/traffic-arz.toml"
);

/// `simulate --plant nonlinear` writes the deviation, the outlet flow and the fields in
/// physical units; `linearize` writes an experiment file with the same linear plant.
#[test]
fn the_nonlinear_road_writes_physical_outputs_and_its_linearisation() {
    let dir = scratch("traffic");
    let out = backstep(&[
        "simulate",
        "--config",
        TRAFFIC,
        "--controller",
        "exact",
        "--plant",
        "nonlinear",
        "--t-final",
        "20",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_ok(&out);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("nonlinear arz plant, 200 cells: deviation"),
        "{stdout}"
    );
    let summary = read_json(dir.join("summary.json"));
    assert_eq!(summary["plant"], "nonlinear");
    assert_eq!(summary["deviation"].as_array().unwrap().len(), 81);
    let trajectory = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    assert!(trajectory
        .lines()
        .next()
        .unwrap()
        .ends_with(",deviation,actuation"));
    let fields = std::fs::read_to_string(dir.join("fields.csv")).unwrap();
    let mut lines = fields.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t_s,x_m,density_veh_per_km,speed_km_per_h,density_veh_per_km_eq,speed_km_per_h_eq"
    );
    // The first row: the benchmark's wave near x = 0 at about 120 veh/km and 36 km/h.
    let row: Vec<f64> = lines
        .next()
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    assert!(
        (row[2] - 120.0).abs() < 1.0 && (row[3] - 36.0).abs() < 0.5,
        "{row:?}"
    );
    let file = dir.join("linear.toml");
    assert_ok(&backstep(&[
        "linearize",
        "--model",
        "arz",
        "--out",
        file.to_str().unwrap(),
    ]));
    let text = std::fs::read_to_string(&file).unwrap();
    assert!(
        text.contains("lambda = 0.02") && text.contains("q = -2.0"),
        "{text}"
    );
    assert!(!text.contains("\n[model"), "{text}");
    // The written file runs as a linear experiment.
    assert_ok(&backstep(&[
        "simulate",
        "--config",
        file.to_str().unwrap(),
        "--controller",
        "exact",
        "--t-final",
        "5",
        "--out",
        dir.join("linear").to_str().unwrap(),
    ]));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn nonlinear_runs_refuse_what_does_not_fit() {
    assert_fails_with(
        &["simulate", "--plant", "nonlinear", "--t-final", "0.1"],
        "[model]",
    );
    assert_fails_with(
        &[
            "simulate",
            "--config",
            TRAFFIC,
            "--plant",
            "nonlinear",
            "--amplitude",
            "0.5",
        ],
        "jam density",
    );
    assert_fails_with(
        &["simulate", "--config", TRAFFIC, "--lambda", "2"],
        "linearisation",
    );
    assert_fails_with(
        &["linearize", "--config", "no/such.toml"],
        "cannot read config",
    );
}

/// `actuation = "equilibrium"` is the open loop: refused with a closed-loop controller, with
/// the advice to run the open loop, and that advice works.
#[test]
fn the_equilibrium_actuation_runs_as_the_open_loop() {
    let dir = scratch("equilibrium");
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("equilibrium.toml");
    std::fs::write(
        &config,
        "[sim]\nn = 50\ndt = 0.25\nt_final = 5.0\n[model]\nkind = \"arz\"\nactuation = \"equilibrium\"\n",
    )
    .unwrap();
    let args = |controller: &'static str, out: &str| {
        [
            "simulate",
            "--config",
            config.to_str().unwrap(),
            "--plant",
            "nonlinear",
            "--controller",
            controller,
            "--out",
            out,
        ]
        .map(str::to_string)
    };
    let out = dir.join("out").display().to_string();
    let refused = backstep(&args("exact", &out));
    assert!(!refused.status.success());
    let text = String::from_utf8_lossy(&refused.stderr);
    assert!(
        text.contains("run --controller open-loop instead"),
        "{text}"
    );
    assert_ok(&backstep(&args("open-loop", &out)));
}

/// A plant whose canonical form lies outside the bounds of the adaptive output-feedback
/// estimates is warned of (the state-feedback adaptive law says the same of m).
#[test]
fn adaptive_output_feedback_warns_of_a_plant_outside_its_bounds() {
    let dir = scratch("aof-outside");
    let out = dir.display().to_string();
    let base = [
        "simulate",
        "--controller",
        "adaptive-output-feedback",
        "--t-final",
        "0.1",
        "--out",
        &out,
    ];
    let run = |m: &str| {
        let mut args = base.to_vec();
        args.extend(["--m", m]);
        let o = backstep(&args);
        assert_ok(&o);
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    // m4 = 6 gives ρ = e⁶ beyond e^{m̄4/μ} = e⁴.
    assert!(run("0,0,0,6").contains("the estimates cannot reach them"));
    assert!(!run("0.4,0.6,1,0.8").contains("warning"));
}
