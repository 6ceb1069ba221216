//! The bundled n + m gain operator (`models/nm-deeponet`, the 2 + 2 family of
//! `experiments/nm-family.toml`) against its teacher, the n + m solver: on fresh seeded
//! members at three grids, through the guard, and outside its box.

use std::path::{Path, PathBuf};

use backstep_neural::guard::{Fallback, GuardConfig};
use backstep_neural::nm::guard::load_checked;
use backstep_neural::nm::{gains_error, solve_gains, GuardedNmGains, NmAccuracy, NmGainOperator};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn model_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/nm-deeponet")
}

fn bundled() -> NmGainOperator {
    load_checked(&model_dir()).unwrap()
}

/// `count` members drawn uniformly from the box with `seed` (neither the training seed nor
/// the seed of `accuracy.json`).
fn fresh(op: &NmGainOperator, count: usize, seed: u64) -> Vec<Vec<f64>> {
    let c = op.family().config().clone();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|_| {
            (0..op.family().len())
                .map(|_| rng.gen_range(c.low..=c.high))
                .collect()
        })
        .collect()
}

fn median(mut e: Vec<f64>) -> f64 {
    e.sort_by(f64::total_cmp);
    e[e.len() / 2]
}

/// On fresh members the operator's error is of the size `accuracy.json` records, at the
/// training grid, a quarter of it and twice it (the grids the restriction serves).
#[test]
fn fresh_members_at_three_grids_match_the_recorded_accuracy() {
    let mut op = bundled();
    let acc = NmAccuracy::load(&model_dir()).unwrap();
    let thetas = fresh(&op, 24, 2024);
    for grid in &acc.grids {
        let errors: Vec<f64> = thetas
            .iter()
            .map(|t| {
                let exact = solve_gains(op.family(), t, grid.n).unwrap();
                gains_error(&op.gains(t, grid.n).unwrap(), &exact)
            })
            .collect();
        let med = median(errors.clone());
        let worst = errors.iter().copied().fold(0.0, f64::max);
        assert!(
            med <= 2.0 * grid.median + 1e-3,
            "N = {}: median {med:.3e} against the recorded {:.3e}",
            grid.n,
            grid.median
        );
        assert!(
            worst <= 2.0 * grid.max + 1e-3,
            "N = {}: worst {worst:.3e} against the recorded {:.3e}",
            grid.n,
            grid.max
        );
        // The operator is not the solver: a vanishing error would mean the comparison
        // compared the solver with itself.
        assert!(med > 1e-6, "N = {}: median {med:e}", grid.n);
    }
}

/// The guard's discrepancy is at most the operator's true error on the coarse grid plus the
/// coarse solve's own error there (measured against a fine solve).
#[test]
fn the_discrepancy_is_bounded_by_the_true_error_plus_the_coarse_error() {
    let mut op = bundled();
    let n_coarse = 32;
    for theta in fresh(&op, 6, 7) {
        let config = GuardConfig {
            n_coarse,
            ..GuardConfig::default()
        };
        let mut guarded = GuardedNmGains::new(op.clone(), config, 0.1).unwrap();
        guarded.gains(&theta, 128).unwrap();
        let d = guarded.steps()[0].discrepancy.unwrap();
        let fine = solve_gains(op.family(), &theta, 1024).unwrap();
        let restrict = |g: &backstep_nm::Gains| {
            // The fine solve at the coarse grid's points (1024 = 32 · 32).
            let mut out = backstep_nm::Gains::zeros(g.n, g.m, n_coarse);
            for (r, row) in out.rows_mut().enumerate() {
                let src = &g.rows().nth(r).unwrap();
                for (j, v) in row.iter_mut().enumerate() {
                    *v = src[j * (1024 / n_coarse)];
                }
            }
            out
        };
        let truth = restrict(&fine);
        let hat = op.gains(&theta, n_coarse).unwrap();
        let coarse = solve_gains(op.family(), &theta, n_coarse).unwrap();
        let bound = gains_error(&hat, &truth) + gains_error(&coarse, &truth);
        assert!(
            d <= bound * (1.0 + 1e-9),
            "discrepancy {d:e} > bound {bound:e}"
        );
    }
}

/// A tolerance below every discrepancy makes the guard hand out the solver's gains, bit for
/// bit; members outside the box do so whatever the tolerance.
#[test]
fn a_failing_check_and_the_outside_of_the_box_give_the_solvers_bits() {
    let op = bundled();
    let theta = fresh(&op, 1, 99).remove(0);
    let config = GuardConfig {
        n_coarse: 64,
        ..GuardConfig::default()
    };
    let mut strict = GuardedNmGains::new(op.clone(), config, 1e-12).unwrap();
    let got = strict.gains(&theta, 128).unwrap();
    let d = strict.steps()[0].discrepancy.unwrap();
    assert!(d > 1e-12, "discrepancy {d:e}");
    assert_eq!(strict.steps()[0].fallback, Some(Fallback::Check));
    assert_eq!(got, solve_gains(op.family(), &theta, 128).unwrap());

    let mut outside = theta.clone();
    outside[0] = op.family().config().high + 0.5;
    let mut loose = GuardedNmGains::new(op.clone(), config, 0.5).unwrap();
    let got = loose.gains(&outside, 128).unwrap();
    assert_eq!(loose.steps()[0].fallback, Some(Fallback::Domain));
    assert_eq!(got, solve_gains(op.family(), &outside, 128).unwrap());
}

/// The bare operator refuses θ of the wrong length or not finite, and evaluates members
/// outside its box (the guard and the CLI refuse or fall back there).
#[test]
fn the_operator_refuses_malformed_members() {
    let mut op = bundled();
    let theta = op.family().theta();
    assert!(op.gains(&theta[..2], 128).is_err());
    let mut nan = theta.clone();
    nan[1] = f64::NAN;
    assert!(op.gains(&nan, 128).is_err());
    assert!(op.gains(&theta, 2).is_err());
    let mut outside = theta;
    outside[0] = op.family().config().high + 0.1;
    assert!(!op.family().contains(&outside));
    assert!(op.gains(&outside, 128).unwrap().check_finite().is_ok());
}

/// A folder whose weights do not match its accuracy record is refused on load.
#[test]
fn a_folder_with_another_models_weights_is_refused() {
    let dir = std::env::temp_dir().join(format!("backstep-nm-mixed-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for f in ["config.json", "model.safetensors", "accuracy.json"] {
        std::fs::copy(model_dir().join(f), dir.join(f)).unwrap();
    }
    // Another system's config beside these weights: one coupling 0.7 → 2.5.
    let path = dir.join("config.json");
    let mut config: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    config["system"]["sigma_mp"][0][0] = serde_json::json!(2.5);
    std::fs::write(&path, serde_json::to_vec(&config).unwrap()).unwrap();
    let e = load_checked(&dir).unwrap_err().to_string();
    assert!(e.contains("retrain") || e.contains("restore"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
