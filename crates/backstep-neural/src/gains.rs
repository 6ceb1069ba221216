//! [`NeuralGains`]: the trained operator behind the [`backstep::GainSource`] seam.
//!
//! The operator's output is α̂(x, ξ) = Σ_k c^α_k f^α_k(x, ξ) and likewise β̂, with coefficients c
//! from the branch and features f that depend only on the point
//! ([`PlainDeepOnet::coefficients_into`], [`PlainDeepOnet::features`]). The features are
//! computed once per N (`docs/neural-operator.md`, "Inference"): for the row x = 1 at
//! construction, for the whole triangle on the first call to [`NeuralGains::kernels`] (unless
//! that cache would exceed [`TRUNK_CACHE_BYTES`]; the features are then recomputed point by
//! point on each call). A gains call then costs one branch pass plus a K × 2(N+1) product,
//! with no allocation.

use std::path::Path;

use backstep::grid::{check_n, Triangle};
use backstep::plant::{KnownPlant, VaryingFamily};
use backstep::{GainSource, Gains, Kernels};

use crate::config::ModelInfo;
use crate::error::{Error, Result};
use crate::inference::{PlainDeepOnet, Scratch};
use crate::linalg::matvec;
use backstep::Theta;

/// Largest feature cache of [`NeuralGains::kernels`] (P × K values per kernel): 1 GiB.
pub const TRUNK_CACHE_BYTES: usize = 1 << 30;

/// The features of a set of points, `[point][K]` for α and, unless shared, for β.
#[derive(Debug, Clone)]
pub struct Features {
    alpha: Vec<f64>,
    beta: Option<Vec<f64>>,
}

impl Features {
    /// The features of the points `(x_i, ξ_i)` from `points`.
    fn of(net: &PlainDeepOnet, scratch: &mut Scratch, points: &[(f64, f64)]) -> Self {
        let k = net.coefficients();
        let len = points.len();
        let mut alpha = vec![0.0; len * k];
        let mut beta = vec![0.0; if net.shared_features() { 0 } else { len * k }];
        let mut fb = vec![0.0; k];
        for (i, &(x, xi)) in points.iter().enumerate() {
            net.features(x, xi, scratch, &mut alpha[i * k..(i + 1) * k], &mut fb);
            if !beta.is_empty() {
                beta[i * k..(i + 1) * k].copy_from_slice(&fb);
            }
        }
        Self {
            alpha,
            beta: (!net.shared_features()).then_some(beta),
        }
    }

    /// The row x = 1 at ξ_j = j/n, j = 0..=n.
    fn row(net: &PlainDeepOnet, scratch: &mut Scratch, n: usize) -> Self {
        let points: Vec<(f64, f64)> = (0..=n).map(|j| (1.0, j as f64 / n as f64)).collect();
        Self::of(net, scratch, &points)
    }

    /// The triangle's grid points in packed order.
    fn triangle(net: &PlainDeepOnet, scratch: &mut Scratch, n: usize) -> Self {
        let nf = n as f64;
        let points: Vec<(f64, f64)> = (0..=n)
            .flat_map(|i| (0..=i).map(move |j| (i as f64 / nf, j as f64 / nf)))
            .collect();
        Self::of(net, scratch, &points)
    }

    /// α̂ = F^α c^α into `alpha`, β̂ = F^β c^β into `beta`, one entry per point.
    fn apply(&self, k: usize, coeff: &[f64], alpha: &mut [f64], beta: &mut [f64]) {
        let (c_alpha, c_beta) = coeff[..2 * k].split_at(k);
        matvec(&self.alpha, k, c_alpha, alpha);
        matvec(self.beta.as_ref().unwrap_or(&self.alpha), k, c_beta, beta);
    }
}

/// Gains and kernels from a trained DeepONet on an N-interval grid.
#[derive(Debug, Clone)]
pub struct NeuralGains {
    net: PlainDeepOnet,
    n: usize,
    /// Features on the row x = 1.
    row: Features,
    /// Features on the whole triangle, filled on first use.
    triangle: Option<Features>,
    /// The coefficients (c^α, c^β) of the last branch pass.
    coeff: Vec<f64>,
    /// Features on the row x = 1 of a coarse grid ([`NeuralGains::set_coarse`]).
    coarse: Option<Features>,
    scratch: Scratch,
}

impl NeuralGains {
    /// Load the model in `model_dir` for this plant's λ, μ, q on N intervals.
    ///
    /// Fails with [`Error::ModelNotFound`], [`Error::Corrupt`] or [`Error::PlantMismatch`].
    pub fn load(model_dir: &Path, plant: &KnownPlant, n: usize) -> Result<NeuralGains> {
        Self::from_network(PlainDeepOnet::load(model_dir)?, plant, n)
    }

    /// Use an already loaded network.
    ///
    /// N must pass [`backstep::grid::check_n`] (2 ≤ N ≤ [`backstep::grid::MAX_N`]).
    pub fn from_network(net: PlainDeepOnet, plant: &KnownPlant, n: usize) -> Result<NeuralGains> {
        let plant = plant.check()?;
        net.info().check_plant(&plant)?;
        net.info().check_family(None)?;
        Self::on_grid(net, n)
    }

    /// Load a model trained for a plant family (λ(x), μ(x), q, shapes g; the estimate is θ in
    /// m_i(x) = θ_i g_i(x)) on N intervals. Fails with [`Error::FamilyMismatch`] for a model of
    /// another family, or of constant coefficients.
    pub fn load_family(model_dir: &Path, family: &VaryingFamily, n: usize) -> Result<NeuralGains> {
        let net = PlainDeepOnet::load(model_dir)?;
        let grid = family.grid(2)?;
        net.info().check_family(Some(family))?;
        net.info()
            .check_plant(&KnownPlant::new(grid.lambda[0], grid.mu[0], family.q)?)?;
        Self::on_grid(net, n)
    }

    /// The same operator on N intervals.
    pub fn resized(&self, n: usize) -> Result<NeuralGains> {
        Self::on_grid(self.net.clone(), n)
    }

    fn on_grid(net: PlainDeepOnet, n: usize) -> Result<NeuralGains> {
        let n = check_n(n)?;
        let mut scratch = net.scratch();
        let row = Features::row(&net, &mut scratch, n);
        Ok(NeuralGains {
            coeff: vec![0.0; 2 * net.coefficients()],
            net,
            n,
            row,
            triangle: None,
            coarse: None,
            scratch,
        })
    }

    /// The model's saved configuration.
    pub fn info(&self) -> &ModelInfo {
        self.net.info()
    }

    /// The underlying network.
    pub fn network(&self) -> &PlainDeepOnet {
        &self.net
    }

    /// Branch pass: the coefficients for m̂ into `coeff`.
    fn branch(&mut self, m_hat: &Theta) -> Result<()> {
        if let Some((index, &value)) = m_hat.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(Error::NonFinite { index, value });
        }
        self.net
            .coefficients_into(m_hat, &mut self.scratch, &mut self.coeff);
        Ok(())
    }

    /// α̂(1, ξ_j), β̂(1, ξ_j) into `out` (length N+1 each).
    pub fn gains_into(&mut self, m_hat: &Theta, out: &mut Gains) -> Result<()> {
        out.check_len(self.n)?;
        self.branch(m_hat)?;
        let k = self.net.coefficients();
        self.row
            .apply(k, &self.coeff, &mut out.alpha, &mut out.beta);
        Ok(())
    }

    /// Features of the row x = 1 at ξ_j = j/n_c, j = 0..=n_c, for
    /// [`NeuralGains::last_gains_at`]: the operator's gains on another grid of the row x = 1
    /// (e.g. a coarse check grid).
    pub fn row_features(&mut self, n_c: usize) -> Result<Features> {
        let n_c = check_n(n_c)?;
        Ok(Features::row(&self.net, &mut self.scratch, n_c))
    }

    /// Keep the features of the row x = 1 of the grid of `n_c` intervals, for
    /// [`NeuralGains::last_coarse_gains`].
    pub fn set_coarse(&mut self, n_c: usize) -> Result<()> {
        self.coarse = Some(self.row_features(n_c)?);
        Ok(())
    }

    /// [`NeuralGains::last_gains_at`] the coarse row of [`NeuralGains::set_coarse`] (nothing
    /// before it is set).
    pub fn last_coarse_gains(&self, alpha: &mut [f64], beta: &mut [f64]) {
        if let Some(f) = &self.coarse {
            self.last_gains_at(f, alpha, beta);
        }
    }

    /// The gains of the last [`NeuralGains::gains_into`] (or [`GainSource::gains`]) call at
    /// the points of `features` (from [`NeuralGains::row_features`]), without a new branch
    /// pass: α̂ into `alpha`, β̂ into `beta`, one entry per point.
    pub fn last_gains_at(&self, features: &Features, alpha: &mut [f64], beta: &mut [f64]) {
        features.apply(self.net.coefficients(), &self.coeff, alpha, beta);
    }

    /// α̂, β̂ on the whole triangle into `out` (which must have `out.n == N`).
    ///
    /// The first call caches the features of all (N+1)(N+2)/2 points (K f64 each, per kernel
    /// unless shared) if they fit in [`TRUNK_CACHE_BYTES`]; the result is the same either way.
    pub fn kernels(&mut self, m: &Theta, out: &mut Kernels) -> Result<()> {
        let len = Triangle { n: self.n }.len();
        if out.n != self.n || out.alpha.len() != len || out.beta.len() != len {
            return Err(Error::GridMismatch {
                expected: self.n,
                got: out.n,
            });
        }
        let k = self.net.coefficients();
        let copies = if self.net.shared_features() { 1.0 } else { 2.0 };
        let cache_fits = copies * (len as f64) * (k as f64) * 8.0 <= TRUNK_CACHE_BYTES as f64;
        self.branch(m)?;
        if !cache_fits {
            let nf = self.n as f64;
            for i in 0..=self.n {
                for j in 0..=i {
                    let at = Triangle::index(i, j);
                    let point = [(i as f64 / nf, j as f64 / nf)];
                    let f = Features::of(&self.net, &mut self.scratch, &point);
                    f.apply(
                        k,
                        &self.coeff,
                        &mut out.alpha[at..=at],
                        &mut out.beta[at..=at],
                    );
                }
            }
            return Ok(());
        }
        if self.triangle.is_none() {
            // Same coordinates as the row cache, so the row x = 1 agrees bit for bit.
            self.triangle = Some(Features::triangle(&self.net, &mut self.scratch, self.n));
        }
        let features = self.triangle.as_ref().expect("filled above");
        features.apply(k, &self.coeff, &mut out.alpha, &mut out.beta);
        Ok(())
    }
}

impl GainSource for NeuralGains {
    fn n(&self) -> usize {
        self.n
    }

    fn gains(&mut self, m_hat: &Theta, out: &mut Gains) -> backstep::Result<()> {
        self.gains_into(m_hat, out).map_err(Into::into)
    }

    fn name(&self) -> &str {
        "neural"
    }
}
