//! The figure of `backstep train`: the loss curve.

use std::path::Path;

use anyhow::Result;

use super::{line_plot, Dash, LinePlot, Series};

/// One epoch of a loss curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LossPoint {
    /// Epoch, from 1.
    pub epoch: usize,
    /// Training loss.
    pub train: f64,
    /// Test loss.
    pub test: f64,
    /// Training phase (2: branch alone).
    pub phase: usize,
}

/// `loss_curve.png` / `.svg` from the records of a training run.
#[cfg(feature = "train")]
pub fn loss_plot(dir: &Path, curve: &[backstep_neural::train::EpochRecord]) -> Result<()> {
    let points: Vec<LossPoint> = curve
        .iter()
        .map(|r| LossPoint {
            epoch: r.epoch,
            train: r.train_loss,
            test: r.test_loss,
            phase: r.phase,
        })
        .collect();
    loss_curve(dir, &points)
}

/// `loss_curve.png` / `.svg`: training and test loss per epoch on a log scale, integer epochs
/// on the x axis.
#[cfg_attr(not(feature = "train"), allow(dead_code))]
pub fn loss_curve(dir: &Path, curve: &[LossPoint]) -> Result<()> {
    let series = |name: &str, loss: fn(&LossPoint) -> f64, colour| {
        // Thin lines: the per-epoch losses are noisy, and the test curve must not bury the train one.
        Series::solid(
            name,
            curve.iter().map(|r| (r.epoch as f64, loss(r))).collect(),
            colour,
        )
        .stroked(Dash::Solid, 1)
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
            integer_x: true,
            series: vec![
                series("train", |r| r.train, 0),
                series("test", |r| r.test, 1),
            ],
        },
    )?;
    Ok(())
}

/// A loss curve from `loss_curve.csv` (`epoch,learning_rate,train_loss,test_loss,seconds,phase`,
/// as a trained model folder holds it).
#[cfg(test)]
pub fn read_loss_csv(text: &str) -> Result<Vec<LossPoint>> {
    use anyhow::Context;
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .context("empty loss curve")?
        .split(',')
        .collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h.trim() == name)
            .with_context(|| format!("no {name} column"))
    };
    let (e, tr, te, ph) = (
        col("epoch")?,
        col("train_loss")?,
        col("test_loss")?,
        col("phase")?,
    );
    lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            Ok(LossPoint {
                epoch: f[e].trim().parse()?,
                train: f[tr].trim().parse()?,
                test: f[te].trim().parse()?,
                phase: f[ph].trim().parse()?,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bundled_loss_curve_draws_with_integer_epochs() {
        let csv = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../models/deeponet/loss_curve.csv"
        );
        let Ok(text) = std::fs::read_to_string(csv) else {
            eprintln!("no {csv}; skipped");
            return;
        };
        let curve = read_loss_csv(&text).unwrap();
        assert!(curve.len() > 100);
        let dir = std::env::temp_dir().join(format!("backstep-loss-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        loss_curve(&dir, &curve).unwrap();
        let png = std::fs::read(dir.join("loss_curve.png")).unwrap();
        assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"));
        let svg = std::fs::read_to_string(dir.join("loss_curve.svg")).unwrap();
        assert!(svg.contains("<svg"));
        // Epoch ticks are integers: "1000", never "1000.0" (the SVG holds each text on a line).
        let texts: Vec<&str> = svg.lines().map(str::trim).collect();
        // Round thousands up to the last epoch (8100 epochs: 1000 … 8000; 16 100: 2000 … 16 000).
        let last = curve.last().unwrap().epoch as u64;
        let ticks: Vec<u64> = texts
            .iter()
            .filter_map(|t| t.parse::<u64>().ok())
            .filter(|v| v % 1000 == 0 && *v > 0)
            .collect();
        assert!(
            ticks.len() >= 3 && ticks.iter().any(|&v| v <= last && v + 2000 >= last),
            "no integer ticks up to epoch {last}: {ticks:?}"
        );
        assert!(
            !texts.iter().any(|t| t.ends_with(".0")),
            "a decimal epoch tick"
        );
        let keep = std::env::var_os("BACKSTEP_KEEP_FIGURES").is_some();
        if !keep {
            let _ = std::fs::remove_dir_all(&dir);
        }
    }
}
