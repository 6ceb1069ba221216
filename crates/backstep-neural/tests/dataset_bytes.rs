//! The bundled operator's data set keeps its exact bytes now that each sample is drawn on
//! its own, and the same file comes out of shards merged.

use backstep_neural::{DatasetConfig, KernelDataset, Shard};
use indicatif::ProgressBar;
use sha2::{Digest, Sha256};

/// SHA-256 of `backstep dataset --samples 2000 --n 50 --seed 0 --out FILE`, the recipe of the
/// data set of `models/deeponet`, with the kernel marches' third-order rule along the
/// characteristics. The model itself was trained on the same draws solved with the earlier
/// second-order rule (kernels within 3e-6 of max |K| of these; that file's SHA-256 was
/// 391c9c1cdbddf8fb10e6018884aa261a3b08e5a96ec0c54fc4e4c974ae2ee648, written by the release
/// binary of commit f2643e5 before samples were drawn one by one, and reproduced by the
/// one-by-one draw until the rule changed).
const BUNDLED_DATASET_SHA256: &str =
    "e0d536e61c2be19a539cdc03c002aaf314f0746663aba1778f4abffa29014480";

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
