//! `backstep dataset` and `backstep train`: kernel data and the DeepONet (SPEC §4).

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::output::write_json;
use crate::plots::{line_plot, LinePlot, Series};
use crate::progress::bar;
use anyhow::Context;
use backstep::PlantParams;
use backstep_neural::metrics::{evaluate, Accuracy};
use backstep_neural::train::EpochRecord;
use backstep_neural::{DatasetConfig, KernelDataset, NeuralGains, TrainConfig};

/// Seed of the fresh accuracy test set drawn after training (never used for training data).
pub const ACCURACY_SEED: u64 = 0xacc0_0200;
/// Size of the fresh accuracy test set.
pub const ACCURACY_SAMPLES: usize = 200;

/// Arguments of `backstep dataset`.
#[derive(Debug, Clone, clap::Args)]
pub struct DatasetArgs {
    /// Number of parameter vectors m.
    #[arg(long, default_value_t = 2000)]
    pub samples: usize,
    /// Intervals N of the kernel grid.
    #[arg(long, default_value_t = 50)]
    pub n: usize,
    /// Seed of the parameter draw.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output file (safetensors).
    #[arg(long)]
    pub out: PathBuf,
    /// m is drawn uniformly from [−m̄, m̄]⁴.
    #[arg(long, default_value_t = 4.0)]
    pub m_bar: f64,
    /// λ, μ, q of the plant the kernels are for.
    #[command(flatten)]
    pub plant: crate::kernel_cmd::PlantArgs,
}

/// Arguments of `backstep train`.
#[derive(Debug, Clone, clap::Args)]
pub struct TrainArgs {
    /// Data set written by `backstep dataset`.
    #[arg(long)]
    pub data: PathBuf,
    /// Training configuration (TOML).
    #[arg(long, default_value = "experiments/train.toml")]
    pub config: PathBuf,
    /// Output model folder.
    #[arg(long, default_value = backstep_neural::DEFAULT_MODEL_DIR)]
    pub out: PathBuf,
    /// Override the number of epochs of the configuration.
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Override the number of phase-2 epochs (branch alone) of the configuration.
    #[arg(long)]
    pub branch_epochs: Option<usize>,
}

/// Generate and save a kernel data set.
pub fn dataset(args: &DatasetArgs) -> anyhow::Result<()> {
    let config = DatasetConfig {
        samples: args.samples,
        n: args.n,
        seed: args.seed,
        m_bar: [args.m_bar; 4],
        lambda: args.plant.lambda,
        mu: args.plant.mu,
        q: args.plant.q,
    };
    let start = Instant::now();
    let pb = bar(
        args.samples as u64,
        "kernels {bar:40} {pos}/{len} [{elapsed_precise}]",
    );
    let data = KernelDataset::generate_with_progress(&config, &pb)?;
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

/// Train the DeepONet, save it, and report its accuracy on a fresh test set.
pub fn train(args: &TrainArgs) -> anyhow::Result<()> {
    let mut config = TrainConfig::from_toml_file(&args.config)
        .with_context(|| format!("reading {}", args.config.display()))?;
    if let Some(epochs) = args.epochs {
        config.epochs = epochs;
    }
    if let Some(epochs) = args.branch_epochs {
        config.branch_epochs = epochs;
    }
    let data = KernelDataset::load(&args.data)
        .with_context(|| format!("reading {}", args.data.display()))?;
    let pb = bar(
        config.epochs as u64,
        "epoch {bar:40} {pos}/{len} [{elapsed_precise}<{eta_precise}] {msg}",
    );
    let trained = backstep_neural::train::train(&data, &config, &pb)?;
    trained.save(&args.out)?;
    loss_plot(&args.out, &trained.curve)?;
    let s = &trained.info.summary;
    eprintln!(
        "trained {} parameters for {} + {} epochs in {:.1} s: train loss {:.3e}, test loss {:.3e}",
        s.parameters, s.epochs, s.branch_epochs, s.seconds, s.final_train_loss, s.final_test_loss
    );
    let accuracy = accuracy_of(&args.out, &data.config)?;
    write_json(&args.out.join("accuracy.json"), &accuracy)?;
    report(&accuracy);
    eprintln!("saved model to {}", args.out.display());
    Ok(())
}

/// `loss_curve.png` / `.svg`: training and test loss per epoch on a log scale.
fn loss_plot(dir: &Path, curve: &[EpochRecord]) -> anyhow::Result<()> {
    let series = |name: &str, loss: fn(&EpochRecord) -> f64| Series {
        name: name.into(),
        points: curve.iter().map(|r| (r.epoch as f64, loss(r))).collect(),
        dashed: false,
    };
    let phase2 = curve
        .iter()
        .find(|r| r.phase == 2)
        .map_or(String::new(), |r| {
            format!(" (branch alone from epoch {})", r.epoch)
        });
    line_plot(
        dir,
        "loss_curve",
        &LinePlot {
            title: format!("DeepONet training loss{phase2}"),
            x_label: "epoch".into(),
            y_label: "normalised MSE".into(),
            log_y: true,
            series: vec![
                series("train", |r| r.train_loss),
                series("test", |r| r.test_loss),
            ],
        },
    )?;
    Ok(())
}

/// Accuracy of the saved model on [`ACCURACY_SAMPLES`] fresh vectors at the data set's N.
fn accuracy_of(dir: &Path, data: &DatasetConfig) -> anyhow::Result<Accuracy> {
    let plant = PlantParams {
        lambda: data.lambda,
        mu: data.mu,
        q: data.q,
        m: [0.0; 4],
    };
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
