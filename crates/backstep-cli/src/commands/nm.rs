//! `backstep kernel` and `backstep simulate` on an experiment file with a `[system]` table:
//! an n + m system (n right-going, m left-going states), solved by the `backstep-nm` crate.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use backstep::kernel::Sensor;
use backstep_neural::nm::{FamilyConfig, NmFamily, NmTrainConfig};
use backstep_nm::sim::{self, RunSummary, SimConfig};
use backstep_nm::{Design, KernelSolver, ObserverGains, System, SystemConfig};
use serde::Serialize;

use super::kernel::{Format, KernelArgs, KernelDesign};
use super::simulate::SimulateArgs;
use crate::output::{write_atomic, write_json, OutputDir};
use crate::plots;

/// An experiment file with a `[system]` table: the n + m system of the run, and the plant
/// family when the file has a `[family]` table (the system is then its member
/// `[family] theta`, default all multipliers 1) with the `[train]` settings of its operator.
pub struct NmFile {
    /// The system a run or a kernel report uses.
    pub system: System,
    /// The `[family]`, if any.
    pub family: Option<NmFamily>,
    /// The `[train]` table, if any.
    #[cfg_attr(not(feature = "train"), allow(dead_code))]
    pub train: Option<NmTrainConfig>,
}

impl NmFile {
    /// The member θ of the run (`[family] theta`, default all 1); `None` without a family.
    pub fn theta(&self) -> Option<Vec<f64>> {
        self.family.as_ref().map(NmFamily::theta)
    }
}

/// The file's n + m system when it has a `[system]` table (the file then holds only
/// `[system]`, `[family]` and `[train]`).
pub fn nm_file(config: Option<&Path>) -> Result<Option<NmFile>> {
    let Some(path) = config else {
        return Ok(None);
    };
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read config {}", path.display()))?;
    let Ok(mut table) = text.parse::<toml::Table>() else {
        // Not TOML: the 2×2 loader reports the error with its position.
        return Ok(None);
    };
    let Some(system) = table.remove("system") else {
        return Ok(None);
    };
    let family = table.remove("family");
    let train = table.remove("train");
    if let Some(other) = table.keys().next() {
        bail!(
            "{}: an n + m experiment file holds only the [system], [family] and [train] tables, not [{other}]",
            path.display()
        );
    }
    let config: SystemConfig = system.try_into().map_err(|e: toml::de::Error| {
        anyhow::anyhow!("{}: [system]: {}", path.display(), e.message())
    })?;
    let train: Option<NmTrainConfig> = train
        .map(|t| {
            t.try_into().map_err(|e: toml::de::Error| {
                anyhow::anyhow!("{}: [train]: {}", path.display(), e.message())
            })
        })
        .transpose()?;
    let Some(family) = family else {
        if train.is_some() {
            bail!(
                "{}: [train] needs a [family] table (the plants the operator is trained for)",
                path.display()
            );
        }
        return Ok(Some(NmFile {
            system: System::new(&config)?,
            family: None,
            train: None,
        }));
    };
    let family: FamilyConfig = family.try_into().map_err(|e: toml::de::Error| {
        anyhow::anyhow!("{}: [family]: {}", path.display(), e.message())
    })?;
    let family =
        NmFamily::new(config, family).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    Ok(Some(NmFile {
        system: family.member(&family.theta())?,
        family: Some(family),
        train,
    }))
}

/// The gains (and with `--full` the kernels) of an n + m system.
#[derive(Serialize)]
struct NmKernelReport {
    /// `classical` or `minimum-time`.
    design: &'static str,
    /// Intervals of the grid.
    n: usize,
    /// Right-going states.
    states_right: usize,
    /// Left-going states (controls).
    states_left: usize,
    xi: Vec<f64>,
    /// K_iℓ(1, ξ_k): m × n × (N+1).
    k_row: Vec<Vec<Vec<f64>>>,
    /// L_ij(1, ξ_k): m × m × (N+1).
    l_row: Vec<Vec<Vec<f64>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    k: Option<Vec<Vec<Vec<Vec<f64>>>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    l: Option<Vec<Vec<Vec<Vec<f64>>>>>,
    solve_seconds: f64,
}

/// Refuse the 2×2 flags that an n + m file does not read.
fn refuse_2x2_flags(args: &KernelArgs) -> Result<()> {
    if args.observer.is_some_and(|s| s != Sensor::AntiCollocated) {
        bail!("an n + m system has the anti-collocated observer only (y = v(0, t)): --observer anti-collocated");
    }
    let used = [
        (args.plant.lambda.is_some(), "--lambda"),
        (args.plant.mu.is_some(), "--mu"),
        (args.plant.q.is_some(), "--q"),
        (args.m.is_some(), "--m"),
        (args.canonical, "--canonical"),
        (args.allow_extrapolation, "--allow-extrapolation"),
    ];
    if let Some((_, flag)) = used.iter().find(|(on, _)| *on) {
        bail!("{flag} is a setting of the 2×2 plant; an n + m [system] is set in its file");
    }
    Ok(())
}

/// The anti-collocated observer's output-injection gains of an n + m system.
#[derive(Serialize)]
struct NmObserverReport {
    n: usize,
    states_right: usize,
    states_left: usize,
    sensor: &'static str,
    x: Vec<f64>,
    /// P⁺_ℓj(x_k): n × m × (N+1).
    p_plus: Vec<Vec<Vec<f64>>>,
    /// P⁻_ij(x_k): m × m × (N+1).
    p_minus: Vec<Vec<Vec<f64>>>,
    solve_seconds: f64,
}

/// `backstep kernel --config FILE --observer anti-collocated` for an n + m system: the gains
/// P⁺(x), P⁻(x) of the observer from y = v(0, t); CSV `x,P+1_1,…,P-1_1,…`.
fn observer(system: &System, args: &KernelArgs) -> Result<()> {
    if args.full {
        bail!("--observer prints the injection gains P+, P- only (no --full)");
    }
    let (n, m, nn) = (system.n(), system.m(), args.n);
    let start = Instant::now();
    let gains = ObserverGains::solve(system, nn)?;
    let solve_seconds = start.elapsed().as_secs_f64();
    let x: Vec<f64> = (0..=nn).map(|k| k as f64 / nn as f64).collect();
    let p_plus: Vec<Vec<Vec<f64>>> = (0..n)
        .map(|l| (0..m).map(|j| gains.p_plus(l, j).to_vec()).collect())
        .collect();
    let p_minus: Vec<Vec<Vec<f64>>> = (0..m)
        .map(|i| (0..m).map(|j| gains.p_minus(i, j).to_vec()).collect())
        .collect();
    let text = match args.format {
        Format::Json => {
            let report = NmObserverReport {
                n: nn,
                states_right: n,
                states_left: m,
                sensor: "anti-collocated",
                x,
                p_plus,
                p_minus,
                solve_seconds,
            };
            format!("{}\n", serde_json::to_string(&report)?)
        }
        Format::Csv => {
            let mut header = vec!["x".to_string()];
            header.extend((1..=n).flat_map(|l| (1..=m).map(move |j| format!("P+{l}_{j}"))));
            header.extend((1..=m).flat_map(|i| (1..=m).map(move |j| format!("P-{i}_{j}"))));
            let mut s = header.join(",") + "\n";
            for k in 0..=nn {
                let _ = write!(s, "{}", x[k]);
                for v in p_plus.iter().chain(&p_minus).flatten() {
                    let _ = write!(s, ",{}", v[k]);
                }
                s.push('\n');
            }
            s
        }
    };
    crate::output::print(&text)
}

/// `backstep kernel --config FILE` for an n + m system.
pub fn kernel(file: &NmFile, args: &KernelArgs) -> Result<()> {
    refuse_2x2_flags(args)?;
    let system = &file.system;
    let neural = args.source == backstep_experiment::report::Source::Neural;
    if neural && (args.observer.is_some() || args.full) {
        bail!("--source neural gives the gains K(1, ·), L(1, ·) of the control law (no --observer, no --full)");
    }
    if !neural && args.model.is_some() {
        bail!("--model is read with --source neural");
    }
    if args.observer.is_some() {
        if args.design != KernelDesign::Classical {
            bail!("--design is read for the control kernels; the observer has one design (no --design with --observer)");
        }
        return observer(system, args);
    }
    let (n, m, nn) = (system.n(), system.m(), args.n);
    let design = match args.design {
        KernelDesign::Classical => Design::Classical,
        KernelDesign::MinimumTime => Design::MinimumTime,
    };
    if neural {
        return super::nm_neural::kernel(file, args, design);
    }
    let solver = KernelSolver::new(system, nn)?.with_design(design);
    let start = Instant::now();
    let kernels = solver.solve()?;
    let solve_seconds = start.elapsed().as_secs_f64();
    let xi: Vec<f64> = (0..=nn).map(|k| k as f64 / nn as f64).collect();
    let k_row = (0..m)
        .map(|i| (0..n).map(|l| kernels.k_row(i, l).to_vec()).collect())
        .collect();
    let l_row = (0..m)
        .map(|i| (0..m).map(|j| kernels.l_row(i, j).to_vec()).collect())
        .collect();
    let rows = |t: &[f64]| -> Vec<Vec<f64>> {
        (0..=nn)
            .map(|k| backstep_nm::NmKernels::triangle_row(t, k).to_vec())
            .collect()
    };
    let text = match args.format {
        Format::Json => {
            let (k, l) = if args.full {
                (
                    Some(
                        (0..m)
                            .map(|i| (0..n).map(|c| rows(kernels.k(i, c))).collect())
                            .collect(),
                    ),
                    Some(
                        (0..m)
                            .map(|i| (0..m).map(|c| rows(kernels.l(i, c))).collect())
                            .collect(),
                    ),
                )
            } else {
                (None, None)
            };
            let report = NmKernelReport {
                design: match args.design {
                    KernelDesign::Classical => "classical",
                    KernelDesign::MinimumTime => "minimum-time",
                },
                n: nn,
                states_right: n,
                states_left: m,
                xi,
                k_row,
                l_row,
                k,
                l,
                solve_seconds,
            };
            format!("{}\n", serde_json::to_string(&report)?)
        }
        Format::Csv => {
            let mut header: Vec<String> = Vec::new();
            if args.full {
                header.push("x".into());
            }
            header.push("xi".into());
            for i in 1..=m {
                header.extend((1..=n).map(|l| format!("K{i}_{l}")));
            }
            for i in 1..=m {
                header.extend((1..=m).map(|j| format!("L{i}_{j}")));
            }
            let mut s = header.join(",") + "\n";
            let first_row = if args.full { 0 } else { nn };
            for k in first_row..=nn {
                for j in 0..=k {
                    if args.full {
                        let _ = write!(s, "{},", k as f64 / nn as f64);
                    }
                    let _ = write!(s, "{}", j as f64 / nn as f64);
                    for i in 0..m {
                        for l in 0..n {
                            let _ = write!(s, ",{}", kernels.k_at(i, l, k, j));
                        }
                    }
                    for i in 0..m {
                        for jj in 0..m {
                            let _ = write!(s, ",{}", kernels.l_at(i, jj, k, j));
                        }
                    }
                    s.push('\n');
                }
            }
            s
        }
    };
    crate::output::print(&text)
}

/// `summary.json` of an n + m run: the library's scalar keys and the records.
#[derive(Serialize)]
struct NmSummary<'a> {
    /// Where the controller's gains came from: `numerical` (the solver) or `neural`.
    gains: &'static str,
    /// `--gains neural`: what the guard did and the operator's error against the solver.
    #[serde(skip_serializing_if = "Option::is_none")]
    guard: Option<super::nm_neural::NeuralGainsReport>,
    #[serde(flatten)]
    summary: RunSummary<'a>,
    t: &'a [f64],
    norm: &'a [f64],
    /// U_j(t): m columns, one row per sample.
    #[serde(rename = "U")]
    u: &'a [Vec<f64>],
    /// Output feedback: ‖(u − û, v − v̂)‖ at each time of `t`.
    #[serde(skip_serializing_if = "Option::is_none")]
    estimation_error: Option<&'a [f64]>,
}

/// `backstep simulate --config FILE` for an n + m system: `summary.json`, `trajectory.csv`
/// and with `--plots` the figures of [`plots::nm`].
pub fn simulate(file: &NmFile, args: &SimulateArgs) -> Result<()> {
    let system = &file.system;
    let refused = [
        (args.plant.lambda.is_some(), "--lambda"),
        (args.plant.mu.is_some(), "--mu"),
        (args.plant.q.is_some(), "--q"),
        (args.m.is_some(), "--m"),
        (args.scheme.is_some(), "--scheme"),
    ];
    if let Some((_, flag)) = refused.iter().find(|(on, _)| *on) {
        bail!("{flag} is not read for an n + m [system]");
    }
    let mut out = OutputDir::open(&args.out)?;
    let mut config = SimConfig::for_run(system, args.n, args.t_final, args.dt, args.max_steps);
    let nn = config.intervals;
    let (steps, _) = config.steps(system)?;
    if args.plots {
        config = config.with_snapshots(plots::nm::snapshot_every(steps));
    }
    let start = Instant::now();
    let neural = args.gains == backstep_experiment::report::Source::Neural;
    let (mut controller, guard) = if neural {
        let (c, guard) = super::nm_neural::neural_controller(file, args, nn)?;
        (c, guard)
    } else {
        let c = backstep_nm::controllers::by_name(system, args.controller.name(), nn)
            .map_err(|e| anyhow::anyhow!("--{e}"))?;
        (c, None)
    };
    let kernel_seconds = start.elapsed().as_secs_f64();
    let run_start = Instant::now();
    let trajectory = sim::run(system, &config, controller.as_mut())?;
    let run_seconds = run_start.elapsed().as_secs_f64();
    out.clear_previous()?;
    let summary = RunSummary::new(
        system,
        &trajectory,
        args.controller.name(),
        kernel_seconds,
        run_seconds,
    );
    let convergence_time = summary.convergence_time;
    let summary = NmSummary {
        gains: if neural { "neural" } else { "numerical" },
        guard,
        summary,
        t: &trajectory.t,
        norm: &trajectory.norm,
        u: &trajectory.control,
        estimation_error: trajectory.estimation_error.as_deref(),
    };
    write_json(&out.file("summary.json"), &summary)?;
    let mut csv = String::from("t,norm");
    for j in 1..=system.m() {
        let _ = write!(csv, ",U{j}");
    }
    csv.push('\n');
    for (k, t) in trajectory.t.iter().enumerate() {
        let _ = write!(csv, "{t},{}", trajectory.norm[k]);
        for u in &trajectory.control[k] {
            let _ = write!(csv, ",{u}");
        }
        csv.push('\n');
    }
    write_atomic(&out.file("trajectory.csv"), csv.as_bytes())?;
    if args.plots {
        let controller = match args.controller.name() {
            "open-loop" => "open loop",
            "minimum-time" => "minimum-time backstepping",
            "output-feedback" => "output feedback",
            _ => "exact backstepping",
        };
        plots::nm::write_nm_plots(
            &args.out,
            &trajectory,
            controller,
            (args.controller.name() == "minimum-time").then(|| system.t_min()),
            convergence_time,
            &mut |name| out.figure(name),
        )?;
    }
    out.finish("simulate")
}
