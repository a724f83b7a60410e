//! Append-only text files (tables and dumps) whose length a checkpoint records.

use crate::error::{Error, Result};
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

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
