//! `backstep kernel`: solve the kernels for given parameters and print the gains.

use std::fmt::Write as _;
use std::io::{BufWriter, Write};
use std::path::PathBuf;

use anyhow::{bail, Result};
use backstep::kernel::Sensor;
use backstep_experiment::report::{
    canonical_form, check_model, observer_gains, solve_kernels, KernelReport, Solved, Source,
};
use backstep_experiment::Spelling;
use clap::{Args, ValueEnum};

use crate::args::PlantArgs;
use crate::progress::Working;

/// From this N on a solve shows a spinner on a terminal.
const LONG_N: usize = 10_000;

/// Output format of `backstep kernel`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// One JSON object.
    Json,
    /// CSV: `xi,alpha,beta` for the gains, `x,xi,alpha,beta` with `--full`, `x,p1,p2` with
    /// `--observer`, `x,theta,kappa,g,rho` with `--canonical`.
    Csv,
}

/// Which target system the kernels of an n + m system are solved for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ValueEnum)]
pub enum KernelDesign {
    /// L_ij(1, ξ) = the system's free values: zero at t_F = max 1/λ + Σ 1/μ.
    #[default]
    Classical,
    /// L_ij (j < i) on the ξ = 0 condition below the line through (1, 1): zero at
    /// t_min = max 1/λ + 1/μ_m.
    MinimumTime,
}

/// Arguments of `backstep kernel`.
#[derive(Debug, Args)]
pub struct KernelArgs {
    /// Read the plant from the [sim.plant] table of an experiment file (its coefficients may
    /// be expressions of x); the flags below override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// λ, μ, q.
    #[command(flatten)]
    pub plant: PlantArgs,
    /// Couplings m1,m2,m3,m4 [default: 0.4,0.6,1.0,0.8; with --config: the file's].
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub m: Option<Vec<f64>>,
    /// Intervals per side of the kernel grid (2 ≤ N ≤ 100000; with --full the triangle must
    /// fit in 4 GiB, N ≤ 23168).
    #[arg(long, default_value_t = 50, allow_hyphen_values = true)]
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
    /// Trained operator folder for `--source neural` (default: the bundled models/deeponet;
    /// with --observer anti-collocated, models/deeponet-observer).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// --source neural: answer couplings outside the operator's training box with the
    /// numerical solver (the report then says `"fallback": "domain"`) instead of refusing them.
    #[arg(long)]
    pub allow_extrapolation: bool,
    /// Solve the observer kernels for this sensor instead, anti-collocated (y0 = φ(0)) or
    /// collocated (y1 = ψ(1)), and print the output-injection gains p1(x), p2(x); with
    /// --source neural from the operator of the plant's dual (constant coefficients).
    #[arg(long)]
    pub observer: Option<Sensor>,
    /// Target system of an n + m [system] file's kernels (a 2×2 plant has one: the two
    /// coincide for m = 1).
    #[arg(long, value_enum, default_value_t = KernelDesign::Classical)]
    pub design: KernelDesign,
    /// Print the plant's observer canonical form instead: θ(x), κ(x), ρ and the control
    /// kernel g of θ (what adaptive-output-feedback estimates; constant coefficients, q ≠ 0).
    #[arg(long, conflicts_with_all = ["observer", "full", "model", "allow_extrapolation"])]
    pub canonical: bool,
}

/// Run `backstep kernel`.
pub fn run(args: &KernelArgs) -> Result<()> {
    let plant = args
        .plant
        .plant(args.config.as_deref(), args.m.as_deref())?;
    check_model(args.source, args.model.is_some(), Spelling::Flag)?;
    if args.allow_extrapolation && args.source != Source::Neural {
        bail!("--allow-extrapolation is only read with --source neural");
    }
    // O(N²) solves: about a second from N = 10 000 on, a minute at the largest N.
    let _spinner = Working::new(
        args.n >= LONG_N,
        format!("solving the kernels on N = {} intervals", args.n),
    );
    if args.canonical {
        if args.source != Source::Numerical {
            bail!("--canonical is computed by the numerical solver (no --source neural)");
        }
        return canonical(&plant, args);
    }
    if let Some(sensor) = args.observer {
        return observer(&plant, sensor, args);
    }
    let solved = solve_kernels(
        &plant,
        args.n,
        args.full,
        args.source,
        args.model.as_deref(),
        args.allow_extrapolation,
        Spelling::Flag,
    )?;
    if solved.fallback.is_some() {
        eprintln!("warning: m lies outside the operator's training box: the numerical solver answered (\"fallback\": \"domain\")");
    }
    let mut out = BufWriter::new(std::io::stdout().lock());
    write_report(&mut out, args, &solved)?;
    out.flush()?;
    Ok(())
}

/// The observer gains p1, p2 of `plant` for `sensor`, timed, as JSON or CSV `x,p1,p2`.
fn observer(plant: &backstep::VaryingPlant, sensor: Sensor, args: &KernelArgs) -> Result<()> {
    if args.full {
        bail!("--observer prints the injection gains p1, p2 only (no --full)");
    }
    if args.allow_extrapolation {
        bail!("--allow-extrapolation is not read with --observer");
    }
    let report = observer_gains(plant, sensor, args.n, args.source, args.model.as_deref())?;
    let text = match args.format {
        Format::Json => {
            let mut s = serde_json::to_string(&report)?;
            s.push('\n');
            s
        }
        Format::Csv => {
            let mut s = String::from("x,p1,p2\n");
            for k in 0..=args.n {
                let _ = writeln!(s, "{},{},{}", report.x[k], report.p1[k], report.p2[k]);
            }
            s
        }
    };
    // A closed pipe surfaces as an I/O error, which `main` ends quietly.
    crate::output::print(&text)
}

/// ρ, θ, κ and g of `plant`, as JSON or CSV `x,theta,kappa,g,rho`.
fn canonical(plant: &backstep::VaryingPlant, args: &KernelArgs) -> Result<()> {
    let r = canonical_form(plant, args.n)?;
    let text = match args.format {
        Format::Json => format!("{}\n", serde_json::to_string(&r)?),
        Format::Csv => {
            let mut s = String::from("x,theta,kappa,g,rho\n");
            for k in 0..=args.n {
                let _ = writeln!(
                    s,
                    "{},{},{},{},{}",
                    r.x[k], r.theta[k], r.kappa[k], r.g[k], r.rho
                );
            }
            s
        }
    };
    crate::output::print(&text)
}

/// Write the report to `out`, streaming (the full triangle can be gigabytes of text).
fn write_report(out: &mut impl Write, args: &KernelArgs, s: &Solved) -> std::io::Result<()> {
    let xi = backstep::grid::points(args.n);
    let g = &s.gains;
    let full = s.kernels.as_ref().filter(|_| args.full);
    match (args.format, full) {
        (Format::Json, _) => {
            serde_json::to_writer(&mut *out, &KernelReport::new(args.n, s)).map_err(|e| match e
                .io_error_kind()
            {
                Some(kind) => kind.into(),
                None => std::io::Error::other(e),
            })?;
            writeln!(out)
        }
        (Format::Csv, Some(k)) => {
            writeln!(out, "x,xi,alpha,beta")?;
            for i in 0..=args.n {
                for j in 0..=i {
                    writeln!(
                        out,
                        "{},{},{},{}",
                        xi[i],
                        xi[j],
                        k.alpha_at(i, j),
                        k.beta_at(i, j)
                    )?;
                }
            }
            Ok(())
        }
        (Format::Csv, None) => {
            writeln!(out, "xi,alpha,beta")?;
            for j in 0..=args.n {
                writeln!(out, "{},{},{}", xi[j], g.alpha[j], g.beta[j])?;
            }
            Ok(())
        }
    }
}
