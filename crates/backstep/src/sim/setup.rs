//! What a controller and the closed loop must agree on.

use crate::error::{positive, Error, Result};
use crate::grid::check_n;
use std::sync::Arc;

use crate::plant::general::is_unit_shapes;
use crate::plant::{CheckedPlant, KnownPlant, PlantGrid};
use crate::transport::Scheme;

/// The known plant (λ, μ, q), grid, control step and transport scheme of a closed loop.
///
/// Controllers are built from the [`Setup`] of the loop that runs them
/// ([`crate::sim::ClosedLoop::setup`]); the loop refuses a controller built for another one.
/// The true couplings m are not part of it: the adaptive controller never sees them.
#[derive(Debug, Clone, PartialEq)]
pub struct Setup {
    /// λ, μ, q; for a plant whose speeds or coupling shapes vary in x, their values at x = 0
    /// (what the boundary condition β(x, 0) = qλ(0)/μ(0) α(x, 0) reads), the whole known plant
    /// being in `profile`.
    pub plant: KnownPlant,
    /// The known plant on the grid (λ(x), μ(x), q, shapes g_i(x), travel times) when its
    /// speeds or shapes vary in x; `None` for constant speeds and unit shapes.
    pub profile: Option<Arc<PlantGrid>>,
    /// Intervals of the grid, 2 ≤ N ≤ [`crate::grid::MAX_N`].
    pub n: usize,
    /// Control (and sampling) step, > 0.
    pub dt: f64,
    /// Transport scheme of the plant and of the filters.
    pub scheme: Scheme,
}

impl Setup {
    /// A setup for constant speeds λ, μ and unit shapes.
    pub fn constant(plant: KnownPlant, n: usize, dt: f64, scheme: Scheme) -> Self {
        Self {
            plant,
            profile: None,
            n,
            dt,
            scheme,
        }
    }

    /// The setup of a loop on `plant` (the one place that picks the constant-coefficient
    /// path): constant when λ, μ are numbers and every shape is 1, else the known plant
    /// sampled on N intervals. Validates the grid.
    pub fn for_plant(plant: &CheckedPlant, n: usize, dt: f64, scheme: Scheme) -> Result<Self> {
        let f = plant.fns();
        match (
            f.lambda.constant(),
            f.mu.constant(),
            is_unit_shapes(&plant.plant().g),
        ) {
            (Some(lambda), Some(mu), true) => {
                Setup::constant(KnownPlant::new(lambda, mu, f.q)?, n, dt, scheme).check()
            }
            _ => Setup::general(PlantGrid::known(f, n)?, dt, scheme),
        }
    }

    /// A setup for a known plant sampled on its grid (N = `profile.n`).
    pub fn general(profile: PlantGrid, dt: f64, scheme: Scheme) -> Result<Self> {
        let plant = KnownPlant::new(profile.lambda[0], profile.mu[0], profile.q)?;
        Self {
            plant,
            n: profile.n,
            profile: Some(Arc::new(profile)),
            dt,
            scheme,
        }
        .check()
    }

    /// Validate every field, and that `plant` and `profile` describe one plant on one grid.
    pub fn check(&self) -> Result<Self> {
        self.plant.check()?;
        check_n(self.n)?;
        positive("dt", self.dt)?;
        if let Some(p) = &self.profile {
            let at_zero = KnownPlant {
                lambda: p.lambda[0],
                mu: p.mu[0],
                q: p.q,
            };
            if p.n != self.n || at_zero != self.plant {
                return Err(Error::SetupMismatch {
                    what: "profile",
                    controller: format!("N = {}, {at_zero:?} at x = 0", p.n),
                    closed_loop: format!("N = {}, {:?}", self.n, self.plant),
                });
            }
        }
        Ok(self.clone())
    }

    /// Fail with [`Error::SetupMismatch`] unless `other` (a controller's) equals `self` (the
    /// loop's).
    pub fn ensure_same(&self, other: &Setup) -> Result<()> {
        let mismatch = |what, c: String, l: String| {
            Err(Error::SetupMismatch {
                what,
                controller: c,
                closed_loop: l,
            })
        };
        if other.plant != self.plant {
            return mismatch(
                "plant",
                format!("{:?}", other.plant),
                format!("{:?}", self.plant),
            );
        }
        if other.profile != self.profile {
            return mismatch(
                "plant",
                "another profile λ(x), μ(x), g(x)".into(),
                "this loop's profile".into(),
            );
        }
        if other.n != self.n {
            return mismatch("n", other.n.to_string(), self.n.to_string());
        }
        if other.dt != self.dt {
            return mismatch("dt", other.dt.to_string(), self.dt.to_string());
        }
        if other.scheme != self.scheme {
            return mismatch(
                "scheme",
                format!("{:?}", other.scheme),
                format!("{:?}", self.scheme),
            );
        }
        Ok(())
    }
}
