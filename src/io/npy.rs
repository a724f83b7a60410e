//! NPY arrays (numpy's format): the (N, 2) position snapshots.

use crate::error::{Error, Result};
use crate::vec2::Vec2;
use std::path::Path;

/// Writes an (N, 2) float64 array as NPY, atomically.
pub fn write_npy_xy(path: &Path, xy: &[Vec2]) -> Result<()> {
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

/// Reads `pos_<step>.npy` (an (N, 2) float64 array of unwrapped x, y) and returns y.
pub fn read_y(path: &Path) -> Result<Vec<f64>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let bad = |msg: String| Error::Parse {
        path: path.to_path_buf(),
        line: 1,
        msg,
    };
    let npy = npyz::NpyFile::new(&bytes[..]).map_err(|e| bad(e.to_string()))?;
    let shape = npy.shape().to_vec();
    if shape.len() != 2 || shape[1] != 2 {
        return Err(bad(format!(
            "expected an (N, 2) array, found shape {shape:?}"
        )));
    }
    let xy: Vec<f64> = npy.into_vec().map_err(|e| bad(e.to_string()))?;
    Ok(xy.chunks_exact(2).map(|p| p[1]).collect())
}
