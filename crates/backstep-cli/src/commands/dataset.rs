//! `backstep dataset`: kernels for seeded random couplings, as one safetensors file;
//! `--shard I/N` writes part I of N, `backstep dataset merge` joins the parts.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use backstep_experiment::dataset::{check_out_is_new, family_dataset, merge_files};
use backstep_neural::{KernelDataset, Shard};

use crate::args::PlantArgs;
use crate::progress::Bar;

/// Arguments of `backstep dataset`.
#[derive(Debug, Clone, clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct DatasetArgs {
    /// `merge`: join shards.
    #[command(subcommand)]
    pub command: Option<DatasetCommand>,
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
    #[arg(long, required = true)]
    pub out: Option<PathBuf>,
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
    /// Write only shard I of N (I from 0): samples ⌊I·S/N⌋ ≤ s < ⌊(I+1)·S/N⌋; the same
    /// --samples, --n, --seed, --m-bar and plant for every shard.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<Shard>,
}

/// Subcommands of `backstep dataset`.
#[derive(Debug, Clone, clap::Subcommand)]
pub enum DatasetCommand {
    /// Join the shard files of one data set into the file one unsharded run writes.
    Merge(MergeArgs),
}

/// Arguments of `backstep dataset merge`.
#[derive(Debug, Clone, clap::Args)]
pub struct MergeArgs {
    /// Shard files (every shard 0/N … (N−1)/N once, in any order).
    #[arg(required = true, num_args = 1..)]
    pub files: Vec<PathBuf>,
    /// Output file (safetensors).
    #[arg(long)]
    pub out: PathBuf,
}

fn merge(args: &MergeArgs) -> anyhow::Result<()> {
    let start = Instant::now();
    check_out_is_new(&args.files, &args.out)?;
    if args
        .files
        .first()
        .is_some_and(|f| crate::commands::nm_neural::is_nm_data(f))
    {
        let data = crate::commands::nm_neural::load_data(&args.files)?;
        data.save(&args.out)
            .with_context(|| format!("writing {}", args.out.display()))?;
        eprintln!(
            "merged {} files into {} samples of n + m gains in {} in {:.2} s",
            args.files.len(),
            data.len(),
            args.out.display(),
            start.elapsed().as_secs_f64()
        );
        return Ok(());
    }
    let data = merge_files(&args.files)?;
    data.save(&args.out)
        .with_context(|| format!("writing {}", args.out.display()))?;
    eprintln!(
        "merged {} files into {} samples × {} points in {} in {:.2} s",
        args.files.len(),
        data.len(),
        data.points(),
        args.out.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Generate and save a kernel data set.
pub fn run(args: &DatasetArgs) -> anyhow::Result<()> {
    if let Some(DatasetCommand::Merge(m)) = &args.command {
        return merge(m);
    }
    let out = args.out.as_ref().context("--out is required")?;
    if let Some(file) = crate::commands::nm::nm_file(args.config.as_deref())? {
        return crate::commands::nm_neural::dataset(&file, args, out);
    }
    let plant = args.plant.plant(args.config.as_deref(), None)?;
    let config = family_dataset(
        &plant,
        args.samples,
        args.n,
        args.seed,
        args.m_bar,
        args.shard,
    )?;
    let start = Instant::now();
    let bar = Bar::shown(
        args.samples as u64,
        "kernels {bar:40} {pos}/{len} [{elapsed_precise}]",
    );
    let data = KernelDataset::generate_part(&config, args.shard, bar.inner())?;
    bar.finish();
    data.save(out)
        .with_context(|| format!("writing {}", out.display()))?;
    let part = match args.shard {
        Some(sh) => {
            let r = data.range();
            format!(" (shard {sh}: samples {}..{})", r.start, r.end)
        }
        None => String::new(),
    };
    eprintln!(
        "wrote {} samples{part} × {} points to {} in {:.2} s",
        data.len(),
        data.points(),
        out.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
