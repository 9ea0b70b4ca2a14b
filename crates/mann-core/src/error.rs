use std::path::{Path, PathBuf};

/// Errors from reading, writing or validating a model file.
///
/// Every variant names the file, so that a user who passes the wrong folder
/// sees which file is at fault and why.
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
    #[error("{path}: metadata `{key}`: {message}")]
    Metadata { path: PathBuf, key: String, message: String },
    /// The file holds the other kind of network than the one needed here.
    #[error("{path}: holds a {}, but a {} is needed here", found.describe(), expected.describe())]
    WrongKind { path: PathBuf, expected: crate::ModelKind, found: crate::ModelKind },
    /// The file was read, but the parameters it holds do not fit together.
    #[error("{path}: {source}")]
    Invalid {
        path: PathBuf,
        #[source]
        source: ParamsError,
    },
}

/// Sizes or parameters that do not fit together, found in memory (by
/// [`crate::MannConfig::validate`] or [`crate::MannParameters::validate`]).
/// Each variant names the field or tensor at fault; [`ParamsError::at`]
/// adds the file they came from, where there is one.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamsError {
    /// A field of [`crate::MannConfig`] is out of range.
    #[error("`{field}` {message}")]
    Config { field: &'static str, message: String },
    /// A tensor's size is not the one the configuration implies.
    #[error("tensor `{tensor}` expects shape {expected:?}, found {found:?}")]
    Shape { tensor: String, expected: Vec<usize>, found: Vec<usize> },
    #[error("tensor `{tensor}` has a non-finite value ({value}) at element {index}")]
    NotFinite { tensor: String, index: usize, value: f32 },
    /// A finite value no trained network or normalisation holds.
    #[error("tensor `{tensor}` element {index} is {value:e}; expected {expected}")]
    OutOfRange { tensor: String, index: usize, value: f32, expected: &'static str },
}

impl ParamsError {
    /// The same error, attributed to the model file `path`.
    pub fn at(self, path: &Path) -> ModelError {
        ModelError::Invalid { path: path.to_path_buf(), source: self }
    }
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
