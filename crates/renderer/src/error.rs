//! Typed errors of the renderer: every message names the file (or the GPU
//! step) and the problem.

use std::path::PathBuf;

/// Loading a glTF character failed.
#[derive(Debug, thiserror::Error)]
pub enum GltfError {
    #[error("{file}: cannot read glTF: {source}")]
    Read {
        file: PathBuf,
        #[source]
        source: gltf::Error,
    },
    /// The file parsed, but uses something this renderer does not draw
    /// (or violates the spec in a way the parser lets through).
    #[error("{file}: {problem}")]
    Unsupported { file: PathBuf, problem: String },
}

/// Setting up or using the GPU failed.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("no GPU adapter: {0}")]
    NoAdapter(#[from] wgpu::RequestAdapterError),
    #[error("cannot create the GPU device: {0}")]
    NoDevice(#[from] wgpu::RequestDeviceError),
    #[error("reading the frame back from the GPU failed: {0}")]
    Readback(String),
    #[error("cannot write {file}: {problem}")]
    Write { file: PathBuf, problem: String },
    #[error("a pose cannot be bound to the skin: {0}")]
    Binding(String),
    #[error("cannot draw this ground: {0}")]
    Ground(String),
}
