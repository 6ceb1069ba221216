//! The guarded operator (`backstep_neural::guard`): silent on the bundled model, falling back on
//! a perturbed one, exact outside the training box, and a lower bound on the true error.

use std::path::Path;

use backstep::adaptive::{AdaptiveConfig, AdaptiveController};
use backstep::plant::KnownPlant;
use backstep::{ClosedLoop, GainSource, Gains, SimConfig};
use backstep_neural::guard::{Fallback, GuardConfig, GuardedGains};
use backstep_neural::inference::HEAD_FILE;
use backstep_neural::metrics::relative_l2;
use backstep_neural::{default_model_dir, ModelInfo, NeuralGains, PlainDeepOnet};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use safetensors::tensor::TensorView;
use safetensors::{Dtype, SafeTensors};

/// The bundled network with the weights of its output layer (the least-squares head)
/// multiplied by `scale`.
fn perturbed(scale: f64) -> PlainDeepOnet {
    let dir = default_model_dir();
    let info = ModelInfo::load(&dir).unwrap();
    let modes = info
        .head
        .as_ref()
        .expect("the bundled model has a head")
        .modes;
    let weights = std::fs::read(dir.join("model.safetensors")).unwrap();
    let mut net = PlainDeepOnet::from_safetensors(info, &weights).unwrap();
    let bytes = std::fs::read(dir.join(HEAD_FILE)).unwrap();
    net.set_head(modes, &scaled_tensor(&bytes, "weight", scale))
        .unwrap();
    net
}

/// The safetensors `bytes` with the F64 tensor `name` multiplied by `scale`.
fn scaled_tensor(bytes: &[u8], name: &str, scale: f64) -> Vec<u8> {
    let st = SafeTensors::deserialize(bytes).unwrap();
    let tensors: Vec<(String, Vec<usize>, Vec<u8>)> = st
        .tensors()
        .into_iter()
        .map(|(n, view)| {
            let mut data = view.data().to_vec();
            if n == name {
                for c in data.chunks_exact_mut(8) {
                    let v = f64::from_le_bytes(c.try_into().unwrap()) * scale;
                    c.copy_from_slice(&v.to_le_bytes());
                }
            }
            (n, view.shape().to_vec(), data)
        })
        .collect();
    let views: Vec<(&str, TensorView)> = tensors
        .iter()
        .map(|(n, s, d)| {
            (
                n.as_str(),
                TensorView::new(Dtype::F64, s.clone(), d).unwrap(),
            )
        })
        .collect();
    safetensors::serialize(views, None).unwrap()
}

fn guarded(net: PlainDeepOnet, plant: &KnownPlant, n: usize, config: GuardConfig) -> GuardedGains {
    let tolerance = config.tolerance_for(&default_model_dir()).unwrap();
    let neural = NeuralGains::from_network(net, plant, n).unwrap();
    GuardedGains::new(Box::new(neural), &(*plant).into(), config, tolerance).unwrap()
}

fn bundled() -> PlainDeepOnet {
    PlainDeepOnet::load(Path::new(&default_model_dir())).unwrap()
}

/// Final ‖ψ‖ + ‖φ‖ of the paper's adaptive run with gains from `source`.
fn paper_run(source: impl GainSource) -> f64 {
    let sim = ClosedLoop::new(SimConfig::default()).unwrap();
    let mut c = AdaptiveController::new(sim.setup(), AdaptiveConfig::default(), source).unwrap();
    *sim.run(&mut c).unwrap().norm.last().unwrap()
}

#[test]
fn the_bundled_model_passes_every_check_of_the_paper_run() {
    let plant = KnownPlant::paper();
    let mut g = guarded(bundled(), &plant, 50, GuardConfig::default());
    let with_guard = paper_run(&mut g);
    let report = g.report();
    assert_eq!((report.checks, report.fallbacks), (2001, 0), "{report:?}");
    assert!(
        report.max_discrepancy < 0.1 * report.tolerance,
        "{report:?}"
    );
    // No fallback: the run is the operator's, bit for bit.
    let bare = NeuralGains::from_network(bundled(), &plant, 50).unwrap();
    assert_eq!(with_guard, paper_run(bare));
}

#[test]
fn a_perturbed_model_falls_back_and_the_loop_still_converges() {
    let plant = KnownPlant::paper();
    let mut g = guarded(perturbed(1.3), &plant, 50, GuardConfig::default());
    let with_guard = paper_run(&mut g);
    let report = g.report();
    assert!(report.fallbacks > 1000, "{report:?}");
    assert_eq!(report.domain_fallbacks, 0);
    assert!(report.max_discrepancy > report.tolerance, "{report:?}");
    let without = paper_run(NeuralGains::from_network(perturbed(1.3), &plant, 50).unwrap());
    // Measured: 1.7e-9 with the guard, 2.8e-2 without.
    assert!(with_guard < 1e-6, "guarded final norm {with_guard:e}");
    assert!(
        without > 1e3 * with_guard,
        "unguarded {without:e} vs {with_guard:e}"
    );
}

#[test]
fn checks_every_kth_step_keep_a_failed_verdict_until_the_next_check() {
    let plant = KnownPlant::paper();
    let config = GuardConfig {
        every: 5,
        ..GuardConfig::default()
    };
    let mut g = guarded(perturbed(1.3), &plant, 50, config);
    let mut out = Gains::zeros(50);
    for _ in 0..12 {
        g.gains(&[0.4, 0.6, 1.0, 0.8], &mut out).unwrap();
    }
    let checked: Vec<bool> = g.steps().iter().map(|s| s.discrepancy.is_some()).collect();
    let expect: Vec<bool> = (0..12).map(|k| k % 5 == 0).collect();
    assert_eq!(checked, expect);
    assert!(g
        .steps()
        .iter()
        .all(|s| s.fallback == Some(Fallback::Check)));
    assert_eq!(g.report().checks, 3);
}

#[test]
fn estimates_outside_the_training_box_use_the_numerical_gains() {
    let plant = KnownPlant::paper();
    let mut g = guarded(bundled(), &plant, 50, GuardConfig::default());
    let m = [0.4, -4.5, 1.0, 0.8];
    let mut out = Gains::zeros(50);
    g.gains(&m, &mut out).unwrap();
    assert_eq!(g.steps()[0].fallback, Some(Fallback::Domain));
    assert_eq!(g.steps()[0].discrepancy, None);
    let exact = backstep::solve_gains(&plant.with_m(m).unwrap(), 50).unwrap();
    assert_eq!(out, exact);
    assert_eq!(g.report().domain_fallbacks, 1);
}

/// The discrepancy is max(0, d − e_c): it must not exceed the operator's true relative error
/// at the coarse points (against a fine solve), which is what makes a fallback mean "the
/// operator is wrong", not "the check grid is coarse". 60 seeded m over the whole box, where
/// the N_c = 32 solve's own error reaches several per cent.
#[test]
fn the_discrepancy_is_a_lower_bound_on_the_true_error() {
    let plant = KnownPlant::paper();
    let n_c = 32;
    let mut g = guarded(bundled(), &plant, 50, GuardConfig::default());
    let mut coarse_neural = NeuralGains::from_network(bundled(), &plant, n_c).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut out = Gains::zeros(50);
    let mut hat = Gains::zeros(n_c);
    let mut worst_ratio: f64 = 0.0;
    for k in 0..60 {
        let m: [f64; 4] = std::array::from_fn(|_| rng.gen_range(-4.0..=4.0));
        g.gains(&m, &mut out).unwrap();
        let d = g.steps()[k].discrepancy.unwrap();
        coarse_neural.gains(&m, &mut hat).unwrap();
        let fine = backstep::solve_gains(&plant.with_m(m).unwrap(), 32 * n_c).unwrap();
        let at = |v: &[f64]| (0..=n_c).map(|j| v[32 * j]).collect::<Vec<f64>>();
        let stack = |a: Vec<f64>, b: Vec<f64>| [a, b].concat();
        let exact = stack(at(&fine.alpha), at(&fine.beta));
        let approx = stack(hat.alpha.clone(), hat.beta.clone());
        let true_error = relative_l2(&approx, &exact);
        worst_ratio = worst_ratio.max(d / true_error);
    }
    println!("worst discrepancy / true error: {worst_ratio}");
    // Richardson's estimate is itself approximate: allow 10 % over the bound.
    assert!(
        worst_ratio <= 1.1,
        "discrepancy / true error up to {worst_ratio}"
    );
}

#[test]
fn invalid_settings_and_a_missing_accuracy_file_are_errors() {
    for bad in [
        GuardConfig {
            n_coarse: 31,
            ..GuardConfig::default()
        },
        GuardConfig {
            n_coarse: 2,
            ..GuardConfig::default()
        },
        GuardConfig {
            every: 0,
            ..GuardConfig::default()
        },
        GuardConfig {
            tolerance: Some(f64::NAN),
            ..GuardConfig::default()
        },
    ] {
        assert!(bad.check().is_err(), "{bad:?}");
    }
    let empty = std::env::temp_dir().join(format!("backstep-guard-{}", std::process::id()));
    std::fs::create_dir_all(&empty).unwrap();
    let err = GuardConfig::default().tolerance_for(&empty).unwrap_err();
    assert!(err.to_string().contains("accuracy.json"), "{err}");
    assert_eq!(
        GuardConfig {
            tolerance: Some(0.1),
            ..GuardConfig::default()
        }
        .tolerance_for(&empty)
        .unwrap(),
        0.1
    );
    std::fs::remove_dir_all(&empty).unwrap();
}

/// λ ≠ μ: a small operator trained for λ = 2, μ = 1/2, q = 1/2 in a few seconds, guarded in
/// the adaptive loop of that plant. The coarse solve's own error is largest when λ ≠ μ, and
/// the discrepancy must still bound the operator's true error from below; the loop converges.
#[cfg(feature = "train")]
#[test]
fn the_guard_works_for_unequal_speeds() {
    use backstep::plant::PlantParams;
    use backstep_neural::train::train;
    use backstep_neural::{DatasetConfig, DeepOnetConfig, KernelDataset, TrainConfig};
    use indicatif::ProgressBar;

    let (lambda, mu, q) = (2.0, 0.5, 0.5);
    let data = KernelDataset::generate(&DatasetConfig {
        samples: 96,
        n: 16,
        seed: 5,
        m_bar: [1.5; 4],
        lambda,
        mu,
        q,
        family: None,
    })
    .unwrap();
    let config = TrainConfig {
        model: DeepOnetConfig {
            branch_width: 32,
            trunk_width: 32,
            basis: 16,
            ..Default::default()
        },
        epochs: 120,
        batch_size: 8,
        learning_rate: 1e-2,
        lr_step_epochs: 40,
        branch_epochs: 200,
        branch_learning_rate: 1e-2,
        branch_lr_step_epochs: 80,
        seed: 1,
        ..Default::default()
    };
    let trained = train(&data, &config, &ProgressBar::hidden()).unwrap();
    let dir = std::env::temp_dir().join(format!("backstep-guard-mu-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    trained.save(&dir).unwrap();
    let net = PlainDeepOnet::load(&dir).unwrap();

    let plant = KnownPlant { lambda, mu, q };
    let n = 40;
    let tolerance = 0.05;
    let guard = GuardConfig {
        tolerance: Some(tolerance),
        ..GuardConfig::default()
    };
    let neural = NeuralGains::from_network(net.clone(), &plant, n).unwrap();
    let mut g = GuardedGains::new(Box::new(neural), &plant.into(), guard, tolerance).unwrap();
    let sim = ClosedLoop::new(SimConfig {
        plant: PlantParams {
            lambda,
            mu,
            q,
            m: [0.5, -0.5, 1.0, 0.3],
        }
        .into(),
        n,
        dt: 0.0125,
        t_final: 15.0,
        ..SimConfig::default()
    })
    .unwrap();
    let adaptive = AdaptiveConfig {
        m_bar: [1.5; 4],
        m_hat0: [0.0; 4],
        ..AdaptiveConfig::default()
    };
    let mut c = AdaptiveController::new(sim.setup(), adaptive, &mut g).unwrap();
    let tr = sim.run(&mut c).unwrap();
    let last = *tr.norm.last().unwrap();
    assert!(last < 1e-3 * tr.norm[0], "final norm {last:e}");

    // Lower bound along the run's estimates.
    let mut coarse_neural = NeuralGains::from_network(net, &plant, 32).unwrap();
    let mut hat = Gains::zeros(32);
    for (k, m) in tr.m_hat.iter().enumerate().step_by(50) {
        let Some(d) = g.steps()[k].discrepancy else {
            continue;
        };
        coarse_neural.gains(m, &mut hat).unwrap();
        let fine = backstep::solve_gains(&plant.with_m(*m).unwrap(), 32 * 32).unwrap();
        let at = |v: &[f64]| (0..=32).map(|j| v[32 * j]).collect::<Vec<f64>>();
        let exact = [at(&fine.alpha), at(&fine.beta)].concat();
        let approx = [hat.alpha.clone(), hat.beta.clone()].concat();
        let true_error = relative_l2(&approx, &exact);
        assert!(
            d <= 1.1 * true_error + 1e-12,
            "step {k}: {d:e} vs {true_error:e}"
        );
    }
    println!("{:?}", g.report());
    std::fs::remove_dir_all(&dir).unwrap();
}
