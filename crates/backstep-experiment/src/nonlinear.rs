//! The `[model]` table: the nonlinear PDE behind an experiment, whose linearisation is the
//! experiment's plant, and the nonlinear plant a `--plant nonlinear` run closes the loop on.
//!
//! ```toml
//! [model]
//! kind = "arz"                # or "saint-venant"
//! cells = 200                 # finite volumes
//! actuation = "continuous"    # or "sample-and-hold"
//! amplitude = 0.1             # initial ρ*(1 + a sin(kπx/L)) (or H*(1 + a sin(kπx/L)))
//! wavenumber = 3.0            # k
//! [model.arz]                 # backstep::nonlinear::Arz (SI units)
//! tau = 60.0
//! ```

use anyhow::{bail, Result};
use backstep::kernel::Sensor;
use backstep::nonlinear::{Actuation, Arz, Model, NonlinearPlant, NonlinearRecord, SaintVenant};
use backstep::sim::{
    ClosedLoop, Controller, ExactBackstepping, Measured, OutputFeedback, PlantState, Stepper,
};

use crate::Experiment;
use backstep::VaryingPlant;
use serde::{Deserialize, Serialize};

/// Which nonlinear PDE.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelKind {
    /// Aw–Rascle–Zhang freeway traffic.
    #[default]
    Arz,
    /// The Saint-Venant equations of an open channel.
    SaintVenant,
}

impl ModelKind {
    /// The name in files.
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Arz => "arz",
            ModelKind::SaintVenant => "saint-venant",
        }
    }
}

/// Largest number of finite volumes.
pub const MAX_CELLS: usize = 100_000;

/// Largest number of cell updates of one run (about 0.2 µs each on one core).
pub const MAX_CELL_UPDATES: f64 = 1e10;

/// The `[model]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelConfig {
    /// The PDE. Default `arz`.
    pub kind: ModelKind,
    /// Finite volumes on [0, L], 4..=100000. Default 200.
    pub cells: usize,
    /// How U reaches the outlet (the open loop always holds the equilibrium value). Default
    /// `continuous`.
    pub actuation: Actuation,
    /// Relative amplitude a of the initial wave. Default 0.1 (the traffic benchmark's 10 %).
    pub amplitude: f64,
    /// Its wavenumber k in sin(kπx/L). Default 3.
    pub wavenumber: f64,
    /// The road of `kind = "arz"`.
    pub arz: Arz,
    /// The channel of `kind = "saint-venant"`.
    pub saint_venant: SaintVenant,
    /// The channel's width b (m), for discharges in m³/s (the model is per unit width).
    /// Default 5.
    pub width: f64,
}

impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            kind: ModelKind::Arz,
            cells: 200,
            actuation: Actuation::Continuous,
            amplitude: 0.1,
            wavenumber: 3.0,
            arz: Arz::default(),
            saint_venant: SaintVenant::default(),
            width: 5.0,
        }
    }
}

/// A physical quantity as the outputs show it: its name, unit and the factor from SI.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quantity {
    /// Name, e.g. `density`.
    pub name: &'static str,
    /// Symbol, e.g. `ρ`.
    pub symbol: &'static str,
    /// Unit, e.g. `veh/km`.
    pub unit: &'static str,
    /// Multiplies the SI value.
    pub factor: f64,
}

impl Quantity {
    /// The column name in CSV files: `density_veh_per_km`, `discharge_m3_per_s`.
    pub fn column(&self) -> String {
        let unit = self.unit.replace('/', "_per_").replace('³', "3");
        format!("{}_{unit}", self.name)
    }
}

impl ModelConfig {
    /// Validate the table.
    pub fn check(&self) -> Result<()> {
        if !(4..=MAX_CELLS).contains(&self.cells) {
            bail!("[model] cells = {} must lie in 4..={MAX_CELLS}", self.cells);
        }
        if !(self.amplitude.is_finite() && self.amplitude.abs() < 1.0) {
            bail!(
                "[model] amplitude = {} must be finite with |a| < 1 (a relative perturbation)",
                self.amplitude
            );
        }
        // Eight cells per wavelength 2L/k of sin(kπx/L) at least: |k| ≤ cells/4.
        let k_max = self.cells as f64 / 4.0;
        if !(self.wavenumber.is_finite() && self.wavenumber.abs() <= k_max) {
            bail!(
                "[model] wavenumber = {} must be finite with |k| ≤ cells/4 = {k_max} (eight cells per wavelength of sin(kπx/L)): use a smaller k or more cells",
                self.wavenumber
            );
        }
        if !(self.width.is_finite() && self.width > 0.0) {
            bail!("[model] width = {} must be positive", self.width);
        }
        match self.kind {
            ModelKind::Arz => {
                let road = self.arz.check()?;
                let top = road.rho_star * (1.0 + self.amplitude.abs());
                if top >= road.rho_m {
                    bail!(
                        "[model] amplitude = {} puts the initial density at {top} veh/m, at or above the jam density rho_m = {}: |a| < {:.4}",
                        self.amplitude,
                        road.rho_m,
                        road.rho_m / road.rho_star - 1.0
                    );
                }
            }
            ModelKind::SaintVenant => {
                self.saint_venant.check()?;
            }
        }
        Ok(())
    }

    /// The model of `kind`.
    fn model(&self) -> &dyn Model {
        match self.kind {
            ModelKind::Arz => &self.arz,
            ModelKind::SaintVenant => &self.saint_venant,
        }
    }

    /// Refuse a run whose finite volumes would take hours: about cells² · T · s_max / (CFL · L)
    /// cell updates, s_max the equilibrium's fastest wave.
    pub fn check_work(&self, t_final: f64) -> Result<()> {
        let x = (0..=8).map(|k| self.length() * k as f64 / 8.0);
        let model = self.model();
        let s_max = x
            .map(|x| model.eigenvalues(model.equilibrium(x)))
            .fold(0.0_f64, |m, e| m.max(e[0].abs()).max(e[1].abs()));
        let cells = self.cells as f64;
        let updates = cells * cells * t_final * s_max / (backstep::nonlinear::CFL * self.length());
        if updates > MAX_CELL_UPDATES {
            bail!(
                "[model] cells = {} over t_final = {t_final} needs about {updates:.1e} finite-volume cell updates (limit {MAX_CELL_UPDATES:.0e}, about 30 minutes here): use fewer cells or a shorter run",
                self.cells
            );
        }
        Ok(())
    }

    /// The linear plant in Riemann variables (λ, μ, q, m1..m4 on ξ = x/L).
    pub fn linearization(&self) -> Result<VaryingPlant> {
        self.check()?;
        Ok(self.model().linearization()?)
    }

    /// The proximal reflection ρ that holding the outlet's physical value implies for the
    /// linearisation (φ(L) = ρ ψ(L) at a held value, [`Model::implied_reflection`]): the ρ
    /// an actuator meets that holds or delays the physical value (docs/actuation.md).
    pub fn implied_reflection(&self) -> Result<f64> {
        self.check()?;
        Ok(self.model().implied_reflection()?)
    }

    /// The length L of the model (m).
    pub fn length(&self) -> f64 {
        self.model().length()
    }

    /// What the boundary sensor measures, in the model's terms.
    pub fn sensor(&self, sensor: Sensor) -> &'static str {
        match (self.kind, sensor) {
            (ModelKind::Arz, Sensor::AntiCollocated) => {
                "a loop detector at the inlet: the speed v(0, t), y = (v − v*)/v*"
            }
            (ModelKind::Arz, Sensor::Collocated) => {
                "a detector at the outlet: speed and density, y = (v + p(ρ) − v_m)/v* at x = L"
            }
            (ModelKind::SaintVenant, Sensor::AntiCollocated) => {
                "depth and velocity gauges at the inflow: y = (R₋ − R₋*)/V*(0) at x = 0, R₋ = V − 2√(gH)"
            }
            (ModelKind::SaintVenant, Sensor::Collocated) => {
                "depth and velocity gauges at the gate: y = (R₊ − R₊*)/V*(0) at x = L, R₊ = V + 2√(gH)"
            }
        }
    }

    /// The equilibrium's physical fields at x (SI).
    pub fn equilibrium_fields(&self, x: f64) -> [f64; 2] {
        let model = self.model();
        model.physical(model.equilibrium(x))
    }

    /// The two physical fields and the actuation, as the outputs show them.
    pub fn quantities(&self) -> [Quantity; 3] {
        match self.kind {
            ModelKind::Arz => [
                Quantity {
                    name: "density",
                    symbol: "ρ",
                    unit: "veh/km",
                    factor: 1000.0,
                },
                Quantity {
                    name: "speed",
                    symbol: "v",
                    unit: "km/h",
                    factor: 3.6,
                },
                Quantity {
                    name: "outlet_flow",
                    symbol: "q(L)",
                    unit: "veh/h",
                    factor: 3600.0,
                },
            ],
            ModelKind::SaintVenant => [
                Quantity {
                    name: "depth",
                    symbol: "H",
                    unit: "m",
                    factor: 1.0,
                },
                Quantity {
                    name: "discharge",
                    symbol: "Q",
                    unit: "m³/s",
                    factor: self.width,
                },
                Quantity {
                    name: "gate_discharge",
                    symbol: "Q(L)",
                    unit: "m³/s",
                    factor: self.width,
                },
            ],
        }
    }

    /// The nonlinear plant for N intervals and the control step dt, from the initial wave;
    /// `open_loop` holds the actuation at equilibrium. Fields are kept every `field_every`-th
    /// sample.
    pub fn plant(
        &self,
        n: usize,
        dt: f64,
        open_loop: bool,
        field_every: usize,
    ) -> Result<Physical> {
        self.check()?;
        if self.actuation == Actuation::Equilibrium && !open_loop {
            bail!("[model] actuation = \"equilibrium\" is the open loop: run --controller open-loop instead");
        }
        let actuation = if open_loop {
            Actuation::Equilibrium
        } else {
            self.actuation
        };
        // The initial wave: the density (or depth) ρ*(1 + a sin(kπx/L)) at the equilibrium flow.
        let (a, k) = (self.amplitude, self.wavenumber);
        fn plant<M: Model + Copy>(
            model: M,
            (a, k): (f64, f64),
            cells: usize,
            (n, dt): (usize, f64),
            actuation: Actuation,
            field_every: usize,
        ) -> Result<NonlinearPlant<M>> {
            let l = model.length();
            let initial =
                move |x: f64| model.perturbed(x, a * (k * std::f64::consts::PI * x / l).sin());
            Ok(NonlinearPlant::new(
                model,
                cells,
                n,
                dt,
                initial,
                actuation,
                field_every,
            )?)
        }
        let grid = (n, dt);
        Ok(match self.kind {
            ModelKind::Arz => Physical::Arz(plant(
                self.arz,
                (a, k),
                self.cells,
                grid,
                actuation,
                field_every,
            )?),
            ModelKind::SaintVenant => Physical::Channel(plant(
                self.saint_venant,
                (a, k),
                self.cells,
                grid,
                actuation,
                field_every,
            )?),
        })
    }
}

/// A nonlinear plant of either kind.
#[derive(Debug)]
pub enum Physical {
    /// A road.
    Arz(NonlinearPlant<Arz>),
    /// A channel.
    Channel(NonlinearPlant<SaintVenant>),
}

/// `$body` with `$p` bound to the plant of either kind.
macro_rules! each {
    ($self:expr, $p:ident => $body:expr) => {
        match $self {
            Physical::Arz($p) => $body,
            Physical::Channel($p) => $body,
        }
    };
}

impl Physical {
    /// The plant as the loop advances it.
    pub fn stepper(&mut self) -> &mut dyn Stepper {
        each!(self, p => p)
    }

    /// Its state in Riemann variables on the loop's grid.
    pub fn state(&self) -> Result<PlantState> {
        Ok(each!(self, p => p.state())?)
    }

    /// The cell centres (m).
    pub fn x(&self) -> Vec<f64> {
        let (dx, cells) = each!(self, p => (p.solver().dx(), p.solver().cells()));
        (0..cells).map(|i| (i as f64 + 0.5) * dx).collect()
    }

    /// The records of the run.
    pub fn into_records(self) -> NonlinearRecord {
        each!(self, p => p.into_records())
    }

    /// The physical fields at x_k = kL/N (SI).
    pub fn physical_on_nodes(&self) -> Result<[Vec<f64>; 2]> {
        Ok(each!(self, p => p.physical_on_nodes())?)
    }

    /// The relative deviation from equilibrium.
    pub fn deviation(&self) -> f64 {
        each!(self, p => p.deviation())
    }

    /// The physical value at x = L for φ(L) = `u`.
    pub fn actuation_for(&self, u: f64) -> f64 {
        each!(self, p => p.actuation_for(u))
    }

    /// The physical value at x = L at equilibrium.
    pub fn outflow(&self) -> f64 {
        each!(self, p => p.model().outflow())
    }

    /// φ(L) of the physical value `value` at x = L.
    pub fn phi_of(&self, value: f64) -> Result<f64> {
        Ok(each!(self, p => p.phi_of(value))?)
    }

    /// Hold `value` at x = L over the next steps.
    pub fn hold(&mut self, value: f64) {
        each!(self, p => p.hold(value))
    }
}

/// A nonlinear plant stepped by an outside agent (a Gymnasium environment), one control step
/// at a time with the physical value at x = L it chooses, beside the baselines that would act
/// on it: the equilibrium value (open loop), backstepping with the state, and backstepping
/// on the estimate of an observer fed by the boundary sensor of `[observer]`.
pub struct Episode {
    plant: Physical,
    state: PlantState,
    exact: ExactBackstepping,
    output: Measured<OutputFeedback>,
    /// The output-feedback controller's U at the current time.
    u_output: f64,
    t: f64,
    dt: f64,
}

impl Episode {
    /// The episode of `exp` (which must have a `[model]`), from its initial wave.
    pub fn new(exp: &Experiment) -> Result<Self> {
        let Some(model) = &exp.model else {
            bail!("an episode runs the PDE of a [model] table, and this experiment has none");
        };
        exp.check()?;
        let sim = ClosedLoop::new(exp.sim.clone())?;
        let setup = sim.setup();
        let exact = ExactBackstepping::new(setup, setup.actual_gains(sim.plant())?)?;
        let mut output = OutputFeedback::new(
            setup,
            &exp.sim.plant,
            setup.actual_gains(sim.plant())?,
            &exp.observer,
        )?;
        let plant = model.plant(exp.sim.n, exp.sim.dt, false, usize::MAX)?;
        let state = plant.state()?;
        let u_output = output.control(0.0, &state)?;
        Ok(Self {
            plant,
            state,
            exact,
            output,
            u_output,
            t: 0.0,
            dt: exp.sim.dt,
        })
    }

    /// The time reached.
    pub fn time(&self) -> f64 {
        self.t
    }

    /// The equilibrium value at x = L (the open loop's action).
    pub fn open_loop_value(&self) -> f64 {
        self.plant.outflow()
    }

    /// The value at x = L of backstepping on the state.
    pub fn backstepping_value(&mut self) -> Result<f64> {
        let u = self.exact.control(self.t, &self.state)?;
        Ok(self.plant.actuation_for(u))
    }

    /// The value at x = L of backstepping on the observer's estimate.
    pub fn output_feedback_value(&self) -> f64 {
        self.plant.actuation_for(self.u_output)
    }

    /// Hold `value` at x = L for one control step; the observer sees the boundary sensor and
    /// the φ(L) that `value` gives.
    pub fn step(&mut self, value: f64) -> Result<()> {
        if !value.is_finite() {
            bail!("the action {value} is not finite");
        }
        let u = self.plant.phi_of(value)?;
        self.plant.hold(value);
        let old = self.state.clone();
        self.plant.stepper().advance(&mut self.state, u)?;
        self.output.observe(self.t, &old, &self.state, u)?;
        self.t += self.dt;
        self.u_output = self.output.control(self.t, &self.state)?;
        Ok(())
    }

    /// The physical fields at x_k = kL/N (SI).
    pub fn fields(&self) -> Result<[Vec<f64>; 2]> {
        self.plant.physical_on_nodes()
    }

    /// The relative deviation from equilibrium.
    pub fn deviation(&self) -> f64 {
        self.plant.deviation()
    }
}

/// Which plant a run closes the loop on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum PlantKind {
    /// The linear 2×2 plant of `[sim.plant]` (or the linearisation of `[model]`).
    #[default]
    Linear,
    /// The nonlinear PDE of `[model]`, solved by finite volumes.
    Nonlinear,
}

impl PlantKind {
    /// The name in flags, keywords and summaries.
    pub fn name(self) -> &'static str {
        match self {
            PlantKind::Linear => "linear",
            PlantKind::Nonlinear => "nonlinear",
        }
    }

    /// Parse `linear` or `nonlinear`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "linear" => Ok(PlantKind::Linear),
            "nonlinear" => Ok(PlantKind::Nonlinear),
            _ => bail!("plant must be \"linear\" or \"nonlinear\", got {s:?}"),
        }
    }
}
