//! Bad input never panics, hangs or writes a half file: every case below ends within seconds
//! with one line `error: …` on stderr and a non-zero status (1 for a failure, 2 for a command
//! line that does not parse). The README lists the same table.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Longest time a case may take.
const LIMIT: Duration = Duration::from_secs(30);

struct Case {
    args: Vec<String>,
    /// Expected exit status.
    status: i32,
    /// Text the error line must contain.
    needle: &'static str,
}

fn case(args: &[&str], status: i32, needle: &'static str) -> Case {
    Case {
        args: args.iter().map(|s| s.to_string()).collect(),
        status,
        needle,
    }
}

/// Run the binary with a time limit; (status, stdout, stderr).
fn run_limited(args: &[String]) -> (Option<i32>, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_backstep"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("binary runs");
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if start.elapsed() > LIMIT {
            child.kill().unwrap();
            panic!("{args:?} ran longer than {LIMIT:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> String {
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p.display().to_string()
}

/// A copy of the bundled model folder with one file replaced (or removed).
fn broken_model(dir: &Path, name: &str, file: &str, bytes: Option<&[u8]>) -> String {
    let bundled = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/deeponet");
    let m = dir.join(name);
    std::fs::create_dir_all(&m).unwrap();
    for f in [
        "config.json",
        "model.safetensors",
        "head.safetensors",
        "accuracy.json",
    ] {
        std::fs::copy(bundled.join(f), m.join(f)).unwrap();
    }
    match bytes {
        Some(b) => std::fs::write(m.join(file), b).unwrap(),
        None => std::fs::remove_file(m.join(file)).unwrap(),
    }
    m.display().to_string()
}

#[test]
fn every_bad_input_gets_one_error_line_and_a_non_zero_status() {
    let dir: PathBuf =
        std::env::temp_dir().join(format!("backstep-bad-input-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("out").display().to_string();
    let o = out.as_str();
    let typo = write(&dir, "typo.toml", b"[sim]\nn = 50\nt_finl = 3.0\n");
    let huge_lambda = write(
        &dir,
        "huge-lambda.toml",
        b"[sim.plant]\nlambda = \"1e300*(1+x)\"\nmu = 1\nq = 1\nm = [0.4, 0.6, 1, 0.8]\n",
    );
    let bundled_config = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/deeponet/config.json"),
    )
    .unwrap();
    let mut boxed: serde_json::Value = serde_json::from_str(&bundled_config).unwrap();
    boxed["m_bar"] = serde_json::json!([40.0, 40.0, 40.0, 40.0]);
    let edited_box = broken_model(
        &dir,
        "edited-box",
        "config.json",
        Some(boxed.to_string().as_bytes()),
    );
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
    let control_kernel = models.join("deeponet-control-kernel").display().to_string();
    let channel = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../experiments/channel-saint-venant.toml")
        .display()
        .to_string();
    let shard = write(&dir, "shard.safetensors", b"not read");
    let wide_box = write(
        &dir,
        "wide.toml",
        b"[adaptive]\nm_bar = [8.0, 8.0, 8.0, 8.0]\n",
    );
    let guard_typo = write(&dir, "guard.toml", b"[guard]\nevry = 2\n");
    let three = write(&dir, "three.toml", b"[sim.plant]\nm = [0.4, 0.6, 1.0]\n");
    let syntax = write(&dir, "syntax.toml", b"[sim\nn = 50\n");
    let wrong_type = write(&dir, "type.toml", b"[sim]\ndt = \"fast\"\n");
    let nan_toml = write(&dir, "nan.toml", b"[sim]\ndt = nan\n");
    let bound = write(
        &dir,
        "bound.toml",
        b"[adaptive]\nm_hat0 = [5.0, 0.4, 0.4, 0.4]\n",
    );
    let empty_data = write(&dir, "empty.safetensors", b"");
    let garbage_data = write(&dir, "garbage.safetensors", &[0xff; 64]);
    let weights = std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/deeponet/model.safetensors"),
    )
    .unwrap();
    let no_config = broken_model(&dir, "no-config", "config.json", None);
    let bad_config = broken_model(&dir, "bad-config", "config.json", Some(b"{\"format\": 3"));
    let truncated = broken_model(
        &dir,
        "truncated",
        "model.safetensors",
        Some(&weights[..weights.len() / 2]),
    );
    let existing_model = broken_model(&dir, "existing", "model.safetensors", Some(&weights));
    let train_toml = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../experiments/train.toml")
        .display()
        .to_string();
    let tc = train_toml.as_str();
    let train_missing = if cfg!(feature = "train") {
        "nonexistent.safetensors"
    } else {
        "--features train"
    };
    let train_empty = if cfg!(feature = "train") {
        "empty.safetensors"
    } else {
        "--features train"
    };

    let config_json = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../models/deeponet/config.json")
        .display()
        .to_string();
    let a_file = write(&dir, "a-file", b"not a folder");
    let singular = write(
        &dir,
        "singular.toml",
        b"[sim.plant]\nlambda = 1.0\nmu = 1.0\nq = 1.0\nm = [\"1/abs(x-0.123456)\", 0.0, 1.0, 0.0]\n",
    );
    let slow = write(
        &dir,
        "slow.toml",
        b"[sim.plant]\nlambda = \"1e-300*(1+x)\"\nmu = 1.0\nq = 1.0\nm = [0.4, 0.6, 1.0, 0.8]\n",
    );
    let cases = [
        // the operator outside its box, anywhere
        case(
            &["kernel", "--source", "neural", "--m", "6,6,6,6"],
            1,
            "outside the box",
        ),
        case(
            &[
                "kernel",
                "--observer",
                "collocated",
                "--source",
                "neural",
                "--m",
                "6,6,6,6",
            ],
            1,
            "outside the box",
        ),
        case(
            &["kernel", "--allow-extrapolation"],
            1,
            "only read with --source neural",
        ),
        // silent rounding, impossible settings
        case(
            &["table", "--dx", "0.021", "--out", o],
            1,
            "1/dx = 47.6190 is not a whole number of intervals",
        ),
        case(
            &["simulate", "--max-steps", "0", "--out", o],
            1,
            "max_steps = 0",
        ),
        case(
            &[
                "simulate",
                "--controller",
                "output-feedback",
                "--seed",
                "-1",
                "--out",
                o,
            ],
            2,
            "invalid value '-1'",
        ),
        case(
            &["simulate", "--bogus"],
            2,
            "see `backstep simulate --help`",
        ),
        case(
            &["dataset", "merge", "--bogus"],
            2,
            "see `backstep dataset merge --help`",
        ),
        case(
            &["simulate", "--n", "2", "--out", o],
            1,
            "at least 4 intervals",
        ),
        // files and folders
        case(
            &[
                "simulate",
                "--controller",
                "adaptive-neural",
                "--model",
                &config_json,
                "--out",
                o,
            ],
            1,
            "is a file: use",
        ),
        case(
            &["simulate", "--out", &a_file],
            1,
            "is a file, not a folder",
        ),
        case(&["table", "--out", &a_file], 1, "is a file, not a folder"),
        // singularities between the check points
        case(
            &["kernel", "--config", &singular],
            1,
            "invalid coefficient m1 = \"1/abs(x-0.123456)\": it has a singularity near x = 0.123456",
        ),
        case(
            &["simulate", "--config", &singular, "--controller", "exact", "--out", o],
            1,
            "singularity near x = 0.123456",
        ),
        case(
            &["kernel", "--config", &slow],
            1,
            "the speeds must be within a factor 1e8 of each other",
        ),
        // memory
        case(
            &[
                "dataset",
                "--samples",
                "1000000000",
                "--n",
                "50",
                "--out",
                o,
            ],
            1,
            "need 21.2 TB of memory",
        ),
        // kernel
        case(&["kernel", "--mu", "0"], 1, "mu = 0"),
        case(&["kernel", "--lambda", "-1"], 1, "lambda = -1"),
        case(&["kernel", "--m", "nan,1,1,1"], 1, "m1 = NaN"),
        case(&["kernel", "--m", "inf,0,0,0"], 1, "m1 = inf"),
        case(&["kernel", "--q", "-inf"], 1, "q = -inf"),
        case(&["kernel", "--m", "1,2,3"], 1, "exactly four values"),
        case(&["kernel", "--n", "0"], 1, "n = 0"),
        case(&["kernel", "--n", "1"], 1, "n = 1"),
        case(&["kernel", "--n", "1000000"], 1, "N ≤ 100000"),
        case(&["kernel", "--n", "50000", "--full"], 1, "N ≤ 23168"),
        case(&["kernel", "--n", "-5"], 2, "invalid value '-5'"),
        case(&["kernel", "--n", "fifty"], 2, "invalid value 'fifty'"),
        case(&["kernel", "--bogus"], 2, "unexpected argument '--bogus'"),
        case(
            &["kernel", "--m", "1e6,0,1e6,0"],
            1,
            "beyond the largest grid N = 100000",
        ),
        case(&["kernel", "--m", "2e3,0,2e3,0"], 1, "use N ≥"),
        case(
            &["kernel", "--source", "neural", "--n", "30000"],
            1,
            "use N ≤ 23168 with the operator, or the numerical solver (--source numerical)",
        ),
        case(&["kernel", "--q", "1e300"], 1, "q λ m3"),
        case(
            &["kernel", "--model", "x"],
            1,
            "only read with --source neural",
        ),
        case(
            &["kernel", "--source", "neural", "--model", "/nonexistent"],
            1,
            "not found",
        ),
        case(
            &["kernel", "--source", "neural", "--lambda", "2"],
            1,
            "lambda",
        ),
        case(
            &["kernel", "--source", "neural", "--model", &no_config],
            1,
            "config.json",
        ),
        case(
            &["kernel", "--source", "neural", "--model", &bad_config],
            1,
            "config.json",
        ),
        case(
            &["kernel", "--source", "neural", "--model", &truncated],
            1,
            "model.safetensors",
        ),
        // simulate
        case(&["simulate", "--dt", "0", "--out", o], 1, "dt = 0"),
        case(
            &["simulate", "--dt", "-0.005", "--out", o],
            1,
            "dt = -0.005",
        ),
        case(
            &["simulate", "--t-final", "0", "--out", o],
            1,
            "t_final = 0",
        ),
        case(
            &["simulate", "--t-final", "nan", "--out", o],
            1,
            "t_final = NaN",
        ),
        case(
            &["simulate", "--t-final", "1e30", "--out", o],
            1,
            "max_steps",
        ),
        case(&["simulate", "--dt", "1e-9", "--out", o], 1, "max_steps"),
        case(
            &["simulate", "--n", "100000000", "--out", o],
            1,
            "N ≤ 100000",
        ),
        case(&["simulate", "--n", "0", "--out", o], 1, "n = 0"),
        case(
            &["simulate", "--m", "1,1,1", "--out", o],
            1,
            "exactly four values",
        ),
        case(&["simulate", "--mu", "-1", "--out", o], 1, "mu = -1"),
        case(
            &["simulate", "--scheme", "upwind", "--dt", "0.05", "--out", o],
            1,
            "CFL",
        ),
        case(&["simulate", "--scheme", "spectral"], 2, "spectral"),
        // observers
        case(
            &["kernel", "--observer", "sideways"],
            2,
            "unknown sensor 'sideways'",
        ),
        case(
            &["kernel", "--observer", "collocated", "--full"],
            1,
            "no --full",
        ),
        case(
            &[
                "kernel",
                "--observer",
                "anti-collocated",
                "--m",
                "1e6,0,1e6,0",
            ],
            1,
            "observer kernels for the anti-collocated sensor",
        ),
        case(
            &[
                "simulate",
                "--controller",
                "output-feedback",
                "--sensor",
                "middle",
                "--out",
                o,
            ],
            2,
            "unknown sensor 'middle'",
        ),
        case(
            &[
                "simulate",
                "--controller",
                "output-feedback",
                "--sensor-noise",
                "-0.1",
                "--out",
                o,
            ],
            1,
            "observer.noise = -0.1",
        ),
        case(
            &[
                "simulate",
                "--controller",
                "output-feedback",
                "--sensor-noise",
                "nan",
                "--out",
                o,
            ],
            1,
            "observer.noise = NaN",
        ),
        case(
            &["simulate", "--sensor", "collocated", "--out", o],
            1,
            "--sensor is only read by --controller output-feedback",
        ),
        case(
            &[
                "simulate",
                "--controller",
                "exact",
                "--model",
                "x",
                "--out",
                o,
            ],
            1,
            "only read by",
        ),
        case(
            &["simulate", "--config", "/nonexistent.toml", "--out", o],
            1,
            "cannot read config",
        ),
        case(
            &["simulate", "--config", &typo, "--out", o],
            1,
            ":3:1: unknown field `t_finl`",
        ),
        case(
            &["simulate", "--config", &three, "--out", o],
            1,
            ":2:5: invalid length 3",
        ),
        case(&["simulate", "--config", &syntax, "--out", o], 1, ":1:"),
        case(
            &["simulate", "--config", &wrong_type, "--out", o],
            1,
            "dt = \"fast\"",
        ),
        case(
            &["simulate", "--config", &nan_toml, "--out", o],
            1,
            "dt = NaN",
        ),
        case(
            &["simulate", "--config", &bound, "--out", o],
            1,
            "m_hat0[1]",
        ),
        case(
            &[
                "simulate",
                "--controller",
                "adaptive-neural",
                "--model",
                &truncated,
                "--out",
                o,
            ],
            1,
            "model.safetensors",
        ),
        // dataset
        case(&["dataset", "--samples", "0", "--out", o], 1, "samples"),
        case(&["dataset", "--n", "1", "--out", o], 1, "n"),
        case(&["dataset", "--n", "1000000", "--out", o], 1, "N ≤"),
        case(&["dataset", "--m-bar", "0", "--out", o], 1, "m_bar"),
        case(&["dataset", "--m-bar", "nan", "--out", o], 1, "m_bar"),
        case(&["dataset", "--mu", "0", "--out", o], 1, "mu = 0"),
        // train
        case(
            &[
                "train",
                "--data",
                "/nonexistent.safetensors",
                "--config",
                tc,
                "--out",
                o,
            ],
            1,
            train_missing,
        ),
        case(
            &["train", "--data", &empty_data, "--config", tc, "--out", o],
            1,
            train_empty,
        ),
        case(
            &[
                "train",
                "--data",
                &empty_data,
                "--config",
                &typo,
                "--out",
                o,
            ],
            1,
            if cfg!(feature = "train") {
                "typo.toml: 1:2: unknown field `sim`"
            } else {
                "--features train"
            },
        ),
        case(
            &["train", "--data", &garbage_data, "--out", &existing_model],
            1,
            "--force",
        ),
        // the guard of adaptive-neural
        case(
            &[
                "simulate",
                "--controller",
                "adaptive-neural",
                "--config",
                &wide_box,
                "--out",
                o,
            ],
            1,
            "--allow-extrapolation",
        ),
        case(
            &["simulate", "--config", &guard_typo, "--out", o],
            1,
            "unknown field `evry`",
        ),
        case(
            &["simulate", "--no-guard", "--out", o],
            1,
            "--no-guard is only read by --controller adaptive-neural",
        ),
        case(
            &[
                "simulate",
                "--controller",
                "adaptive-neural",
                "--guard-n-coarse",
                "33",
                "--out",
                o,
            ],
            1,
            "guard.n_coarse = 33",
        ),
        case(
            &[
                "simulate",
                "--controller",
                "adaptive-neural",
                "--guard-tolerance",
                "0",
                "--out",
                o,
            ],
            1,
            "guard.tolerance = 0",
        ),
        case(
            &[
                "simulate",
                "--controller",
                "adaptive-neural",
                "--guard-every",
                "-1",
                "--out",
                o,
            ],
            2,
            "invalid value '-1'",
        ),
        case(
            &["table", "--dx", "0.02", "--config", &wide_box],
            1,
            "--allow-extrapolation",
        ),
        // messages in the software's own words, with remedies that work
        case(
            &["kernel", "--canonical", "--m", "1e3,0,1e3,0"],
            1,
            "invalid parameter m = 1000: the canonical form overflows",
        ),
        case(
            &["kernel", "--lambda", "1e-300"],
            1,
            "invalid coefficient lambda = 1e-300: its value",
        ),
        case(
            &["kernel", "--config", &huge_lambda],
            1,
            "invalid coefficient lambda = \"1e300*(1+x)\": its value at x = 1 is 2e300",
        ),
        case(
            &["kernel", "--source", "neural", "--model", &edited_box],
            1,
            "does not reproduce the accuracy it records",
        ),
        case(
            &["kernel", "--source", "neural", "--model", &control_kernel],
            1,
            "holds a control-kernel operator",
        ),
        case(
            &["simulate", "--controller", "adaptive-output-feedback-neural", "--mu", "2", "--out", o],
            1,
            "trained for mu = 1, asked for 2",
        ),
        case(
            &["simulate", "--controller", "adaptive-output-feedback", "--config", &channel, "--out", o],
            1,
            "the linearisation of this [model] varies in x: use output-feedback",
        ),
        case(
            &["dataset", "merge", &shard, "--out", &shard],
            1,
            "is the input",
        ),
        // table
        case(&["table", "--dx", "0.3"], 1, "need 0 < dx ≤ 0.25 (at least 4 intervals)"),
        case(&["table", "--dx", "0"], 1, "dx = 0"),
        case(&["table", "--dx", "-0.01"], 1, "dx = -0.01"),
        case(
            &["table", "--dx", "0.02", "--model", "/nonexistent"],
            1,
            "not found",
        ),
        case(&["table", "--dx", "0.000001"], 1, "N ≤ 100000"),
        case(
            &["table", "--dx", "0.00002"],
            1,
            "kernel grid-point updates",
        ),
        case(
            &["simulate", "--n", "50000", "--out", o],
            1,
            "kernel grid-point updates",
        ),
        // nonlinear plants: the loop's grid, the initial wave's resolution and regime
        case(
            &[
                "simulate",
                "--config",
                "../../experiments/traffic-arz.toml",
                "--plant",
                "nonlinear",
                "--controller",
                "exact",
                "--n",
                "2",
                "--out",
                o,
            ],
            1,
            "invalid grid size n = 2: a nonlinear plant is read on at least 4 intervals",
        ),
        case(
            &[
                "simulate",
                "--config",
                &write(
                    &dir,
                    "fine-wave.toml",
                    b"[sim]\nn = 50\ndt = 0.25\nt_final = 5.0\n[model]\nkind = \"arz\"\nwavenumber = 1e9\n",
                ),
                "--plant",
                "nonlinear",
                "--controller",
                "exact",
                "--out",
                o,
            ],
            1,
            "wavenumber = 1000000000 must be finite with |k| ≤ cells/4 = 50",
        ),
        case(
            &[
                "simulate",
                "--config",
                "../../experiments/channel-saint-venant.toml",
                "--plant",
                "nonlinear",
                "--controller",
                "exact",
                "--amplitude",
                "0.9",
                "--out",
                o,
            ],
            1,
            "is supercritical (Froude number 1.039 ≥ 1)",
        ),
    ];
    assert!(cases.len() >= 25);
    let mut failures = Vec::new();
    for c in &cases {
        let (status, _stdout, stderr) = run_limited(&c.args);
        let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
        let ok = status == Some(c.status)
            && lines.len() == 1
            && lines[0].starts_with("error: ")
            && lines[0].contains(c.needle)
            && !stderr.contains("panicked");
        if !ok {
            failures.push(format!(
                "{:?}: status {status:?} (want {}), stderr {stderr:?} (want one line with {:?})",
                c.args, c.status, c.needle
            ));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn a_closed_pipe_ends_the_program_quietly() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_backstep"))
        .args(["kernel", "--n", "400", "--full", "--format", "csv"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Read a little, then close the pipe like `| head -c 100`.
    let mut stdout = child.stdout.take().unwrap();
    let mut buf = [0u8; 100];
    std::io::Read::read_exact(&mut stdout, &mut buf).unwrap();
    drop(stdout);
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.is_empty(), "stderr: {stderr}");
    assert_eq!(out.status.code(), Some(0));
}

#[test]
fn an_existing_model_is_not_replaced_without_force() {
    let bundled = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/deeponet");
    let before = std::fs::read(bundled.join("model.safetensors")).unwrap();
    // Run from the repository root, where the default --out is the bundled model.
    let status = Command::new(env!("CARGO_BIN_EXE_backstep"))
        .args(["train", "--data", "/nonexistent.safetensors"])
        .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("../.."))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&status.stderr);
    assert_eq!(status.status.code(), Some(1));
    assert!(stderr.contains("--force"), "{stderr}");
    assert_eq!(
        std::fs::read(bundled.join("model.safetensors")).unwrap(),
        before
    );
}
