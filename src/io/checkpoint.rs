//! Checkpoint bytes: a magic header, a format version, the body's length and CRC-32, then the
//! postcard-encoded body; written atomically. A flipped byte, a truncated file or garbage
//! appended is refused before any of the body is trusted.

use crate::error::{Error, Result};
use serde::{de::DeserializeOwned, Serialize};
use std::path::Path;

const MAGIC: &[u8; 7] = b"JAMFLOW";
/// The byte format written: `JAMFLOW3`, u64 body length, u32 CRC-32 of the body (both
/// little-endian), body. Format 3 added the atom ids of the discs (which a locality sort
/// permutes); format 2 (the same without them) and 1 (no checksum) are refused.
pub const FORMAT: u8 = b'3';
const HEAD: usize = MAGIC.len() + 1 + 8 + 4;

/// Writes `value` to `path` atomically (temp file + rename).
pub fn save<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let body = postcard::to_stdvec(value).map_err(|e| Error::Checkpoint {
        path: path.to_path_buf(),
        msg: e.to_string(),
    })?;
    let mut bytes = MAGIC.to_vec();
    bytes.push(FORMAT);
    bytes.extend_from_slice(&(body.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&crc32fast::hash(&body).to_le_bytes());
    bytes.extend_from_slice(&body);
    super::write_atomic(path, &bytes)
}

/// The verified body of the checkpoint `bytes` read from `path`.
pub fn verify<'a>(path: &Path, bytes: &'a [u8]) -> Result<&'a [u8]> {
    let bad = |msg: String| Error::Checkpoint {
        path: path.to_path_buf(),
        msg,
    };
    if bytes.len() < MAGIC.len() + 1 || &bytes[..MAGIC.len()] != MAGIC {
        return Err(bad("not a jamflow checkpoint (bad magic)".into()));
    }
    match bytes[MAGIC.len()] {
        FORMAT => {}
        b'1' => {
            return Err(bad(
                "written in checkpoint format 1 (jamflow 0.1.0 before checksums), which cannot be verified; start the run again with --force"
                    .into(),
            ))
        }
        v => {
            return Err(bad(format!(
                "checkpoint format {:?} is not one this jamflow {} reads (format {:?}); resume it with the jamflow that wrote it",
                v as char,
                env!("CARGO_PKG_VERSION"),
                FORMAT as char
            )))
        }
    }
    if bytes.len() < HEAD {
        return Err(bad(format!("truncated: {} bytes", bytes.len())));
    }
    let at = MAGIC.len() + 1;
    let len = u64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes"));
    let crc = u32::from_le_bytes(bytes[at + 8..HEAD].try_into().expect("4 bytes"));
    let body = &bytes[HEAD..];
    if (body.len() as u64) < len {
        return Err(bad(format!(
            "truncated: the body has {} of its {len} bytes",
            body.len()
        )));
    }
    if (body.len() as u64) > len {
        return Err(bad(format!(
            "{} bytes of garbage after its end",
            body.len() as u64 - len
        )));
    }
    if crc32fast::hash(body) != crc {
        return Err(bad(
            "checksum mismatch: the file was changed or damaged after it was written".into(),
        ));
    }
    Ok(body)
}

/// Decodes the leading part `H` of a verified body (a version header), ignoring the rest.
pub fn peek<H: DeserializeOwned>(body: &[u8]) -> Option<H> {
    postcard::take_from_bytes(body).ok().map(|(h, _)| h)
}

/// Decodes a verified body.
pub fn decode<T: DeserializeOwned>(path: &Path, body: &[u8]) -> Result<T> {
    postcard::from_bytes(body).map_err(|e| Error::Checkpoint {
        path: path.to_path_buf(),
        msg: format!("corrupt: {e}"),
    })
}

/// Reads a checkpoint written by [`save`].
pub fn load<T: DeserializeOwned>(path: &Path) -> Result<T> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    decode(path, verify(path, &bytes)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_flipped_byte_truncation_and_appendix_is_refused() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("c.bin");
        save(&p, &(7u32, vec![1.5f64; 20], String::from("x"))).unwrap();
        let good = std::fs::read(&p).unwrap();
        let back: (u32, Vec<f64>, String) = load(&p).unwrap();
        assert_eq!(back.0, 7);
        for i in 0..good.len() {
            let mut b = good.clone();
            b[i] ^= 0x10;
            assert!(verify(&p, &b).is_err(), "flipped byte {i} accepted");
        }
        for n in 0..good.len() {
            assert!(verify(&p, &good[..n]).is_err(), "truncated to {n} accepted");
        }
        let mut b = good.clone();
        b.push(0);
        assert!(verify(&p, &b).is_err());
        let mut old = b"JAMFLOW1".to_vec();
        old.extend_from_slice(&good[HEAD..]);
        let e = verify(&p, &old).unwrap_err().to_string();
        assert!(e.contains("format 1"), "{e}");
    }
}
