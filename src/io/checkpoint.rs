//! Checkpoints: postcard-encoded, with a magic header and a format version, written atomically.

use crate::error::{Error, Result};
use serde::{de::DeserializeOwned, Serialize};
use std::path::Path;

const MAGIC: &[u8; 8] = b"JAMFLOW1";

/// Writes `value` to `path` atomically (temp file + rename).
pub fn save<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let body = postcard::to_stdvec(value).map_err(|e| Error::Checkpoint {
        path: path.to_path_buf(),
        msg: e.to_string(),
    })?;
    let mut bytes = MAGIC.to_vec();
    bytes.extend_from_slice(&body);
    super::write_atomic(path, &bytes)
}

/// Reads a checkpoint written by [`save`].
pub fn load<T: DeserializeOwned>(path: &Path) -> Result<T> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let bad = |msg: String| Error::Checkpoint {
        path: path.to_path_buf(),
        msg,
    };
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Err(bad("not a jamflow checkpoint (bad magic)".into()));
    }
    postcard::from_bytes(&bytes[MAGIC.len()..]).map_err(|e| bad(format!("corrupt: {e}")))
}
