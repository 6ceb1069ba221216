//! Adaptive output feedback (docs/adaptive-output.md): the couplings unknown, the measurement
//! y = φ(0, t) and the input U the only signals.
//!
//! The unknowns are those of the observer canonical form ([`crate::kernel::canonical`]): ρ,
//! θ(x), κ(x). Delay lines of y and U give the filters
//!
//! ```text
//! η(x) = q y(t − x/λ),  ν(x) = U(t − (1−x)/μ),  P(x,ξ) = y(t − (ξ−x)/μ)/μ,
//! M(x,ξ) = q y(t − (1−x)/μ − ξ/λ)
//! ```
//!
//! and the static model y = ρ ν(0) + ⟨θ, P(0,·)⟩ + ⟨κ, M(0,·)⟩, exact once t ≥ t_F = 1/λ + 1/μ.
//! From t_F on, the prediction error ε = y − ŷ drives a normalised gradient law (or least
//! squares), n² = 1 + ν(0)² + ‖P(0,·)‖² + ‖M(0,·)‖², projected onto the bounds. At every step
//! the control kernel ĝ of θ̂ comes from a [`ControlKernelSource`] and
//!
//! ```text
//! ρ̂ U = ∫₀¹ ĝ(1−x) β̂(x) dx − ∫₀¹ κ̂(ξ) η(ξ) dξ,
//! β̂(x) = ρ̂ ν(x) + ∫ₓ¹ θ̂(ξ) P(x,ξ) dξ + ∫₀¹ κ̂(ξ) M(x,ξ) dξ,
//! ```
//!
//! with the input path ∫ĝ(1−x) ν(x) dx = μ ∫₀^{1/μ} ĝ(μτ) U(t − τ) dτ taken on the time grid
//! (every past sample of U; sampling it on the x-grid aliases the compensator). U(t) enters
//! that integral with the trapezoidal weight μ dt ĝ(0)/2 and is solved for.
//!
//! The double integrals of β̂ against ĝ are correlations with the delay line of y, taken by
//! FFT in O(N log N) a step (`filter_integrals`); the least-squares covariance is
//! `least_squares`.

use serde::{Deserialize, Serialize};

use super::delay_line::DelayLine;
use super::filter_integrals::FilterIntegrals;
use super::least_squares::Covariance;
use crate::error::{positive, Error, Result};
use crate::grid::{human_bytes, trapezoid_weights, MAX_TRIANGLE_BYTES};
use crate::kernel::canonical::{CanonicalBounds, CanonicalEstimate};
use crate::kernel::ControlKernelSource;
use crate::plant::Theta;
use crate::sim::{OutputController, Setup};

/// How the estimates follow the prediction error.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Estimator {
    /// Normalised gradient: ρ̂' = γ_ρ ε ν(0)/n², θ̂_t = γ_θ ε P(0,·)/n², κ̂_t = γ_κ ε M(0,·)/n².
    #[default]
    Gradient,
    /// Normalised least squares on the grid values, Γ(0) the gradient gains: p̂' = Γ r ε/n²,
    /// Γ' = −Γ r rᵀ Γ/n² (r the regressor with its quadrature weights).
    LeastSquares,
}

impl Estimator {
    /// `gradient` or `least-squares`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Gradient => "gradient",
            Self::LeastSquares => "least-squares",
        }
    }
}

impl std::str::FromStr for Estimator {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        [Self::Gradient, Self::LeastSquares]
            .into_iter()
            .find(|e| e.name() == s)
            .ok_or_else(|| format!("unknown estimator {s:?}: use gradient or least-squares"))
    }
}

/// Settings of the adaptive output-feedback controller (`[adaptive_output]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AdaptiveOutputConfig {
    /// The update law. Default gradient.
    pub estimator: Estimator,
    /// Gain γ_ρ > 0 of ρ̂. Default 5.
    pub gamma_rho: f64,
    /// Gain γ_θ > 0 of θ̂. Default 5.
    pub gamma_theta: f64,
    /// Gain γ_κ > 0 of κ̂. Default 5.
    pub gamma_kappa: f64,
    /// Prior bounds |m_i| ≤ m̄_i of the couplings, from which the bounds of ρ, θ, κ are
    /// computed. Default 4 each.
    pub m_bar: Theta,
    /// ρ̂(0) > 0, inside its bounds. Default 1 (the estimate of m = 0).
    pub rho_hat0: f64,
    /// θ̂(x, 0), a constant. Default 0.
    pub theta_hat0: f64,
    /// κ̂(x, 0), a constant. Default 0.
    pub kappa_hat0: f64,
    /// Bound |θ̂| ≤ θ̄ in place of the one computed from m̄.
    pub theta_bound: Option<f64>,
    /// Bound |κ̂| ≤ κ̄ in place of the one computed from m̄.
    pub kappa_bound: Option<f64>,
}

impl Default for AdaptiveOutputConfig {
    fn default() -> Self {
        Self {
            estimator: Estimator::Gradient,
            gamma_rho: 5.0,
            gamma_theta: 5.0,
            gamma_kappa: 5.0,
            m_bar: [4.0; 4],
            rho_hat0: 1.0,
            theta_hat0: 0.0,
            kappa_hat0: 0.0,
            theta_bound: None,
            kappa_bound: None,
        }
    }
}

impl AdaptiveOutputConfig {
    /// Validate the gains and the initial estimates' finiteness (their bounds are checked
    /// by [`AdaptiveOutputConfig::bounds`]).
    pub fn check(&self) -> Result<()> {
        positive("adaptive_output.gamma_rho", self.gamma_rho)?;
        positive("adaptive_output.gamma_theta", self.gamma_theta)?;
        positive("adaptive_output.gamma_kappa", self.gamma_kappa)?;
        positive("adaptive_output.rho_hat0", self.rho_hat0)?;
        crate::error::finite("adaptive_output.theta_hat0", self.theta_hat0)?;
        crate::error::finite("adaptive_output.kappa_hat0", self.kappa_hat0)?;
        for (name, b) in [
            ("adaptive_output.theta_bound", self.theta_bound),
            ("adaptive_output.kappa_bound", self.kappa_bound),
        ] {
            if let Some(b) = b {
                positive(name, b)?;
            }
        }
        Ok(())
    }

    /// The projection bounds for the known plant of `setup`, checked to hold the initial
    /// estimates.
    pub fn bounds(&self, setup: &Setup) -> Result<CanonicalBounds> {
        let mut b = CanonicalBounds::for_box(&setup.plant, &self.m_bar)?;
        b.theta = self.theta_bound.unwrap_or(b.theta);
        b.kappa = self.kappa_bound.unwrap_or(b.kappa);
        let outside = |name: &str, v: f64, reason| {
            Err(Error::InvalidParameter {
                name: name.into(),
                value: v,
                reason,
            })
        };
        if !(b.rho[0]..=b.rho[1]).contains(&self.rho_hat0) {
            return outside(
                "adaptive_output.rho_hat0",
                self.rho_hat0,
                "must lie within [e^{−m̄4/μ}, e^{m̄4/μ}]",
            );
        }
        if self.theta_hat0.abs() > b.theta {
            return outside(
                "adaptive_output.theta_hat0",
                self.theta_hat0,
                "must lie within the bound θ̄",
            );
        }
        if self.kappa_hat0.abs() > b.kappa {
            return outside(
                "adaptive_output.kappa_hat0",
                self.kappa_hat0,
                "must lie within the bound κ̄",
            );
        }
        Ok(b)
    }
}

/// The adaptive output-feedback controller, with ĝ from `S`. An [`OutputController`]: put it
/// behind [`crate::sim::Measured`] with an anti-collocated sensor.
#[derive(Debug, Clone)]
pub struct AdaptiveOutputFeedback<S> {
    cfg: AdaptiveOutputConfig,
    setup: Setup,
    bounds: CanonicalBounds,
    source: S,
    /// Samples of y and U.
    y: DelayLine,
    u: DelayLine,
    rho_hat: f64,
    theta_hat: Vec<f64>,
    kappa_hat: Vec<f64>,
    g: Vec<f64>,
    epsilon: f64,
    /// Least squares: Γ on the 2N + 3 values (ρ, θ_j, κ_j).
    gamma: Option<Covariance>,
    /// Trapezoidal weights on the grid.
    w: Vec<f64>,
    /// Regressor at the last update: ν(0), w_j P(0, x_j), w_j M(0, x_j).
    r: Vec<f64>,
    /// y(t − x_j/μ) and y(t − 1/μ − x_j/λ): μ P(0, x_j) and M(0, x_j)/q.
    y_p: Vec<f64>,
    y_m: Vec<f64>,
    /// The double integrals of the law as correlations with the delay line of y.
    integrals: FilterIntegrals,
}

impl<S: ControlKernelSource> AdaptiveOutputFeedback<S> {
    /// The controller for the loop of `setup` (constant λ, μ, q ≠ 0; dt ≤ 1/μ), with ĝ from
    /// `source` on the setup's grid.
    pub fn new(setup: &Setup, cfg: AdaptiveOutputConfig, source: S) -> Result<Self> {
        let setup = setup.check()?;
        cfg.check()?;
        if !matches!(setup.as_constant(), Some((_, g)) if g == [1.0; 4]) {
            return Err(Error::InvalidCoefficient {
                name: "plant".into(),
                text: "λ(x), μ(x) or shapes g(x)".into(),
                reason: "adaptive output feedback is built for constant λ, μ and unit shapes"
                    .into(),
            });
        }
        let (n, dt) = (setup.n, setup.dt);
        let known = setup.plant;
        if dt > 1.0 / known.mu {
            return Err(Error::InvalidParameter {
                name: "dt".into(),
                value: dt,
                reason:
                    "adaptive output feedback needs dt ≤ 1/μ (the input path is sampled in time)",
            });
        }
        if source.n() != n {
            return Err(Error::LengthMismatch {
                what: "control kernel source grid",
                expected: n,
                got: source.n(),
            });
        }
        let bounds = cfg.bounds(&setup)?;
        let capacity = ((1.0 / known.lambda + 1.0 / known.mu) / dt).ceil() as usize + 4;
        let p = 2 * n + 3;
        let bytes = 8.0 * (p * p) as f64;
        if cfg.estimator == Estimator::LeastSquares && bytes > MAX_TRIANGLE_BYTES as f64 {
            return Err(Error::TooLarge {
                name: "n",
                value: n as f64,
                what: "intervals for least squares, whose covariance has (2N + 3)² entries",
                need: human_bytes(bytes),
                limit: human_bytes(MAX_TRIANGLE_BYTES as f64),
                hint: "use a coarser grid or the gradient law",
            });
        }
        let w = trapezoid_weights(n);
        let integrals = FilterIntegrals::new(known.lambda, known.mu, known.q, &w, dt);
        let gamma = (cfg.estimator == Estimator::LeastSquares).then(|| {
            let mut d = vec![0.0; p];
            d[0] = cfg.gamma_rho;
            for j in 0..=n {
                d[1 + j] = cfg.gamma_theta / w[j];
                d[n + 2 + j] = cfg.gamma_kappa / w[j];
            }
            Covariance::diagonal(&d)
        });
        Ok(Self {
            bounds,
            source,
            y: DelayLine::new(capacity),
            u: DelayLine::new(capacity),
            rho_hat: cfg.rho_hat0,
            theta_hat: vec![cfg.theta_hat0; n + 1],
            kappa_hat: vec![cfg.kappa_hat0; n + 1],
            g: vec![0.0; n + 1],
            epsilon: 0.0,
            gamma,
            w,
            r: vec![0.0; p],
            y_p: vec![0.0; n + 1],
            y_m: vec![0.0; n + 1],
            integrals,
            cfg,
            setup,
        })
    }

    /// The projection bounds in use.
    pub fn bounds(&self) -> &CanonicalBounds {
        &self.bounds
    }

    /// The control kernel ĝ of the last step.
    pub fn g(&self) -> &[f64] {
        &self.g
    }

    /// The kernel source.
    pub fn source(&self) -> &S {
        &self.source
    }

    /// Set the estimates (tests with the true canonical form); `theta`, `kappa` on the grid.
    pub fn set_estimates(&mut self, rho: f64, theta: &[f64], kappa: &[f64]) {
        self.rho_hat = rho;
        self.theta_hat.copy_from_slice(theta);
        self.kappa_hat.copy_from_slice(kappa);
    }

    /// A delay `time` in steps of dt.
    fn steps(&self, time: f64) -> f64 {
        time / self.setup.dt
    }

    /// ν(0), w_j P(0, x_j), w_j M(0, x_j) at sample k into `self.r`; returns n².
    fn regressor(&mut self, k: usize) -> f64 {
        let n = self.setup.n;
        let known = self.setup.plant;
        let (mu, q) = (known.mu, known.q);
        let nu0 = self.u.at(k, self.steps(1.0 / mu));
        let mut n2 = 1.0 + nu0 * nu0;
        self.r[0] = nu0;
        self.integrals
            .at_zero(&self.y, k, &mut self.y_p, &mut self.y_m);
        for j in 0..=n {
            let p = self.y_p[j] / mu;
            let m = q * self.y_m[j];
            n2 += self.w[j] * (p * p + m * m);
            self.r[1 + j] = self.w[j] * p;
            self.r[n + 2 + j] = self.w[j] * m;
        }
        n2
    }

    fn project(&mut self) {
        let b = self.bounds;
        self.rho_hat = self.rho_hat.clamp(b.rho[0], b.rho[1]);
        for v in &mut self.theta_hat {
            *v = v.clamp(-b.theta, b.theta);
        }
        for v in &mut self.kappa_hat {
            *v = v.clamp(-b.kappa, b.kappa);
        }
    }

    /// One update of the estimates with ε at sample k (dt of the law).
    fn adapt(&mut self, k: usize, y: f64) {
        let n = self.setup.n;
        let n2 = self.regressor(k);
        let r = &self.r;
        let y_hat = self.rho_hat * r[0]
            + (0..=n)
                .map(|j| self.theta_hat[j] * r[1 + j] + self.kappa_hat[j] * r[n + 2 + j])
                .sum::<f64>();
        self.epsilon = y - y_hat;
        let t = k as f64 * self.setup.dt;
        let t_f = 1.0 / self.setup.plant.lambda + 1.0 / self.setup.plant.mu;
        if t < t_f - 1e-9 * self.setup.dt {
            return;
        }
        let dt = self.setup.dt;
        let e = dt * self.epsilon / n2;
        match self.gamma.as_mut() {
            None => {
                self.rho_hat += self.cfg.gamma_rho * e * r[0];
                for j in 0..=n {
                    // γ ε P(0, x_j)/n²: the regressor without its weight.
                    self.theta_hat[j] += self.cfg.gamma_theta * e * r[1 + j] / self.w[j];
                    self.kappa_hat[j] += self.cfg.gamma_kappa * e * r[n + 2 + j] / self.w[j];
                }
            }
            Some(gamma) => {
                // p̂ += Γ r dt ε/n²; Γ ← Γ − c Γ r rᵀ Γ / (1 + c rᵀ Γ r), c = dt/n² (the
                // exact update of Γ⁻¹ += c r rᵀ, which keeps Γ symmetric positive definite).
                let gr = gamma.gain(r, dt / n2);
                self.rho_hat += e * gr[0];
                for j in 0..=n {
                    self.theta_hat[j] += e * gr[1 + j];
                    self.kappa_hat[j] += e * gr[n + 2 + j];
                }
            }
        }
        self.project();
    }

    /// U(t_k) from the filters at sample k and the current estimates.
    fn law(&mut self, k: usize) -> Result<f64> {
        self.source.control_kernel(&self.theta_hat, &mut self.g)?;
        let n = self.setup.n;
        let known = self.setup.plant;
        let (mu, dt) = (known.mu, self.setup.dt);
        let g = &self.g;
        let g_at = |s: f64| {
            let p = (s * n as f64).clamp(0.0, n as f64);
            let i = (p.floor() as usize).min(n - 1);
            g[i] + (p - i as f64) * (g[i + 1] - g[i])
        };
        // Input path μ ∫₀^{1/μ} ĝ(μτ) U(t − τ) dτ on the time grid; U(t_k) is the unknown.
        let u_past = |j: usize| {
            if j <= k && j > 0 {
                self.u.sample(k - j)
            } else {
                0.0
            }
        };
        let whole = (1.0 / (mu * dt) + 1e-9).floor() as usize;
        let c0 = 0.5 * mu * dt * g[0];
        let mut path = 0.0;
        for j in 0..whole {
            let (a, b) = (g_at(mu * j as f64 * dt), g_at(mu * (j + 1) as f64 * dt));
            path += 0.5 * mu * dt * (if j == 0 { 0.0 } else { a * u_past(j) } + b * u_past(j + 1));
        }
        let rest = 1.0 / mu - whole as f64 * dt;
        if rest > 1e-12 * dt {
            // U(t − 1/μ), between two past samples (dt ≤ 1/μ).
            let end = self.u.at(k, self.steps(1.0 / mu));
            path += 0.5 * mu * rest * (g_at(mu * whole as f64 * dt) * u_past(whole) + g[n] * end);
        }
        // ∫ ĝ(1 − x) (β̂ − ρ̂ν)(x) dx and ∫ κ̂ η.
        let integrals = self
            .integrals
            .evaluate(&self.y, k, g, &self.theta_hat, &self.kappa_hat);
        Ok((self.rho_hat * path + integrals.beta - integrals.eta) / (self.rho_hat * (1.0 - c0)))
    }
}

impl<S: ControlKernelSource> OutputController for AdaptiveOutputFeedback<S> {
    fn name(&self) -> &str {
        "adaptive-output-feedback"
    }
    fn setup(&self) -> Option<&Setup> {
        Some(&self.setup)
    }
    fn control(&mut self, t: f64) -> Result<f64> {
        let k = (t / self.setup.dt).round() as usize;
        let u = self.law(k)?;
        if !u.is_finite() {
            return Err(Error::Diverged {
                time: t,
                what: format!("control U = {u}"),
            });
        }
        Ok(u)
    }
    fn observe(&mut self, t: f64, y_old: f64, y_new: f64, u: f64) -> Result<()> {
        if self.y.len() == 0 {
            self.y.push(y_old);
        }
        self.y.push(y_new);
        self.u.push(u);
        let k = self.y.len() - 1;
        self.adapt(k, y_new);
        let finite = self.rho_hat.is_finite()
            && self
                .theta_hat
                .iter()
                .chain(&self.kappa_hat)
                .all(|v| v.is_finite());
        if !finite {
            return Err(Error::Diverged {
                time: t + self.setup.dt,
                what: "the estimates ρ̂, θ̂, κ̂ are not finite".into(),
            });
        }
        Ok(())
    }
    fn canonical_estimate(&self) -> Option<CanonicalEstimate<'_>> {
        Some(CanonicalEstimate {
            rho: self.rho_hat,
            theta: &self.theta_hat,
            kappa: &self.kappa_hat,
            prediction_error: self.epsilon,
        })
    }
}
