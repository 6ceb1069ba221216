//! The run of the application layer: the plant is compiled once per run, whatever the
//! controller, and the checked run refuses what its controller does not read.

use backstep::plant::compilations;
use backstep_experiment::{run, ControllerKind, Experiment, Overrides, RunSpec, Spelling};

fn varying() -> Experiment {
    preset("varying.toml")
}

/// Compilations of the plant's expressions during one checked run of `controller`.
fn compilations_of(controller: ControllerKind, base: Experiment, overrides: &Overrides) -> usize {
    let before = compilations();
    let spec = RunSpec::new(controller, base, overrides, Spelling::Flag).unwrap();
    let r = run(&spec, &mut |_, _, _| {}, &mut |_, _| {}).unwrap();
    assert!(r.failure.is_none(), "{:?}", r.failure);
    compilations() - before
}

#[test]
fn a_run_compiles_its_plant_once() {
    let short = Overrides {
        t_final: Some(0.5),
        ..Overrides::default()
    };
    for controller in [
        ControllerKind::Adaptive,
        ControllerKind::Exact,
        ControllerKind::OpenLoop,
        ControllerKind::OutputFeedback,
    ] {
        for (name, base) in [("paper", Experiment::default()), ("varying", varying())] {
            let count = compilations_of(controller, base, &short);
            assert_eq!(
                count,
                1,
                "{name} {}: {count} compilations",
                controller.name()
            );
        }
    }
    // The guarded operator adds its own: loading checks the model's family and probes it
    // against its recorded accuracy (one each), the guard builds its three solvers from one
    // compilation, the kernel-error evaluation one more.
    let neural = Overrides {
        model: Some(concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/deeponet-varying").into()),
        ..short.clone()
    };
    let count = compilations_of(ControllerKind::AdaptiveNeural, varying(), &neural);
    assert_eq!(count, 5, "guarded neural: {count} compilations");
}

#[test]
fn settings_for_another_controller_and_bad_values_are_refused_before_any_work() {
    let before = compilations();
    let o = Overrides {
        sensor_noise: Some(0.1),
        ..Overrides::default()
    };
    let e = RunSpec::new(
        ControllerKind::Adaptive,
        Experiment::default(),
        &o,
        Spelling::Keyword,
    )
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "sensor_noise is only read by controller=\"output-feedback\", controller=\"adaptive-output-feedback\" and controller=\"adaptive-output-feedback-neural\""
    );
    assert_eq!(compilations(), before);
    let o = Overrides {
        n: Some(1),
        ..Overrides::default()
    };
    let e = RunSpec::new(
        ControllerKind::Exact,
        Experiment::default(),
        &o,
        Spelling::Flag,
    )
    .unwrap_err();
    assert!(e.to_string().contains("n = 1"), "{e}");
}

fn preset(name: &str) -> Experiment {
    let path = format!("{}/../../experiments/{name}", env!("CARGO_MANIFEST_DIR"));
    Experiment::load(std::path::Path::new(&path)).unwrap()
}

/// The traffic preset's plant is its linearisation: λ = v*/L, μ = (γp* − v*)/L, q = −μ/λ,
/// m = (−1/τ, 0, −1/τ, 0) with the numbers of the preset (v* = 10 m/s, γp* = 30 m/s, L = 500 m,
/// τ = 60 s); the channel's varies in x.
#[test]
fn model_presets_carry_their_linearisation() {
    let arz = preset("traffic-arz.toml");
    let p = arz.sim.plant.as_constant().unwrap();
    assert!((p.lambda - 0.02).abs() < 1e-15 && (p.mu - 0.04).abs() < 1e-15);
    assert!((p.q + 2.0).abs() < 1e-13);
    assert_eq!(p.m, [-1.0 / 60.0, 0.0, -1.0 / 60.0, 0.0]);
    let channel = preset("channel-saint-venant.toml");
    assert!(channel.sim.plant.as_constant().is_none());
    assert!(channel.sim.plant.lambda.as_number().is_none());
}

#[test]
fn a_nonlinear_run_records_its_deviation_beside_every_sample() {
    let overrides = Overrides {
        plant_kind: Some(backstep_experiment::PlantKind::Nonlinear),
        t_final: Some(20.0),
        ..Overrides::default()
    };
    let spec = RunSpec::new(
        ControllerKind::Exact,
        preset("traffic-arz.toml"),
        &overrides,
        Spelling::Flag,
    )
    .unwrap();
    let r = run(&spec, &mut |_, _, _| {}, &mut |_, _| {}).unwrap();
    let n = r.nonlinear.as_ref().unwrap();
    assert_eq!(n.records.deviation.len(), r.trajectory.t.len());
    assert_eq!(n.records.actuation.len(), r.trajectory.t.len());
    assert_eq!(n.x.len(), 200);
    let summary = serde_json::to_value(r.summary()).unwrap();
    assert_eq!(summary["plant"], "nonlinear");
    assert_eq!(summary["deviation"].as_array().unwrap().len(), 81);
    assert_eq!(summary["nonlinear"]["model"], "arz");
    assert_eq!(summary["nonlinear"]["quantities"][0]["unit"], "veh/km");
    // The outlet flow starts near q* = 1.2 veh/s = 4320 veh/h.
    let a0 = summary["actuation"][0].as_f64().unwrap();
    assert!((a0 - 4320.0).abs() < 200.0, "{a0}");
    // The same run on the linear plant starts from the same Riemann variables.
    let linear = RunSpec::new(
        ControllerKind::Exact,
        preset("traffic-arz.toml"),
        &Overrides {
            plant_kind: None,
            ..overrides.clone()
        },
        Spelling::Flag,
    )
    .unwrap();
    let l = run(&linear, &mut |_, _, _| {}, &mut |_, _| {}).unwrap();
    assert!(l.nonlinear.is_none());
    assert!((l.trajectory.norm[0] - r.trajectory.norm[0]).abs() < 1e-12);
    assert!(serde_json::to_value(l.summary())
        .unwrap()
        .get("deviation")
        .is_none());
}

#[test]
fn nonlinear_settings_are_refused_where_they_do_not_apply() {
    let refused = |base: Experiment, o: Overrides| {
        RunSpec::new(ControllerKind::Exact, base, &o, Spelling::Flag)
            .unwrap_err()
            .to_string()
    };
    let nonlinear = Overrides {
        plant_kind: Some(backstep_experiment::PlantKind::Nonlinear),
        ..Overrides::default()
    };
    let e = refused(Experiment::default(), nonlinear);
    assert!(e.contains("[model]"), "{e}");
    let amplitude = |a| Overrides {
        amplitude: Some(a),
        ..Overrides::default()
    };
    let e = refused(Experiment::default(), amplitude(0.2));
    assert!(e.contains("[model]"), "{e}");
    // Beyond the jam density.
    let e = refused(preset("traffic-arz.toml"), amplitude(0.4));
    assert!(e.contains("jam density"), "{e}");
    // The plant of a model is its linearisation.
    let mu = Overrides {
        plant: backstep_experiment::PlantOverrides {
            mu: Some(2.0),
            ..Default::default()
        },
        ..Overrides::default()
    };
    let e = refused(preset("traffic-arz.toml"), mu);
    assert!(e.contains("linearisation"), "{e}");
    let e = Experiment::parse("[sim.plant]\nlambda = 1.0\nmu = 3.0\nq = 1.0\nm = [0.0, 0.0, 0.0, 0.0]\n[model]\nkind = \"arz\"\n").unwrap_err();
    assert!(e.contains("remove [sim.plant]"), "{e}");
    let e = Experiment::parse("[model]\nkind = \"car\"\n").unwrap_err();
    assert!(e.contains("car"), "{e}");
    let e = Experiment::parse("[model]\ncells = 2\n").unwrap_err();
    assert!(e.contains("cells"), "{e}");
    let e = Experiment::parse("[model.arz]\nrho_star = 0.04\n").unwrap_err();
    assert!(e.contains("free flow"), "{e}");
}
