//! `backstep`: kernels, closed-loop simulation, datasets and neural operators from the command line.
//!
//! Failures print one line `error: …` on stderr and exit with status 1; command-line usage
//! errors (an unknown flag, a value that does not parse) print one line and exit with status 2.

mod args;
mod commands;
mod output;
mod progress;

use backstep_cli::plots;

use std::process::ExitCode;

use clap::error::ErrorKind;
use clap::{Parser, Subcommand};

use commands::{
    dataset, kernel, linearize, margin, nm, simulate, table, train, train_control_kernel,
};

/// Backstepping boundary control of 2×2 hyperbolic PDEs with numerical or neural gain kernels.
#[derive(Debug, Parser)]
#[command(
    name = "backstep",
    version = concat!(env!("CARGO_PKG_VERSION"), " (commit ", env!("BACKSTEP_COMMIT"), ")"),
    about
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Solve the backstepping kernels and print the gains α(1,·), β(1,·).
    Kernel(kernel::KernelArgs),
    /// Run the closed loop (paper's case by default) and write summary.json, trajectory.csv.
    Simulate(simulate::SimulateArgs),
    /// Generate a kernel dataset (m uniform in the box, kernels from the numerical solver).
    Dataset(dataset::DatasetArgs),
    /// Train a DeepONet on a dataset and save it with its config.
    Train(train::TrainArgs),
    /// Train the operator θ ↦ g of adaptive output feedback and save it with its config.
    TrainControlKernel(train_control_kernel::TrainControlKernelArgs),
    /// The paper's Table 1: kernel time and error, numerical vs neural, across grid sizes.
    Table(table::TableArgs),
    /// The linear 2×2 plant of a nonlinear model (traffic, channel) as an experiment file.
    Linearize(linearize::LinearizeArgs),
    /// The delay robustness of the loop with a reflection at the actuated end: spectral
    /// abscissa, delay_robust, delay_margin.
    Margin(margin::MarginArgs),
}

/// clap's multi-line message as one line: the error with the lines that continue it (e.g. the
/// missing arguments), then its tips.
fn one_line(e: &clap::Error) -> String {
    let text = e.to_string();
    let continued: Vec<&str> = text
        .lines()
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .map(str::trim)
        .filter(|l| !l.starts_with("tip:"))
        .collect();
    let mut lines = text.lines().map(str::trim).filter(|l| !l.is_empty());
    let first = lines
        .next()
        .unwrap_or("invalid command line")
        .trim_start_matches("error: ");
    let tips: Vec<&str> = lines.filter(|l| l.starts_with("tip:")).collect();
    let mut line = first.to_string();
    for more in continued {
        line.push(' ');
        line.push_str(more);
    }
    for tip in tips {
        line.push_str("; ");
        line.push_str(tip);
    }
    line.push_str(&format!(" (see `{}`)", help_command()));
    line
}

/// `backstep SUBCOMMAND --help` for the subcommand on the command line, else `backstep --help`.
fn help_command() -> String {
    const SUBCOMMANDS: [&str; 8] = [
        "kernel",
        "simulate",
        "dataset",
        "train",
        "train-control-kernel",
        "table",
        "linearize",
        "margin",
    ];
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().filter(|a| SUBCOMMANDS.contains(&a.as_str())) {
        Some(sub) if sub == "dataset" && args.get(1).is_some_and(|a| a == "merge") => {
            "backstep dataset merge --help".into()
        }
        Some(sub) => format!("backstep {sub} --help"),
        None => "backstep --help".into(),
    }
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            return match e.kind() {
                ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => {
                    let _ = e.print();
                    ExitCode::SUCCESS
                }
                ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
                    let _ = e.print();
                    ExitCode::from(2)
                }
                _ => {
                    eprintln!("error: {}", one_line(&e));
                    ExitCode::from(2)
                }
            };
        }
    };
    let result = match &cli.command {
        // A file with a [system] table is an n + m system, run by its own commands.
        Command::Kernel(a) => match nm::nm_file(a.config.as_deref()) {
            Ok(Some(file)) => nm::kernel(&file, a),
            Ok(None) => kernel::run(a),
            Err(e) => Err(e),
        },
        Command::Simulate(a) => match nm::nm_file(a.config.as_deref()) {
            Ok(Some(_)) if !a.actuation_overrides().is_empty() => Err(anyhow::anyhow!(
                "--reflection, --keep-reflection and the actuator flags (--input-delay, --hold, --saturation, --rate-limit, --sensor-delay) are for the 2×2 plant; a [system] file's n + m system does not take them"
            )),
            Ok(Some(file)) => nm::simulate(&file, a),
            Ok(None) => simulate::run(a),
            Err(e) => Err(e),
        },
        Command::Dataset(a) => dataset::run(a),
        Command::Train(a) => train::run(a),
        Command::TrainControlKernel(a) => train_control_kernel::run(a),
        Command::Table(a) => table::run(a),
        Command::Linearize(a) => linearize::run(a),
        Command::Margin(a) => margin::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if output::is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", format!("{e:#}").replace('\n', " "));
            ExitCode::from(1)
        }
    }
}
