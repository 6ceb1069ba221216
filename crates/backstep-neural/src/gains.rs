//! [`NeuralGains`]: the trained operator behind the [`backstep::GainSource`] seam.
//!
//! The trunk depends only on the grid, so its features are computed once per N
//! (`docs/neural-operator.md`, "Inference"): for the row x = 1 at construction, for the whole
//! triangle on the first call to [`NeuralGains::kernels`] (unless that cache would exceed
//! [`TRUNK_CACHE_BYTES`]; the features are then recomputed row by row on each call). A gains
//! call then costs one branch pass plus a p × 2(N+1) product, with no allocation.

use std::path::Path;

use backstep::grid::{check_n, Triangle};
use backstep::plant::{KnownPlant, PlantFamily};
use backstep::{GainSource, Gains, Kernels};

use crate::config::ModelInfo;
use crate::error::{Error, Result};
use crate::inference::{PlainDeepOnet, Scratch};
use crate::linalg::dot as dot_product;

/// Largest trunk-feature cache of [`NeuralGains::kernels`] (P × p values): 1 GiB.
pub const TRUNK_CACHE_BYTES: usize = 1 << 30;

/// Gains and kernels from a trained DeepONet on an N-interval grid.
#[derive(Debug, Clone)]
pub struct NeuralGains {
    net: PlainDeepOnet,
    n: usize,
    /// Trunk features on the row x = 1, `[(N+1)][p]`.
    trunk_row: Vec<f64>,
    /// Trunk features on the whole triangle, `[P][p]`, filled on first use.
    trunk_triangle: Option<Vec<f64>>,
    /// Branch outputs, then scaled in place to (s_α e^{ℓ_α} b_α, s_β e^{ℓ_β} b_β).
    coeff: Vec<f64>,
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
    pub fn load_family(model_dir: &Path, family: &PlantFamily, n: usize) -> Result<NeuralGains> {
        let net = PlainDeepOnet::load(model_dir)?;
        let grid = family.grid(2)?;
        net.info()
            .check_plant(&KnownPlant::new(grid.lambda[0], grid.mu[0], family.q)?)?;
        net.info().check_family(Some(family))?;
        Self::on_grid(net, n)
    }

    fn on_grid(net: PlainDeepOnet, n: usize) -> Result<NeuralGains> {
        let n = check_n(n)?;
        let p = net.basis();
        let mut scratch = net.scratch();
        let mut trunk_row = vec![0.0; (n + 1) * p];
        for (j, t) in trunk_row.chunks_exact_mut(p).enumerate() {
            net.trunk(1.0, j as f64 / n as f64, &mut scratch, t);
        }
        Ok(NeuralGains {
            coeff: vec![0.0; net.info().model.branch_outputs()],
            net,
            n,
            trunk_row,
            trunk_triangle: None,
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

    /// Branch pass: fill `coeff` with the scaled coefficients and return the scaled biases.
    fn branch(&mut self, m_hat: &[f64; 4]) -> Result<[f64; 2]> {
        if let Some((index, &value)) = m_hat.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(Error::NonFinite { index, value });
        }
        self.net.branch(m_hat, &mut self.scratch, &mut self.coeff);
        let p = self.net.basis();
        let (sa, sb) = self.net.output_scales(m_hat, &self.coeff);
        self.coeff[..p].iter_mut().for_each(|c| *c *= sa);
        self.coeff[p..2 * p].iter_mut().for_each(|c| *c *= sb);
        let bias = self.net.bias();
        Ok([sa * bias[0], sb * bias[1]])
    }

    /// α̂(1, ξ_j), β̂(1, ξ_j) into `out` (length N+1 each).
    pub fn gains_into(&mut self, m_hat: &[f64; 4], out: &mut Gains) -> Result<()> {
        out.check_len(self.n)?;
        let [b_alpha, b_beta] = self.branch(m_hat)?;
        let p = self.net.basis();
        let (c_alpha, c_beta) = self.coeff[..2 * p].split_at(p);
        for (j, t) in self.trunk_row.chunks_exact(p).enumerate() {
            out.alpha[j] = dot_product(c_alpha, t) + b_alpha;
            out.beta[j] = dot_product(c_beta, t) + b_beta;
        }
        Ok(())
    }

    /// α̂, β̂ on the whole triangle into `out` (which must have `out.n == N`).
    ///
    /// The first call caches the trunk features of all (N+1)(N+2)/2 points (p f64 each) if
    /// they fit in [`TRUNK_CACHE_BYTES`]; the result is the same either way.
    pub fn kernels(&mut self, m: &[f64; 4], out: &mut Kernels) -> Result<()> {
        let len = Triangle { n: self.n }.len();
        if out.n != self.n || out.alpha.len() != len || out.beta.len() != len {
            return Err(Error::GridMismatch {
                expected: self.n,
                got: out.n,
            });
        }
        let p = self.net.basis();
        let cache_fits = (len as f64) * (p as f64) * 8.0 <= TRUNK_CACHE_BYTES as f64;
        if !cache_fits {
            let [b_alpha, b_beta] = self.branch(m)?;
            let (c_alpha, c_beta) = self.coeff[..2 * p].split_at(p);
            let mut t = vec![0.0; p];
            let nf = self.n as f64;
            for i in 0..=self.n {
                for j in 0..=i {
                    let k = Triangle::index(i, j);
                    self.net
                        .trunk(i as f64 / nf, j as f64 / nf, &mut self.scratch, &mut t);
                    out.alpha[k] = dot_product(c_alpha, &t) + b_alpha;
                    out.beta[k] = dot_product(c_beta, &t) + b_beta;
                }
            }
            return Ok(());
        }
        if self.trunk_triangle.is_none() {
            let mut t_all = vec![0.0; len * p];
            // Same coordinates as the row cache, so the row x = 1 agrees bit for bit.
            let nf = self.n as f64;
            for i in 0..=self.n {
                for j in 0..=i {
                    let k = Triangle::index(i, j);
                    self.net.trunk(
                        i as f64 / nf,
                        j as f64 / nf,
                        &mut self.scratch,
                        &mut t_all[k * p..(k + 1) * p],
                    );
                }
            }
            self.trunk_triangle = Some(t_all);
        }
        let [b_alpha, b_beta] = self.branch(m)?;
        let t_all = self.trunk_triangle.as_deref().expect("filled above");
        let (c_alpha, c_beta) = self.coeff[..2 * p].split_at(p);
        for (k, t) in t_all.chunks_exact(p).enumerate() {
            out.alpha[k] = dot_product(c_alpha, t) + b_alpha;
            out.beta[k] = dot_product(c_beta, t) + b_beta;
        }
        Ok(())
    }
}

impl GainSource for NeuralGains {
    fn n(&self) -> usize {
        self.n
    }

    fn gains(&mut self, m_hat: &[f64; 4], out: &mut Gains) -> backstep::Result<()> {
        self.gains_into(m_hat, out).map_err(Into::into)
    }

    fn name(&self) -> &str {
        "neural"
    }
}
