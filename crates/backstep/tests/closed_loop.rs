//! Known-parameter backstepping closed loop and the open-loop baseline (paper's case).

use backstep::sim::{simulate, ExactBackstepping, OpenLoop, SimConfig, Trajectory};
use backstep::transport::Scheme;
use backstep::{NumericalGains, PlantParams};

fn norm_at(tr: &Trajectory, t: f64) -> f64 {
    let k = tr.t.iter().position(|&s| s >= t - 1e-9).unwrap();
    tr.norm[k]
}

fn exact_run(cfg: &SimConfig) -> Trajectory {
    let mut source = NumericalGains::new(&cfg.plant, cfg.n).unwrap();
    let mut c = ExactBackstepping::new(&mut source, &cfg.plant.m).unwrap();
    simulate(cfg, &mut c, |_, _, _| {}).unwrap()
}

#[test]
fn exact_backstepping_reaches_zero_after_the_finite_time_and_stays_there() {
    let cfg = SimConfig::default();
    let tr = exact_run(&cfg);
    let (n2, n3, n10) = (norm_at(&tr, 2.0), norm_at(&tr, 3.0), norm_at(&tr, 10.0));
    eprintln!(
        "exact, N = 50: ‖·‖(0) = {:.3}, (2) = {n2:.2e}, (3) = {n3:.2e}, (10) = {n10:.2e}",
        tr.norm[0]
    );
    assert!(n3 <= 1e-2, "norm at t = 3 is {n3:e}");
    assert!(n10 <= 1e-6, "norm at t = 10 is {n10:e}");
    // Stays there: no growth over the second half of the run.
    let late = tr.norm[tr.t.iter().position(|&s| s >= 5.0).unwrap()..].to_vec();
    assert!(late.windows(400).all(|w| w[w.len() - 1] <= w[0] * 1.01));
}

#[test]
fn exact_backstepping_converges_with_the_upwind_scheme_and_for_unequal_speeds() {
    let cfg = SimConfig {
        scheme: Scheme::Upwind,
        ..SimConfig::default()
    };
    let tr = exact_run(&cfg);
    eprintln!(
        "exact upwind: ‖·‖(3) = {:.2e}, (10) = {:.2e}",
        norm_at(&tr, 3.0),
        norm_at(&tr, 10.0)
    );
    assert!(norm_at(&tr, 10.0) < 1e-6);

    let cfg = SimConfig {
        plant: PlantParams::new(1.5, 0.8, 0.7, [0.5, 1.2, 2.0, -0.3]).unwrap(),
        n: 100,
        dt: 0.004,
        ..SimConfig::default()
    };
    let tr = exact_run(&cfg);
    let t_star = 1.0 / 1.5 + 1.0 / 0.8;
    eprintln!(
        "exact λ≠μ: ‖·‖(t*+1) = {:.2e}, (10) = {:.2e}",
        norm_at(&tr, t_star + 1.0),
        norm_at(&tr, 10.0)
    );
    assert!(norm_at(&tr, t_star + 1.0) < 1e-2 * tr.norm[0]);
    assert!(norm_at(&tr, 10.0) < 1e-6);
}

#[test]
fn open_loop_is_unstable_for_the_paper_case() {
    let tr = simulate(&SimConfig::default(), &mut OpenLoop, |_, _, _| {}).unwrap();
    let (n0, n5, n10) = (tr.norm[0], norm_at(&tr, 5.0), norm_at(&tr, 10.0));
    eprintln!("open loop: {n0:.3} → {n5:.3e} → {n10:.3e}");
    assert!(n10 > 10.0 * n0 && n10 > 2.0 * n5);
    assert!(tr.u.iter().all(|&u| u == 0.0));
}

/// At an integer CFL number an exact characteristic shift splits the grid into sub-lattices
/// the boundary input cannot steer; the internal sub-steps must keep the loop stable there
/// (dx = 0.005 and dx = 0.0025 with dt = 0.005, CFL 1 and 2).
#[test]
fn exact_backstepping_converges_at_integer_cfl_numbers() {
    for n in [200, 400] {
        let cfg = SimConfig {
            n,
            ..SimConfig::default()
        };
        let tr = exact_run(&cfg);
        eprintln!(
            "exact, N = {n}, CFL {}: ‖·‖(10) = {:.2e}",
            n as f64 * cfg.dt,
            norm_at(&tr, 10.0)
        );
        assert!(norm_at(&tr, 10.0) < 1e-6, "N = {n}");
    }
}

#[test]
fn a_diverging_run_stops_with_an_error_naming_the_time() {
    let cfg = SimConfig {
        plant: PlantParams::new(1.0, 1.0, 1.0, [4.0, 4.0, 4.0, 4.0]).unwrap(),
        divergence_bound: 1e3,
        ..SimConfig::default()
    };
    let err = simulate(&cfg, &mut OpenLoop, |_, _, _| {}).unwrap_err();
    let msg = err.to_string();
    eprintln!("{msg}");
    assert!(matches!(err, backstep::Error::Diverged { time, .. } if time > 0.0 && time < 10.0));
    assert!(msg.starts_with("simulation diverged at t = "), "{msg}");
}
