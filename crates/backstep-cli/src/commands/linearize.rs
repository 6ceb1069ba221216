//! `backstep linearize`: the linear plant of a nonlinear model, as an experiment file.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{bail, Result};
use backstep_experiment::{Experiment, ModelConfig, ModelKind};
use clap::Args;

use crate::output::{print, write_atomic};

/// Arguments of `backstep linearize`.
#[derive(Debug, Args)]
pub struct LinearizeArgs {
    /// Experiment TOML with a [model] table (experiments/traffic-arz.toml,
    /// experiments/channel-saint-venant.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Without --config: the preset of this model (arz or saint-venant).
    #[arg(long, value_parser = ["arz", "saint-venant"])]
    pub model: Option<String>,
    /// Write the experiment file here instead of printing it.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Run `backstep linearize`.
pub fn run(args: &LinearizeArgs) -> Result<()> {
    let exp = match (&args.config, args.model.as_deref()) {
        (Some(_), Some(_)) => bail!("give --config or --model, not both"),
        (Some(path), None) => Experiment::load(path)?,
        (None, kind) => {
            let kind = match kind {
                Some("saint-venant") => ModelKind::SaintVenant,
                _ => ModelKind::Arz,
            };
            Experiment {
                model: Some(ModelConfig {
                    kind,
                    ..ModelConfig::default()
                }),
                ..Experiment::default()
            }
            .linearized()?
        }
    };
    let Some(model) = exp.model.clone() else {
        bail!("the experiment has no [model] table to linearise: see experiments/traffic-arz.toml");
    };
    let t_f = exp.sim.plant.finite_time()?;
    let mut exp = exp;
    if args.config.is_none() {
        // The preset's run on the model's own time scale (the paper's dt = 0.005 and T = 10
        // are a hundred-thousandth of a channel's t_F): dt the 1-2-5 step below t_F/600, and
        // T ≥ 3 t_F a whole hundred of steps.
        let dt = step_125(t_f / 600.0);
        let steps = (3.0 * t_f / dt / 100.0).ceil() * 100.0;
        exp.sim.dt = dt;
        exp.sim.t_final = format!("{:.9}", steps * dt).parse()?;
    }
    let mut text = String::new();
    let _ = writeln!(
        text,
        "# The linearisation of the {} model about its equilibrium, in the Riemann variables of\n# docs/nonlinear.md (x = ξL, L = {} m, time in s); t_F = {t_f:.4} s.\n# Written by `backstep linearize`; the [model] table it came from is left out.\n",
        model.kind.name(),
        model.length()
    );
    let linear = Experiment { model: None, ..exp };
    text.push_str(&toml::to_string(&linear)?);
    match &args.out {
        Some(path) => {
            write_atomic(path, text.as_bytes())?;
            print(&format!("wrote {}\n", path.display()))
        }
        None => print(&text),
    }
}

/// The largest 1, 2 or 5 × 10^k not above `v` (> 0).
fn step_125(v: f64) -> f64 {
    let decade = 10f64.powf(v.log10().floor());
    let mantissa = [5.0, 2.0, 1.0]
        .into_iter()
        .find(|m| m * decade <= v)
        .unwrap_or(1.0);
    format!("{:e}", mantissa * decade)
        .parse()
        .unwrap_or(mantissa * decade)
}
