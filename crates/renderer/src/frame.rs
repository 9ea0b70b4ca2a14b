//! What one frame shows, as the caller hands it to
//! [`Renderer::render`](crate::Renderer::render): the camera, the lighting,
//! the models' instances and the debug lines.

use glam::{Mat4, Vec3};

use crate::camera::CameraMatrices;
use crate::instances::BoundingSphere;
use crate::lines::DebugLines;

/// Sun, sky and ground (linear RGB).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    /// Unit vector from the scene towards the sun.
    pub to_light: Vec3,
    pub light_color: Vec3,
    pub sky_color: Vec3,
    pub horizon_color: Vec3,
    pub ground_color: Vec3,
    pub ambient: f32,
    /// Distance at which the grid has faded out (m).
    pub grid_fade_m: f32,
    /// Distance over which the scene fades into the horizon colour (m).
    pub fog_m: f32,
}

impl Default for Lighting {
    fn default() -> Self {
        Lighting {
            to_light: Vec3::new(0.45, 0.8, 0.35).normalize(),
            light_color: Vec3::new(1.7, 1.6, 1.45),
            sky_color: Vec3::new(0.30, 0.45, 0.75),
            horizon_color: Vec3::new(0.72, 0.78, 0.86),
            ground_color: Vec3::new(0.33, 0.32, 0.30),
            ambient: 0.55,
            grid_fade_m: 12.0,
            fog_m: 40.0,
        }
    }
}

/// A model uploaded with [`Renderer::add_model`](crate::Renderer::add_model).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ModelId(pub(crate) usize);

/// Copies (instances) of one model to draw this frame, each with its own
/// matrix palette (see [`Model::palette_from_world`](crate::Model::palette_from_world)): one draw call per
/// primitive for all of them, with the instances outside the view culled.
/// Several draws may name the same model.
#[derive(Clone, Copy, Debug)]
pub struct ModelDraw<'a> {
    pub model: ModelId,
    /// The palettes of all instances one after another: instance `i` is
    /// `palettes[i·L..(i+1)·L]` with `L` = [`Renderer::palette_len`](crate::Renderer::palette_len)
    /// (a trailing partial palette is ignored).
    pub palettes: &'a [Mat4],
    /// Each instance's world-space bounds for culling, by instance; an
    /// instance without one (an empty slice: all of them) gets a sphere
    /// computed from its palette ([`Renderer::instance_bounds`](crate::Renderer::instance_bounds)).
    pub bounds: &'a [BoundingSphere],
}

impl<'a> ModelDraw<'a> {
    /// One instance, its bounds computed from the palette.
    pub fn single(model: ModelId, palette: &'a [Mat4]) -> ModelDraw<'a> {
        ModelDraw { model, palettes: palette, bounds: &[] }
    }
}

/// Everything one frame shows.
#[derive(Clone, Copy, Debug)]
pub struct FrameData<'a> {
    pub camera: CameraMatrices,
    pub lighting: Lighting,
    pub models: &'a [ModelDraw<'a>],
    pub lines: &'a DebugLines,
    /// Sphere (centre, radius in m) the shadow map always covers: the
    /// character (or what the camera looks at).
    pub shadow_focus: (Vec3, f32),
    /// How far from the focus centre (m) the shadow map may grow to take in
    /// the instances the camera sees (each whole, or it does not count);
    /// at most this radius is covered, and what lies outside casts no
    /// shadow. Up to `shadow_focus`'s radius (0, say): just the focus, as
    /// sharp as the map allows.
    pub shadow_reach_m: f32,
    pub ground: bool,
}
