//! Adaptive output feedback: the canonical model against the simulated plant, the loop with
//! the true canonical form, and the adaptive loop on the paper plant from m̂ = 0.

use backstep::adaptive::{AdaptiveOutputConfig, AdaptiveOutputFeedback, Estimator};
use backstep::kernel::{Canonical, ConvolutionSolver, Sensor};
use backstep::sim::{
    ClosedLoop, Measured, NoisySensor, OutputController, Profile, Setup, SimConfig, Trajectory,
};
use backstep::PlantParams;

mod common;

fn config(p: &PlantParams, n: usize, dt: f64, t_final: f64) -> SimConfig {
    SimConfig {
        plant: (*p).into(),
        n,
        dt,
        t_final,
        ..SimConfig::default()
    }
}

/// Applies a rich open-loop input (smooth, zero at t = 0, so that from the zero state nothing
/// is discontinuous) and records y and U.
struct Recorder {
    setup: Setup,
    y: Vec<f64>,
    u: Vec<f64>,
}

impl OutputController for Recorder {
    fn name(&self) -> &str {
        "recorder"
    }
    fn setup(&self) -> Option<&Setup> {
        Some(&self.setup)
    }
    fn control(&mut self, t: f64) -> backstep::Result<f64> {
        Ok(0.3 * (1.7 * t).sin() + 0.2 * (4.1 * t).sin() - 0.1 * (0.6 * t).sin())
    }
    fn observe(&mut self, _t: f64, y_old: f64, y_new: f64, u: f64) -> backstep::Result<()> {
        if self.y.is_empty() {
            self.y.push(y_old);
        }
        self.y.push(y_new);
        self.u.push(u);
        Ok(())
    }
}

/// The static model y = ρ ν(0) + ⟨θ, P(0,·)⟩ + ⟨κ, M(0,·)⟩ evaluated on recorded y, U (linear
/// interpolation of y in time, U held over each step), its largest |ε| on [t_F + 0.25, T].
fn model_error(p: &PlantParams, c: &Canonical, y: &[f64], u: &[f64], dt: f64) -> f64 {
    let n = c.theta.len() - 1;
    let at = |v: &[f64], s: f64| {
        if s < 0.0 {
            return 0.0;
        }
        let q = s / dt;
        let i = q.floor() as usize;
        if i + 1 >= v.len() {
            return v[v.len() - 1];
        }
        let f = q - i as f64;
        (1.0 - f) * v[i] + f * v[i + 1]
    };
    // U is held over each step, as the plant applies it.
    let held = |v: &[f64], s: f64| {
        if s < 0.0 {
            return 0.0;
        }
        v[((s / dt + 1e-9).floor() as usize).min(v.len() - 1)]
    };
    let t_f = 1.0 / p.lambda + 1.0 / p.mu;
    let h = 1.0 / n as f64;
    let w = |j: usize| if j == 0 || j == n { 0.5 * h } else { h };
    (0..u.len())
        .filter(|&k| k as f64 * dt >= t_f + 0.25)
        .map(|k| {
            let t = k as f64 * dt;
            let y_hat = c.rho * held(u, t - 1.0 / p.mu)
                + (0..=n)
                    .map(|j| {
                        let x = j as f64 * h;
                        w(j) * (c.theta[j] * at(y, t - x / p.mu) / p.mu
                            + c.kappa[j] * p.q * at(y, t - 1.0 / p.mu - x / p.lambda))
                    })
                    .sum::<f64>();
            (y[k] - y_hat).abs()
        })
        .fold(0.0, f64::max)
}

fn open_loop(p: &PlantParams, n: usize, dt: f64) -> (Vec<f64>, Vec<f64>) {
    let sim = ClosedLoop::new(SimConfig {
        psi0: Profile::Constant { value: 0.0 },
        phi0: Profile::Constant { value: 0.0 },
        ..config(p, n, dt, 6.0)
    })
    .unwrap();
    let recorder = Recorder {
        setup: sim.setup().clone(),
        y: Vec::new(),
        u: Vec::new(),
    };
    let mut c = Measured::new(recorder, NoisySensor::new(Sensor::AntiCollocated, 0.0, 0));
    sim.run(&mut c).unwrap();
    let r = c.controller();
    (r.y.clone(), r.u.clone())
}

/// Measured: max |ε| on [t_F + 0.25, 6] for the paper plant, N = 50 / 100 / 200 with
/// dt = 0.25 dx: 5.7e-4 / 2.0e-4 / 7.1e-5 (order 1.5: the plant's interpolation smears the
/// steps of the held input); with ρ, θ (5 % up) and κ (5 % down) off, 0.24. The second plant:
/// 5.9e-5 / 1.4e-5 / 3.8e-6 (order 2), perturbed 1.5e-2.
#[test]
fn the_true_canonical_model_predicts_the_plant_output_under_refinement() {
    let plants = [
        PlantParams::paper(),
        PlantParams::new(1.5, 0.8, -0.6, [0.3, -0.8, 0.9, -0.4]).unwrap(),
    ];
    for p in plants {
        let err = |n: usize| {
            let dt = 0.25 / n as f64;
            let (y, u) = open_loop(&p, n, dt);
            let c = Canonical::of(&p, n).unwrap();
            let off = Canonical {
                rho: 1.05 * c.rho,
                theta: c.theta.iter().map(|v| 1.05 * v).collect(),
                kappa: c.kappa.iter().map(|v| 0.95 * v).collect(),
            };
            (
                model_error(&p, &c, &y, &u, dt),
                model_error(&p, &off, &y, &u, dt),
            )
        };
        let (e1, off1) = err(50);
        let (e2, _) = err(100);
        let (e3, _) = err(200);
        eprintln!("{p:?}: {e1:.2e} {e2:.2e} {e3:.2e}, perturbed {off1:.2e}");
        assert!(e3 < 1e-3, "{e3:.2e}");
        assert!(
            (e1 / e2).log2() > 1.3 && (e2 / e3).log2() > 1.3,
            "{e1:.2e} {e2:.2e} {e3:.2e}"
        );
        assert!(off1 > 30.0 * e1, "perturbed {off1:.2e} vs {e1:.2e}");
    }
}

fn adaptive_run(
    p: &PlantParams,
    n: usize,
    dt: f64,
    t_final: f64,
    cfg: AdaptiveOutputConfig,
    truth: bool,
    noise: f64,
) -> Trajectory {
    let sim = ClosedLoop::new(config(p, n, dt, t_final)).unwrap();
    let setup = sim.setup().clone();
    let source = ConvolutionSolver::new(p.mu, n).unwrap();
    let mut c = AdaptiveOutputFeedback::new(&setup, cfg, source).unwrap();
    if truth {
        let form = Canonical::of(p, n).unwrap();
        c.set_estimates(form.rho, &form.theta, &form.kappa);
    }
    let mut c = Measured::new(c, NoisySensor::new(Sensor::AntiCollocated, noise, 7));
    sim.run(&mut c).unwrap()
}

fn norm_at(tr: &Trajectory, t: f64) -> f64 {
    let k = tr.t.iter().position(|&s| s >= t - 1e-9).unwrap();
    tr.norm[k]
}

/// With the true ρ, θ, κ (gains so small that the estimates stay put) the loop brings the
/// state to zero at 2 t_F: the filters are exact from t_F, the canonical β(1) is zero from
/// there, and the two transports clear the rest.
#[test]
fn with_the_true_canonical_form_the_state_reaches_zero_at_two_t_f() {
    let tiny = AdaptiveOutputConfig {
        gamma_rho: 1e-12,
        gamma_theta: 1e-12,
        gamma_kappa: 1e-12,
        ..AdaptiveOutputConfig::default()
    };
    let p = PlantParams::paper();
    let tr = adaptive_run(&p, 100, 0.0025, 6.0, tiny, true, 0.0);
    let before = norm_at(&tr, 3.5);
    let after = norm_at(&tr, 4.2);
    eprintln!(
        "‖·‖ at 3.5: {before:.2e}, at 4.2: {after:.2e}, at 6: {:.2e}",
        tr.norm.last().unwrap()
    );
    assert!(before > 1e-2, "{before:.2e}");
    assert!(after < 1e-3 * before.max(1.0), "{after:.2e}");
}

/// The reference run: paper plant, N = 100, dt = 0.005, estimates from ρ̂ = 1, θ̂ = κ̂ = 0,
/// gradient gains 5. Measured: ‖ψ‖ + ‖φ‖ = 39.5 at t = 5, 0.691 at 10, 1.79e-6 at 20,
/// 2.12e-12 at 30, peak 75.6; at N = 200: 39.8, 0.647, 5.4e-8, 1.2e-13, peak 75.7 (the same
/// transient; the tails differ at the level of the discretisation). ρ̂ stays in [1, 1.284].
#[test]
fn the_paper_plant_converges_from_zero_estimates_at_two_resolutions() {
    let p = PlantParams::paper();
    let cfg = AdaptiveOutputConfig::default();
    let coarse = adaptive_run(&p, 100, 0.005, 30.0, cfg, false, 0.0);
    let fine = adaptive_run(&p, 200, 0.005, 30.0, cfg, false, 0.0);
    for tr in [&coarse, &fine] {
        let (a, b, c) = (norm_at(tr, 10.0), norm_at(tr, 20.0), norm_at(tr, 30.0));
        let peak = tr.norm.iter().cloned().fold(0.0, f64::max);
        eprintln!("‖·‖ at 10, 20, 30: {a:.2e} {b:.2e} {c:.2e}; peak {peak:.1}");
        assert!(c < 1e-6 && b < 1e-4, "{b:.2e} {c:.2e}");
    }
    for t in [2.0, 5.0, 10.0] {
        let (a, b) = (norm_at(&coarse, t), norm_at(&fine, t));
        assert!((a - b).abs() < 0.1 * a, "t = {t}: {a:.3e} vs {b:.3e}");
    }
    // Every ρ̂ inside its bounds (the projection), and θ̂, κ̂ at the end.
    let sim = ClosedLoop::new(config(&p, 100, 0.005, 1.0)).unwrap();
    let bounds = cfg.bounds(sim.setup()).unwrap();
    assert!(coarse
        .rho_hat
        .iter()
        .all(|r| (bounds.rho[0]..=bounds.rho[1]).contains(r)));
    assert!(coarse.theta_hat.iter().all(|v| v.abs() <= bounds.theta));
    assert!(coarse.kappa_hat.iter().all(|v| v.abs() <= bounds.kappa));
    assert_eq!(coarse.rho_hat.len(), coarse.t.len());
    assert_eq!(coarse.theta_hat.len(), 101);
}

/// Least squares on the same run: measured 0.080 at t = 10, 7.6e-8 at 20, 3.0e-13 at 30,
/// peak 63.5.
#[test]
fn least_squares_converges_on_the_paper_plant() {
    let cfg = AdaptiveOutputConfig {
        estimator: Estimator::LeastSquares,
        ..AdaptiveOutputConfig::default()
    };
    let tr = adaptive_run(&PlantParams::paper(), 100, 0.005, 30.0, cfg, false, 0.0);
    let c = norm_at(&tr, 30.0);
    assert!(c < 1e-6, "{c:.2e}");
}

/// σ = 0.01 on every sample of y (N = 50): measured ‖ψ‖ + ‖φ‖ ≤ 6.8e-3 over the last 10 time
/// units,
/// and the same seed gives the same run bit for bit.
#[test]
fn sensor_noise_keeps_the_loop_bounded_and_reproducible() {
    let p = PlantParams::paper();
    let cfg = AdaptiveOutputConfig::default();
    let a = adaptive_run(&p, 50, 0.005, 30.0, cfg, false, 0.01);
    let b = adaptive_run(&p, 50, 0.005, 30.0, cfg, false, 0.01);
    assert_eq!(a.norm, b.norm);
    let tail = a.norm[a.t.len() - 2000..]
        .iter()
        .cloned()
        .fold(0.0, f64::max);
    eprintln!("largest ‖·‖ on [20, 30] with σ = 0.01: {tail:.3e}");
    assert!(tail < 0.5, "{tail:.3e}");
}

#[test]
fn settings_the_design_cannot_take_are_refused() {
    let p = PlantParams::paper();
    let setup = |p: &PlantParams, dt: f64| {
        ClosedLoop::new(config(p, 50, dt, 1.0))
            .unwrap()
            .setup()
            .clone()
    };
    let new = |s: &Setup, cfg: AdaptiveOutputConfig| {
        AdaptiveOutputFeedback::new(s, cfg, ConvolutionSolver::new(s.plant.mu, s.n).unwrap())
            .map(|_| ())
            .unwrap_err()
            .to_string()
    };
    let cfg = AdaptiveOutputConfig::default();
    let q0 = PlantParams { q: 0.0, ..p };
    assert!(new(&setup(&q0, 0.005), cfg).contains("q ≠ 0"));
    let slow = PlantParams { mu: 4.0, ..p };
    assert!(new(&setup(&slow, 0.3), cfg).contains("dt ≤ 1/μ"));
    let far = AdaptiveOutputConfig {
        rho_hat0: 100.0,
        ..cfg
    };
    assert!(new(&setup(&p, 0.005), far).contains("rho_hat0"));
    let gain = AdaptiveOutputConfig {
        gamma_theta: -1.0,
        ..cfg
    };
    assert!(new(&setup(&p, 0.005), gain).contains("gamma_theta"));
    let huge = ClosedLoop::new(config(&p, 20_000, 0.005, 0.005))
        .unwrap()
        .setup()
        .clone();
    let ls = AdaptiveOutputConfig {
        estimator: Estimator::LeastSquares,
        ..cfg
    };
    assert!(new(&huge, ls).contains("covariance"));
    let varying = ClosedLoop::new(SimConfig {
        plant: common::varying(),
        n: 50,
        t_final: 1.0,
        ..SimConfig::default()
    })
    .unwrap()
    .setup()
    .clone();
    assert!(new(&varying, cfg).contains("constant λ, μ and unit shapes"));
    let s = setup(&p, 0.005);
    let wrong_grid = AdaptiveOutputFeedback::new(&s, cfg, ConvolutionSolver::new(1.0, 40).unwrap());
    assert!(wrong_grid.is_err());
}
