//! `backstep table`: the paper's Table 1 on this machine — total kernel time over the adaptive
//! run with numerical and with neural gains, side by side, and the mean kernel error.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use backstep::adaptive::AdaptiveController;
use backstep::sim::{simulate, Trajectory};
use backstep::{GainSource, NumericalGains};
use clap::Args;
use serde::Serialize;

use crate::experiment::Experiment;
use crate::output::{write_atomic, write_json};
use crate::progress::bar;
use crate::simulate_cmd::{kernel_errors, load_neural, time_average};

/// Arguments of `backstep table`.
#[derive(Debug, Args)]
pub struct TableArgs {
    /// Experiment TOML (default: the paper's case).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Grid spacings to run.
    #[arg(long, value_delimiter = ',', default_values_t = [0.02, 0.01, 0.005, 0.001])]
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
    /// (1/T)∫∫∫ (|α̃| + |β̃|), SPEC §5 (= mean / 2).
    kernel_error_integral: f64,
    /// Steps between kernel-error evaluations (1 = every step).
    kernel_error_stride: usize,
    numerical_final_norm: f64,
    neural_final_norm: f64,
    numerical_m_hat_final: [f64; 4],
    neural_m_hat_final: [f64; 4],
    numerical_wall_seconds: f64,
    neural_wall_seconds: f64,
}

fn adaptive_run(exp: &Experiment, source: &mut dyn GainSource) -> Result<(Trajectory, f64)> {
    let sim = &exp.sim;
    let mut c =
        AdaptiveController::new(exp.adaptive, &sim.plant, sim.n, sim.dt, sim.scheme, source)?;
    let t0 = Instant::now();
    let tr = simulate(sim, &mut c, |_, _, _| {})?;
    Ok((tr, t0.elapsed().as_secs_f64()))
}

/// Run `backstep table`.
pub fn run(args: &TableArgs) -> Result<()> {
    let base = match &args.config {
        Some(p) => Experiment::load(p)?,
        None => Experiment::default(),
    };
    let pb = bar(2 * args.dx.len() as u64, "{bar:30} {pos}/{len} runs  {msg}");
    let mut rows = Vec::new();
    for &dx in &args.dx {
        if !(dx.is_finite() && dx > 0.0 && dx <= 0.5) {
            anyhow::bail!("invalid grid spacing dx = {dx}: need 0 < dx ≤ 0.5");
        }
        let mut exp = base.clone();
        exp.sim.n = (1.0 / dx).round() as usize;
        exp.check()?;
        let n = exp.sim.n;
        pb.set_message(format!("dx = {dx}: numerical"));
        let mut numerical = NumericalGains::new(&exp.sim.plant, n)?;
        let (tr_num, wall_num) = adaptive_run(&exp, &mut numerical)
            .with_context(|| format!("numerical run at dx = {dx}"))?;
        pb.inc(1);
        pb.set_message(format!("dx = {dx}: neural"));
        let mut neural = load_neural(args.model.as_deref(), &exp.sim.plant, n)?;
        let (tr_nn, wall_nn) =
            adaptive_run(&exp, &mut neural).with_context(|| format!("neural run at dx = {dx}"))?;
        // Full-triangle comparisons cost O(N² p) each: thin them out on fine grids.
        let stride = if n <= 200 { 1 } else { 10 };
        let err = kernel_errors(&exp.sim.plant, &mut neural, &tr_nn.m_hat, stride)?;
        let e = time_average(&tr_nn.t, &err);
        pb.inc(1);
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
            numerical_final_norm: *tr_num.norm.last().unwrap(),
            neural_final_norm: *tr_nn.norm.last().unwrap(),
            numerical_m_hat_final: *tr_num.m_hat.last().unwrap(),
            neural_m_hat_final: *tr_nn.m_hat.last().unwrap(),
            numerical_wall_seconds: wall_num,
            neural_wall_seconds: wall_nn,
        });
    }
    pb.finish_and_clear();

    let mut md = String::from(
        "| dx | N | numerical kernel time | neural kernel time | speed-up | mean kernel error | SPEC §5 error | ‖·‖(T) numerical | ‖·‖(T) neural |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut csv = String::from("dx,n,steps,numerical_kernel_seconds,neural_kernel_seconds,speedup,kernel_error_mean,kernel_error_integral,numerical_final_norm,neural_final_norm\n");
    for r in &rows {
        let _ = writeln!(
            md,
            "| {} | {} | {:.4} s | {:.4} s | {:.1}× | {:.2e} | {:.2e} | {:.1e} | {:.1e} |",
            r.dx,
            r.n,
            r.numerical_kernel_seconds,
            r.neural_kernel_seconds,
            r.speedup,
            r.kernel_error_mean,
            r.kernel_error_integral,
            r.numerical_final_norm,
            r.neural_final_norm
        );
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{}",
            r.dx,
            r.n,
            r.steps,
            r.numerical_kernel_seconds,
            r.neural_kernel_seconds,
            r.speedup,
            r.kernel_error_mean,
            r.kernel_error_integral,
            r.numerical_final_norm,
            r.neural_final_norm
        );
    }
    write_json(&args.out.join("table.json"), &rows)?;
    write_atomic(&args.out.join("table.csv"), csv.as_bytes())?;
    write_atomic(&args.out.join("table.md"), md.as_bytes())?;
    print!("{md}");
    println!("wrote {}", args.out.display());
    Ok(())
}
