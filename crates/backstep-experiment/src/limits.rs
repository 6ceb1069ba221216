//! Limits on the work a run may ask for (the command line and Python refuse the same runs
//! with the same message).

use anyhow::{bail, Result};

/// Largest number of kernel grid-point updates (steps × (N+1)(N+2)/2) a command may ask for:
/// at about 3 ns per update, an hour and a half of kernel solves.
pub const MAX_KERNEL_WORK: f64 = 2e12;

/// Refuse a run that recomputes the kernels on the triangle at every one of `steps` steps
/// when that would take hours.
pub fn check_kernel_work(steps: usize, n: usize) -> Result<()> {
    let work = (steps as f64 + 1.0) * backstep::grid::triangle_bytes(n) / 16.0;
    if work > MAX_KERNEL_WORK {
        bail!(
            "{} steps at N = {n} need {work:.1e} kernel grid-point updates (about {:.0} h); the limit is {MAX_KERNEL_WORK:.0e}: use a coarser grid or fewer steps",
            steps,
            work * 3e-9 / 3600.0
        );
    }
    Ok(())
}
