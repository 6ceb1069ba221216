//! The covariance of the normalised least-squares law of adaptive output feedback: Γ on the
//! p = 2N + 3 unknowns (ρ, θ_j, κ_j), updated each step by the exact rank-one step of
//! Γ⁻¹ += c r rᵀ (c = dt/n²):
//!
//! ```text
//! Γ r,    Γ ← Γ − s (Γ r)(Γ r)ᵀ,   s = c / (1 + c rᵀ Γ r),
//! ```
//!
//! which keeps Γ symmetric positive definite. A step costs 2 p² multiply-adds, O(N²): the
//! product Γ r and the rank-one update. The update of one step is held back and applied, row
//! by row, in the pass that forms the next step's Γ r, so that Γ (8 p² bytes, 32 MB at
//! N = 1000) is read and written once a step instead of read twice and written once; each
//! entry gets the same operations in the same order, and the estimates the same bits.

/// Γ, row-major, with the rank-one update of the last step still to apply.
#[derive(Debug, Clone)]
pub(crate) struct Covariance {
    p: usize,
    gamma: Vec<f64>,
    /// Γ r of the last step, and s of its update (0: none pending).
    gr: Vec<f64>,
    s: f64,
    /// Γ r of this step.
    next: Vec<f64>,
}

impl Covariance {
    /// Γ(0) = diag(`diagonal`).
    pub(crate) fn diagonal(diagonal: &[f64]) -> Self {
        let p = diagonal.len();
        let mut gamma = vec![0.0; p * p];
        for (a, &d) in diagonal.iter().enumerate() {
            gamma[a * (p + 1)] = d;
        }
        Self {
            p,
            gamma,
            gr: vec![0.0; p],
            s: 0.0,
            next: vec![0.0; p],
        }
    }

    /// Γ r with the weight c = dt/n² of this step; the step's update of Γ is applied in the
    /// next call.
    pub(crate) fn gain(&mut self, r: &[f64], c: f64) -> &[f64] {
        let p = self.p;
        assert_eq!(r.len(), p, "regressor of the covariance's length");
        for a in 0..p {
            let row = &mut self.gamma[a * p..(a + 1) * p];
            self.next[a] = if self.s == 0.0 {
                row.iter().zip(r).map(|(g, r)| g * r).sum()
            } else {
                let ga = self.s * self.gr[a];
                row.iter_mut()
                    .zip(&self.gr)
                    .zip(r)
                    .map(|((g, gb), r)| {
                        *g -= ga * gb;
                        *g * r
                    })
                    .sum()
            };
        }
        std::mem::swap(&mut self.gr, &mut self.next);
        let rgr: f64 = r.iter().zip(&self.gr).map(|(r, g)| r * g).sum();
        self.s = c / (1.0 + c * rgr);
        &self.gr
    }
}

#[cfg(test)]
mod tests {
    use super::Covariance;

    /// Γ r and Γ as the two passes of the textbook update give them, bit for bit, over steps
    /// with seeded regressors.
    #[test]
    fn the_deferred_update_gives_the_two_pass_bits() {
        let p = 7;
        let diagonal: Vec<f64> = (0..p).map(|a| 1.0 + a as f64 / 3.0).collect();
        let mut fused = Covariance::diagonal(&diagonal);
        let mut gamma = fused.gamma.clone();
        for step in 0..20 {
            let r: Vec<f64> = (0..p)
                .map(|b| ((step * p + b) as f64 * 0.37).sin())
                .collect();
            let c = 0.005 / (1.0 + step as f64);
            // The two passes: Γ r, then Γ −= s (Γ r)(Γ r)ᵀ.
            let gr: Vec<f64> = (0..p)
                .map(|a| {
                    gamma[a * p..(a + 1) * p]
                        .iter()
                        .zip(&r)
                        .map(|(g, r)| g * r)
                        .sum()
                })
                .collect();
            let rgr: f64 = r.iter().zip(&gr).map(|(r, g)| r * g).sum();
            let s = c / (1.0 + c * rgr);
            for a in 0..p {
                let ga = s * gr[a];
                for b in 0..p {
                    gamma[a * p + b] -= ga * gr[b];
                }
            }
            let got = fused.gain(&r, c);
            assert_eq!(got, &gr[..], "Γ r at step {step}");
        }
        // The last update is pending; one more pass with r = 0 applies it.
        fused.gain(&vec![0.0; p], 0.0);
        assert_eq!(fused.gamma, gamma);
        assert!(gamma[1] != 0.0, "the updates reached the off-diagonal");
    }
}
