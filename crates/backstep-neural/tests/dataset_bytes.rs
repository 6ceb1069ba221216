//! The bundled operator's data set keeps its exact bytes now that each sample is drawn on
//! its own, and the same file comes out of shards merged.

use backstep_neural::{DatasetConfig, KernelDataset, Shard};
use indicatif::ProgressBar;
use sha2::{Digest, Sha256};

/// SHA-256 of `backstep dataset --samples 2000 --n 50 --seed 0 --out FILE`, the data set of
/// `models/deeponet`, written by the release binary built from commit f2643e5 (before
/// samples were drawn one by one). That build wrote the two metadata entries in hash-map
/// order, so its file had one of two byte strings; this is the one with `config` before
/// `format`, the key order written now (the other was
/// 412a8017c85be3e7dce1451b15d884b9ff9940b19ceaf33cc4e33ec287541540; both hold the same
/// tensors).
const BUNDLED_DATASET_SHA256: &str =
    "391c9c1cdbddf8fb10e6018884aa261a3b08e5a96ec0c54fc4e4c974ae2ee648";

fn sha256(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

#[test]
fn the_bundled_models_data_set_is_unchanged_and_its_shards_merge_into_it() {
    let config = DatasetConfig {
        samples: 2000,
        n: 50,
        seed: 0,
        ..Default::default()
    };
    let whole = KernelDataset::generate(&config)
        .unwrap()
        .to_bytes()
        .unwrap();
    assert_eq!(sha256(&whole), BUNDLED_DATASET_SHA256);
    let parts = (0..7)
        .map(|i| {
            let sh = Some(Shard::new(i, 7).unwrap());
            let part = KernelDataset::generate_part(&config, sh, &ProgressBar::hidden()).unwrap();
            // Through the file bytes, as `dataset merge` reads them.
            KernelDataset::from_bytes(&part.to_bytes().unwrap()).unwrap()
        })
        .collect();
    let merged = KernelDataset::merge(parts).unwrap().to_bytes().unwrap();
    assert!(
        merged == whole,
        "merged shards differ from the whole data set"
    );
}
