//! Output: atomic files (through [`backstep::io`]) and standard output that a closed pipe
//! ends quietly.

use std::io::Write;
use std::path::Path;

use anyhow::{Context, Result};

/// Write `bytes` to `path` atomically (temp file in the same folder + rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    backstep::io::write_atomic(path, bytes).map_err(anyhow::Error::from)
}

/// Serialize `value` as pretty JSON to `path`, atomically.
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<()> {
    let mut s = serde_json::to_string_pretty(value)
        .with_context(|| format!("cannot serialise {}", path.display()))?;
    s.push('\n');
    write_atomic(path, s.as_bytes())
}

/// Print `text` to standard output. A reader that has gone away (`| head`) surfaces as an
/// [`std::io::ErrorKind::BrokenPipe`] error, which `main` turns into a quiet exit.
pub fn print(text: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())?;
    out.flush()?;
    Ok(())
}

/// Whether `e` is a closed standard output.
pub fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// The name of the list of files a run wrote into its output folder.
pub const MANIFEST: &str = "manifest.json";

/// An output folder that holds the files of one run only: the files an earlier run listed in
/// its [`MANIFEST`] are removed before the new ones are written, and the new run lists its own.
#[derive(Debug)]
pub struct OutputDir {
    dir: std::path::PathBuf,
    written: Vec<String>,
}

#[derive(serde::Serialize, serde::Deserialize)]
struct Manifest {
    command: String,
    files: Vec<String>,
}

impl OutputDir {
    /// The folder `dir` (created when missing); an existing file of that name is refused.
    pub fn open(dir: &Path) -> Result<Self> {
        if dir.exists() && !dir.is_dir() {
            anyhow::bail!(
                "--out {} is a file, not a folder: give a folder for the run's outputs",
                dir.display()
            );
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            written: Vec::new(),
        })
    }

    /// Remove what the previous run listed in the folder's manifest (plain file names only).
    pub fn clear_previous(&self) -> Result<()> {
        let path = self.dir.join(MANIFEST);
        let Ok(text) = std::fs::read_to_string(&path) else {
            return Ok(());
        };
        let Ok(old) = serde_json::from_str::<Manifest>(&text) else {
            return Ok(());
        };
        for name in old.files.iter().filter(|n| is_plain_name(n)) {
            let file = self.dir.join(name);
            if file.is_file() {
                std::fs::remove_file(&file)
                    .with_context(|| format!("cannot remove {}", file.display()))?;
            }
        }
        Ok(())
    }

    /// `dir/name`, recorded as written by this run.
    pub fn file(&mut self, name: &str) -> std::path::PathBuf {
        self.written.push(name.to_string());
        self.dir.join(name)
    }

    /// Record the PNG and SVG of the figure `stem`.
    pub fn figure(&mut self, stem: &str) {
        self.written.push(format!("{stem}.png"));
        self.written.push(format!("{stem}.svg"));
    }

    /// Write the manifest of this run (`command` names it).
    pub fn finish(mut self, command: &str) -> Result<()> {
        self.written.sort();
        self.written.dedup();
        let manifest = Manifest {
            command: command.to_string(),
            files: std::mem::take(&mut self.written),
        };
        write_json(&self.dir.join(MANIFEST), &manifest)
    }
}

/// A file name without a folder part (what a manifest may list).
fn is_plain_name(name: &str) -> bool {
    !name.is_empty() && name != MANIFEST && Path::new(name).file_name() == Some(name.as_ref())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_removes_what_the_previous_run_listed_and_nothing_else() {
        let dir = std::env::temp_dir().join(format!("backstep-manifest-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("mine.txt"), "kept").unwrap();
        let mut first = OutputDir::open(&dir).unwrap();
        std::fs::write(first.file("summary.json"), "{}").unwrap();
        first.figure("psi");
        std::fs::write(dir.join("psi.png"), "png").unwrap();
        std::fs::write(dir.join("psi.svg"), "svg").unwrap();
        first.finish("backstep simulate").unwrap();
        let second = OutputDir::open(&dir).unwrap();
        second.clear_previous().unwrap();
        assert!(!dir.join("psi.png").exists() && !dir.join("summary.json").exists());
        assert!(dir.join("mine.txt").exists());
        assert!(!is_plain_name("../x") && !is_plain_name("/etc/passwd") && is_plain_name("a.csv"));
        let file = dir.join("mine.txt");
        let e = OutputDir::open(&file).unwrap_err();
        assert!(e.to_string().contains("is a file, not a folder"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
