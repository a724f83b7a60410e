//! Run directories and their append-only tables.

use crate::error::{Error, Result};
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// Creates a fresh run directory. An existing one is an error unless `force`, which removes it.
pub fn create_run_dir(path: &Path, force: bool) -> Result<()> {
    if path.exists() {
        if !path.is_dir() {
            return Err(Error::invalid(
                "out",
                path.display(),
                "exists and is not a directory",
            ));
        }
        if !force {
            return Err(Error::RunDirExists(path.to_path_buf()));
        }
        std::fs::remove_dir_all(path).map_err(|e| Error::io(path, e))?;
    }
    std::fs::create_dir_all(path).map_err(|e| Error::io(path, e))
}

/// An append-only text file (a CSV table or a dump) whose length is recorded at checkpoints,
/// so that a resumed run can cut what was written after the last one.
#[derive(Debug)]
pub struct AppendFile {
    path: PathBuf,
    out: BufWriter<File>,
    len: u64,
}

impl AppendFile {
    /// Creates (truncates) the file and writes `header` if given.
    pub fn create(path: &Path, header: Option<&str>) -> Result<AppendFile> {
        let f = File::create(path).map_err(|e| Error::io(path, e))?;
        let mut a = AppendFile {
            path: path.to_path_buf(),
            out: BufWriter::new(f),
            len: 0,
        };
        if let Some(h) = header {
            a.write_line(h)?;
        }
        Ok(a)
    }

    /// Opens an existing file for appending after cutting it to `len` bytes.
    pub fn reopen(path: &Path, len: u64) -> Result<AppendFile> {
        let mut f = OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(|e| Error::io(path, e))?;
        let actual = f.metadata().map_err(|e| Error::io(path, e))?.len();
        if actual < len {
            return Err(Error::Checkpoint {
                path: path.to_path_buf(),
                msg: format!(
                    "is {actual} bytes long, shorter than the {len} the checkpoint recorded"
                ),
            });
        }
        f.set_len(len).map_err(|e| Error::io(path, e))?;
        f.seek(SeekFrom::Start(len))
            .map_err(|e| Error::io(path, e))?;
        Ok(AppendFile {
            path: path.to_path_buf(),
            out: BufWriter::new(f),
            len,
        })
    }

    /// Appends `text` (no newline added).
    pub fn write(&mut self, text: &str) -> Result<()> {
        self.out
            .write_all(text.as_bytes())
            .map_err(|e| Error::io(&self.path, e))?;
        self.len += text.len() as u64;
        Ok(())
    }

    /// Appends `line` and a newline.
    pub fn write_line(&mut self, line: &str) -> Result<()> {
        self.write(line)?;
        self.write("\n")
    }

    /// Flushes buffered text to the OS and returns the file's length.
    pub fn flush(&mut self) -> Result<u64> {
        self.out.flush().map_err(|e| Error::io(&self.path, e))?;
        Ok(self.len)
    }

    /// Flushes and fsyncs (before a checkpoint records the length).
    pub fn sync(&mut self) -> Result<u64> {
        self.flush()?;
        self.out
            .get_ref()
            .sync_data()
            .map_err(|e| Error::io(&self.path, e))?;
        Ok(self.len)
    }
}

/// Writes an (N, 2) float64 array as NPY, atomically.
pub fn write_npy_xy(path: &Path, xy: &[crate::vec2::Vec2]) -> Result<()> {
    use npyz::WriterBuilder;
    let mut bytes = std::io::Cursor::new(Vec::new());
    {
        let mut w = npyz::WriteOptions::<f64>::new()
            .default_dtype()
            .shape(&[xy.len() as u64, 2])
            .writer(&mut bytes)
            .begin_nd()
            .map_err(|e| Error::io(path, e))?;
        for p in xy {
            w.push(&p.x).map_err(|e| Error::io(path, e))?;
            w.push(&p.y).map_err(|e| Error::io(path, e))?;
        }
        w.finish().map_err(|e| Error::io(path, e))?;
    }
    super::write_atomic(path, bytes.get_ref())
}

/// Removes temporary files that a killed atomic write left in `dir` (`*.<pid>.tmp`).
pub fn remove_stale_temps(dir: &Path) -> Result<()> {
    for sub in [dir.to_path_buf(), dir.join("snapshots")] {
        let Ok(entries) = std::fs::read_dir(&sub) else {
            continue;
        };
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().ends_with(".tmp") {
                std::fs::remove_file(e.path()).map_err(|err| Error::io(e.path(), err))?;
            }
        }
    }
    Ok(())
}
