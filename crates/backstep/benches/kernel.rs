//! One kernel solve (gains-only and full triangle) across grid sizes, single-threaded,
//! one full adaptive control step (filters + laws + kernel + U), and the observer gains
//! beside the controller gains of the same plants; the canonical form of adaptive output
//! feedback (its control kernel and one whole step, beside the operator's, are in
//! `backstep-pde-neural`'s `gains` bench).
//!
//! `cargo bench -p backstep-pde --bench kernel` (`-- observer` for the observer group)

use backstep::adaptive::{AdaptiveConfig, AdaptiveController};
use backstep::control::gains_batch;
use backstep::kernel::Canonical;
use backstep::plant::{Coefficient, VaryingPlant};
use backstep::sim::{Controller, PlantSim, PlantState, SimConfig};
use backstep::{
    GainSource, Gains, KernelSolver, Kernels, KnownPlant, NumericalGains, ObserverSolver,
    PlantParams, Sensor, Theta, VaryingGains, VaryingGrid,
};
use divan::{black_box, Bencher};

fn main() {
    divan::main();
}

const SIZES: [usize; 5] = [50, 100, 200, 500, 1000];

#[divan::bench(args = SIZES)]
fn gains(bencher: Bencher, n: usize) {
    let p = PlantParams::paper();
    let mut solver = KernelSolver::new(n).unwrap();
    let mut out = Gains::zeros(n);
    bencher.bench_local(|| solver.gains(black_box(&p), &mut out).unwrap());
}

#[divan::bench(args = SIZES)]
fn full(bencher: Bencher, n: usize) {
    let p = PlantParams::paper();
    let mut solver = KernelSolver::new(n).unwrap();
    let mut out = Kernels::zeros(n);
    bencher.bench_local(|| solver.kernels(black_box(&p), &mut out).unwrap());
}

/// λ ≠ μ takes the interpolating path of the solver.
#[divan::bench(args = [50, 1000])]
fn gains_unequal_speeds(bencher: Bencher, n: usize) {
    let p = PlantParams::new(1.7, 0.6, 0.8, [1.5, -2.0, 3.0, -1.0]).unwrap();
    let mut solver = KernelSolver::new(n).unwrap();
    let mut out = Gains::zeros(n);
    bencher.bench_local(|| solver.gains(black_box(&p), &mut out).unwrap());
}

/// The sloped-channel plant of experiments/varying.toml's kind: speeds and couplings vary in x.
fn channel() -> VaryingPlant {
    let e = |s: &str| Coefficient::Expression(s.into());
    VaryingPlant {
        lambda: e("1.5 + 0.5*x"),
        mu: e("1 - 0.4*x"),
        q: 0.8,
        m: [e("0.5"), e("1 + x"), e("-0.8*cos(x)"), e("0.3*x")],
        ..VaryingPlant::default()
    }
}

/// Gains of the paper's plant through [`VaryingGains`] (constant solver behind the seam).
#[divan::bench(args = [50, 200, 1000])]
fn gains_general_constant(bencher: Bencher, n: usize) {
    let mut source = VaryingGains::new(
        VaryingGrid::known(&VaryingPlant::default().compile().unwrap(), n).unwrap(),
    )
    .unwrap();
    let mut out = Gains::zeros(n);
    let theta = PlantParams::paper().m;
    bencher.bench_local(|| source.gains(black_box(&theta), &mut out).unwrap());
}

/// Gains of a plant whose coefficients vary in x (the varying-coefficient march).
#[divan::bench(args = [50, 200, 1000])]
fn gains_varying(bencher: Bencher, n: usize) {
    let mut source =
        VaryingGains::new(VaryingGrid::actual(&channel().compile().unwrap(), n).unwrap()).unwrap();
    let mut out = Gains::zeros(n);
    bencher.bench_local(|| source.gains(black_box(&[1.0; 4]), &mut out).unwrap());
}

/// The paper's adaptive loop on N intervals at dt = 0.005: its configuration, controller
/// (numerical gains), plant stepper and initial state.
fn adaptive_loop(
    n: usize,
) -> (
    SimConfig,
    AdaptiveController<NumericalGains>,
    PlantSim,
    PlantState,
) {
    let cfg = SimConfig {
        n,
        ..SimConfig::default()
    };
    let setup = cfg.setup().unwrap();
    let source = NumericalGains::new(&setup.plant, n).unwrap();
    let c = AdaptiveController::new(&setup, AdaptiveConfig::default(), source).unwrap();
    let plant = cfg.plant_sim().unwrap();
    let state = cfg.initial_state();
    (cfg, c, plant, state)
}

/// One adaptive control step at dt = 0.005: gains from m̂, U, plant step, filters and laws.
#[divan::bench(args = [50, 200, 1000])]
fn adaptive_step(bencher: Bencher, n: usize) {
    let (cfg, mut c, mut plant, mut state) = adaptive_loop(n);
    let mut old = state.clone();
    bencher.bench_local(|| {
        let u = c.control(0.0, &state).unwrap();
        advance(&cfg, &mut c, &mut plant, &mut state, &mut old, u);
    });
}

/// One adaptive control step without the kernel solve, at dt = 0.005: the plant step (Heun's
/// predictor–corrector over its internal steps), the six swapping filters, the prediction
/// errors and the update laws, with U from the gains of the first step. This is what a step
/// costs beside its gains (two internal steps of CFL 2.5 at N = 1000).
#[divan::bench(args = [50, 200, 1000])]
fn adaptive_step_outside_kernels(bencher: Bencher, n: usize) {
    let (cfg, mut c, mut plant, mut state) = adaptive_loop(n);
    let mut old = state.clone();
    let u = c.control(0.0, &state).unwrap();
    bencher.bench_local(|| advance(&cfg, &mut c, &mut plant, &mut state, &mut old, u));
}

/// U applied, the plant advanced and the controller's filters and laws with it; the state is
/// reset when it grows, to stay bounded over many iterations.
fn advance(
    cfg: &SimConfig,
    c: &mut AdaptiveController<NumericalGains>,
    plant: &mut PlantSim,
    state: &mut PlantState,
    old: &mut PlantState,
    u: f64,
) {
    state.phi[cfg.n] = u;
    old.clone_from(state);
    plant.step(state, u);
    c.observe(0.0, old, state, u).unwrap();
    if state.norm() > 1e6 {
        *state = cfg.initial_state();
    }
}

/// λ = 2x + 1, μ = e^{2x} + 2, m1 = m3 = 2(x + 1), m2 = 2(cosh x + 1), m4 = 0, q = 2/3: the
/// varying plant of the observer tests.
fn observer_plant() -> VaryingPlant {
    let e = |s: &str| Coefficient::Expression(s.into());
    VaryingPlant {
        lambda: e("2*x + 1"),
        mu: e("exp(2*x) + 2"),
        q: 2.0 / 3.0,
        m: [
            e("2*(x + 1)"),
            e("2*(cosh(x) + 1)"),
            e("2*(x + 1)"),
            Coefficient::Constant(0.0),
        ],
        ..VaryingPlant::default()
    }
}

/// Observer gains p1, p2 of the paper's plant (the constant march on the dual plant), beside
/// [`gains`].
#[divan::bench(args = [50, 200, 1000], consts = [0, 1])]
fn observer_gains_paper<const SENSOR: usize>(bencher: Bencher, n: usize) {
    let sensor = [Sensor::AntiCollocated, Sensor::Collocated][SENSOR];
    let mut solver = ObserverSolver::new(&VaryingPlant::default(), sensor, n).unwrap();
    bencher.bench_local(|| black_box(solver.gains().unwrap()));
}

/// Observer gains of the varying plant (the varying march on the dual plant); sensor 0 is
/// anti-collocated, 1 collocated.
#[divan::bench(args = [50, 200, 1000], consts = [0, 1])]
fn observer_gains_varying<const SENSOR: usize>(bencher: Bencher, n: usize) {
    let sensor = [Sensor::AntiCollocated, Sensor::Collocated][SENSOR];
    let mut solver = ObserverSolver::new(&observer_plant(), sensor, n).unwrap();
    bencher.bench_local(|| black_box(solver.gains().unwrap()));
}

/// Controller gains α(1,·), β(1,·) of the same varying plant, for the side-by-side.
#[divan::bench(args = [50, 200, 1000])]
fn observer_plant_controller_gains(bencher: Bencher, n: usize) {
    let mut source =
        VaryingGains::new(VaryingGrid::actual(&observer_plant().compile().unwrap(), n).unwrap())
            .unwrap();
    let mut out = Gains::zeros(n);
    bencher.bench_local(|| source.gains(black_box(&[1.0; 4]), &mut out).unwrap());
}

/// ρ, θ, κ of the paper plant (the canonical form's Goursat solve).
#[divan::bench(args = [50, 200, 1000])]
fn canonical_form(bencher: Bencher, n: usize) {
    let p = PlantParams::paper();
    bencher.bench_local(|| Canonical::of(black_box(&p), n).unwrap());
}

/// A batch of 64 parameter vectors through `gains_batch` on 1 and 2 threads: the throughput
/// is 64 / median, and the ratio of the two medians is the scaling from 1 to 2 threads.
#[divan::bench(consts = [50, 200], args = [1, 2])]
fn gains_batch_64<const N: usize>(bencher: Bencher, threads: usize) {
    let source = NumericalGains::new(&KnownPlant::paper(), N).unwrap();
    let thetas = batch_thetas(64);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    bencher
        .counter(divan::counter::ItemsCount::new(thetas.len()))
        .bench_local(|| pool.install(|| gains_batch(&source, black_box(&thetas)).unwrap()));
}

/// S parameter vectors spread over the paper's box |θ_i| ≤ 4.
fn batch_thetas(s: usize) -> Vec<Theta> {
    (0..s)
        .map(|k| {
            let t = k as f64 / s as f64;
            [4.0 * t - 2.0, 1.0 - t, 0.5 + t, 3.0 * t - 1.0]
        })
        .collect()
}
