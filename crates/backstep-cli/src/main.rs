//! `backstep`: kernels, closed-loop simulation, datasets and neural operators from the command line.

mod experiment;
mod kernel_cmd;
mod neural_cmd;
mod output;
mod plots;
mod progress;
mod simulate_cmd;
mod table_cmd;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Backstepping boundary control of 2×2 hyperbolic PDEs with numerical or neural gain kernels.
#[derive(Debug, Parser)]
#[command(name = "backstep", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Solve the backstepping kernels and print the gains α(1,·), β(1,·).
    Kernel(kernel_cmd::KernelArgs),
    /// Run the closed loop (paper's case by default) and write summary.json, trajectory.csv.
    Simulate(simulate_cmd::SimulateArgs),
    /// Generate a kernel dataset (m uniform in the box, kernels from the numerical solver).
    Dataset(neural_cmd::DatasetArgs),
    /// Train a DeepONet on a dataset and save it with its config.
    Train(neural_cmd::TrainArgs),
    /// The paper's Table 1: kernel time and error, numerical vs neural, across grid sizes.
    Table(table_cmd::TableArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Kernel(a) => kernel_cmd::run(a),
        Command::Simulate(a) => simulate_cmd::run(a),
        Command::Dataset(a) => neural_cmd::dataset(a),
        Command::Train(a) => neural_cmd::train(a),
        Command::Table(a) => table_cmd::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}
