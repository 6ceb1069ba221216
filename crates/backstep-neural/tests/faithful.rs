//! A model folder whose `config.json` no longer matches its weights is refused at load time
//! (the probes of `metrics::check_recorded_accuracy`), not trusted with wrong gains; every
//! bundled operator passes its own probes.

use std::path::{Path, PathBuf};

use backstep::plant::{KnownPlant, VaryingFamily};
use backstep_neural::config::ModelInfo;
use backstep_neural::metrics::ACCURACY_FILE;
use backstep_neural::operator::load_operator;
use backstep_neural::store::CONFIG_FILE;
use backstep_neural::{bundled_model_dir, Error};

/// The family a bundled model folder was trained for, read from its `config.json`.
fn trained_family(dir: &Path) -> VaryingFamily {
    let info = ModelInfo::from_slice(&std::fs::read(dir.join(CONFIG_FILE)).unwrap()).unwrap();
    match &info.dataset.family {
        Some(f) => f.clone(),
        None => KnownPlant::new(info.lambda, info.mu, info.q)
            .unwrap()
            .into(),
    }
}

/// A copy of the bundled folder `name` in a temporary folder.
fn copy_of(name: &str, tag: &str) -> PathBuf {
    let src = bundled_model_dir(name);
    let dir = std::env::temp_dir().join(format!("backstep-faithful-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for e in std::fs::read_dir(&src).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), dir.join(e.file_name())).unwrap();
    }
    dir
}

/// Rewrite the top-level `key` of the folder's config.json.
fn edit_config(dir: &Path, key: &str, value: serde_json::Value) {
    let path = dir.join(CONFIG_FILE);
    let mut json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    json[key] = value;
    std::fs::write(&path, json.to_string()).unwrap();
}

#[test]
fn every_bundled_operator_reproduces_its_recorded_accuracy() {
    for name in [
        "deeponet",
        "deeponet-conv1d",
        "deeponet-conv2d",
        "deeponet-varying",
        "deeponet-observer",
    ] {
        let dir = bundled_model_dir(name);
        load_operator(&dir, &trained_family(&dir), 50).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

#[test]
fn an_edited_box_is_refused_with_the_probe_error() {
    let dir = copy_of("deeponet", "box");
    let family = trained_family(&dir);
    // The box rescales the branch's inputs: m̄ = 40 instead of 4 feeds it m/40.
    edit_config(&dir, "m_bar", serde_json::json!([40.0, 40.0, 40.0, 40.0]));
    let err = load_operator(&dir, &family, 50).unwrap_err();
    let Error::Unfaithful {
        error_percent,
        allowed_percent,
        ..
    } = err
    else {
        panic!("{err:?}");
    };
    assert!(error_percent > 50.0, "{error_percent}");
    assert!(allowed_percent < 10.0, "{allowed_percent}");
    let text = err.to_string();
    assert!(text.contains("restore the folder or retrain"), "{text}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_edited_plant_is_refused_when_asked_for_it() {
    // λ edited to 2 and asked for λ = 2: the plant check passes, the probes do not.
    let dir = copy_of("deeponet-conv1d", "lambda");
    edit_config(&dir, "lambda", serde_json::json!(2.0));
    let family: VaryingFamily = KnownPlant::new(2.0, 1.0, 1.0).unwrap().into();
    let err = load_operator(&dir, &family, 50).unwrap_err();
    assert!(matches!(err, Error::Unfaithful { .. }), "{err:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_folder_without_its_accuracy_file_is_refused() {
    let dir = copy_of("deeponet", "no-accuracy");
    std::fs::remove_file(dir.join(ACCURACY_FILE)).unwrap();
    let err = load_operator(&dir, &trained_family(&dir), 50).unwrap_err();
    assert!(matches!(err, Error::ModelNotFound { .. }), "{err:?}");
    assert!(err.to_string().contains(ACCURACY_FILE), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_folder_of_the_other_kind_is_named_as_such() {
    use backstep_neural::control_kernel::ControlKernelInfo;
    let ck = bundled_model_dir("deeponet-control-kernel");
    let err = load_operator(&ck, &KnownPlant::paper().into(), 50).unwrap_err();
    assert!(matches!(err, Error::WrongKind { .. }), "{err:?}");
    let text = err.to_string();
    assert!(text.contains("holds a control-kernel operator"), "{text}");
    assert!(text.contains("needs a kernel operator"), "{text}");
    let err = ControlKernelInfo::load(&bundled_model_dir("deeponet")).unwrap_err();
    assert!(matches!(err, Error::WrongKind { .. }), "{err:?}");
}
