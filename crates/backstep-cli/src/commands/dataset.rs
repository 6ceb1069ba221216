//! `backstep dataset`: kernels for seeded random couplings, as one safetensors file.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use backstep_neural::{DatasetConfig, KernelDataset};

use crate::args::PlantArgs;
use crate::progress::Bar;

/// Arguments of `backstep dataset`.
#[derive(Debug, Clone, clap::Args)]
pub struct DatasetArgs {
    /// Number of parameter vectors m.
    #[arg(long, default_value_t = 2000, allow_hyphen_values = true)]
    pub samples: usize,
    /// Intervals N of the kernel grid.
    #[arg(long, default_value_t = 50, allow_hyphen_values = true)]
    pub n: usize,
    /// Seed of the parameter draw.
    #[arg(long, default_value_t = 0, allow_hyphen_values = true)]
    pub seed: u64,
    /// Output file (safetensors).
    #[arg(long)]
    pub out: PathBuf,
    /// m is drawn uniformly from [−m̄, m̄]⁴.
    #[arg(long, default_value_t = 4.0, allow_hyphen_values = true)]
    pub m_bar: f64,
    /// The plant family from the [sim.plant] table of an experiment file: its λ(x), μ(x), q
    /// and shapes g are kept, its m is replaced by the draws θ (m_i(x) = θ_i g_i(x)).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// λ, μ, q of the plant the kernels are for (override the config's).
    #[command(flatten)]
    pub plant: PlantArgs,
}

/// Generate and save a kernel data set.
pub fn run(args: &DatasetArgs) -> anyhow::Result<()> {
    let base = match &args.config {
        Some(path) => crate::experiment::Experiment::load(path)?.sim.plant,
        None => backstep::GeneralPlant::default(),
    };
    let family = args.plant.apply_general(base)?.family();
    // A constant family is the constant-coefficient data set, as without --config.
    let grid = family.grid(2)?;
    let config = DatasetConfig {
        samples: args.samples,
        n: args.n,
        seed: args.seed,
        m_bar: [args.m_bar; 4],
        lambda: grid.lambda[0],
        mu: grid.mu[0],
        q: family.q,
        family: family.as_constant().is_none().then_some(family),
    };
    config.check()?;
    let start = Instant::now();
    let bar = Bar::shown(
        args.samples as u64,
        "kernels {bar:40} {pos}/{len} [{elapsed_precise}]",
    );
    let data = KernelDataset::generate_with_progress(&config, bar.inner())?;
    bar.finish();
    data.save(&args.out)
        .with_context(|| format!("writing {}", args.out.display()))?;
    eprintln!(
        "wrote {} samples × {} points to {} in {:.2} s",
        data.len(),
        data.points(),
        args.out.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
