//! The shared real `Dog.glb` (26 MANN-named joints, textured, its own bind
//! pose and node transforms) loads, binds by joint name and renders.
//!
//! Cross-crate because it needs the shared real data (with this crate's
//! rule that CI never skips it) and the motion crate's MANN joint names;
//! the rendering checks are the renderer's own test helpers.

#[path = "../../crates/renderer/tests/common/mod.rs"]
mod render_common;

use render_common::*;
use renderer::{Model, Pose, PoseBinding};

fn shared_dog() -> Option<Model> {
    let dir = test_support::shared_data("render_shared_dog")?;
    Some(Model::load(dir.join("characters/Dog.glb")).expect("load Dog.glb"))
}

#[test]
fn shared_dog_loads_with_its_skin_and_texture() {
    let Some(model) = shared_dog() else { return };
    assert_eq!(model.skins.len(), 1);
    assert_eq!(model.skins[0].joints.len(), 26, "Dog.glb has 26 skin joints");
    assert_eq!(model.primitives[0].vertices.len(), 609);
    assert!(model.materials[0].base_color_texture.is_some(), "base colour texture is used");
    let (lo, hi) = model.rest_bounds();
    let size = hi - lo;
    // A dog about 0.5–0.8 m tall and longer than wide, standing on y = 0.
    assert!(size.y > 0.4 && size.y < 0.9 && size.z > size.x, "rest bounds {lo} – {hi}");
    assert!(lo.y.abs() < 0.05, "paws at y = {}", lo.y);
}

#[test]
fn a_mann_pose_binds_by_joint_name() {
    let Some(model) = shared_dog() else { return };
    // The 27 MANN names: all but HeadSite exist in Dog.glb.
    let names: Vec<String> = motion::MANN_JOINTS.iter().map(|n| n.to_string()).collect();
    let rest = Pose::rest_of(&model);
    let world: Vec<_> = names.iter().map(|n| rest.get(n).unwrap_or_default()).collect();
    let binding = PoseBinding::new(&model, &names, &[]).expect("bind");
    assert_eq!(binding.driven_nodes(), 26);
    // A name map lets a differently named pose drive the same joints.
    let renamed: Vec<String> = names.iter().map(|n| format!("mann:{n}")).collect();
    let map: Vec<(String, String)> = names.iter().map(|n| (format!("mann:{n}"), n.clone())).collect();
    let map: Vec<(&str, &str)> = map.iter().map(|(a, b)| (a.as_str(), b.as_str())).collect();
    let mapped = PoseBinding::new(&model, &renamed, &map).expect("bind through a name map");
    assert_eq!(mapped.driven_nodes(), 26);
    assert!(PoseBinding::new(&model, &renamed, &[]).is_err(), "unmapped foreign names must not bind");
    // The rest pose through the binding reproduces the rest state.
    let mut out = Vec::new();
    binding.node_world(&model, &world, &mut out);
    for (a, b) in out.iter().zip(model.rest_world()) {
        assert!(a.abs_diff_eq(b, 1e-5));
    }
}

#[test]
fn shared_dog_renders_lit_and_its_legs_follow_the_pose() {
    let Some(model) = shared_dog() else { return };
    check_renders_as_a_dog(model);
}
