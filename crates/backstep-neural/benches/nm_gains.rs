//! Table 1 for n + m systems: the gains K(1, ·), L(1, ·) of a member of the 2 + 2 family of
//! experiments/nm-family.toml from the n + m march (`backstep_nm`) and from the bundled
//! operator models/nm-deeponet, bare and guarded (a check against the N_c = 32 solve at every
//! call), for N = 64 … 512. Run with `cargo bench -p backstep-pde-neural --bench nm_gains`.

use std::path::Path;

use backstep_neural::guard::GuardConfig;
use backstep_neural::nm::guard::load_checked;
use backstep_neural::nm::{solve_gains, GuardedNmGains, NmGainOperator};
use divan::{black_box, Bencher};

fn main() {
    divan::main();
}

const GRIDS: [usize; 4] = [64, 128, 256, 512];

fn operator() -> NmGainOperator {
    load_checked(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/nm-deeponet"))
        .expect("the bundled n + m operator loads")
}

/// A member inside the box, away from its centre.
fn theta(op: &NmGainOperator) -> Vec<f64> {
    (0..op.family().len())
        .map(|e| 0.6 + 0.05 * e as f64)
        .collect()
}

#[divan::bench(args = GRIDS)]
fn nm_gains_solver(bencher: Bencher, n: usize) {
    let op = operator();
    let (family, theta) = (op.family().clone(), theta(&op));
    bencher.bench_local(|| black_box(solve_gains(&family, black_box(&theta), n).unwrap()));
}

#[divan::bench(args = GRIDS)]
fn nm_gains_operator(bencher: Bencher, n: usize) {
    let mut op = operator();
    let theta = theta(&op);
    let mut out = op.gains(&theta, n).unwrap();
    bencher.bench_local(|| {
        op.gains_into(black_box(&theta), &mut out).unwrap();
        black_box(&out);
    });
}

#[divan::bench(args = GRIDS)]
fn nm_gains_guarded(bencher: Bencher, n: usize) {
    let op = operator();
    let theta = theta(&op);
    let mut guarded = GuardedNmGains::new(op, GuardConfig::default(), 0.1).unwrap();
    bencher.bench_local(|| black_box(guarded.gains(black_box(&theta), n).unwrap()));
}
