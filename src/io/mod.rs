//! File formats only: LAMMPS data and dump files, NPY arrays, checkpoint bytes, append-only
//! tables, and atomic writes. Nothing here knows what a run is.

pub mod append;
pub mod checkpoint;
pub mod lammps;
pub mod npy;

use crate::error::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` atomically: a temporary file in the same directory, fsync, then
/// rename, so that a reader (or a killed run) never sees half a file. A failed write removes
/// its temporary file, and the error names `path`, never the temporary one; a `path` that is
/// a directory is the caller's mistake (an input error), refused before anything is written.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    if path.is_dir() {
        return Err(Error::invalid(
            "output file",
            path.display(),
            "is a directory: give a file name",
        ));
    }
    let tmp = temp_path(path);
    let written = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)
    })();
    written.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, e)
    })
}

/// Reads a text file; a file that is not UTF-8 text (a binary file given by mistake) is a
/// parse error naming the file and the line of the first bad byte.
pub fn read_text(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let line = 1 + e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count();
        Error::Parse {
            path: path.to_path_buf(),
            line,
            msg: format!("not a text file (byte {at} is not UTF-8)"),
        }
    })
}

/// Formats a float with the shortest text that reads back to the same bits: plain for
/// 1e-4 <= |x| < 1e15 (and 0), scientific otherwise.
pub fn fmt_f64(x: f64) -> String {
    let a = x.abs();
    if a == 0.0 || (1e-4..1e15).contains(&a) || !a.is_finite() {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// Formats a float for people: 6 significant digits, shortest form (0.8600000000000048 is
/// `0.86`, 1.2421234e-3 is `0.00124212`, 3e-15 is `3e-15`). Machine files use [`fmt_f64`].
pub fn fmt_human(x: f64) -> String {
    fmt_digits(x, 6)
}

/// Formats a float to `digits` significant digits, shortest form (see [`fmt_human`]).
pub fn fmt_digits(x: f64, digits: usize) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    let rounded: f64 = format!("{x:.*e}", digits.max(1) - 1)
        .parse()
        .expect("a formatted float parses");
    fmt_f64(rounded)
}

fn temp_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".{}.tmp", std::process::id()));
    path.with_file_name(name)
}

/// Removes temporary files that a killed atomic write left in `dir` (`*.<pid>.tmp`).
pub fn remove_stale_temps(dir: &Path) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    for e in entries.flatten() {
        if e.file_name().to_string_lossy().ends_with(".tmp") {
            std::fs::remove_file(e.path()).map_err(|err| Error::io(e.path(), err))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod human_tests {
    use super::*;

    #[test]
    fn human_numbers_have_six_significant_digits() {
        assert_eq!(fmt_human(0.8600000000000048), "0.86");
        assert_eq!(fmt_human(1.2421234e-3), "0.00124212");
        assert_eq!(fmt_human(3e-15), "3e-15");
        assert_eq!(fmt_human(-0.00056), "-0.00056");
        assert_eq!(fmt_human(900.0), "900");
        assert_eq!(fmt_digits(0.123456789, 3), "0.123");
        assert_eq!(fmt_human(f64::NAN), "NaN");
    }
}
