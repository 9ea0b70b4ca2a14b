//! Helpers for the renderer's tests (`mod common;`); the cross-crate test
//! of the shared `Dog.glb` includes this file too.
#![allow(dead_code)]

use std::path::PathBuf;

use renderer::glam::{Mat4, Vec3};
use renderer::image::RgbaImage;
use renderer::model::PaletteSlot;
use renderer::{Model, OrbitCamera, Pose, PoseBinding, Snapshot, Vertex, skin_position};

pub const W: u32 = 360;
pub const H: u32 = 240;

/// The committed project dog, found from the manifest of whichever test
/// crate includes this file.
pub fn project_dog_path() -> PathBuf {
    let manifest = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    manifest
        .ancestors()
        .map(|dir| dir.join("assets/dog.glb"))
        .find(|path| path.exists())
        .unwrap_or_else(|| panic!("no assets/dog.glb above {}", manifest.display()))
}

/// A binary glTF from a JSON string and a BIN chunk (the gltf crate's own
/// GLB writer: chunks padded to 4 bytes, the header's length computed).
pub fn glb(json: &str, bin: &[u8]) -> Vec<u8> {
    let header = gltf::binary::Header { magic: *b"glTF", version: 2, length: 0 };
    gltf::binary::Glb { header, json: json.as_bytes().into(), bin: Some(bin.into()) }.to_vec().expect("GLB into memory")
}

/// `views` laid out one after another (4-byte aligned) as a BIN chunk, and
/// the glTF `"bufferViews"` and `"buffers"` members that describe them.
pub fn pack_views(views: &[Vec<u8>]) -> (Vec<u8>, String) {
    let mut bin = Vec::new();
    let mut described = Vec::new();
    for view in views {
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        described.push(format!(r#"{{"buffer":0,"byteOffset":{},"byteLength":{}}}"#, bin.len(), view.len()));
        bin.extend_from_slice(view);
    }
    let json = format!(r#""bufferViews":[{}],"buffers":[{{"byteLength":{}}}]"#, described.join(","), bin.len());
    (bin, json)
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
    binding.node_world(model, &pose.world, &mut world);
    world
}

pub const LEGS: [&str; 4] = ["LeftUpLeg", "RightUpLeg", "LeftArm", "RightArm"];

/// The rendering checks shared by both dogs: coverage, lighting, and that
/// moving the legs changes the legs' pixels but not the head's.
pub fn check_renders_as_a_dog(model: Model) {
    let name = model.source.display().to_string();
    assert!(model.node_index("Head").is_some(), "Head joint");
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
    dump(&name, "rest", &image);
    dump(&name, "posed", &posed_image);
    let changed: Vec<bool> = image.pixels().zip(posed_image.pixels()).map(|(a, b)| differs(a.0, b.0, 24)).collect();
    let hip_line = y0 as f32 + (y1 - y0) as f32 * 0.55;
    let legs = changed.iter().enumerate().filter(|(i, c)| **c && (*i as u32 / W) as f32 > hip_line).count();
    assert!(legs > 150, "{name}: posing the legs changed only {legs} pixels below the body");

    // The binding moves exactly what the legs carry: a vertex with no
    // weight on a leg stays put, vertices carried by the legs move.
    let model = &snap.model;
    let leg_nodes = subtrees(model, &LEGS);
    let (before, after) = (skinned_positions(model, &rest), skinned_positions(model, &posed));
    let on_legs: Vec<f32> =
        model.primitives.iter().flat_map(|p| &p.vertices).map(|v| weight_on(model, v, &leg_nodes)).collect();
    let mut moved_legs = 0;
    for (k, w) in on_legs.iter().enumerate() {
        let d = (after[k] - before[k]).length();
        if *w == 0.0 {
            assert!(d < 1e-5, "{name}: vertex {k} has no leg weight but moved {d} m");
        } else if *w > 0.99 && d > 0.01 {
            moved_legs += 1;
        }
    }
    assert!(
        moved_legs * 20 > on_legs.len(),
        "{name}: only {moved_legs} of {} vertices moved with the legs",
        on_legs.len()
    );

    // And on screen: the pixels of the head (where vertices carried by the
    // head alone project) did not change.
    let head_nodes = subtrees(model, &["Head"]);
    let mut head_pixels = 0;
    for (k, p) in before.iter().enumerate() {
        if weight_on(model, &vertex(model, k), &head_nodes) < 0.99 {
            continue;
        }
        let (x, y) = project(&camera, *p);
        let (x, y) = (x.round() as i64, y.round() as i64);
        if x < 0 || y < 0 || x >= W as i64 || y >= H as i64 {
            continue;
        }
        head_pixels += 1;
        assert!(
            !changed[(y as u32 * W + x as u32) as usize],
            "{name}: posing the legs changed the head's pixel ({x}, {y})"
        );
    }
    assert!(head_pixels > 20, "{name}: only {head_pixels} head vertices in view");
    assert_ne!(mask, posed_mask, "{name}: the silhouette did not change");
}

/// Saves `image` into the folder named by `MANN_TEST_IMAGES`, if set, so a
/// failing image check can be looked at.
pub fn dump(model: &str, what: &str, image: &RgbaImage) {
    let Some(dir) = std::env::var_os("MANN_TEST_IMAGES") else { return };
    let stem = std::path::Path::new(model).file_stem().map_or("model".into(), |s| s.to_string_lossy().into_owned());
    let path = std::path::Path::new(&dir).join(format!("{stem}-{what}.png"));
    image.save(&path).unwrap_or_else(|e| panic!("writing {}: {e}", path.display()));
}

/// Node mask of the subtrees rooted at the named nodes.
pub fn subtrees(model: &Model, roots: &[&str]) -> Vec<bool> {
    let roots: Vec<usize> =
        roots.iter().map(|n| model.node_index(n).unwrap_or_else(|| panic!("no node {n}"))).collect();
    (0..model.nodes.len())
        .map(|mut i| {
            loop {
                if roots.contains(&i) {
                    break true;
                }
                match model.nodes[i].parent {
                    Some(p) => i = p,
                    None => break false,
                }
            }
        })
        .collect()
}

/// The `k`-th vertex over all primitives.
pub fn vertex(model: &Model, k: usize) -> Vertex {
    *model.primitives.iter().flat_map(|p| &p.vertices).nth(k).expect("vertex index")
}

/// The share of a vertex's skin weight on the masked nodes.
pub fn weight_on(model: &Model, v: &Vertex, nodes: &[bool]) -> f32 {
    (0..4)
        .filter(|&k| v.weights[k] > 0.0)
        .filter(|&k| match model.palette[v.joints[k] as usize] {
            PaletteSlot::Joint { node, .. } | PaletteSlot::Rigid { node } => nodes[node],
        })
        .map(|k| v.weights[k])
        .sum()
}

/// Skinned positions of all vertices (the CPU twin of the shader).
pub fn skinned_positions(model: &Model, node_world: &[Mat4]) -> Vec<Vec3> {
    let mut palette = Vec::new();
    model.palette_from_world(node_world, Mat4::IDENTITY, &mut palette);
    model.primitives.iter().flat_map(|p| &p.vertices).map(|v| skin_position(v, &palette)).collect()
}
