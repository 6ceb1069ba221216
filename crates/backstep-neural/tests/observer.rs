//! Observer gains from the operator of the dual plant, against the numerical observer gains.

use backstep::kernel::observer_gains::solve_observer_gains;
use backstep::kernel::Sensor;
use backstep::plant::KnownPlant;
use backstep::{PlantParams, VaryingPlant};
use backstep_neural::metrics::{relative_l2, Quantiles};
use backstep_neural::{bundled_model_dir, default_model_dir, Error, NeuralObserverGains};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The bundled operator of the paper's plant's dual for each sensor: the paper's model itself
/// for the collocated sensor (its dual is (μ, λ, qλ/μ) = (1, 1, 1)), the q = 0 model for the
/// anti-collocated one.
fn model(sensor: Sensor) -> std::path::PathBuf {
    match sensor {
        Sensor::Collocated => default_model_dir(),
        Sensor::AntiCollocated => bundled_model_dir("deeponet-observer"),
    }
}

/// 200 seeded m in [−4, 4]⁴ (the training box): relative L² error of (p1, p2) stacked, median
/// ≤ 1 % and 95th percentile ≤ 3 %, the bounds the controller gains are held to.
#[test]
fn operator_observer_gains_match_the_numerical_ones_over_the_box() {
    let n = 50;
    for sensor in [Sensor::AntiCollocated, Sensor::Collocated] {
        let mut neural =
            NeuralObserverGains::load(&model(sensor), &KnownPlant::paper(), sensor, n).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(0x0b5e_0200);
        let errors: Vec<f64> = (0..200)
            .map(|_| {
                let m: [f64; 4] = std::array::from_fn(|_| rng.gen_range(-4.0..=4.0));
                let plant = VaryingPlant::from(PlantParams::new(1.0, 1.0, 1.0, m).unwrap());
                let exact = solve_observer_gains(&plant, sensor, n).unwrap();
                let approx = neural.gains(&m).unwrap();
                assert_eq!(approx.sensor, sensor);
                let stack = |g: &backstep::kernel::ObserverGains| -> Vec<f64> {
                    g.p1.iter().chain(&g.p2).copied().collect()
                };
                relative_l2(&stack(&approx), &stack(&exact))
            })
            .collect();
        let q = Quantiles::of(&errors);
        eprintln!(
            "{}: relative L2 error of p1, p2: median {:.2e}, p95 {:.2e}, max {:.2e}",
            sensor.name(),
            q.median,
            q.p95,
            q.max
        );
        assert!(q.median <= 0.01, "{}: {q:?}", sensor.name());
        assert!(q.p95 <= 0.03, "{}: {q:?}", sensor.name());
    }
}

/// A model trained for another plant than the dual is refused: the paper's model (q = 1) for
/// the anti-collocated observer, whose dual has q* = 0, and the q = 0 model for λ = 2.
#[test]
fn a_model_of_another_dual_plant_is_refused() {
    let e = NeuralObserverGains::load(
        &default_model_dir(),
        &KnownPlant::paper(),
        Sensor::AntiCollocated,
        20,
    )
    .unwrap_err();
    assert!(matches!(e, Error::PlantMismatch { .. }), "{e}");
    let plant = KnownPlant::new(2.0, 1.0, 1.0).unwrap();
    let e = NeuralObserverGains::load(
        &model(Sensor::AntiCollocated),
        &plant,
        Sensor::AntiCollocated,
        20,
    )
    .unwrap_err();
    assert!(matches!(e, Error::PlantMismatch { .. }), "{e}");
}

/// The observer-gain seam: the operator's observer gains injected into output feedback on the
/// paper's plant (θ = m for an operator built for λ, μ, q) drive the loop to zero as the
/// solver's do. Measured at T = 10, N = 50: both below 1e-6.
#[test]
fn output_feedback_runs_on_the_operators_observer_gains() {
    use backstep::sim::{ClosedLoop, ObserverConfig, OutputFeedback, SimConfig};
    use backstep::NumericalGains;
    let m = [0.4, 0.6, 1.0, 0.8];
    for sensor in [Sensor::AntiCollocated, Sensor::Collocated] {
        let sim = ClosedLoop::new(SimConfig::default()).unwrap();
        let setup = sim.setup().clone();
        let config = ObserverConfig {
            sensor,
            ..ObserverConfig::default()
        };
        let neural =
            NeuralObserverGains::load(&model(sensor), &KnownPlant::paper(), sensor, setup.n)
                .unwrap();
        let source = NumericalGains::new(&KnownPlant::paper(), setup.n).unwrap();
        let mut c =
            OutputFeedback::with_observer_gains(&setup, sim.plant(), &m, source, neural, &config)
                .unwrap();
        let tr = sim.run(&mut c).unwrap();
        let last = *tr.norm.last().unwrap();
        assert!(last < 1e-6, "{}: ‖ψ‖+‖φ‖(T) = {last:e}", sensor.name());
        assert!(*tr.estimation_error.last().unwrap() < 1e-6);
    }
}
