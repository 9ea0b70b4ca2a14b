//! The application: one window, one redraw per event-loop turn (the
//! event loop and the window are the platform's, `crate::platform`).
//! Each frame: advance the fixed-step simulation by the elapsed time, run
//! the egui panels, draw scene + panels, then act on the panels' requests.

use std::path::PathBuf;

use anyhow::Context as _;
use glam::{Vec2, Vec3};
use renderer::lines::colors;
use renderer::{DebugLines, Model, OrbitCamera};

use crate::Args;
use crate::camera_rig::{CameraPreset, CameraRig, Subject};
use crate::gfx::{self, Drawn, EguiFrame, Gfx, Scene};
use crate::panels::{Panels, Requests, StatusLine, ViewOptions};
use crate::pick;
use crate::platform::{self, Instant};
use crate::sim::{self, Sim};
use controller::Key;

mod report;

/// The window's title.
pub const TITLE: &str = "mann-demo: Mode-Adaptive Neural Networks for Quadruped Motion Control";

/// What a key does besides steering the dog (the platform maps its keys to these).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shortcut {
    /// Show the user's dog again (Esc).
    YourDog,
    /// A camera preset (1–4).
    Camera(CameraPreset),
    /// The next camera preset (C).
    NextCamera,
}

/// Opens the window and runs until it is closed (or `--exit-after-s`).
#[cfg(not(target_family = "wasm"))]
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut app = App::new(args)?;
    platform::run(&mut app)?;
    if app.args.exit_after_s.is_some() {
        // One JSON line on stdout: what a sceptic needs to judge the run.
        println!("{}", app.summary());
    }
    Ok(())
}

impl App {
    /// Everything the command line names, loaded before a window opens
    /// (so a bad path is a plain error message), and the simulation set
    /// up; the platform then opens the window ([`App::open`]).
    pub fn new(args: Args) -> anyhow::Result<App> {
        let (model_source, character_source) = (args.model_source(), args.character_source());
        let model = sim::load_model_as(&model_source, args.precision)?;
        let character = mann_builtin::load_character(&character_source)
            .with_context(|| format!("loading character {character_source}"))?;
        let script = match &args.script {
            Some(p) => Some((p.clone(), sim::read_script(p)?)),
            None => None,
        };
        let mut sim = Sim::new(model, script)?;
        let terrain = sim::TerrainChoice::from_args(&args.terrain, args.terrain_extent_m, args.terrain_height_m)?;
        sim.set_terrain(sim::load_terrain(&terrain)?);
        sim.set_crowd_behaviour(args.crowd_behaviour);
        if let Some(r) = args.crowd_spawn_radius_m {
            if !(r.is_finite() && r > 0.0) {
                anyhow::bail!("--crowd-spawn-radius-m {r}: expected a positive distance in metres");
            }
            sim.set_crowd_spawn_radius_m(r);
        }
        sim.set_crowd_size(args.crowd).context("--crowd")?;
        if let Some(n) = args.select {
            if n == 0 || n > sim.crowd_len() {
                anyhow::bail!("--select {n}: the crowd's dogs are 1 to {} (--crowd)", sim.crowd_len());
            }
            sim.select(sim::Selection::Crowd(n - 1));
        }
        // The Files panel shows where each came from (a path, or "built-in model (…)").
        let mut panels = Panels::new(model_source.to_string(), character_source.to_string());
        panels.set_terrain(terrain);
        let mut app = App {
            args,
            sim,
            pending_character: Some(character),
            gfx: None,
            pads: platform::Gamepads::new(),
            egui_ctx: egui::Context::default(),
            camera: CameraRig::new(OrbitCamera {
                distance_m: 2.6,
                pitch_rad: 0.3,
                yaw_rad: 0.8,
                ..OrbitCamera::default()
            }),
            panels,
            lines: DebugLines::default(),
            last_frame: None,
            stats: RunStats::default(),
            paws: [None; 4],
            ground_y: 0.0,
            spheres: Vec::new(),
        };
        app.paws = motion::rig::find_paw_sites(app.sim.character().joint_names());
        // Until paws are in contact, the ground under the root.
        app.ground_y = ground_under_root(&app.sim);
        app.panels.weights.open = app.args.weights;
        if let Some(preset) = app.args.camera {
            app.camera.select(preset);
            let follow = app.panels.view.options.follow;
            app.camera.snap(&camera_subject(&app.sim, app.ground_y), follow);
        }
        Ok(app)
    }

    /// A file that came as bytes (dropped on the window or the page): a `.glb` or
    /// `.gltf` is a character, anything else is tried as a model. What came
    /// of it is the Files panel's status line; on error the dog keeps
    /// running on what it had.
    pub fn load_dropped(&mut self, name: &str, bytes: &[u8]) {
        let lower = name.to_ascii_lowercase();
        let status = if lower.ends_with(".glb") || lower.ends_with(".gltf") {
            let loaded = renderer::Model::from_slice(bytes, name)
                .with_context(|| format!("{name} is not a glTF character"))
                .and_then(|model| self.gfx.as_mut().context("the GPU is not open yet")?.set_character(model));
            match loaded {
                Ok(()) => {
                    self.panels.files.character_path = name.to_string();
                    StatusLine::ok(format!("loaded character {name}"))
                }
                Err(e) => StatusLine::error(format!("{e:#} (the current character is kept)")),
            }
        } else {
            match sim::load_model_bytes(name, bytes, self.args.precision).and_then(|m| self.sim.replace_model(m)) {
                Ok(()) => {
                    if let Some(gfx) = &mut self.gfx {
                        gfx.align_to_standing(self.sim.character().standing_world_matrices());
                    }
                    self.panels.files.model_path = name.to_string();
                    StatusLine::ok(format!("loaded model {name}"))
                }
                Err(e) => StatusLine::error(format!("{e:#} (the current model is kept)")),
            }
        };
        tracing::info!("{}", status.text);
        self.panels.files.status = Some(status);
    }
}

#[derive(Default)]
struct RunStats {
    frames: u64,
    /// Frame-to-frame times, after the first frame (shader compilation).
    frame_s_sum: f64,
    wall_s: f64,
    steps: u64,
    network_ms_sum: f64,
    /// The crowd's whole step and its network part, summed over steps.
    crowd_ms_sum: f64,
    crowd_network_ms_sum: f64,
    /// Where a frame's time goes on the main thread: simulation steps,
    /// presenting the last frame (waiting for the GPU to finish it), the egui
    /// pass with tessellation, and drawing (record and submit).
    sim_s_sum: f64,
    present_s_sum: f64,
    ui_s_sum: f64,
    draw_s_sum: f64,
}

pub struct App {
    args: Args,
    sim: Sim,
    /// The character until the window (and GPU) exists.
    pending_character: Option<Model>,
    /// The GPU and the window surface, once the platform opened the window.
    gfx: Option<Gfx>,
    pads: platform::Gamepads,
    egui_ctx: egui::Context,
    camera: CameraRig,
    panels: Panels,
    lines: DebugLines,
    last_frame: Option<Instant>,
    stats: RunStats,
    /// Joint indices of the paws in contact order (left hand, right hand, left foot, right foot).
    paws: [Option<usize>; 4],
    /// The ground under the dog as its paws show it (`sim::ground_under_paws`):
    /// the camera and the shadow follow it over terrain.
    ground_y: f32,
    /// Bounding spheres of the dogs for picking (the user's first), reused.
    spheres: Vec<(Vec3, f32)>,
}

impl App {
    /// The window's size the command line asked for (logical pixels; the
    /// page's canvas takes the page's size instead).
    #[cfg(not(target_family = "wasm"))]
    pub fn window_size(&self) -> (u32, u32) {
        self.args.size
    }

    /// The egui context the platform feeds (input) and asks (keyboard focus).
    pub fn egui_ctx(&self) -> &egui::Context {
        &self.egui_ctx
    }

    /// The platform opened the window: opens the GPU on it and uploads the
    /// character. Returns the largest texture side the GPU allows (for egui).
    #[cfg(not(target_family = "wasm"))]
    pub fn open(&mut self, window: platform::WindowHandle, display: platform::DisplayHandle) -> anyhow::Result<usize> {
        let (gpu, surface) = gfx::open_gpu(&window, display)?;
        self.open_on(window, gpu, surface)
    }

    /// [`open`](Self::open) with the GPU already opened on the window's
    /// `surface` (the web opens it asynchronously).
    pub fn open_on(
        &mut self,
        window: platform::WindowHandle,
        gpu: renderer::Gpu,
        surface: wgpu::Surface<'static>,
    ) -> anyhow::Result<usize> {
        let character = self.pending_character.take().context("the character was already uploaded")?;
        let c = self.sim.character();
        let mut gfx = Gfx::new(
            window,
            gpu,
            surface,
            character,
            c.joint_names(),
            c.standing_world_matrices(),
            self.args.quality,
            self.args.triangle_budget,
        )?;
        gfx.set_ground(self.sim.terrain().map(|t| t.as_ref()))?;
        self.panels.network.adapter = gfx.gpu.adapter_summary();
        self.sim.set_crowd_budget_ms(self.args.crowd_budget_ms.ms())?;
        if gfx.is_software() {
            self.sim.set_crowd_threads(crate::gfx::SOFTWARE_CROWD_THREADS)?;
        }
        let view = &mut self.panels.view;
        (view.render, view.render_note, view.max_samples) =
            (gfx.render_settings(), gfx.render_note.clone(), gfx.max_samples());
        view.panel_hz = self.args.panel_hz.unwrap_or_else(|| gfx.default_panel_hz());
        gfx.take_panel_fill(&self.egui_ctx);
        let max_texture = gfx.gpu.device.limits().max_texture_dimension_2d as usize;
        self.gfx = Some(gfx);
        Ok(max_texture)
    }

    pub fn resize(&mut self, width: u32, height: u32) {
        if let Some(gfx) = &mut self.gfx {
            gfx.resize(width, height);
        }
    }

    /// A steering key went down or up.
    pub fn set_key(&mut self, key: Key, down: bool) {
        self.sim.set_key(key, down);
    }

    /// The window lost the focus: no key stays held.
    pub fn release_keys(&mut self) {
        self.sim.release_keys();
    }

    pub fn shortcut(&mut self, shortcut: Shortcut) {
        if shortcut == Shortcut::YourDog {
            self.select(sim::Selection::User);
        }
        camera_shortcut(&mut self.camera, shortcut);
    }

    /// One frame in `window`; returns whether the app is done (`--exit-after-s`).
    pub fn frame(&mut self, window: &mut platform::Window) -> anyhow::Result<bool> {
        let now = Instant::now();
        // The clock starts once a first frame is drawn: its shader compilation
        // is start-up, not time the dog owes.
        let dt_s = if self.stats.frames == 0 { 0.0 } else { self.last_frame.map_or(0.0, |t| (now - t).as_secs_f64()) };
        if self.last_frame.is_some() {
            self.stats.frame_s_sum += dt_s;
            self.stats.wall_s += dt_s;
        }
        self.last_frame = Some(now);
        let frame_ms = dt_s as f32 * 1e3;
        // The simulation catches up on up to `sim::MAX_CATCH_UP_S` itself and
        // counts what a longer stall drops; the camera never jumps further.
        let (owed_before, dropped_before) = (self.sim.owed_s(), self.sim.dropped_s());
        // The crowd's levels of detail count distance from the camera.
        self.sim.set_viewpoint(Some(self.camera.camera.eye()));
        // Once per rendered frame; every step until the next frame reads this signal.
        self.pads.poll();
        self.sim.set_pad_signal(self.pads.signal());
        let steps = self.sim.advance(dt_s);
        self.count_steps(steps);
        let simulated = Instant::now();
        let dt_s = dt_s.min(sim::MAX_CATCH_UP_S);
        if dt_s > 0.0 {
            let timings = &mut self.panels.network.timings;
            let a = 0.05;
            timings.steps_per_s += (steps as f32 / dt_s as f32 - timings.steps_per_s) * a;
            // Recent real-time factor: smoothed simulated time over smoothed owed time.
            let owed = (self.sim.owed_s() - owed_before) as f32;
            let dropped = (self.sim.dropped_s() - dropped_before) as f32;
            timings.owed_s += (owed - timings.owed_s) * a;
            timings.dropped_s += (dropped - timings.dropped_s) * a;
        }
        self.update_camera(dt_s as f32);

        let Some(gfx) = &mut self.gfx else { return Ok(false) };
        // The steps above ran while the last frame was still being drawn.
        gfx.present();
        let presented = Instant::now();
        let (wpx, hpx) = gfx.size_px();
        if wpx == 0 || hpx == 0 || window.is_minimized() {
            return Ok(false);
        }
        let ctx = self.egui_ctx.clone();
        let input = window.take_input();
        let mut requests = Requests::default();
        let output = ctx.run_ui(input, |ui| requests = self.panels.ui(ui, &mut self.sim, &mut self.camera));
        let gfx = self.gfx.as_mut().expect("the GPU is open");
        gfx.set_render_settings(self.panels.view.render);
        gfx.set_panel_hz(self.panels.view.panel_hz);
        window.handle_output(output.platform_output);
        let pixels_per_point = output.pixels_per_point;
        let vp = self.panels.viewport.rect;
        let viewport_px = if vp.is_positive() {
            [
                vp.min.x * pixels_per_point,
                vp.min.y * pixels_per_point,
                vp.max.x * pixels_per_point,
                vp.max.y * pixels_per_point,
            ]
        } else {
            [0.0, 0.0, wpx as f32, hpx as f32]
        };
        let due = self.args.exit_after_s.is_some_and(|t| self.sim.time_s() >= t as f64);
        let screenshot = if due { self.args.screenshot.as_deref() } else { None };
        // Between redraws of the panels only the shapes over the scene are
        // tessellated and drawn (`Gfx::panels_due`); a screenshot shows them fresh.
        let panels = screenshot.is_some() || gfx.panels_due(gfx::visible_rect(viewport_px));
        let mut shapes = output.shapes;
        if !panels {
            shapes.retain(|s| gfx::over_viewport(s.clip_rect, vp));
        }
        let jobs = ctx.tessellate(shapes, pixels_per_point);
        let egui_frame = EguiFrame { jobs, textures: output.textures_delta, pixels_per_point, viewport: vp, panels };
        let ui_done = Instant::now();

        build_lines(&mut self.lines, &self.sim, &self.panels.view.options, &self.paws);
        let root = self.sim.watched().root_position();
        let scene = Scene {
            camera: &self.camera.camera,
            viewport_px,
            joint_world: self.sim.character().joint_world_matrices(),
            crowd: self.sim.crowd_dogs(),
            show_mesh: self.panels.view.options.mesh,
            lines: &self.lines,
            focus: Vec3::new(root.x, self.ground_y + 0.35, root.z),
        };
        let drawn = gfx.draw(&scene, egui_frame, screenshot)?;
        if matches!(drawn, Drawn::Frame) {
            if self.stats.frames > 0 {
                self.stats.sim_s_sum += (simulated - now).as_secs_f64();
                self.stats.present_s_sum += (presented - simulated).as_secs_f64();
                self.stats.ui_s_sum += (ui_done - presented).as_secs_f64();
                self.stats.draw_s_sum += ui_done.elapsed().as_secs_f64();
            }
            self.stats.frames += 1;
            let a = 0.05;
            let timings = &mut self.panels.network.timings;
            timings.frame_ms += (frame_ms - timings.frame_ms) * a;
        }
        let done = due && (screenshot.is_none() || matches!(drawn, Drawn::Frame));
        self.act_on(requests);
        Ok(done)
    }

    fn count_steps(&mut self, steps: u32) {
        if steps == 0 {
            return;
        }
        let ms = self.sim.character().last_network_ms();
        self.stats.steps += steps as u64;
        self.stats.network_ms_sum += ms as f64 * steps as f64;
        let timings = &mut self.panels.network.timings;
        timings.network_ms += (ms - timings.network_ms) * 0.05;
        let (crowd_ms, crowd_nn_ms) = if self.sim.crowd_len() == 0 {
            (0.0, 0.0)
        } else {
            (self.sim.crowd_report().total_ms, self.sim.crowd_report().network_ms)
        };
        self.stats.crowd_ms_sum += crowd_ms as f64 * steps as f64;
        self.stats.crowd_network_ms_sum += crowd_nn_ms as f64 * steps as f64;
        timings.crowd_ms += (crowd_ms - timings.crowd_ms) * 0.05;
        timings.crowd_network_ms += (crowd_nn_ms - timings.crowd_network_ms) * 0.05;
    }

    fn update_camera(&mut self, dt_s: f32) {
        let stick = self.pads.camera_stick();
        self.camera.orbit(-stick.x * 2.0 * dt_s, stick.y * 1.5 * dt_s);
        let c = self.sim.watched();
        self.ground_y = sim::ground_under_paws(
            c.joint_positions(),
            c.standing_world_matrices(),
            &self.paws,
            c.contacts(),
            self.ground_y,
        );
        let follow = self.panels.view.options.follow;
        self.camera.update(&camera_subject(&self.sim, self.ground_y), follow, dt_s);
    }

    fn act_on(&mut self, requests: Requests) {
        if let Some(dogs) = requests.crowd_size
            && let Err(e) = self.sim.set_crowd_size(dogs)
        {
            self.panels.files.status = Some(StatusLine::error(format!("{e:#}")));
        }
        if requests.respawn_crowd
            && let Err(e) = self.sim.respawn_crowd()
        {
            self.panels.files.status = Some(StatusLine::error(format!("{e:#}")));
        }
        if let Some(at) = requests.pick {
            self.pick(at);
        }
        if let Some(selection) = requests.select {
            self.select(selection);
        }
        if requests.single_step {
            self.sim.step();
            self.count_steps(1);
        }
        if requests.reset {
            self.sim.reset();
        }
        if let Some(path) = requests.load_model {
            let source = mann_builtin::Source::from_text(mann_builtin::Asset::Model, &path.to_string_lossy());
            self.panels.files.status =
                Some(match sim::load_model_as(&source, self.args.precision).and_then(|m| self.sim.replace_model(m)) {
                    Ok(()) => {
                        if let Some(gfx) = &mut self.gfx {
                            gfx.align_to_standing(self.sim.character().standing_world_matrices());
                        }
                        StatusLine::ok(format!("loaded model {}", path.display()))
                    }
                    Err(e) => StatusLine::error(format!("{e:#} (the current model is kept)")),
                });
        }
        if let Some(path) = requests.load_character
            && let Some(gfx) = &mut self.gfx
        {
            let source = mann_builtin::Source::from_text(mann_builtin::Asset::Character, &path.to_string_lossy());
            self.panels.files.status = Some(match gfx.load_character(&source) {
                Ok(()) => StatusLine::ok(format!("loaded character {}", path.display())),
                Err(e) => StatusLine::error(format!("{e:#} (the current character is kept)")),
            });
        }
        if let Some(choice) = requests.terrain {
            self.switch_terrain(choice);
        }
        if requests.save_recording {
            let stem = format!("mann-demo-{}", platform::unix_seconds());
            let dir = PathBuf::from(self.panels.files.record_dir.trim());
            let saved = self.sim.recorder().bvh_files(&stem).and_then(|files| platform::save_files(&dir, &files));
            self.panels.files.status = Some(match saved {
                Ok(names) => StatusLine::ok(format!("saved {}", names.join(" and "))),
                Err(e) => StatusLine::error(format!("{e:#}")),
            });
        }
        if requests.save_gltf
            && let Some(gfx) = &self.gfx
        {
            let stem = format!("mann-demo-{}", platform::unix_seconds());
            let dir = PathBuf::from(self.panels.files.record_dir.trim());
            let (names, standing) = gfx.skeleton();
            let saved = self
                .sim
                .recorder()
                .gltf_file(&stem, &gfx.character.model, names, standing)
                .and_then(|file| platform::save_files(&dir, &[file]));
            self.panels.files.status = Some(match saved {
                Ok(names) => StatusLine::ok(format!("saved {}", names.join(" and "))),
                Err(e) => StatusLine::error(format!("{e:#}")),
            });
        }
    }
}

impl App {
    /// Shows `selection` in the views and the camera (which blends over to it).
    fn select(&mut self, selection: sim::Selection) {
        if self.sim.select(selection) {
            // The new dog's ground until its paws say otherwise.
            self.ground_y = ground_under_root(&self.sim);
        }
    }

    /// Selects the dog under the click at `at` (egui points), nearest to the
    /// camera; a click on no dog changes nothing.
    fn pick(&mut self, at: egui::Pos2) {
        let r = self.panels.viewport.rect;
        let Some(ray) =
            pick::ray_through(&self.camera.camera, [r.min.x, r.min.y, r.max.x, r.max.y], Vec2::new(at.x, at.y))
        else {
            return;
        };
        self.spheres.clear();
        self.spheres.push(pick::bounding_sphere(self.sim.character().joint_positions()));
        self.spheres.extend(self.sim.crowd_dogs().iter().map(|d| pick::bounding_sphere(d.joint_positions())));
        if let Some((i, _)) = pick::nearest_hit(&ray, self.spheres.iter().copied()) {
            self.select(if i == 0 { sim::Selection::User } else { sim::Selection::Crowd(i - 1) });
        }
    }

    /// Loads `choice` and puts the dog and the renderer on it; on error the
    /// Files panel says why and the current terrain stays.
    fn switch_terrain(&mut self, choice: sim::TerrainChoice) {
        let result = sim::load_terrain(&choice).and_then(|t| {
            if let Some(gfx) = &mut self.gfx {
                gfx.set_ground(t.as_deref())?;
            }
            Ok(t)
        });
        self.panels.files.status = Some(match result {
            Ok(t) => {
                self.sim.set_terrain(t);
                let text = format!("terrain {}", choice.label());
                self.panels.set_terrain(choice);
                StatusLine::ok(text)
            }
            Err(e) => StatusLine::error(format!("{e:#} (the current terrain is kept)")),
        });
    }
}

/// Colour of the ring under the selected dog (while there is a crowd).
const SELECTED: glam::Vec4 = glam::Vec4::new(1.0, 0.95, 0.3, 1.0);

/// The debug lines of the watched dog, and a ring under it when it is one among many.
fn build_lines(lines: &mut DebugLines, sim: &Sim, view: &ViewOptions, paws: &[Option<usize>; 4]) {
    lines.clear();
    let c = sim.watched();
    // Lines on the ground lie on the terrain (the trajectory the network
    // sees is flat).
    let ground = |x: f32, z: f32| sim.terrain().map_or(0.0, |t| t.height(x, z));
    if view.skeleton {
        lines.skeleton(c.joint_positions(), c.parents(), colors::SKELETON);
    }
    if view.trajectory {
        let t = c.trajectory();
        let n = t.len();
        let (mut p, mut d, mut v) = ([Vec3::ZERO; 12], [Vec3::ZERO; 12], [Vec3::ZERO; 12]);
        for i in 0..n.min(12) {
            // Lifted a little so the line is not lost in the grid.
            let q = t.position(i);
            p[i] = Vec3::new(q.x, q.y.max(ground(q.x, q.z)) + 0.01, q.z);
            d[i] = t.direction(i);
            v[i] = t.velocity(i);
        }
        let n = n.min(12);
        let velocities: &[Vec3] = if view.velocities { &v[..n] } else { &[] };
        lines.trajectory(&p[..n], &d[..n], velocities, t.current());
    }
    if view.velocities {
        let root = c.root_position();
        lines.arrow(root, c.target_velocity(), c.target_velocity().length() * 0.5, colors::VELOCITY);
        lines.arrow(root, c.target_direction(), 0.5, colors::TARGET);
    }
    if sim.crowd_len() > 0 {
        let root = c.root_position();
        let y = ground(root.x, root.z) + 0.01;
        lines.ring(Vec3::new(root.x, y, root.z), 0.55, SELECTED);
        lines.ring(Vec3::new(root.x, y, root.z), 0.6, SELECTED);
    }
    if view.contacts {
        let positions = c.joint_positions();
        let contacts = c.contacts();
        for (paw, in_contact) in paws.iter().zip(contacts) {
            if let Some(j) = paw
                && in_contact
            {
                let p = positions[*j];
                lines.ring(Vec3::new(p.x, ground(p.x, p.z) + 0.003, p.z), 0.035, colors::CONTACT);
            }
        }
    }
}

/// What the camera presets frame: the dog's body above its root, and its heading.
fn camera_subject(sim: &Sim, ground_y: f32) -> Subject {
    let c = sim.watched();
    let root = c.root_position();
    let t = c.trajectory();
    Subject {
        focus: Vec3::new(root.x, ground_y + 0.35, root.z),
        forward: c.root_direction(),
        velocity: t.velocity(t.current()),
    }
}

/// The terrain's height under the watched dog's root (0 on flat ground).
fn ground_under_root(sim: &Sim) -> f32 {
    let root = sim.watched().root_position();
    sim.terrain().map_or(0.0, |t| t.height(root.x, root.z))
}

/// A shortcut's effect on the camera (1–4: a preset, C: the next one).
pub(crate) fn camera_shortcut(rig: &mut CameraRig, shortcut: Shortcut) {
    match shortcut {
        Shortcut::Camera(preset) => rig.select(preset),
        Shortcut::NextCamera => rig.select(rig.preset().next()),
        Shortcut::YourDog => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn before_a_window_the_status_says_not_ready_and_the_network_can_be_timed() {
        use clap::Parser as _;
        let app = App::new(Args::try_parse_from(["mann-demo", "--crowd", "2"]).unwrap()).unwrap();
        let status = app.status();
        assert_eq!(status["ready"], false, "{status}");
        assert_eq!(status["frames"], 0, "{status}");
        assert_eq!(status["dogs"], 2, "{status}");
        assert_eq!(status["actions"].as_object().map(|a| a.len()), Some(6), "{status}");
        // No panel drawn yet: no buttons to click.
        assert_eq!(status["buttons"].as_object().map(|b| b.len()), Some(0), "{status}");
        let us = app.bench_network(20);
        assert!(us.is_finite() && us > 1.0, "{us} µs a step");
    }

    #[test]
    fn a_dropped_file_that_is_no_model_is_named_in_an_error_and_a_real_one_replaces_the_model() {
        use clap::Parser as _;
        let mut app = App::new(Args::try_parse_from(["mann-demo"]).unwrap()).unwrap();
        let serial = app.sim.model_serial();
        app.load_dropped("notes.txt", b"not a model");
        let status = app.status();
        assert_eq!(status["files"][0], false, "{status}");
        let text = status["files"][1].as_str().unwrap();
        assert!(text.contains("notes.txt") && text.contains("the current model is kept"), "{text}");
        assert_eq!(app.sim.model_serial(), serial, "a bad file replaced the model");
        app.load_dropped("dog.glb", b"glTF but not really");
        let text = app.status()["files"][1].as_str().unwrap().to_string();
        assert!(text.contains("dog.glb") && text.contains("character is kept"), "{text}");
        app.load_dropped("mine.safetensors", mann_builtin::MODEL);
        assert_eq!(app.status()["files"], serde_json::json!([true, "loaded model mine.safetensors"]));
        assert_ne!(app.sim.model_serial(), serial, "the dropped model was not taken");
    }

    #[test]
    fn the_camera_and_the_lines_follow_the_selected_dog() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/models/dog.safetensors");
        if !path.exists() {
            assert!(std::env::var_os("CI").is_none(), "CI must have {}", path.display());
            return;
        }
        let mut sim = Sim::new(sim::load_model(&path).unwrap(), None).unwrap();
        sim.set_crowd_size(2).unwrap();
        for _ in 0..10 {
            sim.step();
        }
        let at = |s: &Subject| Vec2::new(s.focus.x, s.focus.z);
        let flat = |p: Vec3| Vec2::new(p.x, p.z);
        assert_eq!(at(&camera_subject(&sim, 0.0)), flat(sim.character().root_position()));
        sim.select(sim::Selection::Crowd(1));
        let dog = flat(sim.crowd_dogs()[1].root_position());
        assert!(dog.distance(flat(sim.character().root_position())) > 0.4, "the dogs stand apart");
        assert_eq!(at(&camera_subject(&sim, 0.0)), dog, "the camera frames dog 2");
        // The selection ring lies around the selected dog.
        let mut lines = DebugLines::default();
        let view = ViewOptions { trajectory: false, contacts: false, ..ViewOptions::default() };
        build_lines(&mut lines, &sim, &view, &[None; 4]);
        let ring = &lines.overlay;
        assert!(!ring.is_empty(), "a ring under the selected dog");
        let centre = ring.iter().map(|v| Vec2::new(v.position[0], v.position[2])).sum::<Vec2>() / ring.len() as f32;
        assert!(centre.distance(dog) < 0.01, "the ring is centred on dog 2: {centre} vs {dog}");
        // Alone, no ring.
        sim.set_crowd_size(0).unwrap();
        build_lines(&mut lines, &sim, &view, &[None; 4]);
        assert!(lines.overlay.is_empty());
    }
}
