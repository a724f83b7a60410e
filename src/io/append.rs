//! Append-only text files (tables and dumps) whose length and prefix checksum a checkpoint
//! records.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// Where an append-only file stood at a checkpoint: its length and the CRC-32 of those bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Mark {
    /// Length in bytes.
    pub len: u64,
    /// CRC-32 of the first `len` bytes.
    pub crc: u32,
}

/// Checks that the first `mark.len` bytes of `path` are the ones a checkpoint recorded,
/// without changing the file.
pub fn verify(path: &Path, mark: Mark) -> Result<()> {
    let mut f = File::open(path).map_err(|e| Error::io(path, e))?;
    let actual = f.metadata().map_err(|e| Error::io(path, e))?.len();
    let bad = |msg: String| Error::Checkpoint {
        path: path.to_path_buf(),
        msg,
    };
    if actual < mark.len {
        return Err(bad(format!(
            "is {actual} bytes long, shorter than the {} the checkpoint recorded",
            mark.len
        )));
    }
    let mut h = crc32fast::Hasher::new();
    let mut left = mark.len;
    let mut buf = vec![0u8; 1 << 16];
    while left > 0 {
        let n = (buf.len() as u64).min(left) as usize;
        f.read_exact(&mut buf[..n])
            .map_err(|e| Error::io(path, e))?;
        h.update(&buf[..n]);
        left -= n as u64;
    }
    if h.finalize() != mark.crc {
        return Err(bad(format!(
            "its first {} bytes (what the checkpoint covers) were edited since the checkpoint: they no longer match its checksum; restore the file, or start the run again with --force",
            mark.len
        )));
    }
    Ok(())
}

/// An append-only text file (a CSV table or a dump) whose length is recorded at checkpoints,
/// so that a resumed run can cut what was written after the last one.
#[derive(Debug)]
pub struct AppendFile {
    path: PathBuf,
    out: BufWriter<File>,
    len: u64,
    /// CRC-32 of everything written so far.
    crc: crc32fast::Hasher,
}

impl AppendFile {
    /// Creates (truncates) the file and writes `header` if given.
    pub fn create(path: &Path, header: Option<&str>) -> Result<AppendFile> {
        let f = File::create(path).map_err(|e| Error::io(path, e))?;
        let mut a = AppendFile {
            path: path.to_path_buf(),
            out: BufWriter::new(f),
            len: 0,
            crc: crc32fast::Hasher::new(),
        };
        if let Some(h) = header {
            a.write_line(h)?;
        }
        Ok(a)
    }

    /// Opens an existing file for appending after cutting it to `mark.len` bytes, once
    /// [`verify`] has checked those.
    pub fn reopen(path: &Path, mark: Mark) -> Result<AppendFile> {
        verify(path, mark)?;
        let len = mark.len;
        let mut f = OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(|e| Error::io(path, e))?;
        f.set_len(len).map_err(|e| Error::io(path, e))?;
        f.seek(SeekFrom::Start(len))
            .map_err(|e| Error::io(path, e))?;
        Ok(AppendFile {
            path: path.to_path_buf(),
            out: BufWriter::new(f),
            len,
            crc: crc32fast::Hasher::new_with_initial_len(mark.crc, len),
        })
    }

    /// Appends `text` (no newline added).
    pub fn write(&mut self, text: &str) -> Result<()> {
        self.out
            .write_all(text.as_bytes())
            .map_err(|e| Error::io(&self.path, e))?;
        self.len += text.len() as u64;
        self.crc.update(text.as_bytes());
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

    /// Flushes and fsyncs (before a checkpoint records the mark).
    pub fn sync(&mut self) -> Result<Mark> {
        self.flush()?;
        self.out
            .get_ref()
            .sync_data()
            .map_err(|e| Error::io(&self.path, e))?;
        Ok(Mark {
            len: self.len,
            crc: self.crc.clone().finalize(),
        })
    }
}
