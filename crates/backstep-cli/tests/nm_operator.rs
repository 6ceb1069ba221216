//! The n + m gain operator from the command line: `kernel --source neural`, `simulate --gains
//! neural`, `table`, and with training built in, `dataset` and `train` on a `[family]` file.

mod common;

use common::{assert_ok, backstep, scratch};

fn repo(path: &str) -> String {
    format!("{}/../../{path}", env!("CARGO_MANIFEST_DIR"))
}

fn json(bytes: &[u8]) -> serde_json::Value {
    serde_json::from_slice(bytes).unwrap()
}

/// All gain values of `backstep kernel`'s JSON, K rows then L rows.
fn gains(v: &serde_json::Value) -> Vec<f64> {
    ["k_row", "l_row"]
        .iter()
        .flat_map(|k| v[k].as_array().unwrap().iter())
        .flat_map(|row| row.as_array().unwrap().iter())
        .flat_map(|g| g.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
        .collect()
}

fn relative(a: &[f64], b: &[f64]) -> f64 {
    let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    let s: f64 = b.iter().map(|y| y * y).sum();
    (d / s).sqrt()
}

fn one_line_error(out: &std::process::Output) -> String {
    assert!(!out.status.success(), "succeeded");
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.starts_with("error: "), "{err}");
    err
}

#[test]
fn neural_gains_of_the_family_file_are_the_solvers_to_its_accuracy() {
    let file = repo("experiments/nm-family.toml");
    let out = backstep(&[
        "kernel", "--config", &file, "--n", "128", "--source", "neural",
    ]);
    assert_ok(&out);
    let neural = json(&out.stdout);
    assert_eq!(neural["source"], "neural");
    assert!(neural["model"].as_str().unwrap().contains("nm-deeponet"));
    assert_eq!(neural["theta"].as_array().unwrap().len(), 16);
    let out = backstep(&["kernel", "--config", &file, "--n", "128"]);
    assert_ok(&out);
    let e = relative(&gains(&neural), &gains(&json(&out.stdout)));
    // The bundled model's p95 on fresh members is 6.5e-3 (its accuracy.json).
    assert!(e > 1e-7 && e < 6.5e-3, "relative gains error {e:e}");
}

#[test]
fn simulate_with_operator_gains_converges_like_the_solvers() {
    let file = repo("experiments/nm-family.toml");
    let mut norms = Vec::new();
    for gains in ["numerical", "neural"] {
        let dir = scratch(&format!("nm-op-sim-{gains}"));
        let out = backstep(&[
            "simulate",
            "--controller",
            "exact",
            "--config",
            &file,
            "--gains",
            gains,
            "--n",
            "64",
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert_ok(&out);
        let s = json(&std::fs::read(dir.join("summary.json")).unwrap());
        assert_eq!(s["gains"], gains);
        if gains == "neural" {
            assert!(
                s["guard"]["gains_error"].as_f64().unwrap() < 6.5e-3,
                "{}",
                s["guard"]
            );
            assert_eq!(s["guard"]["guarded"], true);
        }
        let norm: Vec<f64> = s["norm"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert!(norm.last().unwrap() / norm[0] < 1e-4, "{gains}: {norm:?}");
        norms.push(*norm.last().unwrap());
    }
    // Both reach the level of the scheme's own residue at T.
    assert!(norms[1] < 10.0 * norms[0] + 1e-6, "{norms:?}");
}

#[test]
fn the_table_writes_its_files_and_speeds_up_at_fine_grids() {
    let dir = scratch("nm-op-table");
    let out = backstep(&[
        "table",
        "--config",
        &repo("experiments/nm-family.toml"),
        "--n",
        "64,256",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_ok(&out);
    let t = json(&std::fs::read(dir.join("table.json")).unwrap());
    let rows = t["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for r in rows {
        assert!(r["speedup"].as_f64().unwrap() > 1.0, "{r}");
        assert!(r["gains_error"].as_f64().unwrap() < 6.5e-3, "{r}");
    }
    let lp = &t["closed_loop"][0];
    assert!(lp["final_norm_operator"].as_f64().unwrap() < 1e-4, "{lp}");
    for f in [
        "table.md",
        "closed_loop_norm.png",
        "closed_loop_control.svg",
    ] {
        assert!(dir.join(f).is_file(), "{f}");
    }
}

#[test]
fn bad_family_input_is_one_line() {
    let dir = scratch("nm-op-bad");
    std::fs::create_dir_all(&*dir).unwrap();
    let family = std::fs::read_to_string(repo("experiments/nm-family.toml")).unwrap();
    let write = |name: &str, text: String| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let outside = write(
        "outside.toml",
        family.replace(
            "# theta = [1.0, ...]",
            &format!("theta = [{}3.0]", "1.0, ".repeat(15)),
        ),
    );
    let err = one_line_error(&backstep(&[
        "kernel", "--config", &outside, "--source", "neural",
    ]));
    assert!(err.contains("box") || err.contains("outside"), "{err}");
    let inverted = write("inverted.toml", family.replace("high = 2.0", "high = -1.0"));
    one_line_error(&backstep(&[
        "kernel", "--config", &inverted, "--source", "neural",
    ]));
    let other = write(
        "other.toml",
        family.replace("mu = [1.5, 0.7]", "mu = [1.6, 0.7]"),
    );
    let err = one_line_error(&backstep(&[
        "kernel", "--config", &other, "--source", "neural",
    ]));
    assert!(err.contains("family") || err.contains("system"), "{err}");
    // A 2×2 model for an n + m family, and the n + m model for the 2×2 plant.
    one_line_error(&backstep(&[
        "kernel",
        "--config",
        &repo("experiments/nm-family.toml"),
        "--source",
        "neural",
        "--model",
        &repo("models/deeponet"),
    ]));
    one_line_error(&backstep(&[
        "simulate",
        "--controller",
        "exact",
        "--gains",
        "neural",
        "--out",
        dir.join("two").to_str().unwrap(),
    ]));
}

/// `dataset` and `train` on a family file: sharded data merge to the whole set's bytes, and a
/// small model trains, loads and answers `kernel --source neural`.
#[cfg(feature = "train")]
#[test]
fn a_small_family_trains_from_merged_shards() {
    let dir = scratch("nm-op-train");
    std::fs::create_dir_all(&*dir).unwrap();
    let family = std::fs::read_to_string(repo("experiments/nm-family.toml"))
        .unwrap()
        .replace("epochs = 2000", "epochs = 20")
        .replace("modes = 48", "modes = 8");
    let file = dir.join("family.toml");
    std::fs::write(&file, family).unwrap();
    let file = file.to_str().unwrap();
    let path = |name: &str| dir.join(name).to_str().unwrap().to_string();
    let data = ["dataset", "--config", file, "--n", "32", "--samples", "40"];
    assert_ok(&backstep(
        &[&data[..], &["--out", &path("whole.safetensors")]].concat(),
    ));
    for s in ["0/2", "1/2"] {
        let name = path(&format!("shard{}.safetensors", &s[..1]));
        assert_ok(&backstep(
            &[&data[..], &["--shard", s, "--out", &name]].concat(),
        ));
    }
    assert_ok(&backstep(&[
        "dataset",
        "merge",
        "--out",
        &path("merged.safetensors"),
        &path("shard1.safetensors"),
        &path("shard0.safetensors"),
    ]));
    assert_eq!(
        std::fs::read(dir.join("whole.safetensors")).unwrap(),
        std::fs::read(dir.join("merged.safetensors")).unwrap()
    );
    assert_ok(&backstep(&[
        "train",
        "--config",
        file,
        "--data",
        &path("merged.safetensors"),
        "--out",
        &path("model"),
    ]));
    for f in [
        "config.json",
        "model.safetensors",
        "accuracy.json",
        "loss_curve.csv",
    ] {
        assert!(dir.join("model").join(f).is_file(), "{f}");
    }
    let out = backstep(&[
        "kernel",
        "--config",
        file,
        "--n",
        "32",
        "--source",
        "neural",
        "--model",
        &path("model"),
    ]);
    assert_ok(&out);
    assert!(gains(&json(&out.stdout)).iter().all(|g| g.is_finite()));
}
