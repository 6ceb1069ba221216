//! The run of the application layer: the plant is compiled once per run, whatever the
//! controller, and the checked run refuses what its controller does not read.

use backstep::plant::compilations;
use backstep_experiment::{run, ControllerKind, Experiment, Overrides, RunSpec, Spelling};

fn varying() -> Experiment {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../experiments/varying.toml"
    );
    Experiment::load(std::path::Path::new(path)).unwrap()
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
    // The guarded operator adds its own: loading checks the model's family, the guard builds
    // its three solvers from one compilation, the kernel-error evaluation one more.
    let neural = Overrides {
        model: Some(concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/deeponet-varying").into()),
        ..short.clone()
    };
    let count = compilations_of(ControllerKind::AdaptiveNeural, varying(), &neural);
    assert_eq!(count, 4, "guarded neural: {count} compilations");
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
        "sensor_noise is only read by controller=\"output-feedback\" and controller=\"adaptive-output-feedback\""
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
