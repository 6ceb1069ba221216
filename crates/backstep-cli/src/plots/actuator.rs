//! The actuator's figures: `actuator` (the computed U, what reached the plant, the updates of
//! the held value) and `growth` (‖ψ‖ + ‖φ‖ on a log scale with the fitted line of
//! `growth_rate`), written for runs with a non-ideal actuator or a reflecting plant.

use std::path::Path;

use anyhow::Result;
use backstep::sim::Trajectory;
use backstep_experiment::Experiment;

use super::simulate::series;
use super::{line_plot, Dash, LinePlot, Series};

/// Write `actuator` (when the actuator is not ideal) and `growth` (when, besides, the run has
/// a fitted growth rate, or the plant reflects); `done` is called with each figure's name.
pub fn write_actuator_plots(
    dir: &Path,
    exp: &Experiment,
    tr: &Trajectory,
    done: &mut dyn FnMut(&str),
) -> Result<()> {
    let actuated = !tr.applied.is_empty();
    if actuated {
        let mut s = vec![
            series("U computed", &tr.t, tr.u.iter().copied(), 0).stroked(Dash::Solid, 1),
            series("U at the plant", &tr.t, tr.applied.iter().copied(), 1),
        ];
        if !tr.events.is_empty() {
            // The events at the value they set (the applied one at that step).
            let points = tr
                .events
                .iter()
                .filter_map(|&t| {
                    let k = tr.t.iter().position(|&s| s == t)?;
                    Some((t, tr.applied[k]))
                })
                .collect();
            s.push(
                Series::solid(format!("updates ({})", tr.events.len()), points, 2)
                    .stroked(Dash::Markers, 3),
            );
        }
        line_plot(
            dir,
            "actuator",
            &LinePlot {
                title: format!("Boundary control: {}", describe(exp)),
                x_label: "t".into(),
                y_label: "U".into(),
                log_y: false,
                integer_x: false,
                series: s,
            },
        )?;
        done("actuator");
    }
    let Some((rate, [t0, t1])) = tr.growth_rate() else {
        return Ok(());
    };
    if !actuated && exp.sim.plant.reflection == 0.0 {
        return Ok(());
    }
    // The fitted line through the window's mean point: ln y = ln ȳ + rate (t − t̄).
    let window: Vec<(f64, f64)> =
        tr.t.iter()
            .zip(&tr.norm)
            .filter(|&(&t, &v)| t >= t0 && v > 0.0 && v.is_finite())
            .map(|(&t, &v)| (t, v.ln()))
            .collect();
    let k = window.len() as f64;
    let (mt, my) = window
        .iter()
        .fold((0.0, 0.0), |(a, b), (t, y)| (a + t / k, b + y / k));
    let fit = |t: f64| (my + rate * (t - mt)).exp();
    let mut s = vec![
        series("‖ψ‖ + ‖φ‖", &tr.t, tr.norm.iter().copied(), 0),
        Series::solid(
            format!("fit, slope {rate:.4} on [{t0}, {t1}]"),
            vec![(t0, fit(t0)), (t1, fit(t1))],
            1,
        )
        .stroked(Dash::Dashed, 2),
    ];
    if !tr.events.is_empty() && tr.events.len() <= 2000 {
        let points = tr
            .events
            .iter()
            .filter_map(|&t| {
                let k = tr.t.iter().position(|&s| s == t)?;
                Some((t, tr.norm[k]))
            })
            .collect();
        s.push(Series::solid("updates", points, 2).stroked(Dash::Markers, 3));
    }
    line_plot(
        dir,
        "growth",
        &LinePlot {
            title: format!("‖ψ‖ + ‖φ‖ and its growth rate {rate:.4}"),
            x_label: "t".into(),
            y_label: "L² norm".into(),
            log_y: true,
            integer_x: false,
            series: s,
        },
    )?;
    done("growth");
    Ok(())
}

/// The actuator's settings in words, for the title.
fn describe(exp: &Experiment) -> String {
    let a = &exp.actuator;
    let mut parts = Vec::new();
    if a.delay != 0.0 {
        parts.push(format!("delay {}", a.delay));
    }
    if a.hold != 0.0 {
        parts.push(format!("hold {}", a.hold));
    }
    if a.trigger.kind == backstep::sim::TriggerKind::Event {
        parts.push("event-triggered".into());
    }
    if let Some(r) = a.rate_limit {
        parts.push(format!("rate ≤ {r}"));
    }
    if let Some(u) = a.saturation {
        parts.push(format!("|U| ≤ {u}"));
    }
    if parts.is_empty() {
        "ideal actuator".into()
    } else {
        parts.join(", ")
    }
}
