//! `backstep kernel` and `backstep simulate` on n + m experiment files (`[system]`).

use std::process::Command;

fn repo(path: &str) -> String {
    format!("{}/../../{path}", env!("CARGO_MANIFEST_DIR"))
}

fn backstep(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_backstep"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text).unwrap()
}

fn numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn the_paper_plant_written_as_a_system_gives_the_two_by_two_gains() {
    let (ok, nm, err) = backstep(&[
        "kernel",
        "--config",
        &repo("experiments/nm-paper.toml"),
        "--n",
        "100",
    ]);
    assert!(ok, "{err}");
    let (ok, two, err) = backstep(&["kernel", "--n", "100"]);
    assert!(ok, "{err}");
    let (nm, two) = (json(&nm), json(&two));
    assert_eq!(nm["n"], 100);
    assert_eq!(
        (nm["states_right"].as_u64(), nm["states_left"].as_u64()),
        (Some(1), Some(1))
    );
    let k = numbers(&nm["k_row"][0][0]);
    let l = numbers(&nm["l_row"][0][0]);
    let (alpha, beta) = (numbers(&two["alpha_row"]), numbers(&two["beta_row"]));
    let d = (k.iter().zip(&alpha).chain(l.iter().zip(&beta)))
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    // Both solvers are second order; at N = 100 they differ by 6.2e-7.
    assert!(d < 2e-6, "largest difference {d}");
}

#[test]
fn exact_feedback_of_a_two_plus_two_system_converges_by_t_f() {
    let dir = std::env::temp_dir().join(format!("backstep-nm-cli-{}", std::process::id()));
    let (ok, _, err) = backstep(&[
        "simulate",
        "--controller",
        "exact",
        "--config",
        &repo("experiments/nm-2plus2.toml"),
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let summary = json(&std::fs::read_to_string(dir.join("summary.json")).unwrap());
    let norm = numbers(&summary["norm"]);
    let t_f = summary["t_F"].as_f64().unwrap();
    assert!((t_f - (1.0 + 1.0 / 1.5 + 1.0 / 0.7)).abs() < 1e-12);
    let converged = summary["convergence_time"].as_f64().unwrap();
    assert!(converged <= t_f, "{converged} > {t_f}");
    assert!(norm.last().unwrap() / norm[0] < 1e-5, "{norm:?}");
    assert_eq!(summary["U"][0].as_array().unwrap().len(), 2);
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    assert!(csv.starts_with("t,norm,U1,U2\n"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn n_plus_m_files_refuse_what_they_do_not_read_in_one_line() {
    let file = repo("experiments/nm-2plus2.toml");
    for args in [
        vec!["kernel", "--config", &file, "--m", "1,2,3,4"],
        vec!["kernel", "--config", &file, "--observer", "collocated"],
        vec!["simulate", "--controller", "adaptive", "--config", &file],
        vec!["kernel", "--config", &file, "--n", "1"],
    ] {
        let (ok, _, err) = backstep(&args);
        assert!(!ok, "{args:?} succeeded");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.starts_with("error: "), "{err}");
    }
    let dir = std::env::temp_dir().join(format!("backstep-nm-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (text, needle) in [
        (
            "[system]\nlambda = [1.0]\nmu = [1.0, 2.0]\n",
            "strictly decreasing",
        ),
        ("[system]\nlambda = [-1.0]\nmu = [1.0]\n", "lambda[1]"),
        (
            "[system]\nlambda = [1.0]\nmu = [1.0]\nq0 = [[1.0, 2.0]]\n",
            "q0 must be 1×1",
        ),
        (
            "[system]\nlambda = [1.0]\nmu = [1.0]\n[sim]\nn = 4\n",
            "holds only the [system], [family] and [train] tables, not [sim]",
        ),
        (
            "[system]\nlambda = [1.0]\nmu = [1.0]\nsigma_pq = [[1.0]]\n",
            "sigma_pq",
        ),
    ] {
        let path = dir.join("bad.toml");
        std::fs::write(&path, text).unwrap();
        let (ok, _, err) = backstep(&["kernel", "--config", path.to_str().unwrap()]);
        assert!(!ok && err.contains(needle), "{text}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn plots_of_a_two_plus_two_run_are_written_and_listed() {
    let dir = std::env::temp_dir().join(format!("backstep-nm-plots-{}", std::process::id()));
    let (ok, _, err) = backstep(&[
        "simulate",
        "--controller",
        "exact",
        "--config",
        &repo("experiments/nm-2plus2.toml"),
        "--plots",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let manifest = json(&std::fs::read_to_string(dir.join("manifest.json")).unwrap());
    let listed: Vec<&str> = manifest["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect();
    for stem in ["u1", "u2", "v1", "v2", "control", "norm"] {
        let png = std::fs::read(dir.join(format!("{stem}.png"))).unwrap();
        assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "{stem}.png");
        assert!(png.len() > 10_000, "{stem}.png: {} bytes", png.len());
        let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
        assert!(svg.contains("<svg") && svg.len() > 10_000, "{stem}.svg");
        for file in [format!("{stem}.png"), format!("{stem}.svg")] {
            assert!(listed.contains(&file.as_str()), "{file} not in {listed:?}");
        }
    }
    // The heat maps hold about 200 snapshots (time rows) of the 101 grid points.
    let cells = std::fs::read_to_string(dir.join("v1.svg"))
        .unwrap()
        .matches("<rect")
        .count();
    assert!(cells > 150 * 101, "{cells} cells");
    // t_F and the convergence time are marked in the norm's legend.
    let norm = std::fs::read_to_string(dir.join("norm.svg")).unwrap();
    assert!(norm.contains("t_F = 3.095"), "no t_F label");
    assert!(norm.contains("converged"), "no convergence label");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn minimum_time_and_output_feedback_runs_of_a_one_plus_three_system() {
    let file = repo("experiments/nm-1plus3.toml");
    let run = |controller: &str| {
        let dir =
            std::env::temp_dir().join(format!("backstep-nm-{controller}-{}", std::process::id()));
        let (ok, _, err) = backstep(&[
            "simulate",
            "--controller",
            controller,
            "--config",
            &file,
            "--t-final",
            "8",
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert!(ok, "{err}");
        let summary = json(&std::fs::read_to_string(dir.join("summary.json")).unwrap());
        std::fs::remove_dir_all(&dir).unwrap();
        summary
    };
    let (exact, fast, observed) = (run("exact"), run("minimum-time"), run("output-feedback"));
    let t_f = exact["t_F"].as_f64().unwrap();
    // max 1/λ + 1/μ_m = 1/1.3 + 1/0.6.
    let t_min = 1.0 / 1.3 + 1.0 / 0.6;
    let converged = |s: &serde_json::Value| s["convergence_time"].as_f64().unwrap();
    assert!(converged(&fast) < t_min + 0.3, "{}", converged(&fast));
    assert!(converged(&exact) > t_min + 0.5 && converged(&exact) <= t_f);
    assert!(converged(&observed) <= 2.0 * t_f);
    let error = numbers(&observed["estimation_error"]);
    assert_eq!(error.len(), numbers(&observed["t"]).len());
    assert!(
        error[0] > 0.1 && *error.last().unwrap() < 1e-4 * error[0],
        "{error:?}"
    );
    assert!(exact.get("estimation_error").is_none());
}

#[test]
fn observer_gains_of_an_n_plus_m_system() {
    let file = repo("experiments/nm-2plus2.toml");
    let (ok, out, err) = backstep(&[
        "kernel",
        "--config",
        &file,
        "--observer",
        "anti-collocated",
        "--n",
        "32",
    ]);
    assert!(ok, "{err}");
    let report = json(&out);
    assert_eq!(report["p_plus"].as_array().unwrap().len(), 2);
    assert_eq!(numbers(&report["p_minus"][1][0]).len(), 33);
    let (ok, _, err) = backstep(&["kernel", "--config", &file, "--observer", "collocated"]);
    assert!(
        !ok && err.contains("anti-collocated observer only"),
        "{err}"
    );
}

/// `--design minimum-time` prints the kernels of the minimum-time target (those its
/// controller applies), which differ from the classical ones in the entries L_ij, j < i.
#[test]
fn kernels_of_the_minimum_time_design() {
    use backstep_nm::{Design, KernelSolver, System};
    let file = repo("experiments/nm-1plus3.toml");
    let run = |design: &str| {
        let (ok, out, err) =
            backstep(&["kernel", "--config", &file, "--n", "40", "--design", design]);
        assert!(ok, "{err}");
        json(&out)
    };
    let (classical, minimum) = (run("classical"), run("minimum-time"));
    assert_eq!(minimum["design"], "minimum-time");
    assert_eq!(classical["design"], "classical");
    let system = System::from_toml(&std::fs::read_to_string(&file).unwrap()).unwrap();
    let want = KernelSolver::new(&system, 40)
        .unwrap()
        .with_design(Design::MinimumTime)
        .solve()
        .unwrap();
    let m = system.m();
    for i in 0..m {
        for j in 0..m {
            let got = numbers(&minimum["l_row"][i][j]);
            let d = got
                .iter()
                .zip(want.l_row(i, j))
                .map(|(a, b)| (a - b).abs() / b.abs().max(1.0))
                .fold(0.0, f64::max);
            assert!(d < 1e-14, "L_{i}{j}: {d}");
        }
    }
    // The entry L_21 (marched from x = 1) changes with the design.
    let (c, t) = (
        numbers(&classical["l_row"][1][0]),
        numbers(&minimum["l_row"][1][0]),
    );
    let change = c
        .iter()
        .zip(&t)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(change > 1e-3, "L_21 moved by {change}");
    let (ok, _, err) = backstep(&[
        "kernel",
        "--config",
        &file,
        "--observer",
        "anti-collocated",
        "--design",
        "minimum-time",
    ]);
    assert!(!ok && err.contains("no --design with --observer"), "{err}");
}
