//! `mann silhouette`: how closely a character's shape follows a reference
//! character's. Both are posed by the same headless rollout (stand, trot,
//! sit, lie), seen from the side and the front by one camera framed on the
//! skeleton, and their coverage masks compared: intersection over union
//! per view, a side-by-side picture, and the masks if asked for.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args as ClapArgs;
use controller::{CharacterOptions, Script};
use motion::MANN_FPS;
use renderer::glam::{Mat4, Vec3};
use renderer::image::{DynamicImage, GrayImage, Rgba, RgbaImage, imageops};
use renderer::{DebugLines, OrbitCamera, PoseBinding, Snapshot, View};

use crate::assets;
use crate::output::OutputFile;
use crate::render::{SKELETON_MARGIN_M, parse_size, write_png};

#[derive(ClapArgs)]
pub struct Args {
    /// The character measured [default: $MANN_CHARACTER, else the built-in dog].
    #[arg(long)]
    pub character: Option<PathBuf>,
    /// The character it is measured against [default: $MANN_SHARED_DATA/characters/Dog.glb].
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// Model that poses both (.safetensors or AI4Animation folder) [default: $MANN_MODEL, else the built-in dog model].
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Size of each mask, WIDTHxHEIGHT.
    #[arg(long, value_parser = parse_size, default_value = "320x240")]
    pub size: (u32, u32),
    /// Also write a picture: per pose, each character and their masks overlaid
    /// (white both, orange the character only, blue the reference only), side then front.
    #[arg(long)]
    pub picture: Option<PathBuf>,
    /// Also write every mask as a PNG into this folder.
    #[arg(long)]
    pub masks: Option<PathBuf>,
    /// Also write the results as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// The rollout that poses both characters, and when each pose is taken.
const POSE_SCRIPT: &str = r#"{
  "duration_s": 16,
  "commands": [
    {"at_s": 0, "move": [0, 0]},
    {"at_s": 2, "move": [0, 1], "gait": "trot"},
    {"at_s": 5, "move": [0, 0]},
    {"at_s": 7, "move": [0, 0], "action": "sit"},
    {"at_s": 10.5, "move": [0, 0], "action": "lie"}
  ]
}"#;
pub const POSES: [(&str, f32); 4] = [("stand", 1.5), ("trot", 4.5), ("sit", 10.0), ("lie", 15.5)];
pub const VIEWS: [(&str, View); 2] = [("side", View::Side), ("front", View::Front)];

/// One pose of the rollout: the joints' world matrices, and the camera of each view.
struct Pose {
    world: Vec<Mat4>,
    cameras: Vec<OrbitCamera>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let reference = match &args.reference {
        Some(p) => p.clone(),
        None => std::env::var_os("MANN_SHARED_DATA")
            .map(|d| PathBuf::from(d).join("characters/Dog.glb"))
            .context("no reference character: give --reference or set MANN_SHARED_DATA")?,
    };
    // Every output is opened before any work, so a bad path fails first.
    let picture = args.picture.as_deref().map(OutputFile::create).transpose()?;
    let json = args.json.as_deref().map(OutputFile::create).transpose()?;
    if let Some(dir) = &args.masks {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let source = assets::character_source(args.character.as_deref());
    let characters = [
        (source.to_string(), assets::dog(&source)?),
        (reference.display().to_string(), assets::dog(&assets::character_source(Some(&reference)))?),
    ];

    let (names, standing, poses) = rollout(args.model.as_deref())?;
    let (w, h) = args.size;
    // Masks and pictures of each character: [pose][view].
    let mut masks: Vec<Vec<Vec<GrayImage>>> = Vec::new();
    let mut shots: Vec<Vec<Vec<RgbaImage>>> = Vec::new();
    for (name, model) in characters {
        let binding = PoseBinding::for_skeleton(&model, names, &standing)
            .with_context(|| format!("binding the rollout's pose to {name}"))?;
        let mut snap = Snapshot::new(model, w, h)?;
        let worlds: Vec<Vec<Mat4>> = poses
            .iter()
            .map(|p| {
                let mut world = Vec::new();
                binding.node_world(&snap.model, &p.world, &mut world);
                world
            })
            .collect();
        let jobs: Vec<(&[Mat4], OrbitCamera)> =
            worlds.iter().zip(&poses).flat_map(|(w, p)| p.cameras.iter().map(move |c| (w.as_slice(), *c))).collect();
        let flat = snap.render_masks(&jobs)?;
        masks.push(flat.chunks(VIEWS.len()).map(<[GrayImage]>::to_vec).collect());
        if picture.is_some() {
            let mut rows = Vec::new();
            for (world, pose) in worlds.iter().zip(&poses) {
                let views: Result<Vec<_>, _> =
                    pose.cameras.iter().map(|c| snap.render(world, c, &DebugLines::default())).collect();
                rows.push(views?);
            }
            shots.push(rows);
        }
        tracing::info!(character = %name, "masks rendered");
    }

    let mut results = Vec::new();
    println!("| pose | view | silhouette IoU |\n| --- | --- | ---: |");
    for (p, (pose, _)) in POSES.iter().enumerate() {
        for (v, (view, _)) in VIEWS.iter().enumerate() {
            let (a, b) = (&masks[0][p][v], &masks[1][p][v]);
            let iou = Snapshot::mask_iou(a, b)
                .with_context(|| format!("{pose} from the {view}: neither character covers a pixel"))?;
            println!("| {pose} | {view} | {iou:.3} |");
            results.push(serde_json::json!({
                "pose": pose, "view": view, "iou": iou,
                "character_px": covered(a), "reference_px": covered(b),
            }));
            if let Some(dir) = &args.masks {
                for (who, m) in [("character", a), ("reference", b)] {
                    save(&dir.join(format!("{pose}-{view}-{who}.png")), &DynamicImage::ImageLuma8(m.clone()))?;
                }
            }
        }
    }
    let ious: Vec<f32> = results.iter().filter_map(|r| r["iou"].as_f64()).map(|v| v as f32).collect();
    let min = ious.iter().copied().fold(f32::INFINITY, f32::min);
    let mean = ious.iter().sum::<f32>() / ious.len() as f32;
    println!("\nlowest {min:.3}, mean {mean:.3} over {} views", ious.len());
    if let Some(out) = json {
        let doc = serde_json::json!({
            "character": source.to_string(), "reference": reference.display().to_string(),
            "size": [w, h], "views": results, "min_iou": min, "mean_iou": mean,
        });
        serde_json::to_writer_pretty(out.file(), &doc).context("writing the JSON")?;
        out.commit()?;
    }
    if let (Some(out), Some(path)) = (picture, &args.picture) {
        write_png(&out, path, &DynamicImage::ImageRgba8(compose(&shots, &masks, w, h)))?;
        out.commit()?;
    }
    Ok(())
}

/// Runs the pose script from a reset and keeps each pose of [`POSES`]: the
/// joint names, the standing pose (the binding's reference) and the poses.
fn rollout(model: Option<&Path>) -> anyhow::Result<(&'static [&'static str], Vec<Mat4>, Vec<Pose>)> {
    let script = Script::from_json_str(POSE_SCRIPT).context("the built-in pose script")?;
    let source = assets::model_source(model);
    let mut character = assets::character(&source, CharacterOptions::default())?;
    character.reset();
    let standing = character.standing_world_matrices().to_vec();
    let mut poses = Vec::new();
    let mut frame = 0usize;
    for (name, t) in POSES {
        let until = (t * MANN_FPS).round() as usize;
        while frame < until {
            let _ = character.step(&script.signal_at(frame as f32 / MANN_FPS));
            frame += 1;
        }
        let world = character.joint_world_matrices().to_vec();
        let joints: Vec<Vec3> = world.iter().map(|m| m.w_axis.truncate()).collect();
        let cameras = VIEWS.iter().map(|(_, v)| Snapshot::camera_on_skeleton(*v, &joints, SKELETON_MARGIN_M)).collect();
        tracing::info!(pose = name, weights = ?character.action_weights(), "posed");
        poses.push(Pose { world, cameras });
    }
    Ok((character.joint_names(), standing, poses))
}

fn covered(m: &GrayImage) -> u64 {
    m.pixels().filter(|p| p.0[0] > 127).count() as u64
}

fn save(path: &Path, image: &DynamicImage) -> anyhow::Result<()> {
    let out = OutputFile::create(path)?;
    write_png(&out, path, image)?;
    out.commit()?;
    Ok(())
}

/// One row per pose: per view, the character, the reference and the overlay.
fn compose(shots: &[Vec<Vec<RgbaImage>>], masks: &[Vec<Vec<GrayImage>>], w: u32, h: u32) -> RgbaImage {
    let cols = VIEWS.len() as u32 * 3;
    let mut out = RgbaImage::from_pixel(cols * w, POSES.len() as u32 * h, Rgba([0, 0, 0, 255]));
    for p in 0..POSES.len() {
        for v in 0..VIEWS.len() {
            let (x, y) = (i64::from(v as u32 * 3 * w), i64::from(p as u32 * h));
            imageops::overlay(&mut out, &shots[0][p][v], x, y);
            imageops::overlay(&mut out, &shots[1][p][v], x + i64::from(w), y);
            let (a, b) = (&masks[0][p][v], &masks[1][p][v]);
            let overlay =
                RgbaImage::from_fn(w, h, |i, j| match (a.get_pixel(i, j).0[0] > 127, b.get_pixel(i, j).0[0] > 127) {
                    (true, true) => Rgba([255, 255, 255, 255]),
                    (true, false) => Rgba([240, 140, 30, 255]),
                    (false, true) => Rgba([40, 110, 240, 255]),
                    (false, false) => Rgba([20, 20, 20, 255]),
                });
            imageops::overlay(&mut out, &overlay, x + 2 * i64::from(w), y);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pose script reaches each pose's action before the pose is taken.
    #[test]
    fn the_poses_are_taken_after_their_requests() {
        let script = Script::from_json_str(POSE_SCRIPT).unwrap();
        assert!(POSES.iter().all(|(_, t)| *t <= script.duration_s()));
        let sit = script.signal_at(POSES[2].1);
        let lie = script.signal_at(POSES[3].1);
        assert_eq!(sit.action, Some(controller::Action::Sit));
        assert_eq!(lie.action, Some(controller::Action::Lie));
    }
}
