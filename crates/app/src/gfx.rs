//! Drawing a frame: the scene (via `renderer`) into the window surface,
//! then the egui panels on top in the same encoder; optionally the
//! composited frame is read back for `--screenshot`.

use std::path::Path;

use anyhow::{Context as _, anyhow};
use glam::{Mat4, Vec3};
use renderer::{
    Acquired, DebugLines, FrameData, Gpu, Lighting, Model, ModelDraw, ModelId, OffscreenTarget, OrbitCamera,
};
use renderer::{PoseBinding, Quality, RenderSettings, Renderer, WindowSurface};

use crate::platform::{self, Instant};

/// A glTF character bound to the network's joints (see
/// [`PoseBinding::for_skeleton`]).
pub struct CharacterModel {
    pub model: Model,
    pub id: ModelId,
    binding: PoseBinding,
}

/// What egui produced this frame, ready to paint.
pub struct EguiFrame {
    pub jobs: Vec<egui::ClippedPrimitive>,
    pub textures: egui::TexturesDelta,
    pub pixels_per_point: f32,
    /// The scene's viewport (egui points): shapes over it are drawn every
    /// frame, the others (the panels) may come from the panel cache.
    pub viewport: egui::Rect,
    /// `jobs` hold the panels too (redraw the cache), not only the shapes
    /// over the viewport (see [`Gfx::panels_due`]).
    pub panels: bool,
}

/// Whether an egui shape or primitive with this clip rectangle is drawn
/// over the scene's viewport (else it lies on the panels beside it).
pub fn over_viewport(clip: egui::Rect, viewport: egui::Rect) -> bool {
    clip.intersect(viewport).is_positive()
}

/// The part of the window the scene is drawn in, in whole pixels, from the
/// viewport in physical pixels (min x, min y, max x, max y).
pub fn visible_rect(viewport_px: [f32; 4]) -> [u32; 4] {
    let [x0, y0, x1, y1] = viewport_px;
    [x0.max(0.0).floor() as u32, y0.max(0.0).floor() as u32, x1.max(0.0).ceil() as u32, y1.max(0.0).ceil() as u32]
}

/// The panels as last rasterised: on a software rasteriser egui's panels
/// (text, plots) cost about as much as the scene, so they are redrawn into
/// this texture only a few times a second and copied into every frame
/// around the scene (a copy is a memcpy; shapes over the viewport are drawn
/// every frame on top).
struct PanelCache {
    texture: wgpu::Texture,
    view: wgpu::TextureView,
    /// The visible rectangle the panels were drawn around.
    around: [u32; 4],
    drawn_at: Option<Instant>,
}

/// The scene of one frame.
pub struct Scene<'a> {
    pub camera: &'a OrbitCamera,
    /// The part of the window not covered by panels, in physical pixels
    /// (min x, min y, max x, max y): the camera centres the view there.
    pub viewport_px: [f32; 4],
    /// The user's dog's joints (world matrices).
    pub joint_world: &'a [Mat4],
    /// The other dogs, drawn as more instances of the same character.
    pub crowd: &'a [controller::Character],
    pub show_mesh: bool,
    pub lines: &'a DebugLines,
    pub focus: Vec3,
}

/// How far from the watched dog other dogs still cast shadows (m).
const CROWD_SHADOW_REACH_M: f32 = 8.0;

pub enum Drawn {
    Frame,
    /// Nothing drawn (minimised, surface busy or just reconfigured).
    Skipped,
}

pub struct Gfx {
    pub gpu: Gpu,
    pub surface: WindowSurface<'static>,
    pub window: platform::WindowHandle,
    renderer: Renderer,
    egui_renderer: egui_wgpu::Renderer,
    pub character: CharacterModel,
    /// The network's joint names and standing pose, kept for characters
    /// loaded later.
    joint_names: Vec<String>,
    standing: Vec<Mat4>,
    node_world: Vec<Mat4>,
    palette: Vec<Mat4>,
    /// Every dog's palette back to back (the user's first): one instanced draw.
    palettes: Vec<Mat4>,
    lighting: Lighting,
    /// The surface can be copied from (needed for screenshots).
    can_read_back: bool,
    /// The last frame: submitted, presented by [`Gfx::present`] after the
    /// next frame's simulation steps, which so run while the GPU (or a
    /// software rasteriser's threads) still draw it.
    pending: Option<wgpu::SurfaceTexture>,
    /// What the View panel says about the settings chosen for the adapter.
    pub render_note: String,
    /// The panels' background (linear RGB), painted by the renderer around
    /// the viewport (see [`Gfx::take_panel_fill`]).
    panel_fill: Vec3,
    /// The adapter is a software rasteriser (lavapipe, WARP, …).
    software: bool,
    /// Seconds between redraws of the panels (0: every frame; see [`PanelCache`]).
    panel_period_s: f32,
    /// The surface can be copied into (the panel cache needs it).
    can_copy_in: bool,
    panel_cache: Option<PanelCache>,
    /// The egui primitives' clip rectangles while some are hidden for a pass.
    clips: Vec<egui::Rect>,
}

/// The most dog triangles a frame draws (`--triangle-budget`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TriangleBudget {
    /// [`SOFTWARE_TRIANGLE_BUDGET`] on a software rasteriser, none on a GPU.
    Auto,
    Off,
    Triangles(u32),
}

/// The user's dog at full detail (always: it is drawn first), the nearest
/// of the crowd at the reduced level, the rest coarse: 64 dogs on lavapipe
/// at 1280×720 draw 11.5 fps with it against 9.2–10.7 with 30 000, which
/// gave the nearest dog full detail too (docs/performance.md).
pub const SOFTWARE_TRIANGLE_BUDGET: u32 = 20_000;

impl TriangleBudget {
    pub fn triangles(self, software: bool) -> Option<u32> {
        match self {
            TriangleBudget::Auto => software.then_some(SOFTWARE_TRIANGLE_BUDGET),
            TriangleBudget::Off => None,
            TriangleBudget::Triangles(n) => Some(n),
        }
    }
}

/// Threads of the crowd's step on a software rasteriser. The rasteriser's
/// threads keep both cores busy, so a step split in two waits for its
/// preempted half: on one thread 256 dogs on lavapipe spent 66–87 ms of
/// simulation a drawn frame against 94–108 ms on two (docs/performance.md).
pub const SOFTWARE_CROWD_THREADS: usize = 1;

/// The crowd's animation budget (`--crowd-budget-ms`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CrowdBudget {
    /// The controller's default, on a GPU and on a software rasteriser
    /// alike: there the crowd runs on one thread
    /// ([`SOFTWARE_CROWD_THREADS`]), and half the budget (2.5 ms) left every
    /// dog of 64 at the 16-frame interval where 5 ms keeps the nearest 16
    /// at full rate, for the same frame rate (docs/performance.md).
    Auto,
    Ms(f32),
}

impl CrowdBudget {
    pub fn ms(self) -> f32 {
        match self {
            CrowdBudget::Auto => controller::DEFAULT_BUDGET_MS,
            CrowdBudget::Ms(ms) => ms,
        }
    }
}

/// How often the panels are redrawn on a software rasteriser by default:
/// the plots still move smoothly, and most frames only copy them.
pub const SOFTWARE_PANEL_HZ: f32 = 10.0;

/// Opens the GPU for `window`: its surface and a device that presents to it
/// (blocking until both are ready; the web's platform opens them asynchronously).
#[cfg(not(target_family = "wasm"))]
pub fn open_gpu(
    window: &platform::WindowHandle,
    display: platform::DisplayHandle,
) -> anyhow::Result<(Gpu, wgpu::Surface<'static>)> {
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_with_display_handle_from_env(Box::new(display)));
    let surface = instance.create_surface(window.clone()).context("creating the window surface")?;
    let gpu = Gpu::with_instance(instance, Some(&surface)).context("opening the GPU")?;
    Ok((gpu, surface))
}

impl Gfx {
    /// Draws into `window` on `gpu` through `surface`, and binds `character` to the network's
    /// joints through their `standing` pose
    /// ([`Character::standing_world_matrices`](controller::Character::standing_world_matrices)).
    /// `quality` picks the render settings ([`Quality::Auto`]: cheap ones on
    /// a software rasteriser, full ones on a GPU).
    // The window, its device and surface, the character and its binding, and two settings.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        window: platform::WindowHandle,
        gpu: Gpu,
        surface: wgpu::Surface<'static>,
        character: Model,
        joint_names: &[&str],
        standing: &[Mat4],
        quality: Quality,
        triangle_budget: TriangleBudget,
    ) -> anyhow::Result<Gfx> {
        let size = window.inner_size();
        let mut surface = WindowSurface::new(&gpu, surface, size.width, size.height);
        // Screenshots copy from the surface texture; ask for that where the surface allows it.
        let caps = surface.surface.get_capabilities(&gpu.adapter);
        let can_read_back = caps.usages.contains(wgpu::TextureUsages::COPY_SRC);
        if can_read_back {
            surface.config.usage |= wgpu::TextureUsages::COPY_SRC;
        }
        let info = gpu.adapter.get_info();
        let software = renderer::is_software_adapter(&info);
        let can_copy_in = software && caps.usages.contains(wgpu::TextureUsages::COPY_DST);
        if can_copy_in {
            surface.config.usage |= wgpu::TextureUsages::COPY_DST;
        }
        if software {
            // A software rasteriser has no display refresh to wait for: waiting
            // for the previous present only idles the cores (measured: +2 fps on lavapipe).
            surface.config.present_mode = wgpu::PresentMode::AutoNoVsync;
        }
        surface.surface.configure(&gpu.device, &surface.config);
        let format = surface.format();
        tracing::info!(adapter = %gpu.adapter_summary(), ?format, "window surface");
        let (w, h) = (surface.config.width, surface.config.height);
        let settings = RenderSettings::preset(quality, &info);
        let render_note = match (software, quality) {
            // A browser's WebGPU may name no adapter: then the backend says what it is.
            (true, Quality::Auto) if info.name.is_empty() => {
                format!("software renderer ({:?}): cheap settings", info.backend)
            }
            (true, Quality::Auto) => format!("software renderer ({}): cheap settings", short_name(&info.name)),
            (false, Quality::Auto) => "GPU: full settings".to_string(),
            (_, q) => format!("--quality {q}"),
        };
        tracing::info!(?settings, note = %render_note, "render settings");
        let mut renderer = Renderer::with_settings(&gpu, format, w, h, settings);
        renderer.set_triangle_budget(triangle_budget.triangles(software));
        let egui_renderer = egui_wgpu::Renderer::new(&gpu.device, format, egui_wgpu::RendererOptions::default());
        let character = bind_character(&mut renderer, character, joint_names, standing)?;
        Ok(Gfx {
            gpu,
            surface,
            window,
            renderer,
            egui_renderer,
            character,
            joint_names: joint_names.iter().map(|s| s.to_string()).collect(),
            standing: standing.to_vec(),
            node_world: Vec::new(),
            palette: Vec::new(),
            palettes: Vec::new(),
            lighting: Lighting::default(),
            can_read_back,
            pending: None,
            render_note,
            panel_fill: Vec3::ZERO,
            software,
            panel_period_s: 0.0,
            can_copy_in,
            panel_cache: None,
            clips: Vec::new(),
        })
    }

    /// The renderer clears the window around the scene's viewport to the
    /// panels' fill colour and egui's panels are made transparent: on a
    /// software rasteriser egui's blended fill of two large panels costs a
    /// good part of a frame, a clear almost nothing.
    pub fn take_panel_fill(&mut self, ctx: &egui::Context) {
        let fill = egui::Rgba::from(ctx.global_style().visuals.panel_fill);
        self.panel_fill = Vec3::new(fill.r(), fill.g(), fill.b());
        ctx.all_styles_mut(|s| s.visuals.panel_fill = egui::Color32::TRANSPARENT);
        if self.software {
            // Feathering (anti-aliased edges) doubles egui's triangles; a CPU
            // rasteriser pays for each one (measured: +2 fps on lavapipe).
            ctx.tessellation_options_mut(|o| o.feathering = false);
        }
    }

    /// How often the panels are redrawn by default: [`SOFTWARE_PANEL_HZ`] on
    /// a software rasteriser, every frame (0) on a GPU.
    pub fn default_panel_hz(&self) -> f32 {
        if self.can_copy_in { SOFTWARE_PANEL_HZ } else { 0.0 }
    }

    /// Redraw the panels at most `hz` times a second (0: every frame, as
    /// also where the surface cannot be copied into).
    pub fn set_panel_hz(&mut self, hz: f32) {
        self.panel_period_s = if hz > 0.0 && hz.is_finite() && self.can_copy_in { 1.0 / hz } else { 0.0 };
        if self.panel_period_s == 0.0 {
            self.panel_cache = None;
        }
    }

    /// Whether this frame must draw the panels (else only the shapes over
    /// the viewport need tessellating): always without the cache, else when
    /// the cache is older than the period, another size, or was drawn
    /// around another `visible` rectangle (see [`visible_rect`]).
    pub fn panels_due(&self, visible: [u32; 4]) -> bool {
        let Some(cache) = self.panel_cache.as_ref().filter(|_| self.panel_period_s > 0.0) else { return true };
        let (w, h) = self.size_px();
        cache.around != visible
            || (cache.texture.width(), cache.texture.height()) != (w, h)
            || cache.drawn_at.is_none_or(|t| t.elapsed().as_secs_f32() >= self.panel_period_s)
    }

    /// The render settings in force (see [`Renderer::settings`]).
    /// Whether the adapter is a software rasteriser (lavapipe, WARP).
    pub fn is_software(&self) -> bool {
        self.software
    }

    /// What the renderer drew in the last frame.
    pub fn frame_stats(&self) -> renderer::FrameStats {
        self.renderer.stats()
    }

    pub fn render_settings(&self) -> RenderSettings {
        self.renderer.settings()
    }

    /// The most MSAA samples the surface format allows.
    pub fn max_samples(&self) -> u32 {
        self.renderer.max_samples()
    }

    /// Applies render settings; nothing happens when they are the current ones.
    pub fn set_render_settings(&mut self, settings: RenderSettings) {
        self.renderer.set_settings(settings);
    }

    /// Loads another glTF character; on error the current one stays.
    pub fn load_character(&mut self, source: &mann_builtin::Source) -> anyhow::Result<()> {
        self.set_character(mann_builtin::load_character(source)?)
    }

    /// Draws `model` from now on, bound to the network's joints; on error
    /// the current character stays.
    pub fn set_character(&mut self, model: Model) -> anyhow::Result<()> {
        self.character = bind_character(&mut self.renderer, model, &self.joint_names, &self.standing)?;
        Ok(())
    }

    /// The network's joint names and the standing pose the character is aligned to.
    pub fn skeleton(&self) -> (&[String], &[Mat4]) {
        (&self.joint_names, &self.standing)
    }

    /// Re-aligns the character to a new standing pose of the network's
    /// joints (after another network was loaded).
    pub fn align_to_standing(&mut self, standing: &[Mat4]) {
        self.character.binding.align_rotations_to_reference(&self.character.model, standing);
        self.standing.clear();
        self.standing.extend_from_slice(standing);
    }

    /// Draws `terrain` as the ground (`None`: the flat grid); on error the
    /// current ground stays.
    pub fn set_ground(&mut self, terrain: Option<&terrain::Terrain>) -> anyhow::Result<()> {
        let field = terrain.map(|t| renderer::HeightField {
            width: t.width(),
            depth: t.depth(),
            extent_m: t.extent_m(),
            heights_m: t.heights_m(),
        });
        Ok(self.renderer.set_ground(field)?)
    }

    /// Presents the frame the last [`Gfx::draw`] submitted, if any (also
    /// before the surface changes or goes away: a surface must not be
    /// reconfigured or dropped while one of its textures is held).
    pub fn present(&mut self) {
        if let Some(frame) = self.pending.take() {
            self.window.pre_present_notify();
            self.gpu.queue.present(frame);
        }
    }

    pub fn resize(&mut self, width: u32, height: u32) {
        self.present();
        if self.surface.resize(&self.gpu.device, width, height) {
            self.renderer.resize(width, height);
        }
    }

    pub fn size_px(&self) -> (u32, u32) {
        (self.surface.config.width, self.surface.config.height)
    }

    /// Draws the scene and the panels; with `screenshot`, also writes the
    /// composited frame to that PNG before presenting it.
    pub fn draw(&mut self, scene: &Scene, egui: EguiFrame, screenshot: Option<&Path>) -> anyhow::Result<Drawn> {
        let EguiFrame { mut jobs, mut textures, pixels_per_point, viewport, panels } = egui;
        self.present();
        let frame = match self.surface.acquire(&self.gpu.device) {
            Acquired::Frame(f) => f,
            Acquired::Skip => {
                drain(&mut textures, &mut self.egui_renderer, &self.gpu);
                return Ok(Drawn::Skipped);
            }
            Acquired::Lost => {
                tracing::warn!("window surface lost; creating a new one");
                let surface =
                    self.gpu.instance.create_surface(self.window.clone()).context("re-creating the surface")?;
                self.surface.replace(&self.gpu.device, surface);
                drain(&mut textures, &mut self.egui_renderer, &self.gpu);
                return Ok(Drawn::Skipped);
            }
        };
        let (w, h) = self.size_px();
        if (frame.texture.width(), frame.texture.height()) != (w, h) {
            // The surface changed size under us; draw the next one.
            drain(&mut textures, &mut self.egui_renderer, &self.gpu);
            return Ok(Drawn::Skipped);
        }
        let view = self.surface.view(&frame);

        let c = &self.character;
        self.palettes.clear();
        let dogs = std::iter::once(scene.joint_world).chain(scene.crowd.iter().map(|d| d.joint_world_matrices()));
        for joint_world in dogs {
            c.binding.node_world(&c.model, joint_world, &mut self.node_world);
            c.model.palette_from_world(&self.node_world, Mat4::IDENTITY, &mut self.palette);
            self.palettes.extend_from_slice(&self.palette);
        }
        // Culling spheres come from each palette (the renderer's, around the posed mesh).
        // The user's dog is its own draw, first: a triangle budget is spent
        // draw by draw, so it always gets full detail.
        let (user, crowd) = self.palettes.split_at(self.palette.len());
        let draws = [
            ModelDraw { model: c.id, palettes: user, bounds: &[] },
            ModelDraw { model: c.id, palettes: crowd, bounds: &[] },
        ];
        let mut camera = scene.camera.matrices(aspect(scene.viewport_px));
        camera.proj = viewport_shift(scene.viewport_px, w as f32, h as f32) * camera.proj;
        let frame_data = FrameData {
            camera,
            lighting: self.lighting,
            models: if scene.show_mesh { &draws[..] } else { &[] },
            lines: scene.lines,
            shadow_focus: (scene.focus, 1.2),
            // With a crowd the shadow map widens to the visible dogs nearby;
            // alone, it stays as sharp as one dog's.
            shadow_reach_m: if scene.crowd.is_empty() { 0.0 } else { CROWD_SHADOW_REACH_M },
            ground: true,
        };
        // The panels cover the rest of the window: the scene is drawn where it is seen.
        let visible = visible_rect(scene.viewport_px);
        self.renderer.set_visible_rect(Some(visible), self.panel_fill);
        let device = &self.gpu.device;
        let queue = &self.gpu.queue;
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("frame") });
        self.renderer.render(&mut encoder, &view, &frame_data);

        for (id, deltas) in textures.set.drain() {
            for delta in &deltas {
                self.egui_renderer.update_texture(device, queue, id, delta);
            }
        }
        let screen = egui_wgpu::ScreenDescriptor { size_in_pixels: [w, h], pixels_per_point };
        let extra = self.egui_renderer.update_buffers(device, queue, &mut encoder, &jobs, &screen);
        if self.panel_period_s > 0.0 {
            if panels {
                let format = self.surface.format();
                let cache = PanelCache::ensure(&mut self.panel_cache, device, format, w, h, visible);
                let fill = self.panel_fill;
                let target = PanelTarget { cache, fill, clips: &mut self.clips };
                draw_panels(&self.egui_renderer, target, &mut encoder, &mut jobs, &screen, viewport, visible);
            }
            if let Some(cache) = &self.panel_cache {
                copy_around(&mut encoder, &cache.texture, &frame.texture, cache.around);
            }
        }
        {
            let pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("egui"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations { load: wgpu::LoadOp::Load, store: wgpu::StoreOp::Store },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            self.egui_renderer.render(&mut pass.forget_lifetime(), &jobs, &screen);
        }
        queue.submit(extra.into_iter().chain([encoder.finish()]));
        for id in textures.free.drain() {
            self.egui_renderer.free_texture(&id);
        }

        if let Some(path) = screenshot {
            self.save_frame(&frame.texture, path)?;
        }
        self.pending = Some(frame);
        Ok(Drawn::Frame)
    }

    fn save_frame(&self, texture: &wgpu::Texture, path: &Path) -> anyhow::Result<()> {
        if !self.can_read_back {
            return Err(anyhow!("this window surface cannot be read back (no COPY_SRC); no screenshot"));
        }
        let target = OffscreenTarget {
            texture: texture.clone(),
            view: texture.create_view(&wgpu::TextureViewDescriptor::default()),
            width: texture.width(),
            height: texture.height(),
        };
        let mut image = target.read_rgba(&self.gpu.device, &self.gpu.queue)?;
        if matches!(texture.format(), wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb) {
            for px in image.pixels_mut() {
                px.0.swap(0, 2);
            }
        }
        // The surface's alpha is whatever the compositor wants; a PNG should be opaque.
        for px in image.pixels_mut() {
            px.0[3] = 255;
        }
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        image.save(path).with_context(|| format!("writing screenshot {}", path.display()))?;
        tracing::info!(path = %path.display(), width = image.width(), height = image.height(), "screenshot");
        Ok(())
    }
}

impl Drop for Gfx {
    fn drop(&mut self) {
        self.present();
    }
}

fn bind_character(
    renderer: &mut Renderer,
    model: Model,
    joint_names: &[impl AsRef<str>],
    standing: &[Mat4],
) -> anyhow::Result<CharacterModel> {
    let binding = PoseBinding::for_skeleton(&model, joint_names, standing).with_context(|| {
        format!("{}: cannot drive this character with the network's joints", model.source.display())
    })?;
    let id = renderer.add_model(&model);
    tracing::info!(file = %model.source.display(), driven = binding.driven_nodes(), "character");
    Ok(CharacterModel { model, id, binding })
}

/// "llvmpipe" from "llvmpipe (LLVM 15.0.6, 256 bits)".
fn short_name(name: &str) -> &str {
    name.split(" (").next().unwrap_or(name)
}

/// Textures egui sent this frame must be applied even when nothing is drawn.
fn drain(textures: &mut egui::TexturesDelta, renderer: &mut egui_wgpu::Renderer, gpu: &Gpu) {
    for (id, deltas) in textures.set.drain() {
        for delta in &deltas {
            renderer.update_texture(&gpu.device, &gpu.queue, id, delta);
        }
    }
    for id in textures.free.drain() {
        renderer.free_texture(&id);
    }
}

impl PanelCache {
    /// The cache for a `w`×`h` target (made or remade at that size).
    fn ensure<'a>(
        slot: &'a mut Option<PanelCache>,
        device: &wgpu::Device,
        format: wgpu::TextureFormat,
        w: u32,
        h: u32,
        visible: [u32; 4],
    ) -> &'a mut PanelCache {
        if slot.as_ref().is_some_and(|c| (c.texture.width(), c.texture.height()) != (w, h)) {
            *slot = None;
        }
        slot.get_or_insert_with(|| {
            let texture = renderer::texture_2d(
                device,
                "panel cache",
                wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
                format,
                wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            );
            let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
            PanelCache { texture, view, around: visible, drawn_at: None }
        })
    }
}

/// Where [`draw_panels`] draws: the cache, the panels' fill (linear RGB)
/// and a buffer for the primitives' clip rectangles.
struct PanelTarget<'a> {
    cache: &'a mut PanelCache,
    fill: Vec3,
    clips: &'a mut Vec<egui::Rect>,
}

/// Rasterises the primitives beside the viewport into the panel cache
/// (cleared to the panels' fill), and leaves in `jobs` only those over the
/// viewport for the window pass: a hidden primitive gets an empty clip
/// rectangle, which egui-wgpu skips while keeping its buffers in step.
fn draw_panels(
    egui_renderer: &egui_wgpu::Renderer,
    target: PanelTarget,
    encoder: &mut wgpu::CommandEncoder,
    jobs: &mut [egui::ClippedPrimitive],
    screen: &egui_wgpu::ScreenDescriptor,
    viewport: egui::Rect,
    visible: [u32; 4],
) {
    let PanelTarget { cache, fill, clips } = target;
    clips.clear();
    clips.extend(jobs.iter().map(|j| j.clip_rect));
    for j in jobs.iter_mut() {
        if over_viewport(j.clip_rect, viewport) {
            j.clip_rect = egui::Rect::ZERO;
        }
    }
    let clear = wgpu::Color { r: fill.x as f64, g: fill.y as f64, b: fill.z as f64, a: 1.0 };
    let pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some("egui panels"),
        color_attachments: &[Some(wgpu::RenderPassColorAttachment {
            view: &cache.view,
            depth_slice: None,
            resolve_target: None,
            ops: wgpu::Operations { load: wgpu::LoadOp::Clear(clear), store: wgpu::StoreOp::Store },
        })],
        depth_stencil_attachment: None,
        timestamp_writes: None,
        occlusion_query_set: None,
        multiview_mask: None,
    });
    egui_renderer.render(&mut pass.forget_lifetime(), jobs, screen);
    for (j, clip) in jobs.iter_mut().zip(clips.iter()) {
        j.clip_rect = if over_viewport(*clip, viewport) { *clip } else { egui::Rect::ZERO };
    }
    cache.around = visible;
    cache.drawn_at = Some(Instant::now());
}

/// Copies everything of `from` outside the rectangle `around` (min x, min y,
/// max x, max y) into `to` (same size and format).
fn copy_around(encoder: &mut wgpu::CommandEncoder, from: &wgpu::Texture, to: &wgpu::Texture, around: [u32; 4]) {
    let (w, h) = (to.width().min(from.width()), to.height().min(from.height()));
    let [x0, y0, x1, y1] = [around[0].min(w), around[1].min(h), around[2].min(w), around[3].min(h)];
    // Left and right strips at full height, above and below the rectangle between them.
    for [x, y, cw, ch] in
        [[0, 0, x0, h], [x1, 0, w - x1, h], [x0, 0, x1.saturating_sub(x0), y0], [x0, y1, x1.saturating_sub(x0), h - y1]]
    {
        if cw == 0 || ch == 0 {
            continue;
        }
        let at = |texture| wgpu::TexelCopyTextureInfo {
            texture,
            mip_level: 0,
            origin: wgpu::Origin3d { x, y, z: 0 },
            aspect: wgpu::TextureAspect::All,
        };
        encoder.copy_texture_to_texture(
            at(from),
            at(to),
            wgpu::Extent3d { width: cw, height: ch, depth_or_array_layers: 1 },
        );
    }
}

fn aspect(r: [f32; 4]) -> f32 {
    (r[2] - r[0]).max(1.0) / (r[3] - r[1]).max(1.0)
}

/// Maps the NDC square of a projection made for the viewport rectangle `r`
/// onto that rectangle of the whole `w`×`h` target, so the scene is framed
/// in the space the panels leave free while still filling the window.
fn viewport_shift(r: [f32; 4], w: f32, h: f32) -> Mat4 {
    let sx = (r[2] - r[0]).max(1.0) / w;
    let sy = (r[3] - r[1]).max(1.0) / h;
    let cx = (r[0] + r[2]) / w - 1.0;
    let cy = 1.0 - (r[1] + r[3]) / h;
    Mat4::from_translation(Vec3::new(cx, cy, 0.0)) * Mat4::from_scale(Vec3::new(sx, sy, 1.0))
}
