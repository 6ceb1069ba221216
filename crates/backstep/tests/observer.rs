//! Boundary observers: with exact parameters the estimation error vanishes after
//! t_F = ∫dx/λ + ∫dx/μ, so at t_F + 0.5 what is left is discretisation error, which must fall
//! as the grid is refined. A wrong kernel equation leaves an error that does not.

use backstep::kernel::observer_gains::{dual_grid, ObserverGains};
use backstep::kernel::{ObserverSolver, Sensor, VaryingSolver};
use backstep::plant::{Coefficient, VaryingGrid, VaryingPlant};
use backstep::sim::{Observer, PlantSim, PlantState, SimConfig};
use backstep::{Gains, Kernels};

mod common;
use common::varying;

/// The paper's plant: λ = μ = q = 1, m = (0.4, 0.6, 1, 0.8); t_F = 2.
fn paper() -> VaryingPlant {
    VaryingPlant::default()
}

const SENSORS: [Sensor; 2] = [Sensor::AntiCollocated, Sensor::Collocated];

/// How the observer gains of a run are made.
#[derive(Clone, Copy)]
enum Gain {
    /// From [`ObserverSolver`].
    Solver,
    /// From the dual march with the sign of the dual m1* flipped: the kernel equations with
    /// one wrong sign.
    FlippedSign,
}

fn gains(plant: &VaryingPlant, sensor: Sensor, n: usize, how: Gain) -> ObserverGains {
    match how {
        Gain::Solver => ObserverSolver::new(plant, sensor, n)
            .unwrap()
            .gains()
            .unwrap(),
        Gain::FlippedSign => {
            let grid = VaryingGrid::actual(&plant.compile().unwrap(), n).unwrap();
            let mut dual = dual_grid(&grid, sensor);
            for v in &mut dual.shape[0] {
                *v = -*v;
            }
            let mut out = Gains::zeros(n);
            VaryingSolver::new(dual)
                .unwrap()
                .gains(&[1.0; 4], &mut out)
                .unwrap();
            ObserverGains::from_dual(sensor, &out, grid.lambda[n], grid.mu[0]).unwrap()
        }
    }
}

/// ‖ψ − ψ̂‖ + ‖φ − φ̂‖ and ‖ψ‖ + ‖φ‖ at t_F + 0.5 of the open loop (U = 0) from the
/// paper's initial data ψ = 1, φ = 2 sin(10x) + 3, the observer from zero, on N intervals with
/// dt = 0.25/N (characteristic scheme).
fn error_after_t_f(plant: &VaryingPlant, sensor: Sensor, n: usize, how: Gain) -> (f64, f64) {
    let cfg = SimConfig {
        plant: plant.clone(),
        n,
        dt: 0.25 / n as f64,
        ..SimConfig::default()
    };
    let setup = cfg.setup().unwrap();
    let mut sim = PlantSim::for_plant(plant, n, cfg.dt, cfg.scheme).unwrap();
    let mut state = cfg.initial_state();
    state.phi[n] = 0.0;
    let zero = PlantState {
        psi: vec![0.0; n + 1],
        phi: vec![0.0; n + 1],
    };
    let mut obs = Observer::new(plant, &setup, gains(plant, sensor, n, how), zero).unwrap();
    let t_end = plant.finite_time().unwrap() + 0.5;
    let steps = (t_end / cfg.dt).round() as usize;
    for _ in 0..steps {
        let y_old = sensor.measure(&state.psi, &state.phi);
        sim.step(&mut state, 0.0);
        let y_new = sensor.measure(&state.psi, &state.phi);
        obs.step(0.0, y_old, y_new);
    }
    (obs.error_norm(&state), state.norm())
}

const GRIDS: [usize; 3] = [100, 200, 400];

/// Errors relative to the state, ‖ψ − ψ̂‖ + ‖φ − φ̂‖ over ‖ψ‖ + ‖φ‖, at N = 100, 200, 400 and
/// the observed orders log2(e_N / e_2N); the state norm at N = 400.
fn refinement(plant: &VaryingPlant, sensor: Sensor, how: Gain) -> ([f64; 3], [f64; 2], f64) {
    let runs = GRIDS.map(|n| error_after_t_f(plant, sensor, n, how));
    let e = runs.map(|(err, norm)| err / norm);
    (e, [(e[0] / e[1]).log2(), (e[1] / e[2]).log2()], runs[2].1)
}

fn plants() -> [(&'static str, VaryingPlant); 2] {
    [("paper", paper()), ("varying", varying())]
}

/// Measured (characteristic scheme, dt = 0.25/N), relative error at t_F + 0.5 for N = 100,
/// 200, 400:
/// paper/anti-collocated 4.1e-7, 1.0e-7, 2.6e-8; paper/collocated 4.8e-6, 1.2e-6, 3.0e-7;
/// varying/anti-collocated 2.7e-6, 7.4e-7, 2.0e-7; varying/collocated 6.3e-6, 1.7e-6, 4.2e-7
/// (orders 1.86–2.03; the open-loop state has grown to norm 47 resp. 62).
#[test]
fn estimation_error_after_t_f_falls_at_second_order_for_both_sensors() {
    for (name, plant) in plants() {
        for sensor in SENSORS {
            let (e, order, norm) = refinement(&plant, sensor, Gain::Solver);
            println!("{name:8} {:16} relative errors {:.3e} {:.3e} {:.3e} orders {order:.2?}, state norm {norm:.3}", sensor.name(), e[0], e[1], e[2]);
            for p in order {
                assert!(
                    (1.0..3.0).contains(&p),
                    "{name}, {}: errors {e:?}, orders {order:?}",
                    sensor.name()
                );
            }
            assert!(e[2] < 1e-5, "{name}, {}: {e:?}", sensor.name());
        }
    }
}

/// The same refinement with one sign of the kernel equations flipped (m1* → −m1* in the dual
/// problem: −m1(x) − 2λ′(x) for m1(x) in the M equation, resp. −m4(x) + 2μ′(x) for m4(x) in
/// the Q equation; with constant coefficients m1 → −m1, resp. m4 → −m4): the error at
/// t_F + 0.5 stays where it is as N doubles (measured: orders below 0.01, relative errors
/// 5.3e-4, 0.19, 5.6e-3, 0.20 for paper/anti-collocated, paper/collocated,
/// varying/anti-collocated, varying/collocated).
#[test]
fn a_flipped_sign_in_the_kernel_equations_leaves_a_flat_error() {
    for (name, plant) in plants() {
        for sensor in SENSORS {
            let (e, order, norm) = refinement(&plant, sensor, Gain::FlippedSign);
            println!("{name:8} {:16} relative errors {:.3e} {:.3e} {:.3e} orders {order:.2?}, state norm {norm:.3}", sensor.name(), e[0], e[1], e[2]);
            for p in order {
                assert!(p.abs() < 0.2, "{name}, {}: {e:?}", sensor.name());
            }
            assert!(e[2] > 1e-4, "{name}, {}: {e:?}", sensor.name());
        }
    }
}

/// With constant coefficients the dual problem solved by the constant march and by the
/// varying-coefficient march gives the same gains (the varying march performs the constant
/// one's operations up to rounding).
#[test]
fn constant_and_varying_dual_marches_agree_for_constant_plants() {
    let plant = VaryingPlant {
        lambda: 1.7.into(),
        mu: 0.6.into(),
        q: 0.8,
        m: [1.5, -2.0, 3.0, -1.0].map(Coefficient::Constant),
        ..VaryingPlant::default()
    };
    let n = 64;
    for sensor in SENSORS {
        let a = ObserverSolver::new(&plant, sensor, n)
            .unwrap()
            .gains()
            .unwrap();
        let grid = VaryingGrid::actual(&plant.compile().unwrap(), n).unwrap();
        let b = ObserverSolver::on_grid(&grid, sensor)
            .unwrap()
            .gains()
            .unwrap();
        let diff =
            a.p1.iter()
                .zip(&b.p1)
                .chain(a.p2.iter().zip(&b.p2))
                .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()));
        assert!(diff < 1e-9, "{}: {diff}", sensor.name());
        assert!(a.p1.iter().chain(&a.p2).any(|v| v.abs() > 0.1));
    }
}

/// Mean |residual| of the two observer kernel equations at the interior nodes, by central
/// differences, for the kernels recovered from the dual solve; and the largest error in the
/// kernels' boundary conditions.
fn kernel_residuals(plant: &VaryingPlant, sensor: Sensor, n: usize) -> (f64, f64) {
    let f = plant.compile().unwrap();
    let grid = VaryingGrid::actual(&f, n).unwrap();
    let mut dual = Kernels::zeros(n);
    VaryingSolver::new(dual_grid(&grid, sensor))
        .unwrap()
        .kernels(&[1.0; 4], &mut dual)
        .unwrap();
    let h = 1.0 / n as f64;
    let x = |i: usize| i as f64 * h;
    let (lambda, mu) = (|y: f64| f.lambda.eval(y), |y: f64| f.mu.eval(y));
    let (dlambda, dmu) = (|y: f64| f.lambda.derivative(y), |y: f64| f.mu.derivative(y));
    let m = |k: usize, y: f64| f.coupling(k, y);
    let (mut sum, mut count, mut bc) = (0.0, 0usize, 0.0_f64);
    match sensor {
        Sensor::AntiCollocated => {
            // M(x_i, ξ_j) = A(1 − ξ_j, 1 − x_i), N likewise with B; 0 ≤ j ≤ i ≤ N.
            let mk = |i: usize, j: usize| dual.alpha_at(n - j, n - i);
            let nk = |i: usize, j: usize| dual.beta_at(n - j, n - i);
            for i in 2..n {
                for j in 1..i - 1 {
                    let (xi, xj) = (x(i), x(j));
                    let d = |k: &dyn Fn(usize, usize) -> f64| {
                        (
                            (k(i + 1, j) - k(i - 1, j)) / (2.0 * h),
                            (k(i, j + 1) - k(i, j - 1)) / (2.0 * h),
                        )
                    };
                    let (mx, mxi) = d(&mk);
                    let (nx, nxi) = d(&nk);
                    let r_m = lambda(xi) * mx
                        - mu(xj) * mxi
                        - (m(0, xi) - m(3, xj) + dmu(xj)) * mk(i, j)
                        - m(1, xi) * nk(i, j);
                    let r_n = mu(xi) * nx + mu(xj) * nxi
                        - (m(3, xj) - m(3, xi) - dmu(xj)) * nk(i, j)
                        + m(2, xi) * mk(i, j);
                    sum += r_m.abs() + r_n.abs();
                    count += 1;
                }
            }
            for i in 0..=n {
                let diag = -m(1, x(i)) / (lambda(x(i)) + mu(x(i)));
                bc = bc.max((mk(i, i) - diag).abs()).max(nk(n, i).abs());
            }
        }
        Sensor::Collocated => {
            // P(x_i, ξ_j) = B(ξ_j, x_i), Q(x_i, ξ_j) = A(ξ_j, x_i); 0 ≤ i ≤ j ≤ N.
            let pk = |i: usize, j: usize| dual.beta_at(j, i);
            let qk = |i: usize, j: usize| dual.alpha_at(j, i);
            for j in 2..n {
                for i in 1..j - 1 {
                    let (xi, xj) = (x(i), x(j));
                    let d = |k: &dyn Fn(usize, usize) -> f64| {
                        (
                            (k(i + 1, j) - k(i - 1, j)) / (2.0 * h),
                            (k(i, j + 1) - k(i, j - 1)) / (2.0 * h),
                        )
                    };
                    let (px, pxi) = d(&pk);
                    let (qx, qxi) = d(&qk);
                    let r_p = lambda(xi) * px + lambda(xj) * pxi
                        - (m(0, xi) - m(0, xj) - dlambda(xj)) * pk(i, j)
                        - m(1, xi) * qk(i, j);
                    let r_q = mu(xi) * qx
                        - lambda(xj) * qxi
                        - (dlambda(xj) + m(0, xj) - m(3, xi)) * qk(i, j)
                        + m(2, xi) * pk(i, j);
                    sum += r_p.abs() + r_q.abs();
                    count += 1;
                }
            }
            for j in 0..=n {
                let diag = -m(2, x(j)) / (lambda(x(j)) + mu(x(j)));
                bc = bc
                    .max((qk(j, j) - diag).abs())
                    .max((pk(0, j) - plant.q * qk(0, j)).abs());
            }
        }
    }
    (sum / count as f64, bc)
}

/// The kernels recovered from the dual solve satisfy the observer kernel equations of
/// docs/observers.md as written (coefficients at x or ξ as derived): the mean residual by
/// central differences falls at second order, and the boundary conditions hold to rounding.
/// Measured mean residuals at N = 50, 100, 200 for the varying plant: anti-collocated
/// 1.9e-3, 4.8e-4, 1.2e-4; collocated 1.4e-3, 3.6e-4, 9.0e-5 (boundary conditions: 2e-16).
#[test]
fn recovered_kernels_satisfy_the_observer_kernel_equations() {
    for sensor in SENSORS {
        let r = [50, 100, 200].map(|n| kernel_residuals(&varying(), sensor, n));
        println!("{}: residuals {r:?}", sensor.name());
        for w in r.windows(2) {
            assert!(w[0].0 / w[1].0 > 3.0, "{}: {r:?}", sensor.name());
        }
        for (_, bc) in r {
            assert!(bc < 1e-12, "{}: {r:?}", sensor.name());
        }
    }
}
