//! The adaptive controller: filter identity, projection, and the paper's run.

use backstep::adaptive::{AdaptiveConfig, AdaptiveController, Filters};
use backstep::grid::l2_norm;
use backstep::sim::{simulate, Controller, ExactBackstepping, PlantState, SimConfig, Trajectory};
use backstep::{NumericalGains, PlantParams};
use proptest::prelude::*;

fn adaptive_run(cfg: &SimConfig, acfg: AdaptiveConfig) -> backstep::Result<Trajectory> {
    let mut source = NumericalGains::new(&cfg.plant, cfg.n)?;
    let mut c = AdaptiveController::new(acfg, &cfg.plant, cfg.n, cfg.dt, cfg.scheme, &mut source)?;
    simulate(cfg, &mut c, |_, _, _| {})
}

fn value_at<T: Copy>(tr: &Trajectory, v: &[T], t: f64) -> T {
    v[tr.t.iter().position(|&s| s >= t - 1e-9).unwrap()]
}

/// Exact backstepping that also runs the swapping filters and records the prediction errors
/// with the true m.
struct FilterProbe {
    inner: ExactBackstepping,
    filters: Filters,
    plant: PlantParams,
    errors: Vec<(f64, f64)>,
}

impl Controller for FilterProbe {
    fn name(&self) -> &str {
        "probe"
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
        let n = new.psi.len() - 1;
        self.filters.z3[n] = u;
        self.filters.step(old, new, u);
        let mut psi_hat = vec![0.0; n + 1];
        let mut phi_hat = vec![0.0; n + 1];
        self.filters
            .estimates(&self.plant.m, self.plant.q, &mut psi_hat, &mut phi_hat);
        // φ̂(1) = z3(1) = U(t_{k+1}) is not known yet; compare on [0, 1).
        let e: Vec<f64> = new.psi.iter().zip(&psi_hat).map(|(a, b)| a - b).collect();
        let tau: Vec<f64> = new.phi[..n]
            .iter()
            .zip(&phi_hat[..n])
            .map(|(a, b)| a - b)
            .collect();
        let tau_max = tau.iter().fold(0.0_f64, |a, b| a.max(b.abs()));
        self.errors.push((t + 0.005, l2_norm(&e) + tau_max));
        Ok(())
    }
}

/// (error at t = 0.5, max error for t ≥ 1.5) of the prediction with the true m.
fn prediction_errors(n: usize, dt: f64) -> (f64, f64) {
    let cfg = SimConfig {
        n,
        dt,
        t_final: 3.0,
        ..SimConfig::default()
    };
    let p = cfg.plant;
    let mut source = NumericalGains::new(&p, cfg.n).unwrap();
    let mut probe = FilterProbe {
        inner: ExactBackstepping::new(&mut source, &p.m).unwrap(),
        filters: Filters::new(&p, cfg.n, cfg.dt, cfg.scheme, 2.0).unwrap(),
        plant: p,
        errors: vec![],
    };
    simulate(&cfg, &mut probe, |_, _, _| {}).unwrap();
    let early = probe.errors.iter().find(|(t, _)| *t >= 0.5).unwrap().1;
    // The filters start at 2 against zero boundary data; the jump this leaves is smeared over a
    // few cells by the interpolation and needs ~0.5 beyond 1/λ = 1/μ = 1 to leave the domain.
    let late = probe
        .errors
        .iter()
        .filter(|(t, _)| *t >= 1.5)
        .map(|e| e.1)
        .fold(0.0, f64::max);
    (early, late)
}

#[test]
fn prediction_errors_vanish_after_the_transport_time_with_true_parameters() {
    let (early, late) = prediction_errors(50, 0.005);
    let (_, late_fine) = prediction_errors(100, 0.0025);
    eprintln!("prediction error: at t = 0.5 {early:.2e}, max after t = 1.5 {late:.2e} (N = 50), {late_fine:.2e} (N = 100)");
    assert!(early > 1.0);
    assert!(
        late < 1e-2,
        "prediction error after max(1/λ, 1/μ) is {late:e}"
    );
    assert!(
        late_fine < late / 2.0,
        "the remaining error is not discretisation error"
    );
}

#[test]
fn paper_run_converges_and_estimates_settle() {
    let cfg = SimConfig::default();
    let tr = adaptive_run(&cfg, AdaptiveConfig::default()).unwrap();
    let m = cfg.plant.m;
    let m6 = value_at(&tr, &tr.m_hat, 6.0);
    let m10 = *tr.m_hat.last().unwrap();
    let n10 = *tr.norm.last().unwrap();
    eprintln!(
        "adaptive paper run: ‖·‖(10) = {n10:.2e}, m̂(6) = {m6:.4?}, m̂(10) = {m10:.4?}, m = {m:?}"
    );
    assert!(n10 < 1e-4, "norm at t = 10 is {n10:e}");
    assert!(
        (m10[2] - m[2]).abs() < 0.2 && (m10[3] - m[3]).abs() < 0.2,
        "m̂3, m̂4 = {m10:?}"
    );
    for i in 0..4 {
        assert!(
            (m10[i] - m6[i]).abs() < 0.05,
            "m̂{} still moving after t = 6",
            i + 1
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, failure_persistence: None, ..ProptestConfig::default() })]

    /// |m̂_i| never exceeds m̄_i by more than one Euler step, from any start (also at the bound).
    #[test]
    fn projection_keeps_estimates_within_bounds(
        m_bar in prop::array::uniform4(0.3f64..4.0),
        start in prop::array::uniform4(-1.2f64..1.2),
        rho in prop::array::uniform4(1.0f64..400.0),
    ) {
        // start ∈ [−1.2, 1.2]: |start| ≥ 1 puts m̂_i(0) exactly on the bound.
        let m_hat0: [f64; 4] = std::array::from_fn(|i| start[i].clamp(-1.0, 1.0) * m_bar[i]);
        let cfg = SimConfig { n: 20, dt: 0.01, t_final: 2.0, ..SimConfig::default() };
        let acfg = AdaptiveConfig { rho, m_bar, m_hat0, filter0: 2.0 };
        match adaptive_run(&cfg, acfg) {
            Ok(tr) => {
                for i in 0..4 {
                    let step = tr.m_hat.windows(2).map(|w| (w[1][i] - w[0][i]).abs()).fold(0.0, f64::max);
                    let worst = tr.m_hat.iter().map(|m| m[i].abs()).fold(0.0, f64::max);
                    prop_assert!(worst <= m_bar[i] + step + 1e-12, "m̂{} reached {worst} > {} + {step}", i + 1, m_bar[i]);
                }
            }
            Err(e) => prop_assert!(matches!(e, backstep::Error::Diverged { .. }), "{e}"),
        }
    }
}
