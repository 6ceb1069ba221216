//! The bundled control-kernel operator θ ↦ g (models/deeponet-control-kernel) against the
//! numerical Volterra solve, and its guard.

use backstep::kernel::convolution::control_kernel;
use backstep::kernel::{Canonical, ControlKernelSource};
use backstep::PlantParams;
use backstep_neural::control_kernel::guard::{tolerance_for, ControlKernelAccuracy};
use backstep_neural::control_kernel::{
    ControlKernelConfig, ControlKernelData, CONTROL_KERNEL_MODEL,
};
use backstep_neural::guard::{Fallback, GuardConfig};
use backstep_neural::metrics::relative_l2;
use backstep_neural::{bundled_model_dir, Error, GuardedControlKernel, NeuralControlKernel};

fn dir() -> std::path::PathBuf {
    bundled_model_dir(CONTROL_KERNEL_MODEL)
}

/// A fresh seeded set like the training set (seed 7, never trained on), at N = 50, 200 and
/// 1000 (the training grid is 200; the others read the modes by interpolation): canonical θ
/// within 0.6 % at the median and 1.2 % at the 95th percentile, random θ within 1.2 % and 4 %
/// (`accuracy.json`: 0.36 %, 0.71 %, 0.62 %, 2.8 %).
#[test]
fn operator_matches_the_solve_on_fresh_samples_at_three_grids() {
    for n in [50, 200, 1000] {
        let mut op = NeuralControlKernel::load(&dir(), 1.0, n).unwrap();
        let config = ControlKernelConfig {
            samples: 200,
            n,
            seed: 7,
            ..op.info().config.clone()
        };
        let data = ControlKernelData::generate(&config).unwrap();
        let accuracy = ControlKernelAccuracy::on(&mut op, &data).unwrap();
        let (c, r) = (accuracy.canonical, accuracy.random);
        println!("N = {n}: canonical {c:?}, random {r:?}");
        assert!(c.median < 0.006 && c.p95 < 0.012, "N = {n}: {c:?}");
        assert!(r.median < 0.012 && r.p95 < 0.04, "N = {n}: {r:?}");
    }
}

/// The paper plant's θ (m = (0.4, 0.6, 1, 0.8)), the target of the reference run.
#[test]
fn operator_gives_the_paper_plants_control_kernel() {
    let n = 100;
    let theta = Canonical::of(&PlantParams::paper(), n).unwrap().theta;
    let mut exact = vec![0.0; n + 1];
    control_kernel(1.0, &theta, &mut exact).unwrap();
    let mut op = NeuralControlKernel::load(&dir(), 1.0, n).unwrap();
    let mut g = vec![0.0; n + 1];
    op.control_kernel(&theta, &mut g).unwrap();
    let e = relative_l2(&g, &exact);
    assert!(e < 0.01, "{e:.3e}");
}

/// θ ≡ 0 gives g ≡ 0 exactly (the factor r/μ); a non-finite θ, a buffer of another grid and a
/// model of another μ are errors.
#[test]
fn zero_bad_input_and_another_mu() {
    let mut op = NeuralControlKernel::load(&dir(), 1.0, 40).unwrap();
    let mut g = vec![1.0; 41];
    op.control_kernel(&[0.0; 41], &mut g).unwrap();
    assert_eq!(g, [0.0; 41]);
    let mut theta = vec![0.5; 41];
    theta[3] = f64::NAN;
    let e = op.control_kernel(&theta, &mut g).unwrap_err();
    assert!(e.to_string().contains("theta[3]"), "{e}");
    let e = op.control_kernel(&[0.5; 30], &mut g).unwrap_err();
    assert!(e.to_string().contains("grid"), "{e}");
    let e = NeuralControlKernel::load(&dir(), 2.0, 40).unwrap_err();
    assert!(matches!(e, Error::PlantMismatch { name: "mu", .. }), "{e}");
    let e = NeuralControlKernel::load(std::path::Path::new("no/such/model"), 1.0, 40).unwrap_err();
    assert!(matches!(e, Error::ModelNotFound { .. }), "{e}");
}

/// A gains model is not a control-kernel model: the error names the format.
#[test]
fn a_gains_model_is_refused_with_its_format() {
    let e = NeuralControlKernel::load(&bundled_model_dir("deeponet"), 1.0, 40).unwrap_err();
    assert!(e.to_string().contains("control-kernel"), "{e}");
}

/// The guard passes the operator's ĝ on canonical θ, and its discrepancy bounds the true
/// error from below (to the coarse solve's error); a θ larger than the training set's falls
/// back for the domain and a tolerance of 1e-9 for the check, both with the solve's bits.
#[test]
fn guard_checks_falls_back_and_reports() {
    let n = 100;
    let op = NeuralControlKernel::load(&dir(), 1.0, n).unwrap();
    let theta_max = op.info().theta_max;
    let tolerance = tolerance_for(&GuardConfig::default(), &dir()).unwrap();
    let claim = ControlKernelAccuracy::load(&dir()).unwrap().claim();
    assert_eq!(tolerance, claim.min(0.1));
    let mut guarded =
        GuardedControlKernel::new(op.clone(), GuardConfig::default(), tolerance).unwrap();
    let mut g = vec![0.0; n + 1];
    let mut exact = vec![0.0; n + 1];
    let mut bare = op.clone();
    let mut g_bare = vec![0.0; n + 1];
    for m in [
        [0.4, 0.6, 1.0, 0.8],
        [-1.0, 0.5, 1.5, -0.3],
        [1.0, -1.0, -1.0, 1.0],
    ] {
        let theta = Canonical::of(&PlantParams::new(1.0, 1.0, 1.0, m).unwrap(), n)
            .unwrap()
            .theta;
        guarded.control_kernel(&theta, &mut g).unwrap();
        bare.control_kernel(&theta, &mut g_bare).unwrap();
        control_kernel(1.0, &theta, &mut exact).unwrap();
        let step = *guarded.steps().last().unwrap();
        assert_eq!(step.fallback, None, "m = {m:?}: {step:?}");
        assert_eq!(g, g_bare);
        let d = step.discrepancy.unwrap();
        assert!(d <= relative_l2(&g, &exact) + 2e-3, "m = {m:?}: {d:.3e}");
    }
    // Beyond the training range: the numerical solve, bit for bit.
    let big = vec![1.5 * theta_max; n + 1];
    let mut g_solve = vec![0.0; n + 1];
    guarded.control_kernel(&big, &mut g).unwrap();
    control_kernel(1.0, &big, &mut g_solve).unwrap();
    assert_eq!(g, g_solve);
    assert_eq!(
        guarded.steps().last().unwrap().fallback,
        Some(Fallback::Domain)
    );
    let report = guarded.report();
    assert_eq!(
        (report.checks, report.fallbacks, report.domain_fallbacks),
        (3, 1, 1)
    );

    let mut strict = GuardedControlKernel::new(op, GuardConfig::default(), 1e-9).unwrap();
    let theta = Canonical::of(&PlantParams::paper(), n).unwrap().theta;
    strict.control_kernel(&theta, &mut g).unwrap();
    control_kernel(1.0, &theta, &mut exact).unwrap();
    assert_eq!(g, exact);
    assert_eq!(strict.steps()[0].fallback, Some(Fallback::Check));
}
