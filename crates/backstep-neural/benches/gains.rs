//! Neural vs numerical kernels, side by side (`docs/metrics.md`, "Kernel-time table";
//! Table 1 of Zhang et al.).
//!
//! `gains_*`: α(1,·), β(1,·) only, as the controller needs at every step, for N = 50, 200, 1000:
//! the numerical solver, the operator alone, and the guarded operator (a check against the
//! N_c = 32 solve at every call, `backstep_neural::guard`).
//! `triangle_*`: the whole triangle at N = 50. `branch_structure`: neural gains at N = 50 for
//! the bundled MLP, Conv1d and Conv2d branches (the paper's Table 2). `family_*`: the same
//! three gain sources for the sloped channel of experiments/varying.toml (coefficients that
//! vary in x; the varying march against models/deeponet-varying). `observer_*`: the
//! anti-collocated observer gains p1, p2 of the paper's plant, from the observer solver and
//! from the operator of the dual plant (models/deeponet-observer). `control_kernel_*`: the
//! control kernel ĝ of adaptive output feedback from the Volterra solve, the operator θ ↦ g
//! (models/deeponet-control-kernel) and the guarded operator; `adaptive_output_step_*`: one
//! whole step of that controller with the solve or the guarded operator. Run with
//! `cargo bench -p backstep-pde-neural --bench gains`.

use backstep::adaptive::{AdaptiveOutputConfig, AdaptiveOutputFeedback};
use backstep::kernel::{Canonical, ControlKernelSource, ConvolutionSolver, ObserverSolver, Sensor};
use backstep::plant::{Coefficient, KnownPlant, VaryingFamily};
use backstep::sim::{Controller, Measured, NoisySensor, PlantState, SimConfig};
use backstep::{GainSource, Gains, KernelSolver, Kernels, PlantParams, VaryingGains};
use backstep_neural::control_kernel::guard::tolerance_for;
use backstep_neural::control_kernel::CONTROL_KERNEL_MODEL;
use backstep_neural::{
    bundled_model_dir, default_model_dir, GuardConfig, GuardedControlKernel, GuardedGains,
    NeuralControlKernel, NeuralGains, NeuralObserverGains,
};
use divan::{black_box, Bencher};

fn main() {
    divan::main();
}

const M_HAT: [f64; 4] = [0.4, 0.6, 1.0, 0.8];

#[divan::bench(args = [50, 200, 1000])]
fn gains_numerical(bencher: Bencher, n: usize) {
    let plant = PlantParams::paper();
    let mut solver = KernelSolver::new(n).unwrap();
    let mut out = Gains::zeros(n);
    bencher.bench_local(|| {
        let p = plant.with_m(black_box(M_HAT)).unwrap();
        solver.gains(&p, &mut out).unwrap();
        black_box(&out);
    });
}

#[divan::bench(args = [50, 200, 1000])]
fn gains_neural(bencher: Bencher, n: usize) {
    let mut neural = NeuralGains::load(&default_model_dir(), &KnownPlant::paper(), n).unwrap();
    let mut out = Gains::zeros(n);
    bencher.bench_local(|| {
        neural.gains(black_box(&M_HAT), &mut out).unwrap();
        black_box(&out);
    });
}

#[divan::bench(args = [50, 200, 1000])]
fn gains_guarded(bencher: Bencher, n: usize) {
    let plant = KnownPlant::paper();
    let neural = NeuralGains::load(&default_model_dir(), &plant, n).unwrap();
    let config = GuardConfig::default();
    let tolerance = config.tolerance_for(&default_model_dir()).unwrap();
    let mut guarded =
        GuardedGains::new(Box::new(neural), &plant.into(), config, tolerance).unwrap();
    let mut out = Gains::zeros(n);
    bencher.bench_local(|| {
        guarded.gains(black_box(&M_HAT), &mut out).unwrap();
        black_box(&out);
    });
    assert_eq!(guarded.report().fallbacks, 0);
}

/// The family of experiments/varying.toml: depth H = 1 − 0.3x, discharge 0.4, shapes 1/H.
fn channel() -> VaryingFamily {
    let e = |s: &str| Coefficient::Expression(s.into());
    VaryingFamily {
        lambda: e("0.4/(1 - 0.3*x) + sqrt(1 - 0.3*x)"),
        mu: e("sqrt(1 - 0.3*x) - 0.4/(1 - 0.3*x)"),
        q: 1.0,
        g: std::array::from_fn(|_| e("1/(1 - 0.3*x)")),
    }
}

fn family_model() -> std::path::PathBuf {
    bundled_model_dir("deeponet-varying")
}

/// θ of experiments/varying.toml.
const THETA: [f64; 4] = [0.2, 0.3, 0.5, 0.4];

#[divan::bench(args = [50, 200, 1000])]
fn family_numerical(bencher: Bencher, n: usize) {
    let mut solver = VaryingGains::family(&channel(), n).unwrap();
    let mut out = Gains::zeros(n);
    bencher.bench_local(|| {
        solver.gains(black_box(&THETA), &mut out).unwrap();
        black_box(&out);
    });
}

#[divan::bench(args = [50, 200, 1000])]
fn family_neural(bencher: Bencher, n: usize) {
    let mut neural = NeuralGains::load_family(&family_model(), &channel(), n).unwrap();
    let mut out = Gains::zeros(n);
    bencher.bench_local(|| {
        neural.gains(black_box(&THETA), &mut out).unwrap();
        black_box(&out);
    });
}

#[divan::bench(args = [50, 200, 1000])]
fn family_guarded(bencher: Bencher, n: usize) {
    let family = channel();
    let neural = NeuralGains::load_family(&family_model(), &family, n).unwrap();
    let config = GuardConfig::default();
    let tolerance = config.tolerance_for(&family_model()).unwrap();
    let mut guarded = GuardedGains::new(Box::new(neural), &family, config, tolerance).unwrap();
    let mut out = Gains::zeros(n);
    bencher.bench_local(|| {
        guarded.gains(black_box(&THETA), &mut out).unwrap();
        black_box(&out);
    });
    assert_eq!(guarded.report().fallbacks, 0);
}

#[divan::bench(args = [50, 200, 1000])]
fn observer_numerical(bencher: Bencher, n: usize) {
    let plant = backstep::VaryingPlant::default();
    let mut solver = ObserverSolver::new(&plant, Sensor::AntiCollocated, n).unwrap();
    bencher.bench_local(|| black_box(solver.gains().unwrap()));
}

#[divan::bench(args = [50, 200, 1000])]
fn observer_neural(bencher: Bencher, n: usize) {
    let dir = bundled_model_dir("deeponet-observer");
    let sensor = Sensor::AntiCollocated;
    let mut neural = NeuralObserverGains::load(&dir, &KnownPlant::paper(), sensor, n).unwrap();
    bencher.bench_local(|| black_box(neural.gains(black_box(&M_HAT)).unwrap()));
}

#[divan::bench]
fn triangle_numerical(bencher: Bencher) {
    let n = 50;
    let plant = PlantParams::paper();
    let mut solver = KernelSolver::new(n).unwrap();
    let mut out = Kernels::zeros(n);
    bencher.bench_local(|| {
        let p = plant.with_m(black_box(M_HAT)).unwrap();
        solver.kernels(&p, &mut out).unwrap();
        black_box(&out);
    });
}

#[divan::bench]
fn triangle_neural(bencher: Bencher) {
    let n = 50;
    let mut neural = NeuralGains::load(&default_model_dir(), &KnownPlant::paper(), n).unwrap();
    let mut out = Kernels::zeros(n);
    neural.kernels(&M_HAT, &mut out).unwrap();
    bencher.bench_local(|| {
        neural.kernels(black_box(&M_HAT), &mut out).unwrap();
        black_box(&out);
    });
}

#[divan::bench(args = ["deeponet", "deeponet-conv1d", "deeponet-conv2d"])]
fn branch_structure(bencher: Bencher, model: &str) {
    let dir = default_model_dir().with_file_name(model);
    let mut neural = NeuralGains::load(&dir, &KnownPlant::paper(), 50).unwrap();
    let mut out = Gains::zeros(50);
    bencher.bench_local(|| {
        neural.gains(black_box(&M_HAT), &mut out).unwrap();
        black_box(&out);
    });
}

/// The operator on a batch of 64 parameter vectors (`backstep::control::gains_batch`) at
/// N = 50 on 1 and 2 threads, beside the solver's batch in `backstep`'s kernel bench.
#[divan::bench(args = [1, 2])]
fn gains_batch_64_neural(bencher: Bencher, threads: usize) {
    let neural = NeuralGains::load(&default_model_dir(), &KnownPlant::paper(), 50).unwrap();
    let thetas: Vec<[f64; 4]> = (0..64)
        .map(|k| {
            let t = k as f64 / 64.0;
            [4.0 * t - 2.0, 1.0 - t, 0.5 + t, 3.0 * t - 1.0]
        })
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    bencher
        .counter(divan::counter::ItemsCount::new(thetas.len()))
        .bench_local(|| {
            pool.install(|| backstep::control::gains_batch(&neural, black_box(&thetas)).unwrap())
        });
}

/// θ of the paper plant on N intervals (the target of the adaptive output-feedback run).
fn paper_theta(n: usize) -> Vec<f64> {
    Canonical::of(&PlantParams::paper(), n).unwrap().theta
}

fn control_kernel_dir() -> std::path::PathBuf {
    bundled_model_dir(CONTROL_KERNEL_MODEL)
}

/// The Volterra solve of ĝ that adaptive output feedback pays at every step.
#[divan::bench(args = [50, 200, 1000])]
fn control_kernel_numerical(bencher: Bencher, n: usize) {
    let theta = paper_theta(n);
    let mut solver = ConvolutionSolver::new(1.0, n).unwrap();
    let mut g = vec![0.0; n + 1];
    bencher.bench_local(|| solver.control_kernel(black_box(&theta), &mut g).unwrap());
}

/// The same ĝ from the operator θ ↦ g (models/deeponet-control-kernel).
#[divan::bench(args = [50, 200, 1000])]
fn control_kernel_neural(bencher: Bencher, n: usize) {
    let theta = paper_theta(n);
    let mut op = NeuralControlKernel::load(&control_kernel_dir(), 1.0, n).unwrap();
    let mut g = vec![0.0; n + 1];
    bencher.bench_local(|| op.control_kernel(black_box(&theta), &mut g).unwrap());
}

/// The operator checked against the N_c = 32 and 16 solves at every call.
#[divan::bench(args = [50, 200, 1000])]
fn control_kernel_guarded(bencher: Bencher, n: usize) {
    let theta = paper_theta(n);
    let mut guarded = guarded_control_kernel(n);
    let mut g = vec![0.0; n + 1];
    bencher.bench_local(|| guarded.control_kernel(black_box(&theta), &mut g).unwrap());
    assert_eq!(guarded.report().fallbacks, 0);
}

fn guarded_control_kernel(n: usize) -> GuardedControlKernel {
    let op = NeuralControlKernel::load(&control_kernel_dir(), 1.0, n).unwrap();
    let config = GuardConfig::default();
    let tolerance = tolerance_for(&config, &control_kernel_dir()).unwrap();
    GuardedControlKernel::new(op, config, tolerance).unwrap()
}

/// One adaptive output-feedback step (control law with its ĝ, plant, filters, update) after
/// the loop has run past t_F, with ĝ from the solve or the guarded operator.
fn adaptive_output_step<S: ControlKernelSource>(bencher: Bencher, n: usize, source: S) {
    let cfg = SimConfig {
        n,
        ..SimConfig::default()
    };
    let setup = cfg.setup().unwrap();
    let c = AdaptiveOutputFeedback::new(&setup, AdaptiveOutputConfig::default(), source).unwrap();
    let mut c = Measured::new(c, NoisySensor::new(Sensor::AntiCollocated, 0.0, 0));
    let mut plant = cfg.plant_sim().unwrap();
    let mut state = cfg.initial_state();
    let mut old = state.clone();
    let mut k = 0usize;
    let mut step = |state: &mut PlantState, old: &mut PlantState| {
        let t = k as f64 * cfg.dt;
        let u = c.control(t, state).unwrap();
        state.phi[n] = u;
        old.clone_from(state);
        plant.step(state, u);
        c.observe(t, old, state, u).unwrap();
        k += 1;
    };
    for _ in 0..420 {
        step(&mut state, &mut old);
    }
    bencher.bench_local(|| step(&mut state, &mut old));
}

#[divan::bench(args = [50, 200, 1000])]
fn adaptive_output_step_numerical(bencher: Bencher, n: usize) {
    adaptive_output_step(bencher, n, ConvolutionSolver::new(1.0, n).unwrap());
}

#[divan::bench(args = [50, 200, 1000])]
fn adaptive_output_step_guarded(bencher: Bencher, n: usize) {
    adaptive_output_step(bencher, n, guarded_control_kernel(n));
}
