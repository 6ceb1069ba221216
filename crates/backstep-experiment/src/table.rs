//! The paper's Table 1 on this machine (`backstep table`, Python `backstep.table`): for each
//! grid spacing, the adaptive run with numerical and with neural gains side by side — total
//! kernel time, final norms and estimates — and the mean kernel error of the operator along
//! the neural run's estimates. [`output_feedback_table`] is the same table for adaptive output
//! feedback (`backstep table --controller adaptive-output-feedback`): the Volterra solve of ĝ
//! against the guarded control-kernel operator θ̂ ↦ ĝ, whole runs.

use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use backstep::adaptive::{AdaptiveController, AdaptiveOutputFeedback};
use backstep::grid::trapezoid_weights;
use backstep::kernel::{ControlKernelSource, ConvolutionSolver, Sensor};
use backstep::plant::VaryingFamily;
use backstep::sim::{ClosedLoop, Measured, NoisySensor, Trajectory};
use backstep::{GainSource, NumericalGains, Theta, Timed};
use backstep_neural::metrics::{kernel_errors, Sampling};
use backstep_neural::GuardConfig;
use serde::{Deserialize, Serialize};

use crate::limits::check_kernel_work;
use crate::source::{ControlKernelOperator, NeuralSource};
use crate::Experiment;
use backstep::transport::MIN_INTERVALS;

/// The grid spacings of `backstep table` when none are given.
pub const DEFAULT_DX: [f64; 4] = [0.02, 0.01, 0.005, 0.001];

/// One row of the table, serialised with the keys of `table.json`. The `*_seconds` fields
/// and `speedup` are timings of this machine; every other field is a number of the runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TableRow {
    /// Grid spacing 1/N.
    pub dx: f64,
    /// Intervals N.
    pub n: usize,
    /// Steps of each run.
    pub steps: usize,
    /// Total kernel time of the run with numerical gains.
    pub numerical_kernel_seconds: f64,
    /// Total kernel time of the run with neural gains.
    pub neural_kernel_seconds: f64,
    /// `numerical_kernel_seconds / neural_kernel_seconds`.
    pub speedup: f64,
    /// Time average of the triangle mean of |α − α̂| + |β − β̂|.
    pub kernel_error_mean: f64,
    /// (1/T)∫∫∫ (|α̃| + |β̃|), docs/metrics.md (= mean / 2).
    pub kernel_error_integral: f64,
    /// Steps between kernel-error evaluations (1 = every step).
    pub kernel_error_stride: usize,
    /// Guarded runs: steps checked against the coarse solve (docs/neural-operator.md, "The
    /// guard").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub guard_checks: Option<usize>,
    /// Guarded runs: steps that used the numerical gains.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub guard_fallbacks: Option<usize>,
    /// Guarded runs: the largest discrepancy.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub guard_max_discrepancy: Option<f64>,
    /// ‖ψ‖ + ‖φ‖ at the end of the numerical run.
    pub numerical_final_norm: f64,
    /// ‖ψ‖ + ‖φ‖ at the end of the neural run.
    pub neural_final_norm: f64,
    /// The last estimate m̂ of the numerical run.
    pub numerical_m_hat_final: Theta,
    /// The last estimate m̂ of the neural run.
    pub neural_m_hat_final: Theta,
    /// Wall time of the numerical run.
    pub numerical_wall_seconds: f64,
    /// Wall time of the neural run.
    pub neural_wall_seconds: f64,
}

impl TableRow {
    /// The fields that are timings of this machine, which differ run to run.
    pub const TIMINGS: [&'static str; 5] = [
        "numerical_kernel_seconds",
        "neural_kernel_seconds",
        "speedup",
        "numerical_wall_seconds",
        "neural_wall_seconds",
    ];
}

/// The intervals N = 1/dx of a grid spacing, refused unless 1/dx is a whole number of at
/// least [`MIN_INTERVALS`] (the simulator's fewest); the suggestions are grids it runs on.
pub fn grid_of(dx: f64) -> Result<usize> {
    let min = MIN_INTERVALS as f64;
    if !(dx.is_finite() && dx > 0.0 && dx <= 1.0 / min) {
        bail!(
            "invalid grid spacing dx = {dx}: need 0 < dx ≤ {} (at least {MIN_INTERVALS} intervals)",
            1.0 / min
        );
    }
    let n = (1.0 / dx).round();
    if (n * dx - 1.0).abs() > 1e-6 {
        let below = (1.0 / dx).floor().max(min);
        bail!(
            "invalid grid spacing dx = {dx}: 1/dx = {:.4} is not a whole number of intervals; use dx = 1/N, e.g. {} (N = {below}) or {} (N = {})",
            1.0 / dx,
            1.0 / below,
            1.0 / (below + 1.0),
            below + 1.0
        );
    }
    Ok(n as usize)
}

/// The rows of the table of `base` (its adaptive runs, with `[sim] n` set from each of `dx`)
/// with the operator in `model` (default: the bundled one). Every grid, the controllers'
/// settings, the kernel work and the model are checked before any run; `on_run(done, what)`
/// is called before each of the 2 × `dx.len()` runs (`what` names it) and once at the end.
pub fn table(
    base: &Experiment,
    dx: &[f64],
    model: Option<&Path>,
    on_run: &mut dyn FnMut(u64, &str),
) -> Result<Vec<TableRow>> {
    let exps = grids(base, dx)?;
    let known = base
        .sim
        .plant
        .known_constant()
        .filter(|_| base.sim.plant.as_constant().is_some())
        .context("the table compares against the neural operator, which is trained for constant coefficients: [sim.plant] must hold numbers")?;
    let family = VaryingFamily::from(known);
    let neural_for = |exp: &Experiment| {
        NeuralSource::load(model, &family, exp.sim.n, &exp.guard, &exp.adaptive.m_bar)
    };
    // Fail on a missing or mismatched model, or a bound beyond its box, before any run.
    neural_for(&exps[0].1)?;
    let mut rows = Vec::new();
    for (dx, exp) in exps {
        let n = exp.sim.n;
        on_run(2 * rows.len() as u64, &format!("dx = {dx}: numerical"));
        let (tr_num, wall_num) = adaptive_run(&exp, NumericalGains::new(&known, n)?)
            .with_context(|| format!("numerical run at dx = {dx}"))?;
        on_run(2 * rows.len() as u64 + 1, &format!("dx = {dx}: neural"));
        let mut neural = neural_for(&exp)?;
        let (tr_nn, wall_nn) = adaptive_run(&exp, neural.source())
            .with_context(|| format!("neural run at dx = {dx}"))?;
        let guard = neural.report();
        // Full-triangle comparisons cost O(N² p) each: thin them out in time on fine grids.
        let stride = if n <= 200 { 1 } else { 10 };
        let sampling = Sampling {
            full: stride == 1,
            time_stride: stride,
            space_stride: 1,
        };
        let err = kernel_errors(&family, neural.neural_mut(), &tr_nn.m_hat, sampling)?;
        let e = err.time_average(&tr_nn.t);
        let (kn, kh) = (tr_num.kernel_seconds_total(), tr_nn.kernel_seconds_total());
        rows.push(TableRow {
            dx,
            n,
            steps: exp.sim.steps(),
            numerical_kernel_seconds: kn,
            neural_kernel_seconds: kh,
            speedup: kn / kh,
            kernel_error_mean: e,
            kernel_error_integral: e / 2.0,
            kernel_error_stride: stride,
            guard_checks: guard.as_ref().map(|g| g.checks),
            guard_fallbacks: guard.as_ref().map(|g| g.fallbacks),
            guard_max_discrepancy: guard.as_ref().map(|g| g.max_discrepancy),
            numerical_final_norm: last(&tr_num.norm)?,
            neural_final_norm: last(&tr_nn.norm)?,
            numerical_m_hat_final: last(&tr_num.m_hat)?,
            neural_m_hat_final: last(&tr_nn.m_hat)?,
            numerical_wall_seconds: wall_num,
            neural_wall_seconds: wall_nn,
        });
    }
    on_run(2 * rows.len() as u64, "");
    Ok(rows)
}

/// `base` with `[sim] n` set from each of `dx`, each checked with its controllers' settings and
/// kernel work.
fn grids(base: &Experiment, dx: &[f64]) -> Result<Vec<(f64, Experiment)>> {
    let mut exps = Vec::new();
    for &dx in dx {
        let n = grid_of(dx)?;
        let mut exp = base.clone();
        exp.sim.n = n;
        exp.check().with_context(|| format!("dx = {dx}"))?;
        exp.check_controllers()
            .with_context(|| format!("dx = {dx}"))?;
        check_kernel_work(exp.sim.steps(), exp.sim.n).with_context(|| format!("dx = {dx}"))?;
        exps.push((dx, exp));
    }
    if exps.is_empty() {
        bail!("the table needs at least one grid spacing dx");
    }
    Ok(exps)
}

/// The adaptive run of `exp` with gains from `source`: its trajectory (with kernel seconds per
/// step) and its wall time.
fn adaptive_run(exp: &Experiment, source: impl GainSource) -> Result<(Trajectory, f64)> {
    let source = Timed::new(source);
    let sim = ClosedLoop::new(exp.sim.clone())?.with_kernel_clock(source.clock());
    let mut c = AdaptiveController::new(sim.setup(), exp.adaptive, source)?;
    let t0 = Instant::now();
    let tr = sim.run(&mut c)?;
    Ok((tr, t0.elapsed().as_secs_f64()))
}

/// One row of the adaptive output-feedback table, serialised with the keys of its
/// `table.json`: the run with ĝ from the Volterra solve against the run with ĝ from the
/// control-kernel operator (guarded unless `[guard] enabled = false`). The `*_seconds` fields
/// and the two speed-ups are timings of this machine; every other field is a number of the
/// runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OutputFeedbackRow {
    /// Grid spacing 1/N.
    pub dx: f64,
    /// Intervals N.
    pub n: usize,
    /// Steps of each run.
    pub steps: usize,
    /// Total time of the Volterra solves of the numerical run.
    pub numerical_kernel_seconds: f64,
    /// Total time of the operator's ĝ (with the guard's checks and fallbacks) in its run.
    pub neural_kernel_seconds: f64,
    /// `numerical_kernel_seconds / neural_kernel_seconds`.
    pub speedup: f64,
    /// Wall time of the numerical run.
    pub numerical_wall_seconds: f64,
    /// Wall time of the operator's run.
    pub neural_wall_seconds: f64,
    /// `numerical_wall_seconds / neural_wall_seconds`: what the operator buys the whole run.
    pub wall_speedup: f64,
    /// Time average over the operator's run of ∫₀¹ |ĝ − g| dx, ĝ the bare operator's and g the
    /// Volterra solve's at that step's θ̂.
    pub kernel_error_mean: f64,
    /// The same average of max_x |g| (the scale of the error).
    pub kernel_scale: f64,
    /// Steps between kernel-error evaluations (1 = every step).
    pub kernel_error_stride: usize,
    /// Guarded runs: steps checked against the coarse solve.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub guard_checks: Option<usize>,
    /// Guarded runs: steps that used the Volterra solve.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub guard_fallbacks: Option<usize>,
    /// Guarded runs: the largest discrepancy.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub guard_max_discrepancy: Option<f64>,
    /// ‖ψ‖ + ‖φ‖ at the end of the numerical run.
    pub numerical_final_norm: f64,
    /// ‖ψ‖ + ‖φ‖ at the end of the operator's run.
    pub neural_final_norm: f64,
}

impl OutputFeedbackRow {
    /// The fields that are timings of this machine, which differ run to run.
    pub const TIMINGS: [&'static str; 6] = [
        "numerical_kernel_seconds",
        "neural_kernel_seconds",
        "speedup",
        "numerical_wall_seconds",
        "neural_wall_seconds",
        "wall_speedup",
    ];
}

/// The rows of the adaptive output-feedback table of `base` (its `[adaptive_output]`,
/// `[observer]` and `[guard]` tables, with `[sim] n` set from each of `dx`), with the
/// control-kernel operator in `model` (default: the bundled one). Every grid and the model
/// are checked before any run; `on_run(done, what)` is called before each of the
/// 2 × `dx.len()` runs and once at the end.
pub fn output_feedback_table(
    base: &Experiment,
    dx: &[f64],
    model: Option<&Path>,
    on_run: &mut dyn FnMut(u64, &str),
) -> Result<Vec<OutputFeedbackRow>> {
    let exps = grids(base, dx)?;
    if base.observer.sensor != Sensor::AntiCollocated {
        bail!("adaptive output feedback measures y = φ(0): set [observer] sensor = \"anti-collocated\" (or leave it out)");
    }
    let mut sims = Vec::new();
    for (dx, exp) in &exps {
        let sim = ClosedLoop::new(exp.sim.clone())?;
        exp.adaptive_output
            .bounds(sim.setup())
            .with_context(|| format!("dx = {dx}"))?;
        sims.push(sim);
    }
    // Fail on a missing or mismatched model before any run.
    let mu = sims[0].setup().plant.mu;
    ControlKernelOperator::load(model, mu, exps[0].1.sim.n, &exps[0].1.guard)?;
    let mut rows = Vec::new();
    for ((dx, exp), sim) in exps.into_iter().zip(sims) {
        let n = exp.sim.n;
        let stride = if n <= 200 { 1 } else { 10 };
        on_run(2 * rows.len() as u64, &format!("dx = {dx}: numerical"));
        let solver = ConvolutionSolver::new(mu, n)?;
        let (tr_num, wall_num, _) = output_feedback_run(&exp, &sim, solver, usize::MAX)
            .with_context(|| format!("numerical run at dx = {dx}"))?;
        on_run(2 * rows.len() as u64 + 1, &format!("dx = {dx}: neural"));
        let mut op = ControlKernelOperator::load(model, mu, n, &exp.guard)?;
        let (tr_nn, wall_nn, thetas) = output_feedback_run(&exp, &sim, op.source(), stride)
            .with_context(|| format!("neural run at dx = {dx}"))?;
        let guard = op.report();
        let (error, scale) = control_kernel_error(model, mu, n, &thetas)?;
        let (kn, kh) = (tr_num.kernel_seconds_total(), tr_nn.kernel_seconds_total());
        rows.push(OutputFeedbackRow {
            dx,
            n,
            steps: exp.sim.steps(),
            numerical_kernel_seconds: kn,
            neural_kernel_seconds: kh,
            speedup: kn / kh,
            numerical_wall_seconds: wall_num,
            neural_wall_seconds: wall_nn,
            wall_speedup: wall_num / wall_nn,
            kernel_error_mean: error,
            kernel_scale: scale,
            kernel_error_stride: stride,
            guard_checks: guard.as_ref().map(|g| g.checks),
            guard_fallbacks: guard.as_ref().map(|g| g.fallbacks),
            guard_max_discrepancy: guard.as_ref().map(|g| g.max_discrepancy),
            numerical_final_norm: last(&tr_num.norm)?,
            neural_final_norm: last(&tr_nn.norm)?,
        });
    }
    on_run(2 * rows.len() as u64, "");
    Ok(rows)
}

/// A control-kernel source that keeps every `stride`-th θ̂ it is asked for.
struct Recorded<S> {
    inner: S,
    stride: usize,
    calls: usize,
    thetas: Vec<Vec<f64>>,
}

impl<S: ControlKernelSource> ControlKernelSource for Recorded<S> {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn n(&self) -> usize {
        self.inner.n()
    }
    fn control_kernel(&mut self, theta: &[f64], g: &mut [f64]) -> backstep::Result<()> {
        if self.calls.is_multiple_of(self.stride) {
            self.thetas.push(theta.to_vec());
        }
        self.calls += 1;
        self.inner.control_kernel(theta, g)
    }
}

/// The adaptive output-feedback run of `exp` on `sim` with ĝ from `source`: its trajectory
/// (with kernel seconds per step), its wall time, and every `stride`-th θ̂.
fn output_feedback_run(
    exp: &Experiment,
    sim: &ClosedLoop,
    source: impl ControlKernelSource,
    stride: usize,
) -> Result<(Trajectory, f64, Vec<Vec<f64>>)> {
    let kernel = Timed::new(source);
    let sim = sim.clone().with_kernel_clock(kernel.clock());
    let recorded = Recorded {
        inner: kernel,
        stride,
        calls: 0,
        thetas: Vec::new(),
    };
    let c = AdaptiveOutputFeedback::new(sim.setup(), exp.adaptive_output, recorded)?;
    let sensor = NoisySensor::new(
        Sensor::AntiCollocated,
        exp.observer.noise,
        exp.observer.seed,
    );
    let mut c = Measured::new(c, sensor);
    let t0 = Instant::now();
    let tr = sim.run(&mut c)?;
    let wall = t0.elapsed().as_secs_f64();
    Ok((tr, wall, c.controller().source().thetas.clone()))
}

/// The mean over `thetas` of ∫₀¹ |ĝ − g| dx (ĝ from the bare operator in `model`, g from the
/// Volterra solve), and of max |g|.
fn control_kernel_error(
    model: Option<&Path>,
    mu: f64,
    n: usize,
    thetas: &[Vec<f64>],
) -> Result<(f64, f64)> {
    let bare = GuardConfig {
        enabled: false,
        ..GuardConfig::default()
    };
    let mut op = ControlKernelOperator::load(model, mu, n, &bare)?;
    let mut solver = ConvolutionSolver::new(mu, n)?;
    let w = trapezoid_weights(n);
    let (mut g_hat, mut g) = (vec![0.0; n + 1], vec![0.0; n + 1]);
    let (mut error, mut scale) = (0.0, 0.0);
    for theta in thetas {
        op.source().control_kernel(theta, &mut g_hat)?;
        solver.control_kernel(theta, &mut g)?;
        error += (0..=n).map(|j| w[j] * (g_hat[j] - g[j]).abs()).sum::<f64>();
        scale += g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    }
    let samples = thetas.len().max(1) as f64;
    Ok((error / samples, scale / samples))
}

/// The last record of a run (every run has at least one sample).
fn last<T: Copy>(v: &[T]) -> Result<T> {
    v.last().copied().context("the run recorded no samples")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_spacings_must_be_whole_fractions_of_the_interval() {
        assert_eq!(grid_of(0.02).unwrap(), 50);
        assert_eq!(grid_of(0.25).unwrap(), MIN_INTERVALS);
        for bad in [0.0, -0.01, 0.3, 0.5, f64::NAN] {
            let e = grid_of(bad).unwrap_err().to_string();
            assert!(
                e.contains("need 0 < dx ≤ 0.25 (at least 4 intervals)"),
                "{e}"
            );
        }
        let e = grid_of(0.021).unwrap_err().to_string();
        assert!(
            e.contains("1/dx = 47.6190 is not a whole number of intervals"),
            "{e}"
        );
    }

    /// Every spacing the message suggests is one the table takes.
    #[test]
    fn the_suggested_spacings_are_accepted() {
        for dx in [0.021, 0.24, 0.0013, 0.17] {
            let e = grid_of(dx).unwrap_err().to_string();
            let tail = e.split("e.g. ").nth(1).expect("a suggestion");
            for part in tail.split(" or ") {
                let s: f64 = part.split(' ').next().unwrap().parse().unwrap();
                assert!(grid_of(s).is_ok(), "{e}: {s}");
            }
        }
    }

    #[test]
    fn an_empty_list_of_spacings_is_refused() {
        let e = table(&Experiment::default(), &[], None, &mut |_, _| {}).unwrap_err();
        assert!(e.to_string().contains("at least one grid spacing"), "{e}");
    }

    /// The paper plant from m̂ = 0 for 3 s (past t_F = 2, so θ̂ moves) at N = 50: the operator's
    /// run follows the solver's, its ĝ within a few per cent of the solve's along the way, and
    /// the guard checked every step.
    #[test]
    fn the_output_feedback_table_runs_the_solver_against_the_operator() {
        let mut base = Experiment::default();
        base.sim.t_final = 3.0;
        let mut calls = Vec::new();
        let rows = output_feedback_table(&base, &[0.02], None, &mut |d, _| calls.push(d)).unwrap();
        assert_eq!(calls, [0, 1, 2]);
        let r = &rows[0];
        eprintln!("{r:?}");
        assert_eq!((r.n, r.steps, r.kernel_error_stride), (50, 600, 1));
        assert!(r.guard_checks.unwrap() >= r.steps);
        assert!(r.kernel_error_mean > 0.0 && r.kernel_error_mean < 0.05 * r.kernel_scale);
        let (a, b) = (r.numerical_final_norm, r.neural_final_norm);
        assert!((a - b).abs() < 0.05 * a, "{a} vs {b}");
        let e = output_feedback_table(&base, &[0.021], None, &mut |_, _| {}).unwrap_err();
        assert!(e.to_string().contains("not a whole number"), "{e}");
    }

    /// The keys of a row are those of `table.json`, the optional guard keys only when set.
    #[test]
    fn a_row_serialises_with_the_keys_of_table_json() {
        let row = TableRow {
            dx: 0.5,
            n: 2,
            steps: 1,
            numerical_kernel_seconds: 1.0,
            neural_kernel_seconds: 1.0,
            speedup: 1.0,
            kernel_error_mean: 0.0,
            kernel_error_integral: 0.0,
            kernel_error_stride: 1,
            guard_checks: None,
            guard_fallbacks: None,
            guard_max_discrepancy: None,
            numerical_final_norm: 0.0,
            neural_final_norm: 0.0,
            numerical_m_hat_final: [0.0; 4],
            neural_m_hat_final: [0.0; 4],
            numerical_wall_seconds: 1.0,
            neural_wall_seconds: 1.0,
        };
        let v = serde_json::to_value(&row).unwrap();
        let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
        assert_eq!(keys.len(), 15);
        assert!(!keys.contains(&"guard_checks"));
        for t in TableRow::TIMINGS {
            assert!(keys.contains(&t), "{t}");
        }
        let back: TableRow = serde_json::from_value(v).unwrap();
        assert_eq!(back, row);
    }
}
