//! `renderer`: draws skinned glTF characters (the project's generated dog or
//! any glTF 2.0 file) with wgpu, into a window surface or an offscreen
//! texture with the same code, and generates the project's dog model.
//!
//! Data flow: [`Model::load`] → [`PoseBinding::new`] (pose joint names →
//! nodes) → [`PoseBinding::node_world`] + [`Model::palette_from_world`] for
//! each pose → [`Renderer::render`] with a [`FrameData`]. The renderer knows
//! poses only as joint names and world matrices; it does not depend on the
//! motion crate or the network.

pub mod camera;
pub mod dog;
pub mod error;
pub mod gpu;
pub mod lines;
pub mod model;
pub mod pose;
pub mod renderer;
pub mod snapshot;

/// Re-exported so callers name the same versions.
pub use glam;
pub use image;

pub use camera::{CameraMatrices, OrbitCamera};
pub use error::{GltfError, RenderError};
pub use gpu::{Acquired, Gpu, OFFSCREEN_FORMAT, OffscreenTarget, WindowSurface};
pub use lines::DebugLines;
pub use model::{MAX_GLTF_BYTES, MAX_TEXTURE_SIZE, Model, Vertex, skin_position};
pub use pose::{Pose, PoseBinding};
pub use renderer::{FrameData, Lighting, ModelDraw, ModelId, Renderer};
pub use snapshot::{Snapshot, View};

/// Renders one frame into `target` and reads it back.
pub fn render_to_image(
    gpu: &Gpu,
    renderer: &mut Renderer,
    target: &OffscreenTarget,
    frame: &FrameData,
) -> Result<image::RgbaImage, RenderError> {
    let mut encoder = gpu.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("frame") });
    renderer.render(&mut encoder, &target.view, frame);
    gpu.queue.submit([encoder.finish()]);
    target.read_rgba(&gpu.device, &gpu.queue)
}
