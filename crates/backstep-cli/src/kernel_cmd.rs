//! `backstep kernel`: solve the kernels for given parameters and print the gains.

use std::time::Instant;

use anyhow::{bail, Result};
use std::path::PathBuf;

use backstep::{GainSource, Gains, KernelSolver, Kernels, PlantParams};
use clap::{Args, ValueEnum};
use serde::Serialize;

use crate::simulate_cmd::load_neural;

/// Output format of `backstep kernel`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// One JSON object.
    Json,
    /// CSV: `xi,alpha,beta` for the gains, `x,xi,alpha,beta` with `--full`.
    Csv,
}

/// Where the kernels come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Source {
    /// The marching Goursat solver.
    Numerical,
    /// The trained DeepONet (`--model`, default the bundled one).
    Neural,
}

/// The known plant data `--lambda`, `--mu`, `--q` (defaults: the paper's 1, 1, 1).
#[derive(Debug, Clone, Copy, Args)]
pub struct PlantArgs {
    /// Speed λ > 0 of ψ.
    #[arg(long, default_value_t = 1.0)]
    pub lambda: f64,
    /// Speed μ > 0 of φ.
    #[arg(long, default_value_t = 1.0)]
    pub mu: f64,
    /// Boundary reflection q.
    #[arg(long, default_value_t = 1.0)]
    pub q: f64,
}

/// Arguments of `backstep kernel`.
#[derive(Debug, Args)]
pub struct KernelArgs {
    /// λ, μ, q.
    #[command(flatten)]
    pub plant: PlantArgs,
    /// Couplings m1,m2,m3,m4.
    #[arg(long, value_delimiter = ',', default_values_t = [0.4, 0.6, 1.0, 0.8], allow_negative_numbers = true)]
    pub m: Vec<f64>,
    /// Intervals per side of the kernel grid (N ≥ 2).
    #[arg(long, default_value_t = 50)]
    pub n: usize,
    /// Also output both kernels on the whole triangle.
    #[arg(long)]
    pub full: bool,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Json)]
    pub format: Format,
    /// Kernel source.
    #[arg(long, value_enum, default_value_t = Source::Numerical)]
    pub source: Source,
    /// Trained operator folder for `--source neural` (default: the bundled models/deeponet).
    #[arg(long)]
    pub model: Option<PathBuf>,
}

#[derive(Serialize)]
struct KernelReport {
    n: usize,
    xi: Vec<f64>,
    alpha_row: Vec<f64>,
    beta_row: Vec<f64>,
    /// max |α| over the triangle.
    alpha_max_abs: f64,
    /// max |β| over the triangle.
    beta_max_abs: f64,
    solve_seconds: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    alpha: Option<Vec<Vec<f64>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    beta: Option<Vec<Vec<f64>>>,
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |a, b| a.max(b.abs()))
}

/// Parse `--m` into the four couplings.
pub fn parse_m(m: &[f64]) -> Result<[f64; 4]> {
    match m {
        [a, b, c, d] => Ok([*a, *b, *c, *d]),
        _ => bail!("--m needs exactly four values m1,m2,m3,m4, got {}", m.len()),
    }
}

/// Run `backstep kernel`.
pub fn run(args: &KernelArgs) -> Result<()> {
    let p = PlantParams::new(
        args.plant.lambda,
        args.plant.mu,
        args.plant.q,
        parse_m(&args.m)?,
    )?;
    let mut k = Kernels::zeros(args.n);
    let solve_seconds = match args.source {
        Source::Numerical => solve_numerical(&p, args, &mut k)?,
        Source::Neural => {
            let mut neural = load_neural(args.model.as_deref(), &p, args.n)?;
            let mut g = Gains::zeros(args.n);
            let t0 = Instant::now();
            if args.full {
                neural.kernels(&p.m, &mut k)?;
            } else {
                neural.gains(&p.m, &mut g)?;
            }
            let s = t0.elapsed().as_secs_f64();
            if !args.full {
                neural.kernels(&p.m, &mut k)?; // for the triangle maxima
            }
            s
        }
    };
    print_report(args, &k, solve_seconds)
}

/// Numerical solve into `k`; returns the seconds of the solve that produced the output.
fn solve_numerical(p: &PlantParams, args: &KernelArgs, k: &mut Kernels) -> Result<f64> {
    let mut solver = KernelSolver::new(args.n)?;
    Ok(if args.full {
        let t0 = Instant::now();
        solver.kernels(p, k)?;
        t0.elapsed().as_secs_f64()
    } else {
        let mut g = Gains::zeros(args.n);
        let t0 = Instant::now();
        solver.gains(p, &mut g)?;
        let s = t0.elapsed().as_secs_f64();
        solver.kernels(p, k)?; // for the triangle maxima
        s
    })
}

fn print_report(args: &KernelArgs, k: &Kernels, solve_seconds: f64) -> Result<()> {
    let g = k.gains();
    let xi = backstep::grid::points(args.n);
    match args.format {
        Format::Json => {
            let report = KernelReport {
                n: args.n,
                xi,
                alpha_row: g.alpha,
                beta_row: g.beta,
                alpha_max_abs: max_abs(&k.alpha),
                beta_max_abs: max_abs(&k.beta),
                solve_seconds,
                alpha: args.full.then(|| k.alpha_rows()),
                beta: args.full.then(|| k.beta_rows()),
            };
            println!("{}", serde_json::to_string(&report)?);
        }
        Format::Csv if args.full => {
            println!("x,xi,alpha,beta");
            for i in 0..=args.n {
                for j in 0..=i {
                    println!(
                        "{},{},{},{}",
                        xi[i],
                        xi[j],
                        k.alpha_at(i, j),
                        k.beta_at(i, j)
                    );
                }
            }
        }
        Format::Csv => {
            println!("xi,alpha,beta");
            for j in 0..=args.n {
                println!("{},{},{}", xi[j], g.alpha[j], g.beta[j]);
            }
        }
    }
    Ok(())
}
