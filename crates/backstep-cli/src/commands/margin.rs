//! `backstep margin`: the delay robustness of the loop's principal part.

use std::path::PathBuf;

use anyhow::Result;
use backstep::margin::PrincipalPart;
use backstep_experiment::Experiment;
use clap::{Args, ValueEnum};
use serde::Serialize;

use crate::args::{ActuationArgs, PlantArgs};
use crate::output::print;

/// Output format of `backstep margin`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// `key = value` lines.
    Text,
    /// One JSON object.
    Json,
}

/// Arguments of `backstep margin`.
#[derive(Debug, Args)]
pub struct MarginArgs {
    /// Experiment TOML (default: the paper's case): its plant, `[design]` and `[actuator]`.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// λ, μ, q of the plant; each overrides the config.
    #[command(flatten)]
    pub plant: PlantArgs,
    /// Reflection ρ, kept part ρ̃, input delay δ (without it: the limit δ → 0).
    #[command(flatten)]
    pub actuation: ActuationArgs,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
}

/// What `backstep margin` prints.
#[derive(Debug, Serialize)]
struct Margin {
    /// Largest Re s of the roots of 1 = q e^{−sτ}(ρ − (ρ − ρ̃) e^{−sδ}) at δ (δ → 0 without
    /// `--input-delay`); `null` where there are none.
    spectral_abscissa: Option<f64>,
    /// |q| (|ρ| + |ρ − ρ̃|) < 1.
    delay_robust: bool,
    /// The largest delay that keeps the principal part stable, where finite.
    delay_margin: Option<f64>,
    note: String,
    /// |q| (|ρ| + |ρ − ρ̃|).
    gamma: f64,
    /// ln|q ρ̃| / τ: the abscissa at δ = 0 exactly.
    nominal_abscissa: Option<f64>,
    q: f64,
    reflection: f64,
    keep_reflection: f64,
    /// δ; `null`: the limit δ → 0.
    input_delay: Option<f64>,
    /// τ = ∫dx/λ + ∫dx/μ.
    tau: f64,
}

/// The keys of [`Margin`] in the order the text format prints them.
const KEYS: [&str; 11] = [
    "spectral_abscissa",
    "delay_robust",
    "delay_margin",
    "note",
    "gamma",
    "nominal_abscissa",
    "q",
    "reflection",
    "keep_reflection",
    "input_delay",
    "tau",
];

/// Run `backstep margin`.
pub fn run(args: &MarginArgs) -> Result<()> {
    let exp = Experiment::load_or_default(args.config.as_deref())?;
    let mut plant = args.plant.overrides(None)?.apply(exp.sim.plant.clone())?;
    let a = &args.actuation;
    // A [model]'s linear plant has φ(1) = U; the reflection is the one its outlet's physical
    // actuation implies when the value is held or delayed.
    let implied = match (&exp.model, a.reflection) {
        (Some(model), None) => Some(model.implied_reflection()?),
        _ => None,
    };
    plant.reflection = a.reflection.or(implied).unwrap_or(plant.reflection);
    let rho_tilde = a.keep_reflection.unwrap_or(exp.design.keep_reflection);
    let delta = match a.input_delay {
        Some(d) => Some(d),
        None if exp.actuator.delay > 0.0 => Some(exp.actuator.delay),
        None => None,
    };
    if let Some(d) = delta {
        if !(d.is_finite() && d >= 0.0) {
            anyhow::bail!("--input-delay {d} must be a finite number ≥ 0");
        }
    }
    let tau = plant.finite_time()?;
    let p = PrincipalPart::new(plant.q, plant.reflection, rho_tilde, tau)?;
    let spectral_abscissa = match delta {
        Some(d) if d > 0.0 => p.spectral_abscissa(d)?,
        _ => p.spectral_abscissa(0.0)?,
    };
    let gamma = p.gamma();
    let nominal = (plant.q * rho_tilde).abs();
    let nominal_abscissa = (nominal > 0.0).then(|| nominal.ln() / tau);
    let note = if gamma == 0.0 {
        "no reflection reaches the actuated end: the principal part has no roots and tolerates every delay".to_string()
    } else if nominal >= 1.0 {
        format!("unstable without delay: |q ρ̃| = {nominal} ≥ 1")
    } else if p.delay_robust() {
        format!("stable for every delay: |q| (|ρ| + |ρ − ρ̃|) = {gamma:.6} < 1 keeps the principal part's roots left of ln({gamma:.6})/τ whatever δ (the distributed couplings are not part of it)")
    } else {
        format!("no delay margin: |q| (|ρ| + |ρ − ρ̃|) = {gamma:.6} ≥ 1, so arbitrarily small delays destabilise the loop (abscissa → ln({gamma:.6})/τ as δ → 0); keep more of the reflection (--keep-reflection)")
    };
    let note = match implied {
        Some(rho) => format!("the outlet's physical value held (or delayed) implies φ(1) = ρ ψ(1) + U with ρ = {rho:.6}, and the principal part leaves out the linearisation's couplings m1..m4; {note}"),
        None => note,
    };
    let out = Margin {
        spectral_abscissa,
        delay_robust: p.delay_robust(),
        delay_margin: None,
        note,
        gamma,
        nominal_abscissa,
        q: plant.q,
        reflection: plant.reflection,
        keep_reflection: rho_tilde,
        input_delay: delta,
        tau,
    };
    let text = match args.format {
        Format::Json => format!("{}\n", serde_json::to_string_pretty(&out)?),
        Format::Text => {
            let v = serde_json::to_value(&out)?;
            KEYS.iter()
                .map(|k| format!("{k} = {}\n", v[k]))
                .collect::<String>()
        }
    };
    print(&text)
}
