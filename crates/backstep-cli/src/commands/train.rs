//! `backstep train`: the DeepONet on a dataset (needs the `train` feature, i.e. burn).

use std::path::PathBuf;

/// Arguments of `backstep train`.
#[derive(Debug, Clone, clap::Args)]
pub struct TrainArgs {
    /// Data set written by `backstep dataset`, or all the shard files of one
    /// (`dataset --shard I/N`), which are merged in memory (not read with --head-only).
    #[arg(long, required_unless_present = "head_only", num_args = 1..)]
    pub data: Vec<PathBuf>,
    /// Training configuration (TOML).
    #[arg(long, default_value = "experiments/train.toml")]
    pub config: PathBuf,
    /// Output model folder; an existing model there is only replaced with --force.
    #[arg(long, default_value = backstep_neural::DEFAULT_MODEL_DIR)]
    pub out: PathBuf,
    /// Replace the model in --out if there is one.
    #[arg(long)]
    pub force: bool,
    /// Override the number of epochs of the configuration.
    #[arg(long, allow_hyphen_values = true)]
    pub epochs: Option<usize>,
    /// Override the number of phase-2 epochs (branch alone) of the configuration.
    #[arg(long, allow_hyphen_values = true)]
    pub branch_epochs: Option<usize>,
    /// After training, fit the least-squares head on this data set (docs/neural-operator.md,
    /// "Least-squares head"; a larger set than the training data is best).
    #[arg(long, value_name = "FILE")]
    pub head_data: Option<PathBuf>,
    /// Modes per kernel of the least-squares head.
    #[arg(long, default_value_t = 24, allow_hyphen_values = true)]
    pub head_modes: usize,
    /// Do not train: fit the head (--head-data) on the model already in --out.
    #[arg(long)]
    pub head_only: bool,
    /// An n + m family (--config with [system] and [family]): also train the DeepONet with an
    /// MLP trunk on the same data and write both test errors to architectures.json and .md.
    #[arg(long)]
    pub compare: bool,
}

/// Refuse to overwrite a model folder unless asked to; `--head-only` needs a model there and
/// a head data set.
fn check_out(args: &TrainArgs) -> anyhow::Result<()> {
    let config = args.out.join(backstep_neural::store::CONFIG_FILE);
    if args.head_only {
        if args.head_data.is_none() {
            anyhow::bail!("--head-only needs --head-data FILE");
        }
        if !config.exists() {
            anyhow::bail!("--head-only: {} holds no trained model", args.out.display());
        }
        return Ok(());
    }
    refuse_overwrite(&args.out, args.force)
}

/// Refuse to replace the trained model in `out` (its `config.json`) unless `force`.
pub(crate) fn refuse_overwrite(out: &std::path::Path, force: bool) -> anyhow::Result<()> {
    if !force && out.join(backstep_neural::store::CONFIG_FILE).exists() {
        anyhow::bail!(
            "{} already holds a trained model; pass --force to replace it or choose another --out",
            out.display()
        );
    }
    Ok(())
}

#[cfg(not(feature = "train"))]
/// Without burn there is no training: say how to get it.
pub fn run(args: &TrainArgs) -> anyhow::Result<()> {
    check_out(args)?;
    anyhow::bail!(
        "this backstep was built without training; rebuild with `cargo build --release -p backstep-pde-cli --features train` (or `cargo install --path crates/backstep-cli --features train`)"
    )
}

#[cfg(feature = "train")]
pub use with_burn::run;

#[cfg(feature = "train")]
mod with_burn {
    use std::path::Path;

    use backstep::KnownPlant;
    use backstep_neural::metrics::{evaluate, evaluate_family, Accuracy};
    use backstep_neural::train::{fit_head, save_head};
    use backstep_neural::{DatasetConfig, KernelDataset, NeuralGains, PlainDeepOnet, TrainConfig};

    use super::{check_out, TrainArgs};
    use crate::output::write_json;
    use crate::plots::training::loss_plot;
    use crate::progress::Bar;

    /// Seed of the fresh accuracy test set drawn after training (never used for training data).
    pub const ACCURACY_SEED: u64 = 0xacc0_0200;
    /// Size of the fresh accuracy test set.
    pub const ACCURACY_SAMPLES: usize = 200;

    /// Train the DeepONet, save it, and report its accuracy on a fresh test set.
    pub fn run(args: &TrainArgs) -> anyhow::Result<()> {
        // The output folder first: before any file is read.
        check_out(args)?;
        if let Some(file) = crate::commands::nm::nm_file(Some(&args.config))? {
            return crate::commands::nm_neural::train(&file, args);
        }
        if args.compare {
            anyhow::bail!("--compare is for an n + m family (--config with [system] and [family])");
        }
        let data_config = if args.head_only {
            backstep_neural::ModelInfo::load(&args.out)?.dataset
        } else {
            train(args)?
        };
        if let Some(path) = &args.head_data {
            let data = KernelDataset::load(path)?;
            let net = PlainDeepOnet::load(&args.out)?;
            let head = fit_head(&net, &data, args.head_modes)?;
            save_head(&args.out, &head)?;
            eprintln!(
                "fitted the least-squares head ({} modes per kernel) on {} samples in {:.1} s ({} of {} feature directions below the cutoff)",
                head.info.modes,
                data.len(),
                head.info.seconds,
                head.info.dropped,
                2 * net.info().model.branch_width + 5
            );
        }
        let accuracy = accuracy_of(&args.out, &data_config)?;
        write_json(&args.out.join("accuracy.json"), &accuracy)?;
        report(&accuracy);
        eprintln!("saved model to {}", args.out.display());
        Ok(())
    }

    /// Train and save; the training data's configuration.
    fn train(args: &TrainArgs) -> anyhow::Result<DatasetConfig> {
        let mut config = TrainConfig::from_toml_file(&args.config)?;
        if let Some(epochs) = args.epochs {
            config.epochs = epochs;
        }
        if let Some(epochs) = args.branch_epochs {
            config.branch_epochs = epochs;
        }
        config.check()?;
        let data = backstep_experiment::dataset::merge_files(&args.data)?;
        let bar = Bar::shown(
            config.epochs as u64,
            "epoch {bar:40} {pos}/{len} [{elapsed_precise}<{eta_precise}] {msg}",
        );
        let trained = backstep_neural::train::train(&data, &config, bar.inner())?;
        bar.finish();
        trained.save(&args.out)?;
        loss_plot(&args.out, &trained.curve)?;
        let s = &trained.info.summary;
        eprintln!(
            "trained {} parameters for {} + {} epochs in {:.1} s: train loss {:.3e}, test loss {:.3e}",
            s.parameters, s.epochs, s.branch_epochs, s.seconds, s.final_train_loss, s.final_test_loss
        );
        Ok(data.config)
    }

    /// Accuracy of the saved model on [`ACCURACY_SAMPLES`] fresh vectors at the data set's N.
    fn accuracy_of(dir: &Path, data: &DatasetConfig) -> anyhow::Result<Accuracy> {
        if let Some(family) = data.varying_family() {
            let mut neural = NeuralGains::load_family(dir, family, data.n)?;
            return Ok(evaluate_family(
                &mut neural,
                family,
                data.m_bar,
                ACCURACY_SAMPLES,
                ACCURACY_SEED,
            )?);
        }
        let plant = KnownPlant::new(data.lambda, data.mu, data.q)?;
        let mut neural = NeuralGains::load(dir, &plant, data.n)?;
        Ok(evaluate(
            &mut neural,
            &plant,
            data.m_bar,
            ACCURACY_SAMPLES,
            ACCURACY_SEED,
        )?)
    }

    fn report(a: &Accuracy) {
        eprintln!(
            "relative L2 error on {} fresh samples (N = {}): median / p95",
            a.samples, a.n
        );
        for (what, q) in [
            ("alpha, triangle", a.alpha_triangle),
            ("beta,  triangle", a.beta_triangle),
            ("alpha, x = 1   ", a.alpha_gains),
            ("beta,  x = 1   ", a.beta_gains),
        ] {
            eprintln!("  {what}: {:.3e} / {:.3e}", q.median, q.p95);
        }
    }
}
