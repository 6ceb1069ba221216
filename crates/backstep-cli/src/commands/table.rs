//! `backstep table`: the paper's Table 1 on this machine — total kernel time over the adaptive
//! run with numerical and with neural gains, side by side, and the mean kernel error; with
//! `--controller adaptive-output-feedback` the same for adaptive output feedback (the Volterra
//! solve of ĝ against the guarded control-kernel operator, whole runs).

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Result;
use backstep_experiment::table::{output_feedback_table, table, OutputFeedbackRow};
use backstep_experiment::Experiment;
use clap::Args;

use crate::output::{print, write_atomic, write_json, OutputDir};
use crate::progress::Bar;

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
    /// The adaptive controller of the table: `adaptive` (state feedback, the paper's Table 1)
    /// or `adaptive-output-feedback` (the control kernel ĝ from the solve or the operator in
    /// --model, default the bundled models/deeponet-control-kernel).
    #[arg(long, default_value = "adaptive", value_parser = ["adaptive", "adaptive-output-feedback"])]
    pub controller: String,
    /// An n + m family (--config with [system] and [family]): the grids of its kernel-time
    /// table.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "64,128,256,512",
        allow_hyphen_values = true
    )]
    pub n: Vec<usize>,
}

/// Run `backstep table`: the rows from [`backstep_experiment::table::table`], written as
/// table.json, table.csv and table.md.
pub fn run(args: &TableArgs) -> Result<()> {
    if let Some(file) = crate::commands::nm::nm_file(args.config.as_deref())? {
        if args.n.is_empty()
            || args
                .n
                .iter()
                .any(|&n| !(4..=backstep_nm::kernel::MAX_N).contains(&n))
        {
            anyhow::bail!(
                "--n needs grids with 4 ≤ N ≤ {}",
                backstep_nm::kernel::MAX_N
            );
        }
        return crate::commands::nm_neural::table(&file, args.model.as_deref(), &args.n, &args.out);
    }
    let out = OutputDir::open(&args.out)?;
    let base = Experiment::load_or_default(args.config.as_deref())?;
    if args.dx.is_empty() {
        anyhow::bail!("--dx needs at least one grid spacing");
    }
    let bar = Bar::new(2 * args.dx.len() as u64, "{bar:30} {pos}/{len} runs  {msg}");
    if args.controller == "adaptive-output-feedback" {
        let rows = output_feedback_table(&base, &args.dx, args.model.as_deref(), &mut |d, w| {
            bar.tick(d, || w.to_string())
        })?;
        bar.finish();
        return write_output_feedback(args, out, &rows);
    }
    let rows = table(&base, &args.dx, args.model.as_deref(), &mut |done, what| {
        bar.tick(done, || what.to_string())
    })?;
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
            guard_cell(r.guard_fallbacks, r.guard_checks)
        );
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
            count_cell(r.guard_checks),
            count_cell(r.guard_fallbacks)
        );
    }
    write_tables(args, out, &rows, &csv, &md)
}

/// table.json, table.csv and table.md of the adaptive output-feedback table.
fn write_output_feedback(
    args: &TableArgs,
    out: OutputDir,
    rows: &[OutputFeedbackRow],
) -> Result<()> {
    let mut md = String::from(
        "| dx | N | kernel time: solve | guarded operator | speed-up | whole run: solve | guarded operator | speed-up | mean kernel error | ‖·‖(T) solve | ‖·‖(T) operator | guard fallbacks |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut csv = String::from("dx,n,steps,numerical_kernel_seconds,neural_kernel_seconds,speedup,numerical_wall_seconds,neural_wall_seconds,wall_speedup,kernel_error_mean,kernel_scale,numerical_final_norm,neural_final_norm,guard_checks,guard_fallbacks\n");
    for r in rows {
        let _ = writeln!(
            md,
            "| {} | {} | {:.4} s | {:.4} s | {:.1}× | {:.4} s | {:.4} s | {:.1}× | {:.2e} | {:.2e} | {:.2e} | {} |",
            r.dx,
            r.n,
            r.numerical_kernel_seconds,
            r.neural_kernel_seconds,
            r.speedup,
            r.numerical_wall_seconds,
            r.neural_wall_seconds,
            r.wall_speedup,
            r.kernel_error_mean,
            r.numerical_final_norm,
            r.neural_final_norm,
            guard_cell(r.guard_fallbacks, r.guard_checks)
        );
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.dx,
            r.n,
            r.steps,
            r.numerical_kernel_seconds,
            r.neural_kernel_seconds,
            r.speedup,
            r.numerical_wall_seconds,
            r.neural_wall_seconds,
            r.wall_speedup,
            r.kernel_error_mean,
            r.kernel_scale,
            r.numerical_final_norm,
            r.neural_final_norm,
            count_cell(r.guard_checks),
            count_cell(r.guard_fallbacks)
        );
    }
    write_tables(args, out, &rows, &csv, &md)
}

/// The guard column of table.md: "F of C checks", or "off" for an unguarded run.
fn guard_cell(fallbacks: Option<usize>, checks: Option<usize>) -> String {
    match (fallbacks, checks) {
        (Some(f), Some(c)) => format!("{f} of {c} checks"),
        _ => "off".to_string(),
    }
}

/// A count of table.csv, empty where the run has none.
fn count_cell(v: Option<usize>) -> String {
    v.map_or(String::new(), |v| v.to_string())
}

/// Write table.json (the rows), table.csv and table.md into `out`, and print the Markdown.
fn write_tables(
    args: &TableArgs,
    mut out: OutputDir,
    rows: &impl serde::Serialize,
    csv: &str,
    md: &str,
) -> Result<()> {
    out.clear_previous()?;
    write_json(&out.file("table.json"), rows)?;
    write_atomic(&out.file("table.csv"), csv.as_bytes())?;
    write_atomic(&out.file("table.md"), md.as_bytes())?;
    out.finish("backstep table")?;
    print(&format!("{md}wrote {}\n", args.out.display()))
}
