//! # backstep — backstepping boundary control of 2×2 linear hyperbolic PDEs
//!
//! ```text
//! ψ_t + λ ψ_x = m1 ψ + m2 φ,   ψ(0,t) = q φ(0,t)
//! φ_t − μ φ_x = m3 ψ + m4 φ,   φ(1,t) = U(t)
//! ```
//!
//! Modules, in the order a reader meets them:
//!
//! * [`plant`] — [`PlantParams`] (λ, μ, q, m), its known part [`KnownPlant`] (λ, μ, q) and
//!   the prior bounds [`ParamBounds`], validated; [`VaryingPlant`] with coefficients that vary
//!   in x (numbers or expressions of x), sampled on a grid as [`VaryingGrid`].
//! * [`grid`] — the uniform line and kernel-triangle grids, trapezoidal quadrature.
//! * [`kernel`] — the Goursat solver for α, β (marching, O(N²)), its counterpart for
//!   coefficients that vary in x ([`VaryingSolver`]), inverse kernels, closed forms, and the
//!   observer gains p1, p2 ([`ObserverSolver`], the same marches on a dual plant).
//! * [`transport`] — time stepping of transport equations (characteristic shift, upwind), with
//!   constant speeds or speeds that vary in x.
//! * [`control`] — the [`GainSource`] seam, its [`Timed`] wrapper and the backstepping law
//!   U = ∫α ψ + ∫β φ.
//! * [`adaptive`] — swapping filters and projected gradient update laws for m̂.
//! * [`io`] — atomic file output (temporary file + rename), shared by every crate.
//! * [`sim`] — the closed loop ([`ClosedLoop`]), the [`Setup`] controllers are built for, and
//!   the records; the boundary observer and the output-feedback controller.
//! * [`nonlinear`] — nonlinear plants: a finite-volume solver for 2×2 balance laws, the ARZ
//!   traffic model and the Saint-Venant channel with their linearisations, and the
//!   [`nonlinear::NonlinearPlant`] a closed loop runs on through its Riemann variables.
//!
//! ## The paper's adaptive run
//!
//! ```
//! use backstep::adaptive::{AdaptiveConfig, AdaptiveController};
//! use backstep::{ClosedLoop, NumericalGains, SimConfig};
//!
//! // λ = μ = q = 1, m = (0.4, 0.6, 1, 0.8), N = 50, dt = 0.005, T = 10.
//! let sim = ClosedLoop::new(SimConfig::default())?;
//! let gains = NumericalGains::new(&sim.setup().plant, sim.setup().n)?;
//! let mut controller = AdaptiveController::new(sim.setup(), AdaptiveConfig::default(), gains)?;
//! let trajectory = sim.run(&mut controller)?;
//! println!("‖ψ‖ + ‖φ‖ at T: {:.2e}", trajectory.norm.last().unwrap());
//! # assert!(*trajectory.norm.last().unwrap() < 1e-4);
//! # Ok::<(), backstep::Error>(())
//! ```

pub mod adaptive;
pub mod control;
pub mod error;
pub mod grid;
pub mod io;
pub mod kernel;
pub mod margin;
pub mod nonlinear;
pub mod plant;
pub mod sim;
mod simd;
pub mod transport;

pub use control::{
    backstepping_u, backstepping_u_reflected, At, GainSource, KernelClock, NumericalGains,
    PlantGainSource, PlantGains, Timed, VaryingGains,
};
pub use error::{Error, Result};
pub use kernel::{
    solve_gains, solve_kernels, Gains, KernelSolver, Kernels, ObserverSolver, Sensor, VaryingSolver,
};
pub use plant::{
    Coefficient, KnownPlant, ParamBounds, PlantParams, Theta, VaryingGrid, VaryingPlant,
};
pub use sim::{ClosedLoop, Setup, SimConfig};
