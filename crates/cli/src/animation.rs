//! `mann render --script S.json --from-s A --to-s B -o OUT.gif`: an animated
//! GIF of a headless rollout. The character loop runs at 60 Hz from a reset
//! (as `mann rollout` does); frames are sampled at `--fps` between A and B
//! and drawn with the same offscreen renderer as the PNG, the camera
//! following the dog smoothly and the shadow following it exactly.
//!
//! Encoding: one global palette (NeuQuant, trained on a few frames spread
//! over the clip), no dithering, and every frame after the first stores
//! only the rectangle that changed, with unchanged pixels transparent. The
//! sky and the dog's surroundings repeat from frame to frame, so the
//! README's 24.5 s at 336×189 and 10 fps takes 2 MB.
//!
//! Every argument is checked before anything is rendered; the GIF is written
//! to a temporary file in the output's folder and renamed at the end, so an
//! error or Ctrl-C never leaves a partial OUT.gif.

use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, bail};
use color_quant::NeuQuant;
use controller::{Character, Script, Terrain};
use indicatif::{ProgressBar, ProgressStyle};
use motion::MANN_FPS;
use renderer::glam::{Mat4, Vec3};
use renderer::{DebugLines, OrbitCamera, PoseBinding, Snapshot, View};

use crate::output::OutputFile;

/// Highest frame rate: GIF delays are whole hundredths of a second, and
/// viewers slow down frames shorter than 2/100 s.
pub const MAX_FPS: u32 = 50;
/// Largest frame side: each frame is rendered, read back and quantised on the CPU.
pub const MAX_SIDE: u32 = 2048;
/// Size when `--size` is not given.
pub const DEFAULT_SIZE: (u32, u32) = (480, 270);
/// Frame rate when `--fps` is not given.
pub const DEFAULT_FPS: u32 = 15;
/// Time constant of the camera's follow (s): smooth, yet it keeps a canter in view.
const FOLLOW_TAU_S: f32 = 0.4;
/// The PNG frames the standing dog tightly; a moving one needs room.
const DISTANCE_FACTOR: f32 = 1.6;
/// Frames rendered first to train the palette.
const PALETTE_SAMPLES: usize = 8;
/// NeuQuant's sampling factor (1 best, 30 fastest): samples come from several frames.
const NEUQUANT_SAMPLING: i32 = 10;
/// The palette index of unchanged pixels.
const TRANSPARENT: u8 = 255;
/// A pixel whose shown colour is within this RGB distance of the new one is
/// left as it is. The camera moves every frame, so without it the whole
/// ground would be stored again each frame for changes nobody can see; the
/// distance is measured to what is on screen, so errors never add up.
const KEEP_DISTANCE: i32 = 8;

/// A checked GIF export.
pub struct Plan {
    pub script_path: PathBuf,
    pub script: Script,
    pub from_s: f32,
    pub to_s: f32,
    pub fps: u32,
    pub size: (u32, u32),
    pub view: View,
    pub output: PathBuf,
}

impl Plan {
    /// Checks the arguments that need no file: rate, size, times.
    pub fn check_numbers(from_s: f32, to_s: f32, fps: u32, size: (u32, u32)) -> anyhow::Result<()> {
        if fps == 0 || fps > MAX_FPS {
            bail!(
                "--fps {fps}: a GIF plays 1 to {MAX_FPS} frames per second (its delays are whole hundredths \
                 of a second, and viewers slow down shorter ones)"
            );
        }
        let (w, h) = size;
        if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE {
            bail!("--size {w}x{h}: a GIF export is between 1x1 and {MAX_SIDE}x{MAX_SIDE} pixels");
        }
        for (flag, t) in [("--from-s", from_s), ("--to-s", to_s)] {
            if !t.is_finite() || t < 0.0 {
                bail!("{flag} {t}: expected seconds from the script's start (0 or more)");
            }
        }
        if from_s >= to_s {
            bail!("--from-s {from_s} is not before --to-s {to_s}");
        }
        Ok(())
    }

    /// Checks the times against the script.
    pub fn check_script(&self) -> anyhow::Result<()> {
        let d = self.script.duration_s();
        if self.to_s > d {
            bail!("--to-s {} is beyond the end of {} ({d} s long)", self.to_s, self.script_path.display());
        }
        Ok(())
    }

    /// Number of frames: `(to − from) · fps`, at least one.
    pub fn frames(&self) -> usize {
        frame_count(self.from_s, self.to_s, self.fps)
    }
}

pub fn frame_count(from_s: f32, to_s: f32, fps: u32) -> usize {
    (((to_s - from_s) as f64 * fps as f64).round() as usize).max(1)
}

/// Delay of frame `i` in hundredths of a second: rounded on the running
/// total, so the clip lasts its length at any rate (15 fps: 7, 6, 7, …).
pub fn delay_cs(i: usize, fps: u32) -> u16 {
    let at = |k: usize| (k as f64 * 100.0 / fps as f64).round() as u64;
    (at(i + 1) - at(i)) as u16
}

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Renders and writes the GIF. `character` and `dog` are the loaded model and
/// glTF; `output` is already created (a temporary file in the right folder).
pub fn export(
    plan: &Plan,
    character: &mut Character,
    dog: renderer::Model,
    terrain: Option<&Terrain>,
    output: OutputFile,
) -> anyhow::Result<()> {
    // Without a handler Ctrl-C would end the process before the temporary
    // file is removed; with it, the loop stops and the file is dropped.
    if let Err(e) = ctrlc::set_handler(|| INTERRUPTED.store(true, Ordering::SeqCst)) {
        tracing::warn!("no Ctrl-C handler ({e}): an interrupted export leaves its temporary file");
    }
    let (width, height) = plan.size;
    let mut snap = Snapshot::new(dog, width, height)?;
    snap.set_ground(terrain.map(crate::terrain::height_field))?;
    let rest_bounds = snap.bounds;
    let mut camera = snap.camera(plan.view);
    camera.distance_m *= DISTANCE_FACTOR;
    let frames = plan.frames();
    let times: Vec<f32> = (0..frames).map(|i| plan.from_s + i as f32 / plan.fps as f32).collect();

    // Pass 1: a few frames spread over the clip train the palette.
    let samples: Vec<usize> = if frames <= PALETTE_SAMPLES {
        (0..frames).collect()
    } else {
        (0..PALETTE_SAMPLES).map(|j| j * (frames - 1) / (PALETTE_SAMPLES - 1)).collect()
    };
    let mut run = Run::new(character, &plan.script, &snap, camera)?;
    let mut pixels = Vec::with_capacity(samples.len() * (width * height * 4) as usize);
    for &i in &samples {
        pixels.extend_from_slice(run.render_at(times[i], &mut snap, rest_bounds)?.as_raw());
    }
    let quant = NeuQuant::new(NEUQUANT_SAMPLING, 255, &pixels);
    drop(pixels);

    // Pass 2: the same rollout again, every frame.
    let mut run = Run::new(character, &plan.script, &snap, camera)?;
    let path = output.final_path().to_path_buf();
    let file = output.file().try_clone().with_context(|| format!("writing {}", path.display()))?;
    let mut gif = GifWriter::new(BufWriter::new(file), width, height, quant, plan.fps)
        .with_context(|| format!("writing {}", path.display()))?;
    let bar = ProgressBar::new(frames as u64);
    bar.set_style(
        ProgressStyle::with_template("[{elapsed_precise}] {bar:40} {pos}/{len} frames ({eta} left)")
            .context("progress bar template")?,
    );
    for &t in &times {
        if INTERRUPTED.load(Ordering::SeqCst) {
            bar.abandon();
            bail!("interrupted: {} was not written", path.display());
        }
        let image = run.render_at(t, &mut snap, rest_bounds)?;
        gif.push(image.as_raw()).with_context(|| format!("writing {}", path.display()))?;
        bar.inc(1);
    }
    bar.finish_and_clear();
    let mut w = gif.finish().with_context(|| format!("writing {}", path.display()))?;
    w.flush().with_context(|| format!("writing {}", path.display()))?;
    drop(w);
    let bytes = output.commit()?;
    tracing::info!(
        path = %path.display(),
        frames,
        width,
        height,
        fps = plan.fps,
        kib = bytes / 1024,
        adapter = %snap.gpu.adapter_summary(),
        "wrote the animation"
    );
    Ok(())
}

/// The rollout in step with the frames: the character, its binding to the
/// glTF and the camera that follows it.
struct Run<'a> {
    character: &'a mut Character,
    script: &'a Script,
    binding: PoseBinding,
    steps: usize,
    camera: OrbitCamera,
    /// Where the camera looks with the dog at the origin.
    base_target: Vec3,
    /// The smoothed ground position the camera follows.
    follow: Vec3,
    /// The dog's smoothed ground velocity and its last ground position.
    velocity: Vec3,
    last_ground: Vec3,
    world: Vec<Mat4>,
    lines: DebugLines,
}

impl<'a> Run<'a> {
    fn new(
        character: &'a mut Character,
        script: &'a Script,
        snap: &Snapshot,
        camera: OrbitCamera,
    ) -> anyhow::Result<Run<'a>> {
        character.reset();
        let binding =
            PoseBinding::for_skeleton(&snap.model, character.joint_names(), character.standing_world_matrices())
                .with_context(|| format!("binding the rollout's pose to {}", snap.model.source.display()))?;
        Ok(Run {
            character,
            script,
            binding,
            steps: 0,
            base_target: camera.target,
            camera,
            follow: Vec3::ZERO,
            velocity: Vec3::ZERO,
            last_ground: Vec3::ZERO,
            world: Vec::new(),
            lines: DebugLines::default(),
        })
    }

    /// Steps the character to `t_s` (frame f shows the state after the step
    /// at f / 60 s, as in `mann rollout`) and renders it.
    fn render_at(
        &mut self,
        t_s: f32,
        snap: &mut Snapshot,
        rest_bounds: (Vec3, Vec3),
    ) -> anyhow::Result<renderer::image::RgbaImage> {
        let target_steps = ((t_s * MANN_FPS).round() as usize).max(1);
        while self.steps < target_steps {
            let _ = self.character.step(&self.script.signal_at(self.steps as f32 / MANN_FPS));
            self.steps += 1;
            // The camera eases after the dog at the loop's rate, so the
            // motion is the same at any --fps.
            // Aiming ahead by the (smoothed) velocity times the lag cancels
            // the lag of the exponential follow: a running dog stays centred.
            let root = self.character.root_position();
            let ground = Vec3::new(root.x, self.character.ground_height_m(), root.z);
            let a = 1.0 - (-(1.0 / MANN_FPS) / FOLLOW_TAU_S).exp();
            self.velocity += ((ground - self.last_ground) * MANN_FPS - self.velocity) * a;
            self.last_ground = ground;
            self.follow += (ground + self.velocity * FOLLOW_TAU_S - self.follow) * a;
        }
        self.binding.node_world(&snap.model, self.character.joint_world_matrices(), &mut self.world);
        let root = self.character.root_position();
        let shift = Vec3::new(root.x, self.character.ground_height_m(), root.z);
        // The shadow map is fitted to the dog where it is now.
        snap.bounds = (rest_bounds.0 + shift, rest_bounds.1 + shift);
        self.camera.target = self.base_target + self.follow;
        Ok(snap.render(&self.world, &self.camera, &self.lines)?)
    }
}

/// Writes frames of one global palette, each after the first as the
/// rectangle that changed visibly, with the other pixels transparent.
pub struct GifWriter<W: Write> {
    encoder: gif::Encoder<W>,
    quant: NeuQuant,
    width: u32,
    height: u32,
    fps: u32,
    frames: usize,
    /// The palette's RGB, for distances.
    palette: Vec<[u8; 3]>,
    /// Palette index on screen, per pixel.
    shown: Vec<u8>,
    /// This frame: the new index, or [`TRANSPARENT`] where the pixel stays.
    current: Vec<u8>,
    crop: Vec<u8>,
}

impl<W: Write> GifWriter<W> {
    pub fn new(out: W, width: u32, height: u32, quant: NeuQuant, fps: u32) -> Result<GifWriter<W>, gif::EncodingError> {
        let mut rgb = quant.color_map_rgb();
        rgb.resize(256 * 3, 0);
        let mut encoder = gif::Encoder::new(out, width as u16, height as u16, &rgb)?;
        let palette = rgb.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        encoder.set_repeat(gif::Repeat::Infinite)?;
        let n = (width * height) as usize;
        Ok(GifWriter {
            encoder,
            quant,
            width,
            height,
            fps,
            frames: 0,
            palette,
            shown: vec![0; n],
            current: vec![0; n],
            crop: Vec::with_capacity(n),
        })
    }

    /// Adds one RGBA frame of the writer's size.
    pub fn push(&mut self, rgba: &[u8]) -> Result<(), gif::EncodingError> {
        let (w, h) = (self.width as usize, self.height as usize);
        assert_eq!(rgba.len(), w * h * 4, "frame of another size");
        let first = self.frames == 0;
        for ((new, shown), px) in self.current.iter_mut().zip(&mut self.shown).zip(rgba.chunks_exact(4)) {
            let q = self.quant.index_of(px) as u8;
            let on_screen = self.palette[*shown as usize];
            let d2: i32 = (0..3).map(|c| (on_screen[c] as i32 - px[c] as i32).pow(2)).sum();
            if first || (q != *shown && d2 > KEEP_DISTANCE * KEEP_DISTANCE) {
                *new = q;
                *shown = q;
            } else {
                *new = TRANSPARENT;
            }
        }
        let delay = delay_cs(self.frames, self.fps);
        let mut frame = gif::Frame { delay, dispose: gif::DisposalMethod::Keep, ..Default::default() };
        if first {
            frame.width = w as u16;
            frame.height = h as u16;
            frame.buffer = std::borrow::Cow::Borrowed(&self.current);
        } else {
            // The bounding box of the pixels that change.
            let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
            for (y, row) in self.current.chunks_exact(w).enumerate() {
                if let Some(first) = row.iter().position(|&i| i != TRANSPARENT) {
                    let last = w - 1 - row.iter().rev().position(|&i| i != TRANSPARENT).unwrap_or(0);
                    (x0, x1, y0, y1) = (x0.min(first), x1.max(last), y0.min(y), y1.max(y));
                }
            }
            if x0 > x1 {
                // Nothing changed: one transparent pixel carries the delay.
                (x0, y0, x1, y1) = (0, 0, 0, 0);
            }
            self.crop.clear();
            for row in self.current.chunks_exact(w).take(y1 + 1).skip(y0) {
                self.crop.extend_from_slice(&row[x0..=x1]);
            }
            frame.left = x0 as u16;
            frame.top = y0 as u16;
            frame.width = (x1 - x0 + 1) as u16;
            frame.height = (y1 - y0 + 1) as u16;
            frame.transparent = Some(TRANSPARENT);
            frame.buffer = std::borrow::Cow::Borrowed(&self.crop);
        }
        self.encoder.write_frame(&frame)?;
        self.frames += 1;
        Ok(())
    }

    /// Writes the trailer and returns the writer.
    pub fn finish(self) -> Result<W, gif::EncodingError> {
        self.encoder.into_inner()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delays_add_up_to_the_clip_at_any_rate() {
        for fps in [1, 7, 10, 12, 15, 24, 30, 50] {
            let total: u32 = (0..fps as usize * 3).map(|i| delay_cs(i, fps) as u32).sum();
            assert_eq!(total, 300, "{fps} fps");
            assert!((0..fps as usize).all(|i| delay_cs(i, fps) >= 2), "{fps} fps");
        }
        assert_eq!((0..4).map(|i| delay_cs(i, 15)).collect::<Vec<_>>(), [7, 6, 7, 7]); // 7, 13, 20, 27
        assert_eq!(frame_count(2.0, 2.5, 10), 5);
        assert_eq!(frame_count(0.0, 0.01, 10), 1);
    }

    #[test]
    fn numbers_out_of_range_are_refused_by_name() {
        let e = |a, b, fps, size| Plan::check_numbers(a, b, fps, size).unwrap_err().to_string();
        assert!(e(0.0, 1.0, 0, (8, 8)).starts_with("--fps 0"));
        assert!(e(0.0, 1.0, 51, (8, 8)).starts_with("--fps 51"));
        assert!(e(0.0, 1.0, 10, (4000, 8)).starts_with("--size 4000x8"));
        assert!(e(f32::NAN, 1.0, 10, (8, 8)).starts_with("--from-s NaN"));
        assert!(e(2.0, 1.0, 10, (8, 8)).contains("not before"));
        assert!(Plan::check_numbers(0.0, 1.0, 50, (2048, 1)).is_ok());
    }
}
