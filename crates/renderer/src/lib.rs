//! `renderer`: draws skinned glTF characters (the project's dog or any
//! glTF 2.0 file) with wgpu, into a window surface or an offscreen texture
//! with the same code. It is runtime only: the project's dog is authored
//! offline by the `dog-asset` crate.
//!
//! Data flow: [`Model::load`] → [`PoseBinding::new`] (pose joint names →
//! nodes; [`PoseBinding::for_skeleton`] for a skeleton with its own joint
//! frames) → [`PoseBinding::node_world`] + [`Model::palette_from_world`] for
//! each pose → [`Renderer::render`] with a [`FrameData`]. The renderer knows
//! poses only as joint names and world matrices; it does not depend on the
//! motion crate or the network. A [`ModelDraw`] draws any number of
//! instances of a model (a crowd) in one draw call per primitive, culled
//! against the view, with [`FrameStats`] of what the last frame drew.
//!
//! Drawing one frame offscreen (needs a GPU adapter; lavapipe will do):
//!
//! ```no_run
//! use renderer::glam::Mat4;
//! use renderer::{DebugLines, Model, PoseBinding, Snapshot, View};
//!
//! let model = Model::load("assets/dog.glb")?;
//! // Drive the model by joint name from some skeleton's world matrices
//! // (here its own rest pose, so nothing moves).
//! let names = ["Hips", "Spine", "Head"];
//! let rest = model.rest_world();
//! let joint_world: Vec<Mat4> = names.iter().map(|n| rest[model.node_index(n).unwrap()]).collect();
//! let binding = PoseBinding::new(&model, &names, &[])?;
//! let mut node_world = Vec::new();
//! binding.node_world(&model, &joint_world, &mut node_world);
//!
//! let mut snapshot = Snapshot::new(model, 640, 360)?;
//! let camera = snapshot.camera(View::ThreeQuarter);
//! snapshot.render(&node_world, &camera, &DebugLines::default())?.save("dog.png")?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod animation;
pub mod camera;
mod culling;
pub mod error;
mod frame;
mod globals;
pub mod gpu;
pub mod instances;
mod layouts;
pub mod lines;
mod mesh_kind;
pub mod model;
mod passes;
mod pipelines;
pub mod pose;
pub mod renderer;
pub mod settings;
// Offscreen renders open a device by blocking, which the web cannot.
#[cfg(not(target_family = "wasm"))]
pub mod snapshot;
mod targets;
pub mod terrain_mesh;
mod upload;

/// Re-exported so callers name the same versions.
pub use glam;
pub use image;

pub use animation::NodeAnimation;
pub use camera::{CameraMatrices, OrbitCamera};
pub use error::{GltfError, RenderError};
pub use gpu::{Acquired, Gpu, OFFSCREEN_FORMAT, OffscreenTarget, WindowSurface, texture_2d};
pub use instances::{BoundingSphere, FrameStats, MAX_INSTANCES};
pub use layouts::PaletteStorage;
pub use lines::DebugLines;
pub use model::{AlphaMode, MAX_GLTF_BYTES, MAX_TEXTURE_SIZE, Material, Model, Vertex, skin_position};
pub use pose::{Pose, PoseBinding};
pub use renderer::{DEFAULT_LOD_RADIUS_PX, FrameData, Lighting, ModelDraw, ModelId, Renderer};
pub use settings::{GroundStyle, Quality, RenderSettings, ShadowFilter, SkyStyle, is_software_adapter};
#[cfg(not(target_family = "wasm"))]
pub use snapshot::{Snapshot, View};
pub use terrain_mesh::{HeightField, MAX_TERRAIN_VERTICES, TerrainMesh};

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
