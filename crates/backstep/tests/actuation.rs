//! The proximal reflection, the design that keeps part of it, the input delay, and the
//! principal part's delay robustness (docs/actuation.md), on pure transport: λ = μ = 1, m = 0,
//! q = 1, so τ = 2 and the kernels vanish.
//!
//! The runs use the upwind scheme at dt = dx (N = 200, dt = 0.005, CFL 1), where a step is an
//! exact shift: the grid adds no damping to the band of roots near Im s = π/δ that decides
//! the loop's stability (the characteristic scheme's interpolating substeps damp it away).

use backstep::margin::PrincipalPart;
use backstep::plant::Coefficient;
use backstep::sim::{ActuatorConfig, ClosedLoop, ExactBackstepping, SimConfig};
use backstep::transport::Scheme;
use backstep::VaryingPlant;
use num_complex::Complex64;

const DT: f64 = 0.005;
const DELTA: f64 = 2.0 * DT;

fn transport(rho: f64, t_final: f64) -> SimConfig {
    SimConfig {
        plant: VaryingPlant {
            lambda: 1.0.into(),
            mu: 1.0.into(),
            q: 1.0,
            m: [0.0; 4].map(Coefficient::Constant),
            reflection: rho,
            ..VaryingPlant::default()
        },
        n: 200,
        dt: DT,
        t_final,
        scheme: Scheme::Upwind,
        ..SimConfig::default()
    }
}

/// The exact law with ρ̃ kept, behind the input delay δ.
fn run(rho: f64, rho_tilde: f64, delay: f64, t_final: f64) -> backstep::sim::Trajectory {
    let sim = ClosedLoop::new(transport(rho, t_final))
        .unwrap()
        .with_actuator(ActuatorConfig {
            delay,
            ..ActuatorConfig::default()
        })
        .unwrap();
    let setup = sim.setup();
    let gains = setup.actual_gains(sim.plant()).unwrap();
    let mut c = ExactBackstepping::new(setup, gains)
        .unwrap()
        .with_reflection(rho, rho_tilde)
        .unwrap();
    sim.run(&mut c).unwrap()
}

/// −(1/2π) Δ arg f(σ + iω) over one period ω ∈ [0, 2π/δ) of f (τ/δ = 200 is whole): the
/// number of roots right of Re s = σ in the period (the horizontal edges cancel, and f → 1
/// far right). The phase is followed by bisection wherever it jumps by more than 0.3 rad.
fn roots_right_of(p: &PrincipalPart, sigma: f64) -> i64 {
    fn arg_change(p: &PrincipalPart, sigma: f64, w0: f64, w1: f64, depth: u32) -> f64 {
        let f = |w: f64| p.characteristic(Complex64::new(sigma, w), DELTA);
        let d = (f(w1) / f(w0)).arg();
        if d.abs() < 0.3 || depth == 0 {
            return d;
        }
        let mid = 0.5 * (w0 + w1);
        arg_change(p, sigma, w0, mid, depth - 1) + arg_change(p, sigma, mid, w1, depth - 1)
    }
    let period = 2.0 * std::f64::consts::PI / DELTA;
    let steps = 20_000;
    let h = period / steps as f64;
    let total: f64 = (0..steps)
        .map(|k| arg_change(p, sigma, k as f64 * h, (k + 1) as f64 * h, 40))
        .sum();
    (-total / (2.0 * std::f64::consts::PI)).round() as i64
}

#[test]
fn abscissa_matches_an_independent_count_of_roots_by_the_argument_principle() {
    for rho_tilde in [0.0, 0.3, 0.5] {
        let p = PrincipalPart::new(1.0, 0.6, rho_tilde, 2.0).unwrap();
        let s = p.spectral_abscissa(DELTA).unwrap().unwrap();
        assert_eq!(
            roots_right_of(&p, s + 1e-3),
            0,
            "ρ̃ = {rho_tilde}, abscissa {s}"
        );
        assert!(
            roots_right_of(&p, s - 1e-3) > 0,
            "ρ̃ = {rho_tilde}, abscissa {s}"
        );
    }
}

#[test]
fn full_cancellation_loses_robustness_where_the_theory_says() {
    // γ = |q| (|ρ| + |ρ − ρ̃|): 1.2 at ρ = 0.6, ρ̃ = 0; 0.9 at ρ̃ = 0.3; 0.8 at ρ = 0.4, ρ̃ = 0.
    let p = PrincipalPart::new(1.0, 0.6, 0.0, 2.0).unwrap();
    assert!(!p.delay_robust());
    let limit = p.limit_abscissa().unwrap();
    assert!((limit - 1.2_f64.ln() / 2.0).abs() < 1e-15);
    // δ → 0: the abscissa at δ tends to the limit (the e^{−σδ} factor is all that differs).
    let at = |d: f64| p.spectral_abscissa(d).unwrap().unwrap();
    assert!((at(0.01) - limit).abs() < 1e-3, "{} vs {limit}", at(0.01));
    assert!((at(1e-4) - limit).abs() < 1e-5, "{} vs {limit}", at(1e-4));
    assert!(PrincipalPart::new(1.0, 0.6, 0.3, 2.0)
        .unwrap()
        .delay_robust());
    assert!(PrincipalPart::new(1.0, 0.4, 0.0, 2.0)
        .unwrap()
        .delay_robust());
}

/// The fitted growth rate of the run against the abscissa, both sides of both thresholds:
/// ρ at full cancellation (2|ρ| = 1) and ρ̃ at ρ = 0.6 (0.6 + |0.6 − ρ̃| = 1, ρ̃ = 0.2).
#[test]
fn fitted_growth_rate_has_the_sign_of_the_abscissa_and_approaches_it_from_below() {
    for (rho, rho_tilde) in [(0.6, 0.0), (0.4, 0.0), (0.6, 0.1), (0.6, 0.3), (0.6, 0.6)] {
        let p = PrincipalPart::new(1.0, rho, rho_tilde, 2.0).unwrap();
        let root = p.spectral_abscissa(DELTA).unwrap().unwrap();
        let tr = run(rho, rho_tilde, DELTA, 30.0);
        let (fit, window) = tr.growth_rate().unwrap();
        assert_eq!(window, [15.0, 30.0]);
        assert_eq!(
            fit > 0.0,
            root > 0.0,
            "ρ = {rho}, ρ̃ = {rho_tilde}: fit {fit}, root {root}"
        );
        assert!(
            fit < root + 2e-3,
            "ρ = {rho}, ρ̃ = {rho_tilde}: fit {fit}, root {root}"
        );
        assert!(
            fit > root - 0.05,
            "ρ = {rho}, ρ̃ = {rho_tilde}: fit {fit}, root {root}"
        );
    }
}

#[test]
fn the_boundary_holds_the_reflection_and_the_delayed_law() {
    // U_k = −ρ ψ_k(1) (kernels 0, ρ̃ = 0) acts two steps later: φ(1) = ρ (ψ_k(1) − ψ_{k−2}(1)).
    let (rho, n) = (0.6, 200);
    let sim = ClosedLoop::new(transport(rho, 1.0))
        .unwrap()
        .with_actuator(ActuatorConfig {
            delay: DELTA,
            ..ActuatorConfig::default()
        })
        .unwrap();
    let setup = sim.setup();
    let gains = setup.actual_gains(sim.plant()).unwrap();
    let mut c = ExactBackstepping::new(setup, gains)
        .unwrap()
        .with_reflection(rho, 0.0)
        .unwrap();
    let mut psi1 = Vec::new();
    let mut worst = 0.0_f64;
    sim.run_observed(&mut c, |k, _, state| {
        psi1.push(state.psi[n]);
        let delayed = if k >= 2 { psi1[k - 2] } else { 0.0 };
        let want = rho * (state.psi[n] - delayed);
        worst = worst.max((state.phi[n] - want).abs());
    })
    .unwrap();
    assert!(worst < 1e-12, "{worst}");
}

#[test]
fn without_delay_full_cancellation_converges_in_finite_time() {
    // δ = 0, ρ̃ = 0: φ(1) = 0 from t = 0 on, so the state is gone after τ = 2 (exact shifts).
    let tr = run(0.6, 0.0, 0.0, 3.0);
    let after = tr.norm[tr.t.iter().position(|&t| t >= 2.0 + 2.0 * DT).unwrap()];
    assert!(after < 1e-12, "{after}");
}

#[test]
fn a_plant_with_varying_coefficients_reflects_at_the_actuated_end_too() {
    // Open loop (U = 0) on λ(x) = 1 + 0.5x, μ(x) = 1.5 − 0.5x, couplings m(x): the boundary node
    // holds φ(1) = ρ ψ(1) at every sample, and the reflection changes the run.
    let e = |s: &str| Coefficient::Expression(s.into());
    let plant = |rho: f64| VaryingPlant {
        lambda: e("1 + 0.5*x"),
        mu: e("1.5 - 0.5*x"),
        m: [e("0.2*x"), e("0.3"), e("0.5 - 0.2*x"), e("0.1")],
        reflection: rho,
        ..VaryingPlant::default()
    };
    let cfg = |rho: f64| SimConfig {
        plant: plant(rho),
        t_final: 2.0,
        ..SimConfig::default()
    };
    let n = cfg(0.0).n;
    let mut worst = 0.0_f64;
    let sim = ClosedLoop::new(cfg(0.7)).unwrap();
    let reflected = sim
        .run_observed(&mut backstep::sim::OpenLoop, |_, _, s| {
            worst = worst.max((s.phi[n] - 0.7 * s.psi[n]).abs());
        })
        .unwrap();
    assert_eq!(worst, 0.0);
    let plain = ClosedLoop::new(cfg(0.0))
        .unwrap()
        .run(&mut backstep::sim::OpenLoop)
        .unwrap();
    let (a, b) = (reflected.norm.last().unwrap(), plain.norm.last().unwrap());
    assert!((a - b).abs() > 1e-3 * b, "{a} vs {b}");
}

/// ‖ψ‖ + ‖φ‖ at t = 1 of the open loop on the paper's couplings with reflection ρ, on N
/// intervals with dt = `cfl`/N (the characteristic scheme), from data that match both
/// boundary conditions: ψ0 = 1, φ0 = 1 + a sin x with 1 + a sin 1 = ρ, so ψ0(0) = q φ0(0)
/// and φ0(1) = ρ ψ0(1).
fn open_loop_norm(n: usize, rho: f64, cfl: f64) -> f64 {
    let cfg = SimConfig {
        plant: VaryingPlant {
            reflection: rho,
            ..VaryingPlant::default()
        },
        n,
        dt: cfl / n as f64,
        t_final: 1.0,
        psi0: backstep::sim::Profile::Constant { value: 1.0 },
        phi0: backstep::sim::Profile::Sine {
            amplitude: (rho - 1.0) / 1.0_f64.sin(),
            frequency: 1.0,
            offset: 1.0,
        },
        ..SimConfig::default()
    };
    let tr = ClosedLoop::new(cfg)
        .unwrap()
        .run(&mut backstep::sim::OpenLoop)
        .unwrap();
    *tr.norm.last().unwrap()
}

/// Observed orders log2(|v_i − v_{i+1}| / |v_{i+1} − v_{i+2}|) on N = 50·2^i.
fn orders(rho: f64, cfl: f64) -> Vec<f64> {
    let v: Vec<f64> = [50, 100, 200, 400, 800]
        .map(|n| open_loop_norm(n, rho, cfl))
        .to_vec();
    (0..3)
        .map(|i| ((v[i] - v[i + 1]) / (v[i + 1] - v[i + 2])).abs().log2())
        .collect()
}

#[test]
fn the_reflecting_plant_converges_at_second_order_under_refinement() {
    // Measured: ρ = 0.5 at CFL 1 (two substeps of ½): 2.07, 2.06, 2.05 (ρ = 0: 2.12, 2.18,
    // 2.20); at CFL ¼ the reflecting plant is pre-asymptotic on coarse grids: 0.57, 1.42, 1.66
    // (ρ = 0: 1.81, 1.79, 1.81), its differences 3.6e-6, 2.4e-6, 9.0e-7, 2.9e-7.
    for p in orders(0.5, 1.0) {
        assert!((1.8..2.4).contains(&p), "CFL 1: observed order {p}");
    }
    let p = orders(0.5, 0.25);
    assert!(
        p[1] < p[2] && (1.5..2.5).contains(&p[2]),
        "CFL ¼: observed orders {p:?}"
    );
}
