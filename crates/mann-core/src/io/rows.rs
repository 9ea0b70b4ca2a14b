//! Raw rows (`mann predict`): little-endian float32, row-major, no header.

use std::path::Path;

use crate::ModelError;

/// Rows of `dims` finite values from raw bytes; `path` names the file in errors.
pub fn rows_from_le(bytes: &[u8], dims: usize, path: &Path) -> Result<Vec<f32>, ModelError> {
    let err = |message: String| ModelError::Format { path: path.to_path_buf(), message };
    if dims == 0 || !bytes.len().is_multiple_of(4 * dims) {
        return Err(err(format!("{} bytes is not a whole number of rows of {dims} float32 values", bytes.len())));
    }
    let x: Vec<f32> = bytes.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
    if let Some(i) = x.iter().position(|v| !v.is_finite()) {
        return Err(err(format!("row {}, column {} is not a finite number", i / dims, i % dims)));
    }
    Ok(x)
}
