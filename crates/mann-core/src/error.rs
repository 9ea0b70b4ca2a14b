use std::path::PathBuf;

/// Errors from reading, writing or validating a model.
///
/// Every variant that concerns a file names it, so that a user who passes the
/// wrong folder sees which file is at fault and why.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Format { path: PathBuf, message: String },
    #[error("{path}: tensor `{tensor}` is missing")]
    MissingTensor { path: PathBuf, tensor: String },
    #[error("{path}: tensor `{tensor}` expects shape {expected:?}, found {found:?}")]
    Shape { path: PathBuf, tensor: String, expected: Vec<usize>, found: Vec<usize> },
    #[error("{path}: tensor `{tensor}` has a non-finite value ({value}) at element {index}")]
    NotFinite { path: PathBuf, tensor: String, index: usize, value: f32 },
    #[error("{path}: tensor `{tensor}` element {index} is {value:e}; expected {expected}")]
    OutOfRange { path: PathBuf, tensor: String, index: usize, value: f32, expected: &'static str },
    #[error("{path}: metadata `{key}`: {message}")]
    Metadata { path: PathBuf, key: String, message: String },
    #[error("invalid model configuration: {0}")]
    Config(String),
}

/// A buffer handed to an evaluation call has the wrong length.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{buffer} buffer has {found} values, expected {expected}")]
pub struct ShapeError {
    pub buffer: &'static str,
    pub expected: usize,
    pub found: usize,
}

impl ShapeError {
    pub(crate) fn check(buffer: &'static str, expected: usize, found: usize) -> Result<(), Self> {
        if expected == found { Ok(()) } else { Err(Self { buffer, expected, found }) }
    }
}
