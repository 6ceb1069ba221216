//! One closed-loop step (control law with its kernel, plant step, filters, update) of each
//! output-feedback controller beside the state-feedback adaptive step, on the paper plant at
//! dt = 0.005 and N = 50, 200, 1000, 2000:
//!
//! * `output_feedback` — known m: observer and backstepping on its estimate;
//! * `adaptive_output_feedback` — ĝ from the Volterra solve (O(N²)) every step;
//! * `adaptive_output_feedback_fixed_kernel` — ĝ handed over at O(N) cost, the floor an
//!   operator θ̂ ↦ ĝ approaches: the law's filter integrals, the regressor and the update;
//! * `adaptive_output_feedback_least_squares` — the same with the least-squares update, whose
//!   covariance Γ of the 2N + 3 unknowns costs 2 (2N + 3)² multiply-adds a step;
//! * `adaptive` and `adaptive_fixed_gains` — the state-feedback adaptive step with the kernel
//!   solve, and with the gains handed over (the floor of `adaptive-neural`).
//!
//! The adaptive output-feedback steps are timed after the loop has run past t_F (the laws
//! adapt from there). `cargo bench -p backstep-pde --bench output_feedback`; the operator's
//! own steps are in `backstep-pde-neural`'s `gains` bench.

use backstep::adaptive::{
    AdaptiveConfig, AdaptiveController, AdaptiveOutputConfig, AdaptiveOutputFeedback, Estimator,
};
use backstep::kernel::{ControlKernelSource, ConvolutionSolver, Sensor};
use backstep::sim::{
    Controller, Measured, NoisySensor, ObserverConfig, OutputFeedback, PlantState, SimConfig,
};
use backstep::{GainSource, Gains, NumericalGains, Theta};
use divan::{black_box, Bencher};

fn main() {
    divan::main();
}

const SIZES: [usize; 4] = [50, 200, 1000, 2000];

fn config(n: usize) -> SimConfig {
    SimConfig {
        n,
        ..SimConfig::default()
    }
}

/// Runs `steps` steps of `c` on the paper plant, then times one step at a time; the state is
/// reset when it grows, to stay bounded over many iterations.
fn bench_steps(bencher: Bencher, n: usize, steps: usize, mut c: impl Controller) {
    let cfg = config(n);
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
        if state.norm() > 1e6 {
            *state = cfg.initial_state();
        }
        k += 1;
    };
    for _ in 0..steps {
        step(&mut state, &mut old);
    }
    bencher.bench_local(|| step(&mut state, &mut old));
}

/// The known plant's output feedback (observer + backstepping on ψ̂, φ̂).
#[divan::bench(args = SIZES)]
fn output_feedback(bencher: Bencher, n: usize) {
    let cfg = config(n);
    let setup = cfg.setup().unwrap();
    let plant = cfg.plant.checked().unwrap();
    let source = setup.actual_gains(&plant).unwrap();
    let c = OutputFeedback::new(&setup, &cfg.plant, source, &ObserverConfig::default()).unwrap();
    bench_steps(bencher, n, 10, c);
}

/// ĝ of the paper plant's θ handed over at every step (the cost of a copy).
struct FixedKernel {
    g: Vec<f64>,
}

impl FixedKernel {
    fn paper(n: usize) -> Self {
        let theta = backstep::kernel::Canonical::of(&backstep::PlantParams::paper(), n)
            .unwrap()
            .theta;
        let mut g = vec![0.0; n + 1];
        ConvolutionSolver::new(1.0, n)
            .unwrap()
            .control_kernel(&theta, &mut g)
            .unwrap();
        Self { g }
    }
}

impl ControlKernelSource for FixedKernel {
    fn name(&self) -> &str {
        "fixed"
    }
    fn n(&self) -> usize {
        self.g.len() - 1
    }
    fn control_kernel(&mut self, _theta: &[f64], g: &mut [f64]) -> backstep::Result<()> {
        g.copy_from_slice(black_box(&self.g));
        Ok(())
    }
}

fn adaptive_output(
    n: usize,
    estimator: Estimator,
    source: impl ControlKernelSource,
) -> impl Controller {
    let setup = config(n).setup().unwrap();
    let cfg = AdaptiveOutputConfig {
        estimator,
        ..AdaptiveOutputConfig::default()
    };
    let c = AdaptiveOutputFeedback::new(&setup, cfg, source).unwrap();
    Measured::new(c, NoisySensor::new(Sensor::AntiCollocated, 0.0, 0))
}

/// t_F = 2 on the paper plant is 400 steps; 420 put the laws at work.
const PAST_T_F: usize = 420;

#[divan::bench(args = SIZES)]
fn adaptive_output_feedback(bencher: Bencher, n: usize) {
    let source = ConvolutionSolver::new(1.0, n).unwrap();
    bench_steps(
        bencher,
        n,
        PAST_T_F,
        adaptive_output(n, Estimator::Gradient, source),
    );
}

#[divan::bench(args = SIZES)]
fn adaptive_output_feedback_fixed_kernel(bencher: Bencher, n: usize) {
    let c = adaptive_output(n, Estimator::Gradient, FixedKernel::paper(n));
    bench_steps(bencher, n, PAST_T_F, c);
}

#[divan::bench(args = SIZES)]
fn adaptive_output_feedback_least_squares(bencher: Bencher, n: usize) {
    let c = adaptive_output(n, Estimator::LeastSquares, FixedKernel::paper(n));
    bench_steps(bencher, n, PAST_T_F, c);
}

/// The state-feedback adaptive step with the kernel solve from m̂.
#[divan::bench(args = SIZES)]
fn adaptive(bencher: Bencher, n: usize) {
    let setup = config(n).setup().unwrap();
    let source = NumericalGains::new(&setup.plant, n).unwrap();
    let c = AdaptiveController::new(&setup, AdaptiveConfig::default(), source).unwrap();
    bench_steps(bencher, n, 10, c);
}

/// The gains of the paper plant handed over at every step (the cost of a copy).
struct FixedGains {
    gains: Gains,
}

impl GainSource for FixedGains {
    fn name(&self) -> &str {
        "fixed"
    }
    fn n(&self) -> usize {
        self.gains.alpha.len() - 1
    }
    fn gains(&mut self, _m_hat: &Theta, out: &mut Gains) -> backstep::Result<()> {
        out.clone_from(black_box(&self.gains));
        Ok(())
    }
}

#[divan::bench(args = SIZES)]
fn adaptive_fixed_gains(bencher: Bencher, n: usize) {
    let setup = config(n).setup().unwrap();
    let mut solver = NumericalGains::new(&setup.plant, n).unwrap();
    let mut gains = Gains::zeros(n);
    solver
        .gains(&backstep::PlantParams::paper().m, &mut gains)
        .unwrap();
    let c =
        AdaptiveController::new(&setup, AdaptiveConfig::default(), FixedGains { gains }).unwrap();
    bench_steps(bencher, n, 10, c);
}
