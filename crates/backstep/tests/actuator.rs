//! The actuator between controller and plant (docs/actuation.md): the zero-order hold
//! converges to the continuous loop as H → 0, the saturation and the rate limit bound what
//! reaches the plant.

use backstep::sim::{
    ActuatorConfig, ClosedLoop, ExactBackstepping, SimConfig, Trajectory, TriggerConfig,
    TriggerKind,
};

/// The exact law on the paper's plant (λ = μ = q = 1, m = (0.4, 0.6, 1, 0.8)) at N, dt, T,
/// behind `actuator`.
fn exact(n: usize, dt: f64, t_final: f64, actuator: ActuatorConfig) -> Trajectory {
    let sim = ClosedLoop::new(SimConfig {
        n,
        dt,
        t_final,
        ..SimConfig::default()
    })
    .unwrap()
    .with_actuator(actuator)
    .unwrap();
    let setup = sim.setup();
    let gains = setup.actual_gains(sim.plant()).unwrap();
    let mut c = ExactBackstepping::new(setup, gains).unwrap();
    sim.run(&mut c).unwrap()
}

fn held(hold: f64) -> ActuatorConfig {
    ActuatorConfig {
        hold,
        ..ActuatorConfig::default()
    }
}

/// sup_t |‖x_H(t)‖ − ‖x_dt(t)‖| and |‖x_H(T)‖ − ‖x_dt(T)‖| for H = dt·{2, 4, 8, 16, 32}.
fn hold_differences(n: usize, dt: f64, t_final: f64) -> Vec<(usize, f64, f64)> {
    let base = exact(n, dt, t_final, held(0.0));
    // H = dt is the loop without a hold, bit for bit.
    assert_eq!(exact(n, dt, t_final, held(dt)).norm, base.norm);
    [2usize, 4, 8, 16, 32]
        .into_iter()
        .map(|p| {
            let tr = exact(n, dt, t_final, held(p as f64 * dt));
            assert_eq!(tr.actuator.events, (tr.t.len() - 1) / p + 1);
            assert_eq!(tr.actuator.min_event_interval, Some(p as f64 * dt));
            let sup = tr
                .norm
                .iter()
                .zip(&base.norm)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            let last = (tr.norm.last().unwrap() - base.norm.last().unwrap()).abs();
            (p, sup, last)
        })
        .collect()
}

/// The order p of e(H) = C (H − dt)^p between successive periods: the reference H = dt has a
/// hold error of its own, C dt, so the distance from it is C (H − dt) at first order.
fn orders(e: &[(usize, f64)]) -> Vec<f64> {
    e.windows(2)
        .map(|w| {
            let (a, b) = (w[0].0 as f64 - 1.0, w[1].0 as f64 - 1.0);
            (w[1].1 / w[0].1).ln() / (b / a).ln()
        })
        .collect()
}

/// N = 200, dt = 0.00125, T = 4 (twice the travel time τ = 2). The trajectory's distance from
/// the loop held over one step is of order 1.00 to 1.02 in H − dt over H = 2…32 dt (a
/// zero-order hold is a first-order perturbation of the input); the final norm, deep in the
/// decay, shows 1.07 to 1.41 (docs/actuation.md#the-zero-order-hold).
#[test]
fn zero_order_hold_converges_at_first_order_in_the_period() {
    let rows = hold_differences(200, 0.00125, 4.0);
    for r in &rows {
        println!("H = {:>2} dt: sup {:.4e}, final {:.4e}", r.0, r.1, r.2);
    }
    let sup = orders(&rows.iter().map(|r| (r.0, r.1)).collect::<Vec<_>>());
    let last = orders(&rows.iter().map(|r| (r.0, r.2)).collect::<Vec<_>>());
    println!("orders: sup {sup:.3?}, final {last:.3?}");
    for p in sup {
        assert!((0.95..1.1).contains(&p), "trajectory order {p}");
    }
    for p in last {
        assert!((0.9..1.6).contains(&p), "final-norm order {p}");
    }
}

#[test]
fn saturation_and_rate_limit_bound_what_reaches_the_plant() {
    let (u_max, rate) = (3.5, 10.0);
    let dt = 0.005;
    let tr = exact(
        50,
        dt,
        4.0,
        ActuatorConfig {
            saturation: Some(u_max),
            rate_limit: Some(rate),
            ..ActuatorConfig::default()
        },
    );
    assert_eq!(tr.applied.len(), tr.t.len());
    assert!(tr.applied.iter().all(|s| s.abs() <= u_max));
    let mut last = 0.0;
    for s in &tr.applied {
        assert!(
            (s - last).abs() <= rate * dt * (1.0 + 1e-12),
            "{s} after {last}"
        );
        last = *s;
    }
    let st = tr.actuator;
    assert!(st.saturated > 0 && st.rate_limited > 0, "{st:?}");
    assert!(st.saturated_fraction() < 1.0 && st.rate_limited_fraction() < 1.0);
    // The computed U of the unbounded loop leaves both bounds, so they were active.
    let free = exact(50, dt, 4.0, ActuatorConfig::default());
    assert!(free.u.iter().any(|u| u.abs() > u_max));
    // Bounded, the loop still converges, slower: ‖ψ‖ + ‖φ‖ from 4.63 to 0.048 at T = 4 (to
    // 4·10⁻⁴ unbounded, where |U| passes 4.1).
    assert!(
        *tr.norm.last().unwrap() < 0.02 * tr.norm[0],
        "{:?}",
        tr.norm.last()
    );
}

#[test]
fn bounds_that_are_never_reached_leave_the_run_unchanged() {
    let free = exact(50, 0.005, 2.0, ActuatorConfig::default());
    let big = free.u.iter().fold(0.0_f64, |m, u| m.max(u.abs()));
    let steps = free
        .u
        .windows(2)
        .fold(free.u[0].abs(), |m, w| m.max((w[1] - w[0]).abs()));
    let bounded = exact(
        50,
        0.005,
        2.0,
        ActuatorConfig {
            saturation: Some(2.0 * big),
            rate_limit: Some(2.0 * steps / 0.005),
            ..ActuatorConfig::default()
        },
    );
    assert_eq!(bounded.norm, free.norm);
    assert_eq!(bounded.applied, free.u);
    assert_eq!(
        (bounded.actuator.saturated, bounded.actuator.rate_limited),
        (0, 0)
    );
}

fn event_triggered() -> ActuatorConfig {
    ActuatorConfig {
        trigger: TriggerConfig {
            kind: TriggerKind::Event,
            ..TriggerConfig::default()
        },
        ..ActuatorConfig::default()
    }
}

/// No Zeno behaviour: refining dt (and N with it) leaves the shortest time between two
/// updates near 0.025 (5, 11 and 21 steps), far from dt; the loop converges on 39 or 40
/// updates over T = 10 (paper's plant, the default trigger, docs/actuation.md).
#[test]
fn the_event_trigger_keeps_a_dwell_time_away_from_zero_as_dt_shrinks() {
    for (n, dt) in [(50, 0.005), (100, 0.0025), (200, 0.00125)] {
        let tr = exact(n, dt, 10.0, event_triggered());
        let st = tr.actuator;
        let min = st.min_event_interval.unwrap();
        println!(
            "N = {n}, dt = {dt}: {} events, min interval {min}, final {:.3e}",
            st.events,
            tr.norm.last().unwrap()
        );
        assert!(min >= 0.02 && min >= 4.0 * dt, "dt = {dt}: {min}");
        assert!((30..=50).contains(&st.events), "{}", st.events);
        assert_eq!(tr.events.len(), st.events);
        assert_eq!(tr.events[0], 0.0);
        assert!(tr.growth_rate().unwrap().0 < -0.5);
        // U is held between the events.
        let mut j = 0;
        for k in 1..tr.t.len() {
            if tr.events.get(j + 1) == Some(&tr.t[k]) {
                j += 1;
            } else {
                assert_eq!(tr.applied[k], tr.applied[k - 1]);
            }
        }
        assert_eq!(j + 1, st.events);
    }
}

/// At the event-triggered run's final norm (5.50·10⁻³ at T = 10, 39 updates), the periodic
/// hold that reaches it with the fewest updates needs more (docs/actuation.md).
#[test]
fn the_event_trigger_updates_less_often_than_periodic_sampling_at_the_same_final_norm() {
    let (n, dt) = (50, 0.005);
    let tr = exact(n, dt, 10.0, event_triggered());
    let target = *tr.norm.last().unwrap();
    let periodic = (1..=100)
        .map(|p| exact(n, dt, 10.0, held(p as f64 * dt)))
        .filter(|h| *h.norm.last().unwrap() <= target)
        .map(|h| (h.actuator.events, *h.norm.last().unwrap()))
        .min_by_key(|p| p.0)
        .unwrap();
    println!(
        "event: {} updates, final {target:.4e}; periodic: {} updates, final {:.4e}",
        tr.actuator.events, periodic.0, periodic.1
    );
    assert!(tr.actuator.events < periodic.0);
}
