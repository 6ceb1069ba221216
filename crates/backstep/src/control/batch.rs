//! Gains for many parameter vectors at once (data sets, vector environments, robustness
//! sweeps), in parallel: the batch is cut into a few chunks per thread of the current rayon
//! pool, and each chunk solves with its own copy of the source.

use rayon::prelude::*;

use super::GainSource;
use crate::error::{Error, Result};
use crate::kernel::Gains;
use crate::plant::Theta;

/// The gains of S parameter vectors θ_s, row-major: row s of `alpha` is α(1, ξ_j) for θ_s,
/// j = 0..=N, and likewise `beta`.
#[derive(Debug, Clone, PartialEq)]
pub struct GainsBatch {
    /// Intervals N of the grid.
    pub n: usize,
    /// S × (N+1) values α(1, ξ_j).
    pub alpha: Vec<f64>,
    /// S × (N+1) values β(1, ξ_j).
    pub beta: Vec<f64>,
}

impl GainsBatch {
    /// The number of rows S.
    pub fn len(&self) -> usize {
        self.alpha.len() / (self.n + 1)
    }

    /// Whether the batch has no rows.
    pub fn is_empty(&self) -> bool {
        self.alpha.is_empty()
    }

    /// Row s: (α(1, ·), β(1, ·)) for θ_s.
    pub fn row(&self, s: usize) -> (&[f64], &[f64]) {
        let w = self.n + 1;
        (
            &self.alpha[s * w..(s + 1) * w],
            &self.beta[s * w..(s + 1) * w],
        )
    }
}

/// Chunks per thread: enough to balance rows of unequal cost, few enough that copying the
/// source (a solver workspace, or an operator's weights) stays negligible.
const CHUNKS_PER_THREAD: usize = 4;

/// α(1, ·), β(1, ·) of `source` for every θ in `thetas`, on the threads of the current rayon
/// pool (run it inside `ThreadPool::install` to choose their number). The rows are the same,
/// bit for bit, whatever the number of threads: each is one call of [`GainSource::gains`].
/// A failing row is reported as [`Error::BatchRow`], the first one in row order.
pub fn gains_batch<S>(source: &S, thetas: &[Theta]) -> Result<GainsBatch>
where
    S: GainSource + Clone + Send + Sync,
{
    let n = source.n();
    let w = n + 1;
    let mut alpha = vec![0.0; thetas.len() * w];
    let mut beta = vec![0.0; thetas.len() * w];
    let chunk = thetas
        .len()
        .div_ceil(CHUNKS_PER_THREAD * rayon::current_num_threads())
        .max(1);
    let results: Vec<Result<()>> = alpha
        .par_chunks_mut(chunk * w)
        .zip(beta.par_chunks_mut(chunk * w))
        .zip(thetas.par_chunks(chunk))
        .enumerate()
        .map(|(c, ((a, b), rows))| {
            let mut source = source.clone();
            let mut g = Gains::zeros(n);
            for (k, theta) in rows.iter().enumerate() {
                source.gains(theta, &mut g).map_err(|e| Error::BatchRow {
                    row: c * chunk + k,
                    source: Box::new(e),
                })?;
                a[k * w..(k + 1) * w].copy_from_slice(&g.alpha);
                b[k * w..(k + 1) * w].copy_from_slice(&g.beta);
            }
            Ok(())
        })
        .collect();
    results.into_iter().collect::<Result<()>>()?;
    Ok(GainsBatch { n, alpha, beta })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::NumericalGains;
    use crate::plant::KnownPlant;

    fn thetas(s: usize) -> Vec<Theta> {
        (0..s)
            .map(|k| {
                let t = k as f64 / s as f64;
                [4.0 * t - 2.0, 1.0 - t, 0.5 + t, 3.0 * t - 1.0]
            })
            .collect()
    }

    /// Every row equals a lone solve, bit for bit, on one thread and on three.
    #[test]
    fn rows_equal_single_solves_on_any_number_of_threads() {
        let source = NumericalGains::new(&KnownPlant::paper(), 30).unwrap();
        let thetas = thetas(37);
        let mut lone = source.clone();
        let mut g = Gains::zeros(30);
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let batch = pool.install(|| gains_batch(&source, &thetas)).unwrap();
            assert_eq!(batch.len(), 37);
            for (s, theta) in thetas.iter().enumerate() {
                lone.gains(theta, &mut g).unwrap();
                assert_eq!(batch.row(s), (&g.alpha[..], &g.beta[..]), "row {s}");
            }
        }
        let empty = gains_batch(&source, &[]).unwrap();
        assert!(empty.is_empty());
    }

    /// The first failing row in row order is named, with its θ and the cause.
    #[test]
    fn the_first_failing_row_is_named() {
        let source = NumericalGains::new(&KnownPlant::paper(), 10).unwrap();
        let mut thetas = thetas(40);
        thetas[33][1] = f64::NAN;
        thetas[21][3] = f64::INFINITY;
        let e = gains_batch(&source, &thetas).unwrap_err();
        assert!(matches!(e, Error::BatchRow { row: 21, .. }), "{e:?}");
        let text = e.to_string();
        assert!(
            text.starts_with("row 21: invalid parameter m4 = inf"),
            "{text}"
        );
    }
}
