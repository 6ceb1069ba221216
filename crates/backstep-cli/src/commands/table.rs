//! `backstep table`: the paper's Table 1 on this machine — total kernel time over the adaptive
//! run with numerical and with neural gains, side by side, and the mean kernel error.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use backstep::adaptive::AdaptiveController;
use backstep::plant::VaryingFamily;
use backstep::sim::{ClosedLoop, Trajectory};
use backstep::{GainSource, NumericalGains, Timed};
use backstep_neural::metrics::{kernel_errors, Sampling};
use clap::Args;
use serde::Serialize;

use crate::output::{print, write_atomic, write_json, OutputDir};
use crate::progress::Bar;
use backstep::Theta;
use backstep_experiment::limits::check_kernel_work;
use backstep_experiment::source::NeuralSource;
use backstep_experiment::Experiment;

/// Arguments of `backstep table`.
#[derive(Debug, Args)]
pub struct TableArgs {
    /// Experiment TOML (default: the paper's case).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Grid spacings to run.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "0.02,0.01,0.005,0.001",
        allow_hyphen_values = true
    )]
    pub dx: Vec<f64>,
    /// Trained operator folder (default: the bundled models/deeponet).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Output folder for table.json, table.csv and table.md.
    #[arg(long, default_value = "out/table")]
    pub out: PathBuf,
}

/// One row of the table.
#[derive(Debug, Serialize)]
struct Row {
    dx: f64,
    n: usize,
    steps: usize,
    numerical_kernel_seconds: f64,
    neural_kernel_seconds: f64,
    speedup: f64,
    /// Time average of the triangle mean of |α − α̂| + |β − β̂|.
    kernel_error_mean: f64,
    /// (1/T)∫∫∫ (|α̃| + |β̃|), docs/metrics.md (= mean / 2).
    kernel_error_integral: f64,
    /// Steps between kernel-error evaluations (1 = every step).
    kernel_error_stride: usize,
    /// Guarded runs: steps checked against the coarse solve, steps that used the numerical
    /// gains, and the largest discrepancy (docs/neural-operator.md, "The guard").
    #[serde(skip_serializing_if = "Option::is_none")]
    guard_checks: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    guard_fallbacks: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    guard_max_discrepancy: Option<f64>,
    numerical_final_norm: f64,
    neural_final_norm: f64,
    numerical_m_hat_final: Theta,
    neural_m_hat_final: Theta,
    numerical_wall_seconds: f64,
    neural_wall_seconds: f64,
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

/// Run `backstep table`.
pub fn run(args: &TableArgs) -> Result<()> {
    let mut out = OutputDir::open(&args.out)?;
    let base = Experiment::load_or_default(args.config.as_deref())?;
    let mut exps = Vec::new();
    for &dx in &args.dx {
        if !(dx.is_finite() && dx > 0.0 && dx <= 0.5) {
            anyhow::bail!("invalid grid spacing dx = {dx}: need 0 < dx ≤ 0.5");
        }
        let n = (1.0 / dx).round();
        if (n * dx - 1.0).abs() > 1e-6 {
            let below = (1.0 / dx).floor().max(2.0);
            anyhow::bail!(
                "invalid grid spacing dx = {dx}: 1/dx = {:.4} is not a whole number of intervals; use dx = 1/N, e.g. {} (N = {below}) or {} (N = {})",
                1.0 / dx,
                1.0 / below,
                1.0 / (below + 1.0),
                below + 1.0
            );
        }
        let mut exp = base.clone();
        exp.sim.n = n as usize;
        exp.check().with_context(|| format!("dx = {dx}"))?;
        check_kernel_work(exp.sim.steps(), exp.sim.n).with_context(|| format!("dx = {dx}"))?;
        exps.push((dx, exp));
    }
    if exps.is_empty() {
        anyhow::bail!("--dx needs at least one grid spacing");
    }
    let known = base
        .sim
        .plant
        .known_constant()
        .filter(|_| base.sim.plant.as_constant().is_some())
        .context("the table compares against the neural operator, which is trained for constant coefficients: [sim.plant] must hold numbers")?;
    let family = VaryingFamily::from(known);
    let neural_for = |exp: &Experiment| {
        NeuralSource::load(
            args.model.as_deref(),
            &family,
            exp.sim.n,
            &exp.guard,
            &exp.adaptive.m_bar,
        )
    };
    // Fail on a missing or mismatched model, or a bound beyond its box, before any run.
    neural_for(&exps[0].1)?;
    let bar = Bar::new(2 * exps.len() as u64, "{bar:30} {pos}/{len} runs  {msg}");
    let mut rows = Vec::new();
    for (dx, exp) in exps {
        let n = exp.sim.n;
        bar.tick(bar_pos(&rows), || format!("dx = {dx}: numerical"));
        let (tr_num, wall_num) = adaptive_run(&exp, NumericalGains::new(&known, n)?)
            .with_context(|| format!("numerical run at dx = {dx}"))?;
        bar.inc(|| format!("dx = {dx}: neural"));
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
        bar.inc(String::new);
        let (kn, kh) = (tr_num.kernel_seconds_total(), tr_nn.kernel_seconds_total());
        rows.push(Row {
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
    bar.finish();

    let mut md = String::from(
        "| dx | N | numerical kernel time | neural kernel time | speed-up | mean kernel error | error integral | ‖·‖(T) numerical | ‖·‖(T) neural | guard fallbacks |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut csv = String::from("dx,n,steps,numerical_kernel_seconds,neural_kernel_seconds,speedup,kernel_error_mean,kernel_error_integral,numerical_final_norm,neural_final_norm,guard_checks,guard_fallbacks\n");
    for r in &rows {
        let _ = writeln!(
            md,
            "| {} | {} | {:.4} s | {:.4} s | {:.1}× | {:.2e} | {:.2e} | {:.1e} | {:.1e} | {} |",
            r.dx,
            r.n,
            r.numerical_kernel_seconds,
            r.neural_kernel_seconds,
            r.speedup,
            r.kernel_error_mean,
            r.kernel_error_integral,
            r.numerical_final_norm,
            r.neural_final_norm,
            match (r.guard_fallbacks, r.guard_checks) {
                (Some(f), Some(c)) => format!("{f} of {c} checks"),
                _ => "off".to_string(),
            }
        );
        let opt = |v: Option<usize>| v.map_or(String::new(), |v| v.to_string());
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            r.dx,
            r.n,
            r.steps,
            r.numerical_kernel_seconds,
            r.neural_kernel_seconds,
            r.speedup,
            r.kernel_error_mean,
            r.kernel_error_integral,
            r.numerical_final_norm,
            r.neural_final_norm,
            opt(r.guard_checks),
            opt(r.guard_fallbacks)
        );
    }
    out.clear_previous()?;
    write_json(&out.file("table.json"), &rows)?;
    write_atomic(&out.file("table.csv"), csv.as_bytes())?;
    write_atomic(&out.file("table.md"), md.as_bytes())?;
    out.finish("backstep table")?;
    print(&format!("{md}wrote {}\n", args.out.display()))
}

/// Runs finished so far (two per row).
fn bar_pos(rows: &[Row]) -> u64 {
    2 * rows.len() as u64
}

/// The last record of a run (every run has at least one sample).
fn last<T: Copy>(v: &[T]) -> Result<T> {
    v.last().copied().context("the run recorded no samples")
}
