//! Training, saving, and the plain-Rust forward pass against burn's.

mod common;

use backstep::plant::KnownPlant;
use backstep::{GainSource, Gains, Kernels};
use backstep_neural::dataset::triangle_coordinates;
use backstep_neural::store::load_burn;
use backstep_neural::train::train;
use backstep_neural::{BranchKind, NeuralGains, PlainDeepOnet};
use burn::prelude::*;
use indicatif::ProgressBar;

fn burn_eval(
    model: &backstep_neural::DeepOnet,
    m: &[[f64; 4]],
    n: usize,
    scales: (f64, f64),
) -> Vec<(Vec<f64>, Vec<f64>)> {
    let device = Device::flex();
    let model = model.valid();
    let ms: Vec<f32> = m
        .iter()
        .flat_map(|v| v.iter().map(|&a| (a / 4.0) as f32))
        .collect();
    let (x, xi) = triangle_coordinates(n);
    let c: Vec<f32> = x
        .iter()
        .zip(&xi)
        .flat_map(|(&a, &b)| [(2.0 * a - 1.0) as f32, (2.0 * b - 1.0) as f32])
        .collect();
    let (a, b) = model.forward(
        Tensor::from_data(TensorData::new(ms, [m.len(), 4]), &device),
        Tensor::from_data(TensorData::new(c, [x.len(), 2]), &device),
    );
    let a = a.into_data().try_to_vec::<f32>().unwrap();
    let b = b.into_data().try_to_vec::<f32>().unwrap();
    let p = x.len();
    (0..m.len())
        .map(|s| {
            (
                a[s * p..(s + 1) * p]
                    .iter()
                    .map(|&v| v as f64 * scales.0)
                    .collect(),
                b[s * p..(s + 1) * p]
                    .iter()
                    .map(|&v| v as f64 * scales.1)
                    .collect(),
            )
        })
        .collect()
}

#[test]
fn tiny_training_reduces_the_loss_tenfold() {
    let data = common::tiny_data();
    let trained = train(
        &data,
        &common::tiny_config(BranchKind::Mlp, 100),
        &ProgressBar::hidden(),
    )
    .unwrap();
    let first = trained.curve.first().unwrap().train_loss;
    let last = trained.curve.last().unwrap().train_loss;
    assert!(
        last * 10.0 <= first,
        "loss fell only from {first:.3e} to {last:.3e}"
    );
    assert!(trained.curve.iter().all(|r| r.test_loss.is_finite()));
    assert!(trained.curve.iter().any(|r| r.phase == 2));

    // Without the scale head (plain normalised MSE) both phases train too.
    let mut config = common::tiny_config(BranchKind::Mlp, 100);
    config.model.scale_head = false;
    let trained = train(&data, &config, &ProgressBar::hidden()).unwrap();
    let first = trained.curve.first().unwrap().train_loss;
    let last = trained.curve.last().unwrap().train_loss;
    assert!(
        last * 10.0 <= first,
        "no scale head: {first:.3e} → {last:.3e}"
    );
}

#[test]
fn plain_forward_matches_burn_and_save_load_is_bit_identical_for_every_branch() {
    let data = common::tiny_data();
    let m = [
        [0.4, 0.6, 1.0, 0.8],
        [-3.0, 2.5, -1.0, 3.9],
        [0.0, 0.0, 0.0, 0.0],
    ];
    let n = data.config.n;
    let (x, xi) = triangle_coordinates(n);
    for branch in [BranchKind::Mlp, BranchKind::Conv1d, BranchKind::Conv2d] {
        let trained = train(
            &data,
            &common::tiny_config(branch, 3),
            &ProgressBar::hidden(),
        )
        .unwrap();
        let dir = common::temp_dir(&format!("roundtrip-{branch:?}"));
        trained.save(&dir).unwrap();
        assert!(dir.join("loss_curve.csv").is_file());
        let scales = (trained.info.alpha_scale, trained.info.beta_scale);

        // burn before saving vs burn after loading: bit-identical.
        let before = burn_eval(&trained.model, &m, n, scales);
        let (loaded, info) = load_burn(&dir, &Device::flex()).unwrap();
        assert_eq!(info, trained.info);
        let after = burn_eval(&loaded, &m, n, scales);
        assert_eq!(
            before, after,
            "{branch:?}: burn outputs changed across save/load"
        );

        // plain Rust (f64 from the saved f32 weights) vs burn (f32).
        let plain = PlainDeepOnet::load(&dir).unwrap();
        let plain_again = PlainDeepOnet::load(&dir).unwrap();
        for (s, mi) in m.iter().enumerate() {
            let (pa, pb) = plain.eval_points(mi, &x, &xi);
            assert_eq!(
                (pa.clone(), pb.clone()),
                plain_again.eval_points(mi, &x, &xi)
            );
            let scale = pa
                .iter()
                .chain(&pb)
                .fold(1e-3f64, |acc, v| acc.max(v.abs()));
            for (plain_v, burn_v) in pa
                .iter()
                .zip(&before[s].0)
                .chain(pb.iter().zip(&before[s].1))
            {
                let diff = (plain_v - burn_v).abs() / scale;
                assert!(diff < 1e-5, "{branch:?}: plain {plain_v} vs burn {burn_v}");
            }
        }

        // NeuralGains: the gains are the last row of the triangle, on any grid.
        let plant = KnownPlant::paper();
        let mut neural = NeuralGains::from_network(plain, &plant, n).unwrap();
        let mut k = Kernels::zeros(n);
        let mut g = Gains::zeros(n);
        neural.kernels(&m[1], &mut k).unwrap();
        neural.gains(&m[1], &mut g).unwrap();
        assert_eq!(g.alpha, k.alpha_row(n));
        assert_eq!(g.beta, k.beta_row(n));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// The least-squares head: on a fresh test set it is at least as accurate as the trained last
/// layer it replaces (measured here: median errors 12 % → 2.6 % for α, 21 % → 6 % for β), and a saved head
/// loads back to the same outputs, bit for bit.
#[test]
fn the_least_squares_head_beats_the_trained_layer_and_round_trips() {
    use backstep_neural::metrics::evaluate;
    use backstep_neural::train::{fit_head, save_head};
    use backstep_neural::{DatasetConfig, KernelDataset};

    let data = common::tiny_data();
    let trained = train(
        &data,
        &common::tiny_config(BranchKind::Mlp, 60),
        &ProgressBar::hidden(),
    )
    .unwrap();
    let dir = common::temp_dir("head");
    trained.save(&dir).unwrap();
    let plant = KnownPlant::paper();
    let n = data.config.n;
    let m_bar = data.config.m_bar;
    let before = {
        let mut g = NeuralGains::load(&dir, &plant, n).unwrap();
        evaluate(&mut g, &plant, m_bar, 40, 99).unwrap()
    };
    let fit_data = KernelDataset::generate(&DatasetConfig {
        samples: 400,
        n,
        seed: 8,
        ..data.config.clone()
    })
    .unwrap();
    let net = PlainDeepOnet::load(&dir).unwrap();
    let head = fit_head(&net, &fit_data, 12).unwrap();
    assert_eq!(head.info.modes, 12);
    save_head(&dir, &head).unwrap();
    let loaded = PlainDeepOnet::load(&dir).unwrap();
    assert_eq!(loaded.coefficients(), 12);
    let mut g = NeuralGains::load(&dir, &plant, n).unwrap();
    let after = evaluate(&mut g, &plant, m_bar, 40, 99).unwrap();
    println!(
        "median α, β before {:.3e} {:.3e}, after {:.3e} {:.3e}",
        before.alpha_triangle.median,
        before.beta_triangle.median,
        after.alpha_triangle.median,
        after.beta_triangle.median
    );
    assert!(after.alpha_triangle.median <= before.alpha_triangle.median);
    assert!(after.beta_triangle.median <= before.beta_triangle.median);

    let (x, xi) = triangle_coordinates(n);
    let m = [0.4, -1.5, 2.0, 0.8];
    let again = PlainDeepOnet::load(&dir).unwrap();
    assert_eq!(
        loaded.eval_points(&m, &x, &xi),
        again.eval_points(&m, &x, &xi)
    );
    // The kernels from the gains source agree with the point evaluation to rounding.
    let mut k = Kernels::zeros(n);
    g.kernels(&m, &mut k).unwrap();
    let (a, _) = loaded.eval_points(&m, &x, &xi);
    for (u, v) in a.iter().zip(&k.alpha) {
        assert!((u - v).abs() <= 1e-9 * (1.0 + v.abs()), "{u} vs {v}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The control-kernel operator trains (the test loss falls by a factor 10), saves, and loads
/// back with the same outputs as the operator its accuracy was measured on.
#[test]
fn control_kernel_operator_trains_saves_and_loads() {
    use backstep::kernel::convolution::control_kernel;
    use backstep::kernel::ControlKernelSource;
    use backstep_neural::control_kernel::guard::ControlKernelAccuracy;
    use backstep_neural::control_kernel::train::train;
    use backstep_neural::control_kernel::ControlKernelConfig;
    use backstep_neural::metrics::relative_l2;
    use backstep_neural::NeuralControlKernel;

    let config = ControlKernelConfig {
        samples: 400,
        n: 40,
        sensors: 17,
        width: 32,
        modes: 12,
        epochs: 60,
        batch_size: 32,
        lr_step_epochs: 30,
        ..Default::default()
    };
    let trained = train(&config, &ProgressBar::hidden()).unwrap();
    let curve = &trained.curve;
    assert_eq!(curve.len(), 60);
    let (first, last) = (curve[0].test_loss, curve[59].test_loss);
    assert!(last < 0.1 * first, "test loss {first:.3e} → {last:.3e}");
    assert!(trained.info.summary.pod_residual < 1e-6);

    let dir = common::temp_dir("control-kernel");
    trained.save(&dir).unwrap();
    assert_eq!(ControlKernelAccuracy::load(&dir).unwrap(), trained.accuracy);
    let mut loaded = NeuralControlKernel::load(&dir, 1.0, 40).unwrap();
    let mut fresh =
        NeuralControlKernel::from_parts(trained.info.clone(), &trained.weights, 40).unwrap();
    let theta: Vec<f64> = (0..=40).map(|j| 0.8 + 0.3 * (j as f64 / 40.0)).collect();
    let (mut a, mut b, mut exact) = (vec![0.0; 41], vec![0.0; 41], vec![0.0; 41]);
    loaded.control_kernel(&theta, &mut a).unwrap();
    fresh.control_kernel(&theta, &mut b).unwrap();
    assert_eq!(a, b);
    control_kernel(1.0, &theta, &mut exact).unwrap();
    let e = relative_l2(&a, &exact);
    assert!(e < 0.2, "{e:.3e}");
    assert!(
        trained.accuracy.canonical.median < 0.2,
        "{:?}",
        trained.accuracy
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
