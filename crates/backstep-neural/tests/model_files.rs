//! Missing, empty, truncated or inconsistent model files give one clear error, never a panic
//! (no training needed: the bundled model is copied and damaged).

use std::path::{Path, PathBuf};

use backstep::plant::KnownPlant;
use backstep_neural::inference::HEAD_FILE;
use backstep_neural::store::{CONFIG_FILE, WEIGHTS_FILE};
use backstep_neural::{default_model_dir, Error, NeuralGains, PlainDeepOnet};

/// A fresh copy of the bundled model in a temporary folder.
fn copy_of_bundled(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("backstep-files-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for f in [CONFIG_FILE, WEIGHTS_FILE, HEAD_FILE] {
        std::fs::copy(default_model_dir().join(f), dir.join(f)).unwrap();
    }
    dir
}

fn load(dir: &Path) -> Result<NeuralGains, Error> {
    NeuralGains::load(dir, &KnownPlant::paper(), 20)
}

/// The error as the CLI prints it (anyhow's `{:#}`: the message and its causes).
fn shown(e: Error) -> String {
    format!("{:#}", anyhow::Error::from(e))
}

/// A corrupt-file error naming `file`, shown with `needle` exactly once.
fn assert_corrupt(err: Error, file: &str, needle: &str) {
    assert!(matches!(err, Error::Corrupt { .. }), "{err:?}");
    let text = shown(err);
    assert!(text.contains(file), "{text}");
    assert_eq!(text.matches(needle).count(), 1, "{text}");
}

#[test]
fn missing_folder_or_files_are_not_found() {
    let err = load(Path::new("/nonexistent/backstep-model")).unwrap_err();
    assert!(matches!(err, Error::ModelNotFound { .. }), "{err}");
    for f in [CONFIG_FILE, WEIGHTS_FILE, HEAD_FILE] {
        let dir = copy_of_bundled(&format!("missing-{f}"));
        std::fs::remove_file(dir.join(f)).unwrap();
        let err = load(&dir).unwrap_err();
        assert!(matches!(err, Error::ModelNotFound { .. }), "{err}");
        assert!(err.to_string().contains(f), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn empty_or_truncated_files_are_corrupt() {
    let dir = copy_of_bundled("truncated");
    let config = std::fs::read(dir.join(CONFIG_FILE)).unwrap();
    let weights = std::fs::read(dir.join(WEIGHTS_FILE)).unwrap();
    let head = std::fs::read(dir.join(HEAD_FILE)).unwrap();
    for (file, good) in [
        (CONFIG_FILE, &config),
        (WEIGHTS_FILE, &weights),
        (HEAD_FILE, &head),
    ] {
        for len in [0, 7, good.len() / 2, good.len() - 1] {
            std::fs::write(dir.join(file), &good[..len]).unwrap();
            let needle = if file == CONFIG_FILE {
                "invalid config"
            } else {
                "not safetensors"
            };
            assert_corrupt(load(&dir).unwrap_err(), file, needle);
        }
        std::fs::write(dir.join(file), good).unwrap();
    }
    assert!(load(&dir).is_ok());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn wrong_shapes_or_values_in_the_config_are_corrupt() {
    let dir = copy_of_bundled("shapes");
    let path = dir.join(CONFIG_FILE);
    let good = std::fs::read_to_string(&path).unwrap();
    // (edit, the file the error names, what it says): sizes that no longer fit the weights
    // are found in the weights file.
    let edits = [
        (
            "\"trunk_width\": 128",
            "\"trunk_width\": 96",
            WEIGHTS_FILE,
            "config.json and the weights disagree",
        ),
        (
            "\"branch\": \"mlp\"",
            "\"branch\": \"conv1d\"",
            WEIGHTS_FILE,
            "missing tensor",
        ),
        ("\"basis\": 64", "\"basis\": 0", CONFIG_FILE, "basis = 0"),
        (
            "\"alpha_scale\": ",
            "\"alpha_scale\": -",
            CONFIG_FILE,
            "alpha_scale",
        ),
        (
            "\"lambda\": 1.0",
            "\"lambda\": 0.0",
            CONFIG_FILE,
            "lambda = 0",
        ),
        (
            "backstep-deeponet/2",
            "backstep-deeponet/9",
            CONFIG_FILE,
            "format",
        ),
    ];
    for (from, to, file, needle) in edits {
        let bad = good.replacen(from, to, 1);
        assert_ne!(bad, good, "{from}");
        std::fs::write(&path, bad).unwrap();
        assert_corrupt(load(&dir).unwrap_err(), file, needle);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn nan_weights_are_corrupt() {
    let dir = copy_of_bundled("nan");
    let path = dir.join(WEIGHTS_FILE);
    let mut bytes = std::fs::read(&path).unwrap();
    let header = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    // The first tensor's first entry (an F32) becomes NaN.
    bytes[8 + header..12 + header].copy_from_slice(&f32::NAN.to_le_bytes());
    std::fs::write(&path, &bytes).unwrap();
    assert_corrupt(load(&dir).unwrap_err(), WEIGHTS_FILE, "non-finite");
    assert!(PlainDeepOnet::load(&dir).is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn grid_sizes_beyond_the_limits_are_core_errors() {
    let net = PlainDeepOnet::load(&default_model_dir()).unwrap();
    let plant = KnownPlant::paper();
    for n in [0, 1, backstep::grid::MAX_N + 1, usize::MAX] {
        let err = NeuralGains::from_network(net.clone(), &plant, n).unwrap_err();
        assert!(matches!(err, Error::Core(_)), "N = {n}: {err}");
        // Transparent: the core message once, with nothing in front.
        let text = shown(err);
        assert!(
            text.starts_with("invalid grid size") || text.contains("too large"),
            "{text}"
        );
        assert_eq!(text.matches("n = ").count(), 1, "{text}");
    }
    assert!(NeuralGains::from_network(net, &plant, 2).is_ok());
}

#[test]
fn other_plant_is_a_mismatch_and_keeps_its_structure_in_the_core_error() {
    let plant = KnownPlant {
        mu: 2.0,
        ..KnownPlant::paper()
    };
    let err = NeuralGains::load(&default_model_dir(), &plant, 20).unwrap_err();
    assert!(
        matches!(err, Error::PlantMismatch { name: "mu", trained, requested } if trained == 1.0 && requested == 2.0),
        "{err}"
    );
    let core = backstep::Error::from(err);
    let backstep::Error::GainSource(inner) = &core else {
        panic!("expected a gain-source error, got {core:?}");
    };
    assert!(matches!(
        inner.downcast_ref::<Error>(),
        Some(Error::PlantMismatch { name: "mu", .. })
    ));
    // Core errors pass through unwrapped.
    let grid = backstep::grid::check_n(1).unwrap_err();
    let back = backstep::Error::from(Error::Core(grid));
    assert!(matches!(back, backstep::Error::InvalidGrid { .. }));
}
