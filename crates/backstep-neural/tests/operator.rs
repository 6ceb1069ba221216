//! The operator seam: the guard and the kernel-error metrics work for any [`KernelOperator`],
//! not only the DeepONet. A stand-in operator made of the numerical solver (its gains scaled
//! by a factor) is exact at factor 1 (zero discrepancy, zero kernel error, no fallback) and
//! caught by the guard at factor 1.5.

use backstep::plant::{KnownPlant, VaryingFamily};
use backstep::{solve_kernels, GainSource, Gains, KernelSolver, Kernels, PlantParams};
use backstep_neural::guard::{GuardConfig, GuardedGains};
use backstep_neural::metrics::{kernel_errors, Sampling};
use backstep_neural::{default_model_dir, KernelOperator, ModelInfo};

/// The numerical solver dressed as an operator: gains × `factor`.
#[derive(Debug, Clone)]
struct Solver {
    info: ModelInfo,
    plant: KnownPlant,
    n: usize,
    factor: f64,
    /// The coarse grid's intervals and the gains there of the last evaluation.
    coarse: Option<(usize, Gains)>,
}

impl Solver {
    fn new(n: usize, factor: f64) -> Self {
        Self {
            info: ModelInfo::load(&default_model_dir()).unwrap(),
            plant: KnownPlant::paper(),
            n,
            factor,
            coarse: None,
        }
    }

    fn solve(&self, n: usize, m: &[f64; 4], out: &mut Gains) -> backstep::Result<()> {
        KernelSolver::new(n)?.gains(&self.plant.with_m(*m)?, out)?;
        out.alpha
            .iter_mut()
            .chain(out.beta.iter_mut())
            .for_each(|v| *v *= self.factor);
        Ok(())
    }
}

impl GainSource for Solver {
    fn n(&self) -> usize {
        self.n
    }
    fn gains(&mut self, m: &[f64; 4], out: &mut Gains) -> backstep::Result<()> {
        self.solve(self.n, m, out)?;
        if let Some((n_c, mut g)) = self.coarse.take() {
            self.solve(n_c, m, &mut g)?;
            self.coarse = Some((n_c, g));
        }
        Ok(())
    }
    fn name(&self) -> &str {
        "solver"
    }
}

impl KernelOperator for Solver {
    fn info(&self) -> &ModelInfo {
        &self.info
    }
    fn kernels(&mut self, m: &[f64; 4], out: &mut Kernels) -> backstep_neural::Result<()> {
        let mut k = solve_kernels(&self.plant.with_m(*m)?, self.n)?;
        k.alpha
            .iter_mut()
            .chain(k.beta.iter_mut())
            .for_each(|v| *v *= self.factor);
        *out = k;
        Ok(())
    }
    fn resized(&self, n: usize) -> backstep_neural::Result<Box<dyn KernelOperator>> {
        Ok(Box::new(Self { n, ..self.clone() }))
    }
    fn prepare_coarse(&mut self, n_c: usize) -> backstep_neural::Result<()> {
        self.coarse = Some((n_c, Gains::zeros(n_c)));
        Ok(())
    }
    fn coarse_gains(&self, out: &mut Gains) {
        if let Some((_, g)) = &self.coarse {
            out.alpha.copy_from_slice(&g.alpha);
            out.beta.copy_from_slice(&g.beta);
        }
    }
    fn clone_box(&self) -> Box<dyn KernelOperator> {
        Box::new(self.clone())
    }
}

fn estimates() -> Vec<[f64; 4]> {
    (0..20)
        .map(|k| {
            let s = k as f64 / 20.0;
            [0.4 * s, -1.0 + s, 1.0, 0.8 - s]
        })
        .collect()
}

#[test]
fn the_guard_checks_any_operator() {
    let family = VaryingFamily::from(KnownPlant::paper());
    let config = GuardConfig::default();
    for (factor, caught) in [(1.0, false), (1.5, true)] {
        let mut g =
            GuardedGains::new(Box::new(Solver::new(50, factor)), &family, config, 0.02).unwrap();
        let mut out = Gains::zeros(50);
        for m in estimates() {
            g.gains(&m, &mut out).unwrap();
            let exact = {
                let mut e = Gains::zeros(50);
                KernelSolver::new(50)
                    .unwrap()
                    .gains(&PlantParams::new(1.0, 1.0, 1.0, m).unwrap(), &mut e)
                    .unwrap();
                e
            };
            // Whatever the operator, the applied gains are the solver's once it is caught.
            if caught {
                assert_eq!(out.alpha, exact.alpha);
            }
        }
        let r = g.report();
        assert_eq!(r.checks, 20);
        if caught {
            assert_eq!(r.fallbacks, 20, "factor {factor}: {r:?}");
            assert!(r.max_discrepancy > 0.3, "{r:?}");
        } else {
            assert_eq!(r.fallbacks, 0, "factor {factor}: {r:?}");
            assert!(r.max_discrepancy < 1e-3, "{r:?}");
        }
    }
}

#[test]
fn kernel_errors_are_measured_for_any_operator() {
    let family = VaryingFamily::from(KnownPlant::paper());
    let m_hat = estimates();
    let exact = Solver::new(20, 1.0);
    let e = kernel_errors(&family, &exact, &m_hat, Sampling::full()).unwrap();
    assert_eq!(e.index.len(), m_hat.len());
    assert!(e.value.iter().all(|v| *v == 0.0), "{:?}", e.value);
    let off = Solver::new(20, 1.1);
    let e = kernel_errors(&family, &off, &m_hat, Sampling::full()).unwrap();
    assert!(e.value.iter().all(|v| *v > 0.0));
}

/// What the guard's default tolerance cap rests on: the paper's adaptive run with every gain
/// 10 % off (a discrepancy at the cap) still converges, by four decades (measured: final norm
/// 3.6e-4 from 4.7, 10 % low 1.5e-3; exact gains 1.7e-9; 2 % off 1.1e-6, 5 % off 1.0e-5,
/// 30 % off 2.6e-2).
#[test]
fn the_paper_run_tolerates_gains_ten_percent_off() {
    use backstep::adaptive::{AdaptiveConfig, AdaptiveController};
    use backstep::{ClosedLoop, SimConfig};
    let run = |factor: f64| {
        let sim = ClosedLoop::new(SimConfig::default()).unwrap();
        let source = Solver::new(sim.setup().n, factor);
        let mut c =
            AdaptiveController::new(sim.setup(), AdaptiveConfig::default(), source).unwrap();
        let tr = sim.run(&mut c).unwrap();
        (tr.norm[0], *tr.norm.last().unwrap())
    };
    let (start, exact) = run(1.0);
    assert!(exact < 1e-8, "{exact:e}");
    for factor in [0.9, 1.1] {
        let (_, off) = run(factor);
        assert!(off < 1e-3 * start, "gains × {factor}: {off:e} from {start}");
    }
    // Far beyond the cap the loop no longer gets anywhere near: what the guard is for.
    let (_, far) = run(1.3);
    assert!(far > 1e-3 * start, "gains × 1.3: {far:e}");
}
