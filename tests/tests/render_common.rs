//! Helpers for the `render_*` tests (included with `mod render_common;`).
#![allow(dead_code)]

use std::path::PathBuf;

use renderer::glam::{Mat4, Vec3};
use renderer::image::RgbaImage;
use renderer::{Model, OrbitCamera, Pose, PoseBinding, Snapshot};

pub const W: u32 = 360;
pub const H: u32 = 240;

/// The committed project dog.
pub fn project_dog_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/dog.glb")
}

pub fn snapshot(model: Model) -> Snapshot {
    Snapshot::new(model, W, H).expect("a GPU adapter (headless: apt-get install mesa-vulkan-drivers libvulkan1)")
}

/// Which pixels the model covers: the frame without ground (sky only)
/// against the same frame without the model.
pub fn coverage(snap: &mut Snapshot, world: &[Mat4], camera: &OrbitCamera) -> (Vec<bool>, RgbaImage) {
    let lines = renderer::DebugLines::default();
    snap.ground = false;
    snap.show_model = true;
    let with = snap.render(world, camera, &lines).expect("render");
    snap.show_model = false;
    let without = snap.render(world, camera, &lines).expect("render");
    snap.ground = true;
    snap.show_model = true;
    let mask = with.pixels().zip(without.pixels()).map(|(a, b)| differs(a.0, b.0, 12)).collect();
    (mask, with)
}

pub fn differs(a: [u8; 4], b: [u8; 4], threshold: i32) -> bool {
    (0..3).any(|c| (a[c] as i32 - b[c] as i32).abs() > threshold)
}

pub fn luminance(p: [u8; 4]) -> f32 {
    (0.2126 * p[0] as f32 + 0.7152 * p[1] as f32 + 0.0722 * p[2] as f32) / 255.0
}

/// 10th and 90th percentile of luminance over the masked pixels.
pub fn luminance_spread(image: &RgbaImage, mask: &[bool]) -> (f32, f32) {
    let mut l: Vec<f32> = image.pixels().zip(mask).filter(|(_, m)| **m).map(|(p, _)| luminance(p.0)).collect();
    l.sort_by(f32::total_cmp);
    (l[l.len() / 10], l[l.len() * 9 / 10])
}

/// Bounding box (x0, y0, x1, y1) of the masked pixels.
pub fn bbox(mask: &[bool]) -> (u32, u32, u32, u32) {
    let (mut x0, mut y0, mut x1, mut y1) = (W, H, 0, 0);
    for (i, _) in mask.iter().enumerate().filter(|(_, m)| **m) {
        let (x, y) = (i as u32 % W, i as u32 / W);
        x0 = x0.min(x);
        y0 = y0.min(y);
        x1 = x1.max(x);
        y1 = y1.max(y);
    }
    (x0, y0, x1, y1)
}

/// Pixel position of a world point.
pub fn project(camera: &OrbitCamera, p: Vec3) -> (f32, f32) {
    let m = camera.matrices(W as f32 / H as f32);
    let clip = m.proj * m.view * p.extend(1.0);
    let ndc = clip.truncate() / clip.w;
    ((ndc.x * 0.5 + 0.5) * W as f32, (0.5 - ndc.y * 0.5) * H as f32)
}

/// Node world transforms with the named joints turned by `angle_rad`
/// about their local Z axis (the legs swing fore and aft), driven through
/// a [`PoseBinding`] as an application would.
pub fn posed_world(model: &Model, joints: &[&str], angle_rad: f32) -> Vec<Mat4> {
    let mut locals = model.rest_locals();
    for name in joints {
        let i = model.node_index(name).unwrap_or_else(|| panic!("{}: no joint {name}", model.source.display()));
        locals[i] *= Mat4::from_rotation_z(angle_rad);
    }
    let pose = Pose::from_node_world(model, &model.world_from_locals(&locals));
    let binding = PoseBinding::new(model, &pose.names, &[]).expect("bind");
    let mut world = Vec::new();
    binding.node_world(model, &pose, &mut world);
    world
}

pub const LEGS: [&str; 4] = ["LeftUpLeg", "RightUpLeg", "LeftArm", "RightArm"];

/// The rendering checks shared by both dogs: coverage, lighting, and that
/// moving the legs changes the legs' pixels but not the head's.
pub fn check_renders_as_a_dog(model: Model) {
    let name = model.source.display().to_string();
    let head = model.node_index("Head").expect("Head joint");
    let mut snap = snapshot(model);
    let camera = snap.camera(renderer::View::Side);
    let rest = snap.model.rest_world();

    let (mask, image) = coverage(&mut snap, &rest, &camera);
    let covered = mask.iter().filter(|m| **m).count() as f32 / mask.len() as f32;
    assert!((0.05..0.6).contains(&covered), "{name}: the dog covers {:.1} % of the side view", covered * 100.0);
    let (x0, y0, x1, y1) = bbox(&mask);
    // From the side a dog is longer than tall.
    assert!(x1 - x0 > y1 - y0, "{name}: side-view box {}×{} px is not longer than tall", x1 - x0, y1 - y0);
    let (lo, hi) = luminance_spread(&image, &mask);
    assert!(hi - lo > 0.08, "{name}: flat shading, luminance p10 {lo:.3} p90 {hi:.3}");

    // With the ground: the shadow darkens ground pixels below the dog.
    let full = snap.render(&rest, &camera, &renderer::DebugLines::default()).expect("render");
    assert!(full.pixels().zip(&mask).any(|(p, m)| !*m && luminance(p.0) < 0.25), "{name}: no shadow on the ground");

    let posed = posed_world(&snap.model, &LEGS, 0.7);
    let (posed_mask, posed_image) = coverage(&mut snap, &posed, &camera);
    let changed: Vec<bool> = image.pixels().zip(posed_image.pixels()).map(|(a, b)| differs(a.0, b.0, 24)).collect();
    let (hx, hy) = project(&camera, rest[head].w_axis.truncate());
    let (mut legs, mut near_head) = (0, 0);
    let hip_line = y0 as f32 + (y1 - y0) as f32 * 0.55;
    for (i, c) in changed.iter().enumerate().filter(|(_, c)| **c) {
        let (x, y) = ((i as u32 % W) as f32, (i as u32 / W) as f32);
        if y > hip_line {
            legs += 1;
        }
        if (x - hx).abs() < 12.0 && (y - hy).abs() < 12.0 {
            near_head += 1;
        }
        let _ = c;
    }
    assert!(legs > 150, "{name}: posing the legs changed only {legs} pixels below the body");
    assert_eq!(near_head, 0, "{name}: posing the legs changed pixels at the head");
    assert_ne!(mask, posed_mask, "{name}: the silhouette did not change");
}
