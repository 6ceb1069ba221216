//! The gain operator of an n + m family on the command line: `backstep kernel --source
//! neural`, `backstep simulate --gains neural`, and the data set and training of a file with
//! a `[family]` table.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use backstep_neural::nm::{design_name, NmGainOperator};
use backstep_nm::Design;
use serde::Serialize;

use super::kernel::{Format, KernelArgs};
use super::nm::NmFile;

/// The operator folder: `--model`, else the bundled 2 + 2 operator.
pub fn model_dir(model: Option<&Path>) -> PathBuf {
    backstep_neural::nm::model_dir(model)
}

/// The file's base `[system]` (the family's, or the file's own) and member θ.
fn request_of(file: &NmFile) -> (&backstep_nm::SystemConfig, Option<Vec<f64>>) {
    let system = file
        .family
        .as_ref()
        .map_or_else(|| file.system.config(), |f| f.system_config());
    (system, file.theta())
}

/// The operator in `dir`, checked against its own accuracy and against the file: the same
/// base `[system]` (initial state aside) and design; with the member θ the file asks for.
pub fn operator_for(
    file: &NmFile,
    dir: &Path,
    design: Design,
) -> Result<(NmGainOperator, Vec<f64>)> {
    let (system, theta) = request_of(file);
    Ok(backstep_neural::nm::operator_for(
        system, theta, dir, design,
    )?)
}

/// `backstep kernel --config FILE --source neural`: the keys of the solver's report, from
/// the operator, with `source`, `theta` and `model`.
#[derive(Serialize)]
struct NeuralKernelReport<'a> {
    design: &'static str,
    source: &'static str,
    model: String,
    n: usize,
    states_right: usize,
    states_left: usize,
    theta: &'a [f64],
    xi: Vec<f64>,
    k_row: Vec<Vec<Vec<f64>>>,
    l_row: Vec<Vec<Vec<f64>>>,
    solve_seconds: f64,
}

/// The gains of the file's member from the operator (`--model`, default the bundled one).
pub fn kernel(file: &NmFile, args: &KernelArgs, design: Design) -> Result<()> {
    let dir = model_dir(args.model.as_deref());
    let (mut op, theta) = operator_for(file, &dir, design)?;
    let nn = args.n;
    let start = Instant::now();
    let gains = op.gains(&theta, nn)?;
    let solve_seconds = start.elapsed().as_secs_f64();
    let (n, m) = (gains.n, gains.m);
    let xi: Vec<f64> = (0..=nn).map(|k| k as f64 / nn as f64).collect();
    let text = match args.format {
        Format::Json => {
            let report = NeuralKernelReport {
                design: design_name(design),
                source: "neural",
                model: dir.display().to_string(),
                n: nn,
                states_right: n,
                states_left: m,
                theta: &theta,
                xi,
                k_row: (0..m)
                    .map(|i| gains.k[i * n..(i + 1) * n].to_vec())
                    .collect(),
                l_row: (0..m)
                    .map(|i| gains.l[i * m..(i + 1) * m].to_vec())
                    .collect(),
                solve_seconds,
            };
            format!("{}\n", serde_json::to_string(&report)?)
        }
        Format::Csv => {
            let mut header = vec!["xi".to_string()];
            for i in 1..=m {
                header.extend((1..=n).map(|l| format!("K{i}_{l}")));
            }
            for i in 1..=m {
                header.extend((1..=m).map(|j| format!("L{i}_{j}")));
            }
            let mut s = header.join(",") + "\n";
            for (j, x) in xi.iter().enumerate() {
                s.push_str(&x.to_string());
                for row in gains.rows() {
                    s.push(',');
                    s.push_str(&row[j].to_string());
                }
                s.push('\n');
            }
            s
        }
    };
    crate::output::print(&text)
}

/// `backstep dataset --config FILE` for a file with `[system]` and `[family]`: seeded
/// members and their gains on N intervals, whole or one shard.
pub fn dataset(file: &NmFile, args: &super::dataset::DatasetArgs, out: &Path) -> Result<()> {
    let Some(family) = &file.family else {
        bail!("a data set of an n + m system needs a [family] table (the multipliers' box: low, high)");
    };
    if args.m_bar != 4.0
        || args.plant.lambda.is_some()
        || args.plant.mu.is_some()
        || args.plant.q.is_some()
    {
        bail!("--m-bar, --lambda, --mu and --q are settings of the 2×2 plant; an n + m family is set in its file ([family] low, high)");
    }
    let config = backstep_neural::nm::NmDataConfig {
        system: family.system_config().clone(),
        family: backstep_neural::nm::FamilyConfig {
            theta: None,
            ..family.config().clone()
        },
        n: args.n,
        samples: args.samples,
        seed: args.seed,
    };
    let start = Instant::now();
    let bar = crate::progress::Bar::shown(
        args.samples as u64,
        "n + m gains {bar:40} {pos}/{len} [{elapsed_precise}<{eta_precise}]",
    );
    let data = backstep_neural::nm::NmDataset::generate(&config, args.shard, bar.inner())?;
    bar.finish();
    data.save(out)
        .with_context(|| format!("writing {}", out.display()))?;
    eprintln!(
        "wrote {} samples of {} multipliers × {} gain values (N = {}) to {} in {:.2} s",
        data.len(),
        data.p(),
        data.width(),
        args.n,
        out.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Load and merge the files of an n + m data set (one whole file, or every shard).
pub fn load_data(files: &[PathBuf]) -> Result<backstep_neural::nm::NmDataset> {
    let parts = files
        .iter()
        .map(|f| backstep_neural::nm::NmDataset::load(f))
        .collect::<backstep_neural::Result<Vec<_>>>()?;
    Ok(backstep_neural::nm::NmDataset::merge(parts)?)
}

/// Whether the file is an n + m data set (its metadata says so).
pub fn is_nm_data(path: &Path) -> bool {
    std::fs::read(path).is_ok_and(|b| backstep_neural::nm::NmDataset::is_nm(&b))
}

/// `backstep train --config FILE --data DATA` for a file with `[system]` and `[family]`:
/// the POD-DeepONet, saved with its accuracy; with `--compare` also the DeepONet with an MLP
/// trunk on the same data, both rows in `architectures.json` and `architectures.md`.
#[cfg(feature = "train")]
pub fn train(file: &NmFile, args: &super::train::TrainArgs) -> Result<()> {
    use backstep_neural::nm::train::{pod_row, train, train_mlp_trunk};
    let Some(family) = &file.family else {
        bail!(
            "training an n + m operator needs a [family] table in {}",
            args.config.display()
        );
    };
    if args.head_only || args.head_data.is_some() || args.branch_epochs.is_some() {
        bail!("--head-only, --head-data and --branch-epochs are settings of the 2×2 operator");
    }
    super::train::refuse_overwrite(&args.out, args.force)?;
    let data = load_data(&args.data)?;
    let strip = |f: &backstep_neural::nm::FamilyConfig| backstep_neural::nm::FamilyConfig {
        theta: None,
        ..f.clone()
    };
    let same = |a: &backstep_nm::SystemConfig, b: &backstep_nm::SystemConfig| {
        backstep_nm::SystemConfig {
            initial: None,
            ..a.clone()
        } == backstep_nm::SystemConfig {
            initial: None,
            ..b.clone()
        }
    };
    if !same(&data.config.system, family.system_config())
        || strip(&data.config.family) != strip(family.config())
    {
        bail!(
            "the data set was made for another [system] or [family] than {}: make it with backstep dataset --config {}",
            args.config.display(),
            args.config.display()
        );
    }
    let mut config = file.train.clone().unwrap_or_default();
    if let Some(e) = args.epochs {
        config.epochs = e;
    }
    let n = data.config.n;
    let grids = [n, (n / 4).max(4), 2 * n];
    let bar = crate::progress::Bar::shown(
        config.epochs as u64,
        "epoch {bar:40} {pos}/{len} [{elapsed_precise}<{eta_precise}] {msg}",
    );
    let trained = train(&data, &config, &grids, bar.inner())?;
    bar.finish();
    trained.save(&args.out)?;
    crate::plots::training::loss_plot(&args.out, &trained.curve)?;
    let s = &trained.info.summary;
    eprintln!(
        "trained {} parameters ({} POD modes, residual {:.2e}) for {} epochs in {:.1} s: train loss {:.3e}, test loss {:.3e}",
        s.parameters, trained.info.train.modes, s.pod_residual, config.epochs, s.seconds, s.final_train_loss, s.final_test_loss
    );
    eprintln!(
        "relative L2 gains error on {} fresh samples: median / p95 / max",
        trained.accuracy.samples
    );
    for g in &trained.accuracy.grids {
        eprintln!(
            "  N = {:4}: {:.3e} / {:.3e} / {:.3e}",
            g.n, g.median, g.p95, g.max
        );
    }
    if args.compare {
        let bar = crate::progress::Bar::shown(
            config.epochs as u64,
            "mlp trunk {bar:40} {pos}/{len} [{elapsed_precise}<{eta_precise}] {msg}",
        );
        let trunk = train_mlp_trunk(&data, &config, bar.inner())?;
        bar.finish();
        let rows = [pod_row(&data, &trained)?, trunk];
        crate::output::write_json(&args.out.join("architectures.json"), &rows)?;
        let mut md = String::from(
            "| architecture | parameters | training s | median | p95 | max |\n|---|---|---|---|---|---|\n",
        );
        for r in &rows {
            md.push_str(&format!(
                "| {} | {} | {:.1} | {:.2e} | {:.2e} | {:.2e} |\n",
                r.architecture, r.parameters, r.seconds, r.median, r.p95, r.max
            ));
        }
        crate::output::write_atomic(&args.out.join("architectures.md"), md.as_bytes())?;
        eprint!("test-set gains error by architecture:\n{md}");
    }
    eprintln!("saved model to {}", args.out.display());
    Ok(())
}

/// What `simulate --gains neural` reports of its gains (`guard` in `summary.json`).
pub use backstep_neural::nm::NeuralGainsReport;

/// The exact or minimum-time feedback with the operator's gains (guarded unless
/// `--no-guard`), and its report.
pub fn neural_controller(
    file: &NmFile,
    args: &super::simulate::SimulateArgs,
    nn: usize,
) -> Result<(
    Box<dyn backstep_nm::control::Controller>,
    Option<NeuralGainsReport>,
)> {
    let design = match args.controller.name() {
        "exact" => Design::Classical,
        "minimum-time" => Design::MinimumTime,
        other => bail!(
            "--gains neural is read by the exact and minimum-time controllers, not by {other}"
        ),
    };
    let (system, theta) = request_of(file);
    let guard = (!args.no_guard).then(|| backstep_neural::GuardConfig {
        n_coarse: args
            .guard_n_coarse
            .unwrap_or(backstep_neural::guard::DEFAULT_N_COARSE),
        tolerance: args.guard_tolerance,
        ..Default::default()
    });
    let (gains, report) =
        backstep_neural::nm::neural_gains(backstep_neural::nm::NeuralGainsRequest {
            system,
            theta,
            model: args.model.as_deref(),
            design,
            n: nn,
            guard,
        })?;
    Ok((
        Box::new(backstep_nm::ExactBackstepping::from_gains(&gains)?),
        Some(report),
    ))
}

/// One grid of the n + m kernel-time table.
#[derive(Debug, Clone, Serialize)]
pub struct NmTableRow {
    /// Intervals N.
    pub n: usize,
    /// Median seconds of one solve of the kernels (the whole triangle, the gains taken).
    pub solve_seconds: f64,
    /// Median seconds of one operator evaluation of the gains.
    pub operator_seconds: f64,
    /// Median seconds of one guarded evaluation (operator + coarse solves on N_c, N_c/2).
    pub guarded_seconds: f64,
    /// solve / operator.
    pub speedup: f64,
    /// solve / guarded.
    pub guarded_speedup: f64,
    /// Relative L² error of the operator's gains against the solve's at this N.
    pub gains_error: f64,
}

/// The closed loop with solver and operator gains side by side.
#[derive(Debug, Clone, Serialize)]
pub struct NmLoopRow {
    /// `exact` or `minimum-time`.
    pub controller: &'static str,
    /// Intervals N of the run.
    pub n: usize,
    /// Final time.
    pub t_final: f64,
    /// ‖(u, v)‖ at the end with the solver's gains.
    pub final_norm_solver: f64,
    /// The same with the operator's gains.
    pub final_norm_operator: f64,
    /// Largest |‖·‖_operator − ‖·‖_solver| over the run.
    pub max_norm_difference: f64,
    /// Time to 10⁻⁴ of the initial norm, solver's gains.
    pub convergence_time_solver: Option<f64>,
    /// The same, operator's gains.
    pub convergence_time_operator: Option<f64>,
    /// The time theory gives: t_F (exact) or t_min (minimum-time).
    pub theory_time: f64,
}

/// `table.json` of `backstep table --config FAMILY.toml`.
#[derive(Debug, Clone, Serialize)]
pub struct NmTable {
    /// The operator folder.
    pub model: String,
    /// n, m.
    pub states_right: usize,
    /// m.
    pub states_left: usize,
    /// The member θ timed and run.
    pub theta: Vec<f64>,
    /// Kernel time and error per grid.
    pub rows: Vec<NmTableRow>,
    /// The closed loop per controller.
    pub closed_loop: Vec<NmLoopRow>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Median seconds of `f` over at least `min` calls and about 0.3 s.
fn timed(min: usize, mut f: impl FnMut() -> Result<()>) -> Result<f64> {
    let mut times = Vec::new();
    let start = Instant::now();
    while times.len() < min || (start.elapsed().as_secs_f64() < 0.3 && times.len() < 10_000) {
        let t = Instant::now();
        f()?;
        times.push(t.elapsed().as_secs_f64());
    }
    Ok(median(times))
}

/// `backstep table --config FAMILY.toml`: the kernel-time table of the family's operator
/// (solve, operator, guarded operator at each N; speed-ups and errors) and the exact closed
/// loop with solver and operator gains, as table.json and table.md in `out`.
pub fn table(file: &NmFile, model: Option<&Path>, grids: &[usize], out: &Path) -> Result<()> {
    use backstep_neural::nm::{gains_error, solve_gains, GuardedNmGains, NmAccuracy};
    let dir = model_dir(model);
    let design = file
        .family
        .as_ref()
        .map_or(Design::Classical, |f| f.design());
    let (mut op, theta) = operator_for(file, &dir, design)?;
    let family = op.family().clone();
    let claim = NmAccuracy::load(&dir)?.claim();
    let mut rows = Vec::new();
    let bar = crate::progress::Bar::new(grids.len() as u64 + 1, "{bar:30} {pos}/{len}  {msg}");
    for &n in grids {
        bar.inc(|| format!("N = {n}"));
        let exact = solve_gains(&family, &theta, n)?;
        let solve_seconds = timed(3, || {
            solve_gains(&family, &theta, n)
                .map(drop)
                .map_err(Into::into)
        })?;
        let operator_seconds = timed(20, || op.gains(&theta, n).map(drop).map_err(Into::into))?;
        let mut guarded = GuardedNmGains::new(op.clone(), Default::default(), claim)?;
        let guarded_seconds = timed(5, || guarded.gains(&theta, n).map(drop).map_err(Into::into))?;
        rows.push(NmTableRow {
            n,
            solve_seconds,
            operator_seconds,
            guarded_seconds,
            speedup: solve_seconds / operator_seconds,
            guarded_speedup: solve_seconds / guarded_seconds,
            gains_error: gains_error(&op.gains(&theta, n)?, &exact),
        });
    }
    bar.inc(|| "closed loop".into());
    let system = family.member(&theta)?;
    let n = 128;
    let config = backstep_nm::SimConfig::for_run(&system, Some(n), None, None, None);
    let run = |gains: &backstep_nm::Gains| -> Result<backstep_nm::Trajectory> {
        let mut c = backstep_nm::ExactBackstepping::from_gains(gains)?;
        Ok(backstep_nm::run(&system, &config, &mut c)?)
    };
    let solver = run(&solve_gains(&family, &theta, n)?)?;
    let neural = run(&op.gains(&theta, n)?)?;
    let tol = backstep_nm::sim::DEFAULT_CONVERGENCE_TOLERANCE;
    let closed_loop = vec![NmLoopRow {
        controller: match design {
            Design::Classical => "exact",
            Design::MinimumTime => "minimum-time",
        },
        n,
        t_final: config.t_final,
        final_norm_solver: *solver.norm.last().expect("a run has samples"),
        final_norm_operator: *neural.norm.last().expect("a run has samples"),
        max_norm_difference: solver
            .norm
            .iter()
            .zip(&neural.norm)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max),
        convergence_time_solver: solver.convergence_time(tol),
        convergence_time_operator: neural.convergence_time(tol),
        theory_time: match design {
            Design::Classical => system.t_f(),
            Design::MinimumTime => system.t_min(),
        },
    }];
    bar.finish();
    let table = NmTable {
        model: dir.display().to_string(),
        states_right: family.n(),
        states_left: family.m(),
        theta,
        rows,
        closed_loop,
    };
    let mut md = format!(
        "n + m = {} + {}, operator {}\n\n| N | solve ms | operator µs | guarded ms | speed-up | guarded speed-up | gains error |\n|---|---|---|---|---|---|---|\n",
        table.states_right, table.states_left, table.model
    );
    for r in &table.rows {
        md.push_str(&format!(
            "| {} | {:.3} | {:.1} | {:.3} | {:.0}× | {:.1}× | {:.2e} |\n",
            r.n,
            1e3 * r.solve_seconds,
            1e6 * r.operator_seconds,
            1e3 * r.guarded_seconds,
            r.speedup,
            r.guarded_speedup,
            r.gains_error
        ));
    }
    md.push_str("\n| controller | N | final norm, solver | final norm, operator | max norm difference | convergence solver | convergence operator | theory |\n|---|---|---|---|---|---|---|---|\n");
    let show = |t: Option<f64>| t.map_or("—".to_string(), |t| format!("{t:.3}"));
    for r in &table.closed_loop {
        md.push_str(&format!(
            "| {} | {} | {:.3e} | {:.3e} | {:.2e} | {} | {} | {:.3} |\n",
            r.controller,
            r.n,
            r.final_norm_solver,
            r.final_norm_operator,
            r.max_norm_difference,
            show(r.convergence_time_solver),
            show(r.convergence_time_operator),
            r.theory_time
        ));
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    crate::output::write_json(&out.join("table.json"), &table)?;
    crate::output::write_atomic(&out.join("table.md"), md.as_bytes())?;
    side_by_side(out, &solver, &neural, table.closed_loop[0].controller)?;
    print!("{md}");
    Ok(())
}

/// `closed_loop_norm.png` and `closed_loop_control.png` (with their SVGs): the closed loop
/// with the solver's gains (solid) and the operator's (dashed), on one chart each.
fn side_by_side(
    out: &Path,
    solver: &backstep_nm::Trajectory,
    neural: &backstep_nm::Trajectory,
    controller: &str,
) -> Result<()> {
    use crate::plots::{line_plot, Dash, LinePlot, Series};
    let curve =
        |name: String, tr: &backstep_nm::Trajectory, y: &dyn Fn(usize) -> f64, colour, dashed| {
            let s = Series::solid(
                name,
                (0..tr.t.len()).map(|k| (tr.t[k], y(k))).collect(),
                colour,
            );
            if dashed {
                s.stroked(Dash::Dashed, 2)
            } else {
                s
            }
        };
    let norm = |tr: &backstep_nm::Trajectory, source: &str, dashed| {
        curve(
            format!("‖(u, v)‖, {source}"),
            tr,
            &|k| tr.norm[k],
            if dashed { 1 } else { 0 },
            dashed,
        )
    };
    line_plot(
        out,
        "closed_loop_norm",
        &LinePlot {
            title: format!("‖(u, v)‖, {controller}: solver and operator gains"),
            x_label: "t".into(),
            y_label: "L² norm".into(),
            log_y: true,
            integer_x: false,
            series: vec![
                norm(solver, "solver", false),
                norm(neural, "operator", true),
            ],
        },
    )?;
    let m = solver.control.first().map_or(0, Vec::len);
    let mut controls = Vec::with_capacity(2 * m);
    for j in 0..m {
        controls.push(curve(
            format!("U{}, solver", j + 1),
            solver,
            &|k| solver.control[k][j],
            j,
            false,
        ));
        controls.push(curve(
            format!("U{}, operator", j + 1),
            neural,
            &|k| neural.control[k][j],
            j,
            true,
        ));
    }
    line_plot(
        out,
        "closed_loop_control",
        &LinePlot {
            title: format!(
                "Boundary controls, {controller}: solver (solid) and operator (dashed) gains"
            ),
            x_label: "t".into(),
            y_label: "U".into(),
            log_y: false,
            integer_x: false,
            series: controls,
        },
    )?;
    Ok(())
}
