//! The trained operators bundled with backstep, embedded in the library (about 2.7 MB).
//!
//! The loaders read model folders, so [`extract`] writes a model's files into a folder of a
//! cache ([`cache_root`]) on first use; a folder already there with the same files is reused.

use std::io;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// One file of a bundled model folder.
#[derive(Debug, Clone, Copy)]
pub struct File {
    /// Its name in the folder.
    pub name: &'static str,
    /// Its bytes.
    pub bytes: &'static [u8],
}

macro_rules! files {
    ($model:literal: $($file:literal),+) => {
        ($model, &[$(File {
            name: $file,
            bytes: include_bytes!(concat!("../models/", $model, "/", $file)),
        }),+])
    };
}

/// The bundled models: their folder names and files.
pub const MODELS: &[(&str, &[File])] = &[
    files!("deeponet": "config.json", "model.safetensors", "head.safetensors", "accuracy.json", "README.md"),
    files!("deeponet-conv1d": "config.json", "model.safetensors", "accuracy.json"),
    files!("deeponet-conv2d": "config.json", "model.safetensors", "accuracy.json"),
    files!("deeponet-control-kernel": "config.json", "model.safetensors", "accuracy.json", "README.md"),
    files!("deeponet-observer": "config.json", "model.safetensors", "head.safetensors", "accuracy.json", "README.md"),
    files!("deeponet-varying": "config.json", "model.safetensors", "head.safetensors", "accuracy.json", "README.md"),
    files!("nm-deeponet": "config.json", "model.safetensors", "accuracy.json", "README.md"),
];

/// The files of the bundled model `name`.
pub fn files(name: &str) -> Option<&'static [File]> {
    MODELS.iter().find(|(n, _)| *n == name).map(|(_, f)| *f)
}

/// Where bundled models are extracted: `$BACKSTEP_MODEL_CACHE`, else
/// `$XDG_CACHE_HOME/backstep/models-VERSION`, else `~/.cache/backstep/models-VERSION`, else the
/// system's temporary folder.
pub fn cache_root() -> PathBuf {
    if let Some(dir) = std::env::var_os("BACKSTEP_MODEL_CACHE").filter(|d| !d.is_empty()) {
        return PathBuf::from(dir);
    }
    let versioned = format!("models-{}", env!("CARGO_PKG_VERSION"));
    let base = std::env::var_os("XDG_CACHE_HOME")
        .filter(|d| !d.is_empty())
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(std::env::temp_dir);
    base.join("backstep").join(versioned)
}

/// The folder `root/name` holding the bundled model `name`, written now unless it already
/// holds the same files. The folder appears whole or not at all (written beside it, then
/// renamed), so concurrent first uses are safe.
pub fn extract(name: &str, root: &Path) -> io::Result<PathBuf> {
    let files = files(name).ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::NotFound,
            format!("no bundled model {name:?}"),
        )
    })?;
    let dir = root.join(name);
    let same = |dir: &Path| {
        files
            .iter()
            .all(|f| std::fs::read(dir.join(f.name)).is_ok_and(|bytes| bytes == f.bytes))
    };
    if same(&dir) {
        return Ok(dir);
    }
    std::fs::create_dir_all(root)?;
    // Unique per call, not only per process: threads of one process extract concurrently.
    static CALLS: AtomicU64 = AtomicU64::new(0);
    let call = CALLS.fetch_add(1, Ordering::Relaxed);
    let staging = root.join(format!(".{name}.{}.{call}.tmp", std::process::id()));
    let _ = std::fs::remove_dir_all(&staging);
    std::fs::create_dir_all(&staging)?;
    for f in files {
        std::fs::write(staging.join(f.name), f.bytes)?;
    }
    if same(&dir) {
        // Another caller put the same folder in place while this one wrote.
        let _ = std::fs::remove_dir_all(&staging);
        return Ok(dir);
    }
    if dir.exists() {
        // A stale or partial copy (another version's files): replace it.
        let _ = std::fs::remove_dir_all(&dir);
    }
    match std::fs::rename(&staging, &dir) {
        Ok(()) => Ok(dir),
        // Another process put the same folder in place first.
        Err(_) if same(&dir) => {
            let _ = std::fs::remove_dir_all(&staging);
            Ok(dir)
        }
        Err(e) => {
            let _ = std::fs::remove_dir_all(&staging);
            Err(e)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Threads of one process extracting the same model into an empty cache all get the
    /// whole folder (each writes its own staging folder).
    #[test]
    fn concurrent_extractions_in_one_process_all_succeed() {
        let root =
            std::env::temp_dir().join(format!("backstep-models-concurrent-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let dirs: Vec<io::Result<PathBuf>> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..8)
                .map(|_| s.spawn(|| extract("deeponet", &root)))
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        for dir in dirs {
            let dir = dir.unwrap();
            for f in files("deeponet").unwrap() {
                assert_eq!(std::fs::read(dir.join(f.name)).unwrap(), f.bytes);
            }
        }
        let leftovers = std::fs::read_dir(&root).unwrap().count();
        assert_eq!(leftovers, 1, "only the model folder remains");
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn every_bundled_file_is_the_repositorys_and_extracts_whole() {
        let root =
            std::env::temp_dir().join(format!("backstep-models-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        for (name, files) in MODELS {
            let repo = Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("models")
                .join(name);
            for f in *files {
                assert_eq!(
                    std::fs::read(repo.join(f.name)).unwrap(),
                    f.bytes,
                    "{name}/{}",
                    f.name
                );
            }
            let dir = extract(name, &root).unwrap();
            assert_eq!(dir, root.join(name));
            // A changed file is put right on the next use.
            std::fs::write(dir.join("config.json"), b"{}").unwrap();
            extract(name, &root).unwrap();
            assert_eq!(
                std::fs::read(dir.join("config.json")).unwrap(),
                files[0].bytes
            );
        }
        assert!(extract("no-such-model", &root).is_err());
        std::fs::remove_dir_all(&root).unwrap();
    }
}
