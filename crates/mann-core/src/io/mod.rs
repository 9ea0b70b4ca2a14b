//! Model files: the project's safetensors format and the original
//! AI4Animation parameter folder.

mod ai4animation;
mod rows;
mod safetensors_file;

use std::path::Path;

pub use ai4animation::{AI4ANIMATION_REQUIRED_FILES, load_ai4animation};
pub use rows::rows_from_le;
pub use safetensors_file::{FORMAT_VERSION, load_safetensors, load_safetensors_from_bytes, save_safetensors};

use crate::{MannParameters, ModelError};

/// How to read a model whose files do not record everything.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LoadOptions {
    /// The normalised input dimensions that feed the gating network, for an
    /// AI4Animation folder (its files do not record them). `None`: the
    /// paper's [`crate::PAPER_GATING_INDICES`], which needs a gating network
    /// with 19 inputs. A project model file records its own; indices given
    /// for one must match them.
    pub gating_indices: Option<Vec<usize>>,
}

/// Loads either kind of model: a folder is read as an AI4Animation parameter
/// folder with the paper's gating inputs, a file as the project's
/// safetensors. See [`load_model_with`] for folders gated otherwise.
pub fn load_model(path: &Path) -> Result<MannParameters, ModelError> {
    load_model_with(path, &LoadOptions::default())
}

/// [`load_model`] with options.
pub fn load_model_with(path: &Path, options: &LoadOptions) -> Result<MannParameters, ModelError> {
    let indices = options.gating_indices.as_deref();
    if path.is_dir() {
        return load_ai4animation(path, indices);
    }
    let params = load_safetensors(path)?;
    if indices.is_some() && params.config.kind != crate::ModelKind::Mann {
        return Err(ModelError::Metadata {
            path: path.to_path_buf(),
            key: "gating_indices".into(),
            message: format!("given, but the file is a {}, which has no gating network", params.config.kind.describe()),
        });
    }
    match indices {
        Some(given) if given != params.config.gating_indices.as_slice() => Err(ModelError::Metadata {
            path: path.to_path_buf(),
            key: "gating_indices".into(),
            message: format!("the file records {:?}, {given:?} were asked for", params.config.gating_indices),
        }),
        _ => Ok(params),
    }
}

/// Largest model file (or AI4Animation folder, all files together) read:
/// 256 MiB, 64 million float32 parameters, twelve times the paper's network.
pub const MAX_MODEL_BYTES: u64 = 256 << 20;

/// Reads a whole file of at most [`MAX_MODEL_BYTES`]. Reading stops at the
/// limit, so a device or pipe (`/dev/zero`) ends in an error too.
pub(crate) fn read_file(path: &Path) -> Result<Vec<u8>, ModelError> {
    use std::io::Read;
    let io = |source| ModelError::Io { path: path.to_path_buf(), source };
    let mut bytes = Vec::new();
    std::fs::File::open(path).map_err(io)?.take(MAX_MODEL_BYTES + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > MAX_MODEL_BYTES {
        return Err(ModelError::Format {
            path: path.to_path_buf(),
            message: format!("larger than {MAX_MODEL_BYTES} bytes, the most a model file may have"),
        });
    }
    Ok(bytes)
}

/// Little-endian f32 from raw bytes; `path` names the file in errors.
pub(crate) fn f32_from_le(path: &Path, bytes: &[u8]) -> Result<Vec<f32>, ModelError> {
    if !bytes.len().is_multiple_of(4) {
        return Err(ModelError::Format {
            path: path.to_path_buf(),
            message: format!("{} bytes is not a whole number of float32 values", bytes.len()),
        });
    }
    Ok(bytes.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect())
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder,
/// then a rename, so an interrupted write never leaves a half model.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), ModelError> {
    let io = |source| ModelError::Io { path: path.to_path_buf(), source };
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    std::fs::write(&tmp, bytes).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io(e)
    })
}
