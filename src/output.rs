//! Where commands write their files: one [`OutDir`] type, so that every
//! output names its path when it cannot be written.

use std::path::{Path, PathBuf};

use crate::error::Error;

/// A directory a command writes into (`--out DIR`), created when opened.
#[derive(Debug, Clone)]
pub struct OutDir {
    path: PathBuf,
}

impl OutDir {
    /// Creates `path` (and its parents) if missing.
    pub fn create(path: impl Into<PathBuf>) -> Result<Self, Error> {
        let path = path.into();
        std::fs::create_dir_all(&path).map_err(|error| Error::Output {
            path: path.display().to_string(),
            error,
        })?;
        Ok(Self { path })
    }

    /// [`OutDir::create`], then [`OutDir::probe`]: a directory that can
    /// take the outputs, before anything runs.
    pub fn create_probed(path: impl Into<PathBuf>) -> Result<Self, Error> {
        let dir = Self::create(path)?;
        dir.probe()?;
        Ok(dir)
    }

    /// Writes and removes a small file: a directory that cannot take one
    /// is refused before anything runs, not after a run whose data would
    /// then be lost.
    pub fn probe(&self) -> Result<(), Error> {
        let p = self.file(".write-test");
        write_file(&p, b"exo-testbed\n")?;
        std::fs::remove_file(&p).map_err(|error| Error::Output {
            path: p.display().to_string(),
            error,
        })
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The path of the file `name` in it.
    pub fn file(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }

    /// Creates the subdirectory `name`.
    pub fn subdir(&self, name: &str) -> Result<OutDir, Error> {
        OutDir::create(self.file(name))
    }

    /// Writes the file `name`; its path.
    pub fn write(&self, name: &str, contents: impl AsRef<[u8]>) -> Result<PathBuf, Error> {
        let p = self.file(name);
        write_file(&p, contents)?;
        Ok(p)
    }

    /// Writes the file `name` with a writer that reports its own errors as
    /// text (the plotting backends); its path.
    pub fn write_with<E: std::fmt::Display>(
        &self,
        name: &str,
        write: impl FnOnce(&Path) -> Result<(), E>,
    ) -> Result<PathBuf, Error> {
        let p = self.file(name);
        write(&p).map_err(|e| Error::Output {
            path: p.display().to_string(),
            error: std::io::Error::other(e.to_string()),
        })?;
        Ok(p)
    }
}

impl OutDir {
    /// Writes the file `name` atomically: into `name.tmp` beside it, then
    /// renamed over `name`, so that a kill mid-write leaves the old file
    /// whole (a checkpoint a resume reads); its path.
    pub fn write_atomic(&self, name: &str, contents: impl AsRef<[u8]>) -> Result<PathBuf, Error> {
        let p = self.file(name);
        let tmp = self.file(&format!("{name}.tmp"));
        write_file(&tmp, contents)?;
        std::fs::rename(&tmp, &p).map_err(|error| Error::Output {
            path: p.display().to_string(),
            error,
        })?;
        Ok(p)
    }
}

/// Writes one file, naming it in the error.
pub fn write_file(path: &Path, contents: impl AsRef<[u8]>) -> Result<(), Error> {
    std::fs::write(path, contents).map_err(|error| Error::Output {
        path: path.display().to_string(),
        error,
    })
}

/// A file named on the command line by `flag` must be in a directory that
/// exists (the output is not created half-way through a run).
pub fn check_parent(flag: &str, file: &Path) -> Result<(), Error> {
    match file.parent().filter(|p| !p.as_os_str().is_empty()) {
        Some(dir) if !dir.is_dir() => Err(Error::Usage(format!(
            "{flag} {}: directory {} does not exist",
            file.display(),
            dir.display()
        ))),
        _ => Ok(()),
    }
}
