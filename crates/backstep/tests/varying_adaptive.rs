//! The adaptive controller on plants whose speeds and coupling shapes vary in x:
//! m_i(x) = θ_i g_i(x), filters with the shapes and the variable speeds.

use backstep::adaptive::{AdaptiveConfig, AdaptiveController};
use backstep::grid::l2_norm;
use backstep::plant::{Coefficient, VaryingPlant};
use backstep::sim::{ClosedLoop, Controller, PlantState, Setup, SimConfig, Trajectory};
use backstep::{GainSource, NumericalGains, VaryingGains};

fn expr(s: &str) -> Coefficient {
    Coefficient::Expression(s.into())
}

/// The numerical gain source of the loop of `cfg`, built from its setup.
fn known_gains(cfg: &SimConfig) -> VaryingGains {
    ClosedLoop::new(cfg.clone())
        .unwrap()
        .setup()
        .known_gains()
        .unwrap()
}

fn run(cfg: &SimConfig, source: impl GainSource) -> Trajectory {
    let sim = ClosedLoop::new(cfg.clone()).unwrap();
    let mut c = AdaptiveController::new(sim.setup(), AdaptiveConfig::default(), source).unwrap();
    sim.run(&mut c).unwrap()
}

/// The sloped channel of experiments/varying.toml: depth H = 1 − 0.3x, discharge 0.4,
/// λ = V + √H, μ = √H − V, shapes g_i = 1/H, θ = (0.2, 0.3, 0.5, 0.4).
fn channel() -> SimConfig {
    SimConfig {
        plant: VaryingPlant {
            lambda: expr("0.4/(1 - 0.3*x) + sqrt(1 - 0.3*x)"),
            mu: expr("sqrt(1 - 0.3*x) - 0.4/(1 - 0.3*x)"),
            q: 1.0,
            m: [0.2, 0.3, 0.5, 0.4].map(Coefficient::Constant),
            g: std::array::from_fn(|_| expr("1/(1 - 0.3*x)")),
            reflection: 0.0,
        },
        t_final: 15.0,
        ..SimConfig::default()
    }
}

/// Unit shapes through [`VaryingGains`] are the paper's run, bit for bit: the final norm is the
/// 1.696e-9 that examples/paper.rs prints (1.698e-9 with the second-order rule along the
/// characteristics, before the third-order one).
#[test]
fn unit_shapes_reproduce_the_paper_run_exactly() {
    let cfg = SimConfig::default();
    let setup = ClosedLoop::new(cfg.clone()).unwrap().setup().clone();
    let numerical = run(&cfg, NumericalGains::new(&setup.plant, setup.n).unwrap());
    let general = run(&cfg, known_gains(&cfg));
    assert_eq!(numerical, general);
    let last = *general.norm.last().unwrap();
    assert_eq!(format!("{last:.3e}"), "1.696e-9");

    // The same constants written as an expression of x are constant on the grid, so they take
    // the constant road too (the one test, `VaryingGrid::as_constant`), bit for bit.
    let mut written = cfg.clone();
    written.plant.g[0] = expr("1 + 0*x");
    let sim = ClosedLoop::new(written.clone()).unwrap();
    assert!(sim.setup().as_constant().is_some());
    assert_eq!(run(&written, sim.setup().known_gains().unwrap()), general);

    // A shape 10⁻¹² away from 1 varies on the grid: the varying road (travel-time feet, the
    // varying march) agrees with the constant one to far below the discretisation error.
    let mut varying = cfg.clone();
    varying.plant.g[0] = expr("1 + 1e-12*x");
    let sim = ClosedLoop::new(varying.clone()).unwrap();
    assert!(sim.setup().as_constant().is_none());
    let source = sim.setup().known_gains().unwrap();
    assert!(!source.is_constant());
    let other = run(&varying, source);
    let d = general
        .norm
        .iter()
        .zip(&other.norm)
        .map(|(a, b)| (a - b).abs() / a.max(1e-300))
        .fold(0.0, f64::max);
    eprintln!("paper run, constant vs varying road: max relative norm difference {d:.2e}");
    assert!(d < 1e-6, "{d:e}");
}

/// Adaptive control with the shapes frozen at the true θ (ρ tiny), recording the prediction
/// errors ‖ψ − ψ̂‖ + max|φ − φ̂| on [0, 1) after each step.
struct Probe {
    inner: AdaptiveController<VaryingGains>,
    errors: Vec<(f64, f64)>,
}

impl Controller for Probe {
    fn name(&self) -> &str {
        "probe"
    }
    fn setup(&self) -> Option<&Setup> {
        self.inner.setup()
    }
    fn control(&mut self, t: f64, state: &PlantState) -> backstep::Result<f64> {
        self.inner.control(t, state)
    }
    fn observe(
        &mut self,
        t: f64,
        old: &PlantState,
        new: &PlantState,
        u: f64,
    ) -> backstep::Result<()> {
        self.inner.observe(t, old, new, u)?;
        let n = new.psi.len() - 1;
        let (e, tau) = self.inner.prediction_errors(new);
        let tau_max = tau[..n].iter().fold(0.0_f64, |a, b| a.max(b.abs()));
        self.errors.push((t, l2_norm(e) + tau_max));
        Ok(())
    }
}

/// With θ̂ = θ the estimates ψ̂ = θ1 n1 + θ2 n2 + q n3, φ̂ = θ3 z1 + θ4 z2 + z3 match the plant
/// once the filters' initial values have left the domain (after T_μ(1) ≈ 2.2): what is left is
/// discretisation error, which shrinks with the grid.
#[test]
fn shaped_filters_predict_the_plant_with_the_true_theta() {
    let late_error = |n: usize| {
        let cfg = SimConfig {
            n,
            dt: 0.25 / n as f64,
            t_final: 5.0,
            ..channel()
        };
        let theta = cfg.plant.theta().unwrap();
        let sim = ClosedLoop::new(cfg.clone()).unwrap();
        let acfg = AdaptiveConfig {
            rho: [1e-12; 4],
            m_hat0: theta,
            ..AdaptiveConfig::default()
        };
        let source = sim.setup().known_gains().unwrap();
        let mut probe = Probe {
            inner: AdaptiveController::new(sim.setup(), acfg, source).unwrap(),
            errors: vec![],
        };
        sim.run(&mut probe).unwrap();
        let early = probe.errors.iter().find(|(t, _)| *t >= 0.5).unwrap().1;
        let late = probe
            .errors
            .iter()
            .filter(|(t, _)| *t >= 3.0)
            .map(|e| e.1)
            .fold(0.0, f64::max);
        (early, late)
    };
    let (early, late) = late_error(50);
    let (_, late_fine) = late_error(100);
    eprintln!("shaped filters: error at t = 0.5 {early:.2e}, after t = 3: {late:.2e} (N = 50), {late_fine:.2e} (N = 100)");
    assert!(early > 0.1);
    assert!(late < 1e-2 * early, "{late:e}");
    assert!(
        late_fine < late / 1.6,
        "the remaining error is not discretisation error"
    );
}

/// The adaptive run of experiments/varying.toml drives the state to zero and θ̂3, θ̂4 (the
/// ones the φ filters see through z1(0), z2(0)) to θ.
#[test]
fn adaptive_control_of_the_sloped_channel_converges() {
    let cfg = channel();
    let theta = cfg.plant.theta().unwrap();
    let tr = run(&cfg, known_gains(&cfg));
    let m = *tr.m_hat.last().unwrap();
    let n_end = *tr.norm.last().unwrap();
    eprintln!("sloped channel, adaptive: ‖·‖(15) = {n_end:.2e}, θ̂(15) = {m:.4?}, θ = {theta:?}");
    assert!(n_end < 1e-6, "{n_end:e}");
    assert!((m[2] - theta[2]).abs() < 0.05 && (m[3] - theta[3]).abs() < 0.05);
}

/// Robustness: 20 seeded plants with speeds λ = a(1 + b sin πx), μ = c(1 + d cos πx),
/// shapes g_i = 1 + e_i x, q ∈ [1/2, 3/2] and θ ∈ [0.3, 1.5]⁴ (ChaCha8, seed 0x5eed_0010),
/// couplings of the paper's sign and size. Every adaptive run with the default laws ends below
/// 10⁻³ of its initial norm at T = 20, and at least half of the open loops grow.
#[test]
fn adaptive_control_converges_on_twenty_seeded_varying_plants() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5eed_0010);
    let mut worst: f64 = 0.0;
    let mut growing = 0;
    for k in 0..20 {
        let mut u = |lo: f64, hi: f64| rng.gen_range(lo..=hi);
        let (a, b, c, d) = (u(0.7, 1.5), u(-0.3, 0.3), u(0.7, 1.5), u(-0.3, 0.3));
        let e: [f64; 4] = std::array::from_fn(|_| u(-0.5, 0.5));
        let q = u(0.5, 1.5);
        let theta: [f64; 4] = std::array::from_fn(|_| u(0.3, 1.5));
        let plant = VaryingPlant {
            lambda: expr(&format!("{a}*(1 + {b}*sin(pi*x))")),
            mu: expr(&format!("{c}*(1 + {d}*cos(pi*x))")),
            q,
            m: theta.map(Coefficient::Constant),
            g: e.map(|e| expr(&format!("1 + {e}*x"))),
            reflection: 0.0,
        };
        let cfg = SimConfig {
            plant: plant.clone(),
            t_final: 20.0,
            ..SimConfig::default()
        };
        let tr = run(&cfg, known_gains(&cfg));
        let ratio = tr.norm.last().unwrap() / tr.norm[0];
        let open = ClosedLoop::new(cfg.clone())
            .unwrap()
            .run(&mut backstep::sim::OpenLoop)
            .map_or(f64::INFINITY, |t| *t.norm.last().unwrap() / t.norm[0]);
        growing += usize::from(open > 1.0);
        eprintln!(
            "plant {k:2}: λ = {a:.2}(1 {b:+.2} sin πx), μ = {c:.2}(1 {d:+.2} cos πx), q = {q:+.2}, θ = {theta:+.2?}: ‖·‖(20)/‖·‖(0) = {ratio:.1e}, open loop {open:.1e}"
        );
        assert!(ratio.is_finite() && ratio < 1e-3, "plant {k}: {ratio:e}");
        worst = worst.max(ratio);
    }
    eprintln!("worst ratio {worst:.2e}; {growing} of 20 open loops grow");
    assert!(growing >= 10, "{growing} of 20 open loops grow");
}
