//! One character on the ground, rendered offscreen: what `mann render`, the
//! tests and the benchmark share.

use glam::{Mat4, Vec3};

use crate::camera::OrbitCamera;
use crate::error::RenderError;
use crate::gpu::{Gpu, OFFSCREEN_FORMAT, OffscreenTarget};
use crate::lines::DebugLines;
use crate::model::Model;
use crate::renderer::{FrameData, Lighting, ModelDraw, ModelId, Renderer};

/// Camera presets around a character that faces +z.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum View {
    Front,
    /// From the character's left (+x).
    Side,
    Top,
    ThreeQuarter,
}

impl std::str::FromStr for View {
    type Err = String;
    fn from_str(s: &str) -> Result<View, String> {
        match s {
            "front" => Ok(View::Front),
            "side" => Ok(View::Side),
            "top" => Ok(View::Top),
            "three-quarter" => Ok(View::ThreeQuarter),
            _ => Err(format!("unknown view '{s}' (front, side, top, three-quarter)")),
        }
    }
}

/// Yaw and pitch of a camera preset.
fn view_angles(view: View) -> (f32, f32) {
    match view {
        View::Front => (0.0, 0.12),
        View::Side => (std::f32::consts::FRAC_PI_2, 0.08),
        View::Top => (0.0, 1.45),
        View::ThreeQuarter => (0.75, 0.3),
    }
}

pub struct Snapshot {
    pub gpu: Gpu,
    pub renderer: Renderer,
    pub target: OffscreenTarget,
    pub model: Model,
    pub model_id: ModelId,
    pub lighting: Lighting,
    /// Rest-pose bounds of the model.
    pub bounds: (Vec3, Vec3),
    /// Draw the ground plane (off: sky only, handy for masks in tests).
    pub ground: bool,
    /// Draw the model (off: the empty scene).
    pub show_model: bool,
    palette: Vec<Mat4>,
}

impl Snapshot {
    pub fn new(model: Model, width: u32, height: u32) -> Result<Snapshot, RenderError> {
        let gpu = Gpu::headless()?;
        let mut renderer = Renderer::new(&gpu, OFFSCREEN_FORMAT, width, height);
        let model_id = renderer.add_model(&model);
        let target = OffscreenTarget::new(&gpu.device, width, height);
        let bounds = model.rest_bounds();
        Ok(Snapshot {
            gpu,
            renderer,
            target,
            model,
            model_id,
            lighting: Lighting::default(),
            bounds,
            ground: true,
            show_model: true,
            palette: Vec::new(),
        })
    }

    /// A camera that frames the rest-pose bounds from `view`.
    pub fn camera(&self, view: View) -> OrbitCamera {
        let mut c = OrbitCamera::default();
        (c.yaw_rad, c.pitch_rad) = view_angles(view);
        c.frame_box(self.bounds.0, self.bounds.1);
        // frame_box fits a sphere; the dog is long and low, so come closer.
        c.distance_m *= if view == View::Top { 0.95 } else { 0.8 };
        c
    }

    /// Renders the model with node world transforms `node_world`.
    pub fn render(
        &mut self,
        node_world: &[Mat4],
        camera: &OrbitCamera,
        lines: &DebugLines,
    ) -> Result<image::RgbaImage, RenderError> {
        self.model.palette_from_world(node_world, Mat4::IDENTITY, &mut self.palette);
        let (lo, hi) = self.bounds;
        let draws = [ModelDraw::single(self.model_id, &self.palette)];
        let draws = if self.show_model { &draws[..] } else { &[] };
        let frame = FrameData {
            camera: camera.matrices(self.target.width as f32 / self.target.height as f32),
            lighting: self.lighting,
            models: draws,
            lines,
            shadow_focus: ((lo + hi) * 0.5, (hi - lo).length() * 0.5 + 0.3),
            shadow_reach_m: 0.0,
            ground: self.ground,
        };
        crate::render_to_image(&self.gpu, &mut self.renderer, &self.target, &frame)
    }

    /// Renders instances of the model, their `palettes` back to back (see
    /// [`ModelDraw::palettes`]), bounds computed from the palettes; the
    /// shadow map covers `shadow_focus`, grown to the visible instances
    /// within `shadow_reach_m` (see [`FrameData::shadow_reach_m`]).
    pub fn render_instances(
        &mut self,
        palettes: &[Mat4],
        camera: &OrbitCamera,
        shadow_focus: (Vec3, f32),
        shadow_reach_m: f32,
    ) -> Result<image::RgbaImage, RenderError> {
        let draws = [ModelDraw { model: self.model_id, palettes, bounds: &[] }];
        let lines = DebugLines::default();
        let frame = FrameData {
            camera: camera.matrices(self.target.width as f32 / self.target.height as f32),
            lighting: self.lighting,
            models: if self.show_model { &draws[..] } else { &[] },
            lines: &lines,
            shadow_focus,
            shadow_reach_m,
            ground: self.ground,
        };
        crate::render_to_image(&self.gpu, &mut self.renderer, &self.target, &frame)
    }

    /// The ground: a height field, or `None` for the flat grid (the
    /// default). Move [`bounds`](Self::bounds) with the character so the
    /// shadow map covers it where it stands.
    pub fn set_ground(&mut self, field: Option<crate::HeightField>) -> Result<(), RenderError> {
        self.renderer.set_ground(field)
    }

    /// A camera that frames the joints `positions` from `view`: a box around
    /// the skeleton grown by `margin_m`, so that two characters in the same
    /// pose get the same camera whatever their meshes (a silhouette
    /// comparison; [`Snapshot::camera`] frames each mesh's own bounds).
    pub fn camera_on_skeleton(view: View, positions: &[Vec3], margin_m: f32) -> OrbitCamera {
        let (lo, hi) =
            positions.iter().fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
        let (lo, hi) = if lo.is_finite() && hi.is_finite() { (lo, hi) } else { (Vec3::ZERO, Vec3::ZERO) };
        let mut c = OrbitCamera::default();
        (c.yaw_rad, c.pitch_rad) = view_angles(view);
        c.frame_box(lo - Vec3::splat(margin_m), hi + Vec3::splat(margin_m));
        // As in `camera`: the sphere frame_box fits leaves a long, low dog small.
        c.distance_m *= if view == View::Top { 0.95 } else { 0.7 };
        c
    }

    /// The model's coverage in each of `poses` (node world transforms and a
    /// camera): 255 where it covers a pixel, 0 elsewhere. Each pose is drawn
    /// without ground or lines over a flat sky twice, the sky black and then
    /// white: the model's pixels are the same both times (the horizon colour
    /// lights nothing nearer than the fog's 20 m), the sky's differ by 765.
    /// A pixel is covered where they differ by less than half that, so an
    /// antialiased edge counts where the model covers half of it or more and
    /// alpha-tested cards where they draw.
    pub fn render_masks(&mut self, poses: &[(&[Mat4], OrbitCamera)]) -> Result<Vec<image::GrayImage>, RenderError> {
        let (settings, lighting, ground) = (self.renderer.settings(), self.lighting, self.ground);
        self.renderer.set_settings(crate::RenderSettings { sky: crate::SkyStyle::Flat, ..settings });
        self.ground = false;
        let lines = DebugLines::default();
        let render = |snap: &mut Snapshot, world: &[Mat4], camera: &OrbitCamera, horizon: f32| {
            snap.lighting = Lighting { horizon_color: Vec3::splat(horizon), ..lighting };
            snap.render(world, camera, &lines)
        };
        let masks = poses
            .iter()
            .map(|(world, camera)| {
                let black = render(self, world, camera, 0.0)?;
                let white = render(self, world, camera, 1.0)?;
                Ok(image::GrayImage::from_fn(black.width(), black.height(), |x, y| {
                    let (a, b) = (black.get_pixel(x, y).0, white.get_pixel(x, y).0);
                    let diff: u32 = (0..3).map(|i| u32::from(a[i].abs_diff(b[i]))).sum();
                    image::Luma([if diff < 765 / 2 { 255 } else { 0 }])
                }))
            })
            .collect();
        self.renderer.set_settings(settings);
        (self.lighting, self.ground) = (lighting, ground);
        masks
    }

    /// Intersection over union of two masks of the same size (covered: a
    /// value above 127), or `None` if the sizes differ or neither covers a pixel.
    pub fn mask_iou(a: &image::GrayImage, b: &image::GrayImage) -> Option<f32> {
        if a.dimensions() != b.dimensions() {
            return None;
        }
        let (mut both, mut either) = (0u64, 0u64);
        for (p, q) in a.pixels().zip(b.pixels()) {
            let (p, q) = (p.0[0] > 127, q.0[0] > 127);
            both += u64::from(p && q);
            either += u64::from(p || q);
        }
        (either > 0).then(|| both as f32 / either as f32)
    }

    /// Renders the rest pose.
    pub fn render_rest(&mut self, view: View) -> Result<image::RgbaImage, RenderError> {
        let world = self.model.rest_world();
        let camera = self.camera(view);
        self.render(&world, &camera, &DebugLines::default())
    }
}
