//! The actuator between controller and plant: an input delay, a zero-order hold (or the
//! dynamic event trigger, [`TriggerConfig`]), a rate limit and a saturation, composed in that
//! order.
//!
//! ```text
//! v(t)   = U(t − δ)                                  delay line (U = 0 for t < 0)
//! h(t)   = v(t_j),  t_j = j H ≤ t < t_j + H           zero-order hold of period H
//! r_k    = s_{k−1} + clamp(h_k − s_{k−1}, −R dt, R dt)   rate limit |dU/dt| ≤ R (s_{−1} = 0)
//! s_k    = clamp(r_k, −U_max, U_max)                  saturation: what reaches the plant
//! ```
//!
//! The control is computed at the samples t_k = k dt and held over each step, so every stage
//! lives on the control grid. With δ = (d + f) dt, d whole and 0 ≤ f < 1, the delay line holds
//! the linear interpolation (1 − f) U_{k−d} + f U_{k−d−1} over [t_k, t_{k+1}) (exact when δ is
//! a multiple of dt). The hold samples the delayed signal at the multiples of H, which must be
//! a whole number of steps dt (H/dt within 10⁻⁹ of a whole number counts as one). The rate
//! limiter starts from rest (U = 0 before t = 0, as the delay line does) and limits the step
//! from what reached the plant at the previous sample, so a saturated actuator does not wind
//! up; the saturation, being 1-Lipschitz, keeps the rate bound. The two clamps commute on the
//! output (both clamp to intervals that meet, as |s_{k−1}| ≤ U_max), so what the counts of
//! [`ActuatorStats`] say is which bound stopped the output from following the command: the
//! saturation when |h_k| > U_max, the rate limit when the step to clamp(h_k, ±U_max) exceeds
//! R dt.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Settings of the actuator (`[actuator]`). `Default` is the ideal actuator: U acts at once,
/// at every step, unbounded.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActuatorConfig {
    /// Input delay δ ≥ 0 (time units): U computed at t acts at t + δ. Default 0.
    pub delay: f64,
    /// Period H of the zero-order hold: U updated at the multiples of H and held between; 0
    /// (the default) updates at every step dt, else H ≥ dt, a whole number of steps.
    pub hold: f64,
    /// Saturation U_max > 0: |U| ≤ U_max on what reaches the plant. Default none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub saturation: Option<f64>,
    /// Rate limit R > 0: |U_k − U_{k−1}| ≤ R dt on what reaches the plant. Default none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rate_limit: Option<f64>,
    /// When the held value is updated: periodically (every step, or at the multiples of
    /// `hold`; the default) or by the dynamic event trigger (`[actuator.trigger]`).
    #[serde(skip_serializing_if = "TriggerConfig::is_periodic")]
    pub trigger: TriggerConfig,
    /// Sensor delay δ_s ≥ 0 of the output-feedback controllers: the measurement y taken at t
    /// reaches the observer at t + δ_s ([`super::Measured::with_sensor_delay`]). Default 0.
    pub sensor_delay: f64,
}

impl ActuatorConfig {
    /// Whether U acts at once, unchanged, and the measurement arrives at once.
    pub fn is_ideal(&self) -> bool {
        *self == Self::default()
    }

    /// Whether U acts at once, unchanged (whatever the sensor delay).
    pub fn input_is_ideal(&self) -> bool {
        Self {
            sensor_delay: 0.0,
            ..*self
        }
        .is_ideal()
    }

    /// Validate: δ finite and ≥ 0, H finite and ≥ 0, U_max and R finite and > 0.
    pub fn check(&self) -> Result<Self> {
        let bad = |name: &str, value: f64, reason| Error::InvalidParameter {
            name: name.into(),
            value,
            reason,
        };
        if !(self.delay.is_finite() && self.delay >= 0.0) {
            return Err(bad(
                "delay",
                self.delay,
                "the input delay must be a finite number ≥ 0",
            ));
        }
        if !(self.sensor_delay.is_finite() && self.sensor_delay >= 0.0) {
            return Err(bad(
                "sensor_delay",
                self.sensor_delay,
                "the sensor delay must be a finite number ≥ 0",
            ));
        }
        if !(self.hold.is_finite() && self.hold >= 0.0) {
            return Err(bad(
                "hold",
                self.hold,
                "the hold period must be a finite number ≥ 0 (0: no hold)",
            ));
        }
        if self.trigger.kind == TriggerKind::Event && self.hold != 0.0 {
            return Err(bad(
                "hold",
                self.hold,
                "a hold and the event trigger exclude each other: the trigger decides when U is updated",
            ));
        }
        self.trigger.check()?;
        for (name, v) in [
            ("saturation", self.saturation),
            ("rate_limit", self.rate_limit),
        ] {
            if let Some(v) = v.filter(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(bad(name, v, "must be a finite number > 0"));
            }
        }
        Ok(*self)
    }

    /// The hold period in whole control steps: 1 without a hold. Fails when H < dt or H/dt is
    /// not a whole number (within 10⁻⁹ relative).
    pub fn hold_steps(&self, dt: f64) -> Result<usize> {
        if self.hold == 0.0 {
            return Ok(1);
        }
        let steps = self.hold / dt;
        let whole = steps.round();
        if steps < 1.0 - WHOLE || whole > 1e8 || (steps - whole).abs() > WHOLE * steps.max(1.0) {
            return Err(Error::InvalidParameter {
                name: "hold".into(),
                value: self.hold,
                reason: if steps < 1.0 - WHOLE {
                    "the hold period must be at least one control step dt"
                } else {
                    "the hold period must be a whole number of control steps dt (at most 10⁸)"
                },
            });
        }
        Ok(whole as usize)
    }
}

/// When the actuator's held value is updated.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TriggerKind {
    /// At every step, or at the multiples of the hold period.
    #[default]
    Periodic,
    /// When the dynamic trigger of [`TriggerConfig`] fires.
    Event,
}

impl TriggerKind {
    /// The name in files and flags.
    pub fn name(self) -> &'static str {
        match self {
            Self::Periodic => "periodic",
            Self::Event => "event",
        }
    }
}

impl std::str::FromStr for TriggerKind {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "periodic" => Ok(Self::Periodic),
            "event" => Ok(Self::Event),
            _ => Err(format!("unknown trigger {s:?}: periodic or event")),
        }
    }
}

/// The dynamic event trigger (`[actuator.trigger]`) of Espitia, Girard, Marchand & Prieur
/// (IEEE TAC 63(8), 2018, for 2×2 backstepping; after Girard, IEEE TAC 60(7), 2015), with the
/// deviation d(t) = U(t_j) − U(t) of the held value from the law's current one:
///
/// ```text
/// ṁ(t)    = −η m(t) + ρ d²(t) − β_ψ ‖ψ(·, t)‖² − β_φ ‖φ(·, t)‖²,   m(0) = m₀ < 0,
/// t_{j+1} = inf { t > t_j : θ d²(t) ≥ −m(t) }.
/// ```
///
/// The state's energy feeds the slack −m, the deviation spends it. On the control grid m is
/// advanced by the exponential Euler step over each dt from the values at its start, and the
/// condition is checked at every t_k (t_0 is always an event). Defaults tuned on the paper's
/// plant (docs/actuation.md#event-triggered-updates).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TriggerConfig {
    /// `periodic` (default) or `event`.
    pub kind: TriggerKind,
    /// θ > 0, the weight of d² in the condition. Default 1.
    pub theta: f64,
    /// η > 0, the decay rate of m. Default 1.
    pub eta: f64,
    /// ρ > 0, the weight of d² in ṁ. Default 1.
    pub rho: f64,
    /// β_ψ ≥ 0, the weight of ‖ψ‖² in ṁ. Default 0.001.
    pub beta_psi: f64,
    /// β_φ ≥ 0, the weight of ‖φ‖² in ṁ. Default 0.001.
    pub beta_phi: f64,
    /// m₀ < 0, the initial slack. Default −0.01.
    pub m0: f64,
}

impl Default for TriggerConfig {
    fn default() -> Self {
        Self {
            kind: TriggerKind::Periodic,
            theta: 1.0,
            eta: 1.0,
            rho: 1.0,
            beta_psi: 0.001,
            beta_phi: 0.001,
            m0: -0.01,
        }
    }
}

impl TriggerConfig {
    /// Whether this is the default periodic update (then the parameters are not read).
    pub fn is_periodic(&self) -> bool {
        *self == Self::default()
    }

    /// Validate: θ, η, ρ finite and > 0, β_ψ, β_φ finite and ≥ 0, m₀ finite and < 0.
    pub fn check(&self) -> Result<()> {
        let bad = |name: &str, value: f64, reason| Error::InvalidParameter {
            name: format!("trigger.{name}"),
            value,
            reason,
        };
        for (name, v) in [("theta", self.theta), ("eta", self.eta), ("rho", self.rho)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(name, v, "must be a finite number > 0"));
            }
        }
        for (name, v) in [("beta_psi", self.beta_psi), ("beta_phi", self.beta_phi)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(name, v, "must be a finite number ≥ 0"));
            }
        }
        if !(self.m0.is_finite() && self.m0 < 0.0) {
            return Err(bad("m0", self.m0, "must be a finite number < 0"));
        }
        Ok(())
    }
}

/// The state of the dynamic trigger between samples.
#[derive(Debug, Clone)]
struct EventTrigger {
    cfg: TriggerConfig,
    /// e^{−η dt} and (1 − e^{−η dt})/η.
    decay: f64,
    gain: f64,
    /// m(t_k).
    m: f64,
    /// ρ d² − β_ψ ‖ψ‖² − β_φ ‖φ‖² at the last sample.
    drive: f64,
}

impl EventTrigger {
    fn new(cfg: TriggerConfig, dt: f64) -> Self {
        let decay = (-cfg.eta * dt).exp();
        Self {
            cfg,
            decay,
            gain: -(-cfg.eta * dt).exp_m1() / cfg.eta,
            m: cfg.m0,
            drive: 0.0,
        }
    }

    /// Advance m to t_k (k > 0) and say whether the deviation d fires the trigger there.
    fn fires(&mut self, k: usize, d: f64) -> bool {
        if k == 0 {
            return true;
        }
        self.m = self.decay * self.m + self.gain * self.drive;
        self.cfg.theta * d * d >= -self.m
    }

    /// Record the values at t_k that drive m over [t_k, t_{k+1}): d after any update, and
    /// the squared norms ‖ψ‖², ‖φ‖².
    fn record(&mut self, d: f64, energy: [f64; 2]) {
        self.drive =
            self.cfg.rho * d * d - self.cfg.beta_psi * energy[0] - self.cfg.beta_phi * energy[1];
    }
}

/// Relative distance from a whole number of steps under which δ/dt or H/dt counts as whole.
const WHOLE: f64 = 1e-9;

/// The delay line U(t_k) ↦ U(t_k − δ) on the control grid of step dt.
#[derive(Debug, Clone)]
pub struct DelayLine {
    /// Whole steps d of δ.
    whole: usize,
    /// Fraction f of a step.
    fraction: f64,
    /// U_{k−d−1}, …, U_k (zeros before t = 0).
    past: VecDeque<f64>,
}

impl DelayLine {
    /// The line for delay δ ≥ 0 and step dt > 0.
    pub fn new(delay: f64, dt: f64) -> Result<Self> {
        ActuatorConfig {
            delay,
            ..ActuatorConfig::default()
        }
        .check()?;
        let steps = delay / dt;
        if !steps.is_finite() || steps > 1e8 {
            return Err(Error::InvalidParameter {
                name: "delay".into(),
                value: delay,
                reason: "more than 10⁸ control steps dt",
            });
        }
        let (mut whole, mut fraction) = (steps.floor(), steps - steps.floor());
        if fraction < WHOLE * steps.max(1.0) {
            fraction = 0.0;
        } else if 1.0 - fraction < WHOLE * steps.max(1.0) {
            (whole, fraction) = (whole + 1.0, 0.0);
        }
        let whole = whole as usize;
        Ok(Self {
            whole,
            fraction,
            past: std::iter::repeat_n(0.0, whole + 2).collect(),
        })
    }

    /// Push U(t_k) and return what acts over [t_k, t_{k+1}): U(t_k − δ).
    pub fn push(&mut self, u: f64) -> f64 {
        self.past.pop_front();
        self.past.push_back(u);
        let len = self.past.len();
        let now = self.past[len - 1 - self.whole];
        if self.fraction == 0.0 {
            now
        } else {
            (1.0 - self.fraction) * now + self.fraction * self.past[len - 2 - self.whole]
        }
    }
}

/// What the actuator did over a run: counts of control steps (samples t_k, k = 0..=steps).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ActuatorStats {
    /// Control steps seen.
    pub samples: usize,
    /// Steps where the command exceeded the saturation (|h_k| > U_max).
    pub saturated: usize,
    /// Steps where the rate limit cut the step to the bounded command
    /// (|clamp(h_k, ±U_max) − s_{k−1}| > R dt).
    pub rate_limited: usize,
    /// Updates of the held value (every step without a hold).
    pub events: usize,
    /// Shortest time between two updates (`None` with fewer than two).
    pub min_event_interval: Option<f64>,
}

impl ActuatorStats {
    /// `saturated / samples` (0 before the first sample).
    pub fn saturated_fraction(&self) -> f64 {
        fraction(self.saturated, self.samples)
    }

    /// `rate_limited / samples` (0 before the first sample).
    pub fn rate_limited_fraction(&self) -> f64 {
        fraction(self.rate_limited, self.samples)
    }
}

fn fraction(count: usize, of: usize) -> f64 {
    if of == 0 {
        0.0
    } else {
        count as f64 / of as f64
    }
}

/// The actuator of one run: [`ActuatorConfig`] on the control grid of step dt.
#[derive(Debug, Clone)]
pub struct Actuator {
    dt: f64,
    delay: Option<DelayLine>,
    /// Hold period in steps (1: every step).
    period: usize,
    held: f64,
    /// R dt.
    rate_step: Option<f64>,
    saturation: Option<f64>,
    /// What reached the plant at the previous sample (0 before t = 0).
    last: f64,
    /// The step of the last update.
    last_event: Option<usize>,
    /// The dynamic trigger, with `trigger = event`.
    trigger: Option<EventTrigger>,
    stats: ActuatorStats,
}

impl Actuator {
    /// The actuator of `cfg` (validated) for control step dt > 0.
    pub fn new(cfg: &ActuatorConfig, dt: f64) -> Result<Self> {
        let cfg = cfg.check()?;
        Ok(Self {
            dt,
            delay: (cfg.delay != 0.0)
                .then(|| DelayLine::new(cfg.delay, dt))
                .transpose()?,
            period: cfg.hold_steps(dt)?,
            held: 0.0,
            rate_step: cfg.rate_limit.map(|r| r * dt),
            saturation: cfg.saturation,
            last: 0.0,
            last_event: None,
            trigger: (cfg.trigger.kind == TriggerKind::Event)
                .then(|| EventTrigger::new(cfg.trigger, dt)),
            stats: ActuatorStats::default(),
        })
    }

    /// Whether [`Actuator::push_with`] reads the state's energy (the event trigger does).
    pub fn reads_energy(&self) -> bool {
        self.trigger.is_some()
    }

    /// Push U(t_k), k = 0, 1, … in order, and return what acts on the plant over
    /// [t_k, t_{k+1}); `event` is set when the held value was updated at t_k.
    pub fn push(&mut self, k: usize, u: f64) -> (f64, bool) {
        self.push_with(k, u, [0.0; 2])
    }

    /// [`Actuator::push`] with the state's energy [‖ψ‖², ‖φ‖²] at t_k, which the event trigger
    /// reads ([`Actuator::reads_energy`]).
    pub fn push_with(&mut self, k: usize, u: f64, energy: [f64; 2]) -> (f64, bool) {
        let v = self.delay.as_mut().map_or(u, |line| line.push(u));
        let event = match self.trigger.as_mut() {
            Some(trigger) => trigger.fires(k, self.held - v),
            None => k.is_multiple_of(self.period),
        };
        if event {
            self.held = v;
            self.stats.events += 1;
            if let Some(prev) = self.last_event {
                let gap = (k - prev) as f64 * self.dt;
                let min = self.stats.min_event_interval.get_or_insert(gap);
                *min = min.min(gap);
            }
            self.last_event = Some(k);
        }
        if let Some(trigger) = self.trigger.as_mut() {
            trigger.record(self.held - v, energy);
        }
        // Saturation, then the step from the last output: the same output as the rate limit
        // first (both clamp to intervals that meet, since |s_{k−1}| ≤ U_max), and the
        // counts say which bound stopped the output from following the command.
        let mut s = self.held;
        if let Some(max) = self.saturation {
            if s.abs() > max {
                s = max.copysign(s);
                self.stats.saturated += 1;
            }
        }
        if let Some(step) = self.rate_step {
            let change = s - self.last;
            if change.abs() > step {
                s = self.last + step.copysign(change);
                self.stats.rate_limited += 1;
            }
        }
        self.stats.samples += 1;
        self.last = s;
        (s, event)
    }

    /// What the actuator did so far.
    pub fn stats(&self) -> ActuatorStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn whole_delays_shift_and_fractions_interpolate() {
        let mut line = DelayLine::new(0.5, 0.25).unwrap();
        let out: Vec<f64> = [1.0, 2.0, 3.0, 4.0].map(|u| line.push(u)).to_vec();
        assert_eq!(out, [0.0, 0.0, 1.0, 2.0]);
        let mut line = DelayLine::new(0.375, 0.25).unwrap();
        let out: Vec<f64> = [1.0, 2.0, 3.0, 4.0].map(|u| line.push(u)).to_vec();
        // U(t_k − 1.5 dt) between U_{k−1} and U_{k−2}.
        assert_eq!(out, [0.0, 0.5, 1.5, 2.5]);
        let mut line = DelayLine::new(0.0, 0.01).unwrap();
        assert_eq!(line.push(7.0), 7.0);
    }

    #[test]
    fn negative_and_non_finite_settings_are_refused() {
        for d in [-0.1, f64::NAN, f64::INFINITY] {
            assert!(DelayLine::new(d, 0.01).is_err());
            let cfg = ActuatorConfig::default();
            assert!(ActuatorConfig { delay: d, ..cfg }.check().is_err());
            assert!(ActuatorConfig { hold: d, ..cfg }.check().is_err());
            assert!(ActuatorConfig {
                saturation: Some(d),
                ..cfg
            }
            .check()
            .is_err());
            assert!(ActuatorConfig {
                rate_limit: Some(d),
                ..cfg
            }
            .check()
            .is_err());
        }
        let zero = ActuatorConfig {
            saturation: Some(0.0),
            ..ActuatorConfig::default()
        };
        assert!(zero.check().is_err());
    }

    #[test]
    fn hold_is_a_whole_number_of_steps_at_least_one() {
        let at = |hold: f64| ActuatorConfig {
            hold,
            ..ActuatorConfig::default()
        };
        assert_eq!(at(0.0).hold_steps(0.005).unwrap(), 1);
        assert_eq!(at(0.005).hold_steps(0.005).unwrap(), 1);
        assert_eq!(at(0.04).hold_steps(0.005).unwrap(), 8);
        assert_eq!(at(0.1).hold_steps(0.01).unwrap(), 10);
        let e = at(0.004).hold_steps(0.005).unwrap_err().to_string();
        assert!(e.contains("at least one control step"), "{e}");
        let e = at(0.0075).hold_steps(0.005).unwrap_err().to_string();
        assert!(e.contains("whole number of control steps"), "{e}");
    }

    #[test]
    fn hold_rate_limit_and_saturation_compose_in_order() {
        let cfg = ActuatorConfig {
            hold: 0.2,
            rate_limit: Some(10.0),
            saturation: Some(1.5),
            ..ActuatorConfig::default()
        };
        // dt = 0.1: the hold keeps every other value; R dt = 1; |U| ≤ 1.5.
        let mut a = Actuator::new(&cfg, 0.1).unwrap();
        let u = [3.0, 9.0, -2.0, 9.0, 0.5, 9.0];
        let out: Vec<(f64, bool)> = u.iter().enumerate().map(|(k, &u)| a.push(k, u)).collect();
        // held: 3 3 −2 −2 0.5 0.5, saturated 1.5 1.5 −1.5 −1.5 0.5 0.5, steps of at most 1
        // from 0: 1 1.5 0.5 −0.5 0.5 0.5.
        let s: Vec<f64> = out.iter().map(|o| o.0).collect();
        assert_eq!(s, [1.0, 1.5, 0.5, -0.5, 0.5, 0.5]);
        let events: Vec<bool> = out.iter().map(|o| o.1).collect();
        assert_eq!(events, [true, false, true, false, true, false]);
        let st = a.stats();
        assert_eq!((st.samples, st.events), (6, 3));
        assert_eq!((st.rate_limited, st.saturated), (3, 4));
        assert_eq!(st.min_event_interval, Some(2.0 * 0.1));
    }

    #[test]
    fn bad_trigger_parameters_and_a_hold_beside_the_trigger_are_refused() {
        let event = TriggerConfig {
            kind: TriggerKind::Event,
            ..TriggerConfig::default()
        };
        let cfg = ActuatorConfig {
            trigger: event,
            ..ActuatorConfig::default()
        };
        assert!(cfg.check().is_ok());
        let e = ActuatorConfig { hold: 0.02, ..cfg }.check().unwrap_err();
        assert!(e.to_string().contains("exclude each other"), "{e}");
        for bad in [
            TriggerConfig {
                theta: 0.0,
                ..event
            },
            TriggerConfig {
                eta: f64::NAN,
                ..event
            },
            TriggerConfig {
                beta_psi: -1.0,
                ..event
            },
            TriggerConfig { m0: 0.0, ..event },
        ] {
            let e = ActuatorConfig {
                trigger: bad,
                ..cfg
            }
            .check()
            .unwrap_err();
            assert!(e.to_string().contains("trigger."), "{e}");
        }
    }

    #[test]
    fn the_trigger_fires_at_the_first_step_and_when_the_deviation_exhausts_the_slack() {
        let cfg = ActuatorConfig {
            trigger: TriggerConfig {
                kind: TriggerKind::Event,
                beta_psi: 0.0,
                beta_phi: 0.0,
                ..TriggerConfig::default()
            },
            ..ActuatorConfig::default()
        };
        // dt = 0.1, m₀ = −0.01, η = ρ = θ = 1: no energy feeds the slack, which decays as
        // e^{−0.1 k} m₀; a deviation of 0.05 (d² = 0.0025) fires once −m ≤ 0.0025 + what ρ d²
        // spends.
        let mut a = Actuator::new(&cfg, 0.1).unwrap();
        let mut fired = Vec::new();
        for k in 0..40 {
            let u = if k < 1 { 1.0 } else { 1.05 };
            if a.push_with(k, u, [0.0; 2]).1 {
                fired.push(k);
            }
        }
        assert_eq!(fired[0], 0);
        assert!(fired.len() >= 2 && fired[1] > 1, "{fired:?}");
        // −m(t_k) = 0.01 e^{−0.1k} − spent ≤ 0.0025 at the firing step, > 0.0025 before.
        let (decay, gain) = ((-0.1f64).exp(), -(-0.1f64).exp_m1());
        let mut m = -0.01;
        let mut k_fire = 0;
        for k in 1..40 {
            // Over [t_0, t_1] the deviation was 0 (the update at t_0).
            let drive = if k == 1 { 0.0 } else { 0.0025 };
            m = decay * m + gain * drive;
            if 0.0025 >= -m {
                k_fire = k;
                break;
            }
        }
        assert_eq!(fired[1], k_fire);
    }

    #[test]
    fn the_ideal_actuator_passes_u_unchanged_at_every_step() {
        let mut a = Actuator::new(&ActuatorConfig::default(), 0.01).unwrap();
        for (k, u) in [1.25, -3.0, 1e6].into_iter().enumerate() {
            assert_eq!(a.push(k, u), (u, true));
        }
        let st = a.stats();
        assert_eq!((st.events, st.saturated, st.rate_limited), (3, 0, 0));
        assert_eq!(st.min_event_interval, Some(0.01));
    }
}
