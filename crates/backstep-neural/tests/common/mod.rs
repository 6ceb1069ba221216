//! Small data sets and configurations shared by the integration tests.

#![allow(dead_code)]

use std::path::PathBuf;

use backstep_neural::{BranchKind, DatasetConfig, DeepOnetConfig, KernelDataset, TrainConfig};

/// A fresh temporary folder for one test.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("backstep-neural-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// 48 kernels on a 10-interval grid, seed 7.
pub fn tiny_data() -> KernelDataset {
    KernelDataset::generate(&DatasetConfig {
        samples: 48,
        n: 10,
        seed: 7,
        ..Default::default()
    })
    .unwrap()
}

/// A small network trained for a few seconds.
pub fn tiny_config(branch: BranchKind, epochs: usize) -> TrainConfig {
    TrainConfig {
        model: DeepOnetConfig {
            branch,
            branch_width: 32,
            conv_channels: 4,
            conv_size: 6,
            trunk_width: 32,
            basis: 16,
            ..Default::default()
        },
        epochs,
        batch_size: 8,
        learning_rate: 1e-2,
        lr_step_epochs: 40,
        lr_gamma: 0.5,
        test_fraction: 0.1,
        seed: 1,
        branch_epochs: epochs / 2,
        branch_learning_rate: 1e-2,
        branch_lr_step_epochs: 40,
    }
}
