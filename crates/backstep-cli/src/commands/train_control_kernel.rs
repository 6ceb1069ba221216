//! `backstep train-control-kernel`: the operator θ ↦ g of adaptive output feedback (needs the
//! `train` feature, i.e. burn).

use std::path::PathBuf;

/// Arguments of `backstep train-control-kernel`.
#[derive(Debug, Clone, clap::Args)]
pub struct TrainControlKernelArgs {
    /// Settings (TOML; every field optional, see experiments/train-control-kernel.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output model folder; an existing model there is only replaced with --force.
    #[arg(long, default_value = "models/deeponet-control-kernel")]
    pub out: PathBuf,
    /// Replace the model in --out if there is one.
    #[arg(long)]
    pub force: bool,
    /// Override the number of epochs.
    #[arg(long, allow_hyphen_values = true)]
    pub epochs: Option<usize>,
    /// Override the number of samples.
    #[arg(long, allow_hyphen_values = true)]
    pub samples: Option<usize>,
    /// Override the seed.
    #[arg(long, allow_hyphen_values = true)]
    pub seed: Option<u64>,
}

/// The settings of the file (or the defaults) with the flags' overrides, checked.
fn settings(
    args: &TrainControlKernelArgs,
) -> anyhow::Result<backstep_neural::control_kernel::ControlKernelConfig> {
    use backstep_neural::control_kernel::ControlKernelConfig;
    let mut config = match &args.config {
        Some(path) => ControlKernelConfig::from_toml_file(path)?,
        None => ControlKernelConfig::default(),
    };
    config.epochs = args.epochs.unwrap_or(config.epochs);
    config.samples = args.samples.unwrap_or(config.samples);
    config.seed = args.seed.unwrap_or(config.seed);
    config.check()?;
    super::train::refuse_overwrite(&args.out, args.force)?;
    Ok(config)
}

#[cfg(not(feature = "train"))]
/// Without burn there is no training: say how to get it.
pub fn run(args: &TrainControlKernelArgs) -> anyhow::Result<()> {
    settings(args)?;
    anyhow::bail!(
        "this backstep was built without training; rebuild with `cargo build --release -p backstep-pde-cli --features train`"
    )
}

#[cfg(feature = "train")]
/// Train, save, and report the accuracy on a fresh set.
pub fn run(args: &TrainControlKernelArgs) -> anyhow::Result<()> {
    use crate::plots::training::loss_plot;
    use crate::progress::Bar;

    let config = settings(args)?;
    let bar = Bar::shown(
        config.epochs as u64,
        "epoch {bar:40} {pos}/{len} [{elapsed_precise}<{eta_precise}] {msg}",
    );
    let trained = backstep_neural::control_kernel::train::train(&config, bar.inner())?;
    bar.finish();
    trained.save(&args.out)?;
    loss_plot(&args.out, &trained.curve)?;
    let s = &trained.info.summary;
    let a = &trained.accuracy;
    eprintln!(
        "trained {} parameters for {} epochs in {:.1} s: train loss {:.3e}, test loss {:.3e}; POD residual {:.2e}; max |θ| of the training set {:.3}",
        s.parameters, config.epochs, s.seconds, s.final_train_loss, s.final_test_loss, s.pod_residual, trained.info.theta_max
    );
    eprintln!(
        "relative L2 error of g on {} fresh samples (N = {}): canonical θ median {:.2e} / p95 {:.2e} / max {:.2e}; random θ {:.2e} / {:.2e} / {:.2e}",
        a.samples, a.n, a.canonical.median, a.canonical.p95, a.canonical.max, a.random.median, a.random.p95, a.random.max
    );
    eprintln!("saved model to {}", args.out.display());
    Ok(())
}
