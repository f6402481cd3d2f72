//! Files written whole or not at all: each output is written to a
//! temporary name beside it (`.name.tmp`) and renamed into place once
//! complete, so a failed write (a full disk, a closed pipe) leaves no
//! truncated file behind. Every error names the file.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// The temporary name of `path`: `.NAME.tmp` in the same folder.
pub fn temporary(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map_or_else(|| "output".into(), |n| n.to_string_lossy().into_owned());
    path.with_file_name(format!(".{name}.tmp"))
}

/// Write `bytes` to `path` through a temporary file.
pub fn write(path: &Path, bytes: &[u8]) -> Result<(), String> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    f.commit()
}

/// Run `write` on the temporary name of `path` (for writers that take a
/// path, such as the plotting backend), then rename it into place; on an
/// error, remove the temporary file and name `path`.
pub fn write_with<T>(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<T, String>,
) -> Result<T, String> {
    let tmp = temporary(path);
    let out = write(&tmp).and_then(|v| {
        std::fs::rename(&tmp, path)
            .map(|()| v)
            .map_err(|e| e.to_string())
    });
    out.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        let shown = path.display().to_string();
        if e.contains(&shown) {
            e
        } else {
            format!("{shown}: {e}")
        }
    })
}

/// A file being written under its temporary name; [`commit`](Self::commit)
/// renames it into place, dropping it uncommitted removes it.
#[derive(Debug)]
pub struct AtomicFile {
    path: PathBuf,
    tmp: PathBuf,
    out: Option<BufWriter<File>>,
}

impl AtomicFile {
    /// Start writing `path`.
    pub fn create(path: &Path) -> Result<Self, String> {
        let tmp = temporary(path);
        let file = File::create(&tmp).map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(Self {
            path: path.to_path_buf(),
            tmp,
            out: Some(BufWriter::with_capacity(1 << 16, file)),
        })
    }

    /// The final path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Flush, sync and rename into place.
    pub fn commit(mut self) -> Result<(), String> {
        let named = |e: std::io::Error| format!("{}: {e}", self.path.display());
        let out = self
            .out
            .take()
            .ok_or_else(|| named(std::io::Error::other("already closed")))?;
        let done = out
            .into_inner()
            .map_err(|e| e.into_error())
            .and_then(|file| file.sync_all())
            .and_then(|()| std::fs::rename(&self.tmp, &self.path));
        if done.is_err() {
            let _ = std::fs::remove_file(&self.tmp);
        }
        done.map_err(named)
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match &mut self.out {
            Some(o) => o.write(buf),
            None => Err(std::io::Error::other("already closed")),
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        match &mut self.out {
            Some(o) => o.flush(),
            None => Ok(()),
        }
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.out.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}
