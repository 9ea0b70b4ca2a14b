//! The scene renderer: a thin owner of the GPU resources. Pipelines and
//! targets are built once (and again when [`RenderSettings`] change),
//! models are uploaded once ([`Renderer::add_model`]); `render` records one
//! frame: it culls and sorts the instances, uploads what the frame needs,
//! and records the passes (shadow maps, then characters, ground, sky,
//! blended surfaces and debug lines in one pass, multisampled and resolved,
//! optionally at a reduced size and scaled up into the caller's target
//! view).
//!
//! Where the rest lives: bind group and vertex layouts in `layouts`, the
//! pipeline builders in `pipelines`, the render targets in `targets`, model
//! upload and levels of detail in `upload`, the per-frame uniform block and
//! shadow maps in `globals`, culling and sorting in `culling`, and the
//! passes themselves in `passes`.

use glam::{Mat4, Vec3};

use crate::culling::{BlendOrder, CullView, InstanceBuffers};
use crate::globals::{Globals, LightViews};
use crate::gpu::Gpu;
use crate::instances::{BoundingSphere, FrameStats, Frustum, palette_sphere};
use crate::layouts::{Layouts, PaletteStorage};
use crate::lines::LineBuffer;
use crate::model::Model;
use crate::passes::Passes;
use crate::pipelines::Pipelines;
use crate::settings::RenderSettings;
use crate::targets::{Targets, max_sample_count, upscale_sampler};
use crate::terrain_mesh::{GpuTerrain, HeightField, MAX_TERRAIN_VERTICES, TerrainMesh};
use crate::upload::{GpuModel, MaterialDefaults};

pub use crate::frame::{FrameData, Lighting, ModelDraw, ModelId};

/// The default of [`Renderer::set_lod_radius_px`]: a dog about 70 px long.
pub const DEFAULT_LOD_RADIUS_PX: f32 = 40.0;

/// Owns every pipeline and GPU resource; draws into any view of `color_format`.
pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    color_format: wgpu::TextureFormat,
    /// The most samples `color_format` allows (4 or 1).
    max_samples: u32,
    settings: RenderSettings,
    layouts: Layouts,
    globals: Globals,
    material_defaults: MaterialDefaults,
    upscale_sampler: wgpu::Sampler,
    /// Mesh pipelines exist for the kinds some uploaded model uses.
    pipelines: Pipelines,
    lines: LineBuffer,
    models: Vec<GpuModel>,
    targets: Targets,
    /// The height field drawn instead of the flat ground (`set_ground`).
    terrain: Option<GpuTerrain>,
    /// The part of the target that is seen (x0, y0, x1, y1 in target
    /// pixels) and the colour the rest is cleared to.
    visible: Option<([u32; 4], wgpu::Color)>,
    blend_order: BlendOrder,
    instances: InstanceBuffers,
    stats: FrameStats,
    /// Instances whose sphere's projected radius is below this (target
    /// pixels) draw the reduced level of detail; 0: never.
    lod_radius_px: f32,
    triangle_budget: Option<u32>,
}

impl Renderer {
    /// Builds pipelines for targets of `color_format` and size `width`×`height`
    /// with the full-quality [`RenderSettings::HIGH`] (4× MSAA, or 1× if the
    /// format cannot be multisampled).
    pub fn new(gpu: &Gpu, color_format: wgpu::TextureFormat, width: u32, height: u32) -> Renderer {
        Renderer::with_settings(gpu, color_format, width, height, RenderSettings::default())
    }

    /// As [`new`](Self::new), with `settings` (see [`RenderSettings::for_adapter`]).
    pub fn with_settings(
        gpu: &Gpu,
        color_format: wgpu::TextureFormat,
        width: u32,
        height: u32,
        settings: RenderSettings,
    ) -> Renderer {
        let palette = PaletteStorage::for_device(&gpu.device);
        Renderer::with_palette_storage(gpu, color_format, width, height, settings, palette)
    }

    /// As [`with_settings`](Self::with_settings), with the palettes in
    /// `palette` whatever the device supports best (a texture works
    /// everywhere; a buffer needs vertex-stage storage buffers).
    pub fn with_palette_storage(
        gpu: &Gpu,
        color_format: wgpu::TextureFormat,
        width: u32,
        height: u32,
        settings: RenderSettings,
        palette: PaletteStorage,
    ) -> Renderer {
        let Gpu { device, queue, adapter, .. } = gpu;
        let max_samples = max_sample_count(adapter, color_format);
        let settings = effective(settings, max_samples);
        let layouts = Layouts::new(device, palette);
        let globals = Globals::new(device, &layouts, settings.shadow_map_size);
        let pipelines = Pipelines::new(device, &layouts, color_format, settings, &Default::default());
        let upscale_sampler = upscale_sampler(device);
        let targets = Targets::new(device, &layouts, &upscale_sampler, color_format, &settings, width, height);
        tracing::debug!(?color_format, ?settings, ?palette, width, height, "renderer ready");
        Renderer {
            device: device.clone(),
            queue: queue.clone(),
            color_format,
            max_samples,
            settings,
            globals,
            material_defaults: MaterialDefaults::new(device, queue),
            upscale_sampler,
            pipelines,
            lines: LineBuffer::new(device),
            models: Vec::new(),
            targets,
            terrain: None,
            visible: None,
            blend_order: BlendOrder::default(),
            instances: InstanceBuffers::new(device, &layouts),
            layouts,
            stats: FrameStats::default(),
            lod_radius_px: DEFAULT_LOD_RADIUS_PX,
            triangle_budget: None,
        }
    }

    /// Where the skinning palettes live on this device.
    pub fn palette_storage(&self) -> PaletteStorage {
        self.layouts.palette_storage
    }

    pub fn color_format(&self) -> wgpu::TextureFormat {
        self.color_format
    }

    /// Samples per pixel of the scene (1 or 4).
    pub fn sample_count(&self) -> u32 {
        self.settings.msaa_samples
    }

    /// The settings in force: those asked for, brought into range and to
    /// what the target format supports (4× MSAA may be 1×).
    pub fn settings(&self) -> RenderSettings {
        self.settings
    }

    /// The most MSAA samples the target format allows (4 or 1).
    pub fn max_samples(&self) -> u32 {
        self.max_samples
    }

    /// Applies new settings, rebuilding only what they change (the shadow
    /// map, targets, pipelines); nothing happens if they equal the current
    /// ones. Not for every frame: rebuilding pipelines compiles shaders.
    pub fn set_settings(&mut self, settings: RenderSettings) {
        let new = effective(settings, self.max_samples);
        let old = self.settings;
        if new == old {
            return;
        }
        self.settings = new;
        if new.shadow_map_size.max(1) != self.globals.shadow_size {
            self.globals = Globals::new(&self.device, &self.layouts, new.shadow_map_size);
        }
        let shaders_differ = (new.msaa_samples, new.shadows(), new.shadow_filter, new.sky, new.ground)
            != (old.msaa_samples, old.shadows(), old.shadow_filter, old.sky, old.ground);
        if shaders_differ {
            let kinds = self.pipelines.kinds();
            self.pipelines = Pipelines::new(&self.device, &self.layouts, self.color_format, new, &kinds);
        }
        if (new.msaa_samples, new.render_scale) != (old.msaa_samples, old.render_scale) {
            self.rebuild_targets(self.targets.width, self.targets.height);
        }
        tracing::info!(settings = ?new, "render settings");
    }

    /// Only the rectangle `[x0, y0, x1, y1]` of the target (in its pixels) is
    /// seen, the rest is covered (an application's panels): the scene is
    /// drawn there alone and the rest is cleared to `outside` (linear RGB),
    /// so panels drawn on top may leave their background transparent (a
    /// clear costs a software rasteriser next to nothing, a blended fill a
    /// lot). `None`: all of it. Cheap; may change every frame.
    pub fn set_visible_rect(&mut self, rect: Option<[u32; 4]>, outside: Vec3) {
        let outside = wgpu::Color { r: outside.x as f64, g: outside.y as f64, b: outside.z as f64, a: 1.0 };
        self.visible = rect.map(|r| (r, outside));
    }

    /// The target's size (the scene may be drawn smaller, see
    /// [`RenderSettings::render_scale`]).
    pub fn size(&self) -> (u32, u32) {
        (self.targets.width, self.targets.height)
    }

    /// The size the scene is drawn at.
    pub fn scene_size(&self) -> (u32, u32) {
        (self.targets.scene_width, self.targets.scene_height)
    }

    /// Recreates the depth and MSAA targets for a new target size.
    pub fn resize(&mut self, width: u32, height: u32) {
        let (width, height) = (width.max(1), height.max(1));
        if (width, height) != self.size() {
            self.rebuild_targets(width, height);
        }
    }

    /// The ground: `Some` draws `field` (its mesh built and uploaded once,
    /// here, decimated to at most [`MAX_TERRAIN_VERTICES`]), `None` the flat
    /// grid on y = 0. An invalid field is an error and changes nothing.
    pub fn set_ground(&mut self, field: Option<HeightField>) -> Result<(), crate::RenderError> {
        self.terrain = match field {
            Some(f) => {
                let mesh = TerrainMesh::build(&f, MAX_TERRAIN_VERTICES).map_err(crate::RenderError::Ground)?;
                tracing::debug!(vertices = mesh.vertices.len(), stride = mesh.stride, "terrain mesh");
                Some(GpuTerrain::new(&self.device, &mesh))
            }
            None => None,
        };
        Ok(())
    }

    fn rebuild_targets(&mut self, width: u32, height: u32) {
        self.targets = Targets::new(
            &self.device,
            &self.layouts,
            &self.upscale_sampler,
            self.color_format,
            &self.settings,
            width,
            height,
        );
    }

    /// Uploads a model's meshes, materials and textures.
    pub fn add_model(&mut self, model: &Model) -> ModelId {
        let gpu = GpuModel::upload(&self.device, &self.queue, &self.layouts, &self.material_defaults, model);
        for p in &gpu.primitives {
            self.pipelines.ensure(&self.device, &self.layouts, p.kind);
        }
        self.blend_order.reserve_for(&gpu);
        self.models.push(gpu);
        ModelId(self.models.len() - 1)
    }

    /// Matrices per instance palette of `model` (its [`Model::palette`]'s
    /// length): [`ModelDraw::palettes`] holds this many per instance.
    pub fn palette_len(&self, model: ModelId) -> usize {
        self.models.get(model.0).map_or(1, |m| m.palette_len)
    }

    /// The sphere an instance of `model` posed by `palette` is culled by
    /// when its draw gives none: around each palette slot's sphere of the
    /// vertices it moves, so it contains the posed mesh (a few centimetres
    /// larger than the mesh's own). `None` for a non-finite palette.
    pub fn instance_bounds(&self, model: ModelId, palette: &[Mat4]) -> Option<BoundingSphere> {
        palette_sphere(&self.models.get(model.0)?.slot_spheres, palette)
    }

    /// Instances whose bounding sphere covers a radius below `px` target
    /// pixels draw their reduced level of detail (about a quarter of the
    /// triangles), and the crowd's shadow map takes it for all; 0 turns it
    /// off. Default [`DEFAULT_LOD_RADIUS_PX`]. Cheap; may change any frame.
    pub fn set_lod_radius_px(&mut self, px: f32) {
        self.lod_radius_px = if px.is_finite() { px.max(0.0) } else { 0.0 };
    }

    /// At most `triangles` character triangles a frame in the scene pass
    /// (`None`, the default: no limit). Nearest first, each visible
    /// instance takes the finest level of detail that still fits — full,
    /// reduced, then a coarse level of about a sixteenth of the triangles,
    /// which every instance gets once the budget is spent — so a crowd's
    /// cost stays bounded on a software rasteriser, whose vertex stage
    /// runs on one thread. With a budget the shadow maps follow: the
    /// focus's draws each caster at its scene level (coarse when outside
    /// the view), the crowd's at the coarse level. Cheap; may change any
    /// frame.
    pub fn set_triangle_budget(&mut self, triangles: Option<u32>) {
        self.triangle_budget = triangles;
    }

    /// Triangles of `model` at each level of detail: full, reduced,
    /// coarse (a primitive without a level counts its next finer one).
    pub fn level_triangles(&self, model: ModelId) -> [u32; 3] {
        self.models.get(model.0).map_or([0; 3], GpuModel::level_triangles)
    }

    /// Triangles of `model` at full and at reduced detail (primitives
    /// without a reduced level count the same in both).
    pub fn triangle_counts(&self, model: ModelId) -> (usize, usize) {
        self.models.get(model.0).map_or((0, 0), GpuModel::triangle_counts)
    }

    /// What the last frame drew: instances asked for, drawn, shadow
    /// casters, clamped, mesh draw calls.
    pub fn stats(&self) -> FrameStats {
        self.stats
    }

    /// Records one frame into `encoder`, drawing into `target` (a view of a
    /// texture of this renderer's colour format and size).
    pub fn render(&mut self, encoder: &mut wgpu::CommandEncoder, target: &wgpu::TextureView, frame: &FrameData) {
        let (device, queue) = (&self.device, &self.queue);
        // What each pass draws: the instances the camera and each shadow map see.
        let view_proj = frame.camera.proj * frame.camera.view;
        let view = CullView::new(frame, view_proj, self.targets.height, self.lod_radius_px, self.triangle_budget);
        // With a budget the focus's casters take their scene level and the
        // crowd's the coarse one; without, full detail and the reduced one.
        let reduced = self.lod_radius_px > 0.0;
        let (focus_level, crowd_level) = match (self.triangle_budget, reduced) {
            (Some(_), _) => (None, Some(2)),
            (None, true) => (Some(0), Some(1)),
            (None, false) => (Some(0), Some(0)),
        };
        let mut stats = self.instances.prepare(device, queue, &self.layouts, &self.models, frame, &view);
        let lights = LightViews::new(frame, stats.shadow_radius_m);
        if self.settings.shadows() {
            stats.shadow_casters =
                self.instances.cull_shadow_casters(&Frustum::from_view_proj(lights.focus), 0, focus_level);
            if lights.crowd_shadow {
                // The crowd's box contains the focus's: its casters are all of them.
                stats.shadow_casters =
                    self.instances.cull_shadow_casters(&Frustum::from_view_proj(lights.crowd), 1, crowd_level);
            }
        }
        if !lights.crowd_shadow {
            stats.shadow_radius_m = frame.shadow_focus.1;
        }
        // What the shaders read this frame.
        self.instances.upload_lists(device, queue);
        self.globals.write(queue, frame, view_proj, &lights);
        self.lines.upload(device, queue, frame.lines);
        self.blend_order.sort(frame, &self.models, &self.instances.draws);

        let passes = self.passes(frame);
        if self.settings.shadows() {
            stats.mesh_draw_calls += passes.shadow(encoder, 0);
            if lights.crowd_shadow {
                stats.mesh_draw_calls += passes.shadow(encoder, 1);
            }
        }
        let scene_target = self.targets.scaled.as_ref().map_or(target, |(view, _)| view);
        stats.mesh_draw_calls += passes.scene(encoder, scene_target);
        passes.upscale(encoder, target);
        self.stats = stats;
    }

    /// The passes over this frame's prepared resources.
    fn passes<'a>(&'a self, frame: &'a FrameData<'a>) -> Passes<'a> {
        Passes {
            frame,
            models: &self.models,
            instances: &self.instances,
            blend_order: &self.blend_order,
            pipelines: &self.pipelines,
            globals: &self.globals,
            targets: &self.targets,
            terrain: self.terrain.as_ref(),
            lines: &self.lines.buffer,
            visible: self.visible,
            sky: self.settings.sky,
        }
    }
}

/// `settings` in range and within what the target format allows.
fn effective(settings: RenderSettings, max_samples: u32) -> RenderSettings {
    let s = settings.sanitized();
    RenderSettings { msaa_samples: s.msaa_samples.min(max_samples), ..s }
}
