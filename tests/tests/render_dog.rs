//! The project's generated dog: the model itself and how it renders (lavapipe).

mod render_common;

use render_common::*;
use renderer::dog::{self, MANN_JOINTS};
use renderer::glam::Vec3;
use renderer::{Model, View};

#[test]
fn generation_is_deterministic_and_matches_the_committed_asset() {
    let skel = dog::mann_standing_skeleton();
    let a = dog::make_dog_glb(&skel).expect("build dog");
    let b = dog::make_dog_glb(&skel).expect("build dog");
    assert!(a == b, "two builds of the dog differ");
    let committed = std::fs::read(project_dog_path()).expect("assets/dog.glb is committed");
    let fresh = Model::from_slice(&a, "fresh dog.glb").expect("load fresh");
    let old = Model::from_slice(&committed, project_dog_path()).expect("load committed");
    // Same generator version: same topology (bytes may differ across libm builds).
    assert_eq!(fresh.triangle_count(), old.triangle_count(), "assets/dog.glb is stale: run `mann make-dog`");
}

#[test]
fn dog_mesh_has_the_mann_skeleton_smooth_weights_and_a_dog_shape() {
    let model = Model::load(project_dog_path()).expect("load assets/dog.glb");
    let names: Vec<&str> = model.skins[0].joints.iter().map(|&n| model.nodes[n].name.as_deref().unwrap()).collect();
    let mann: Vec<&str> = MANN_JOINTS.iter().map(|(n, _)| *n).collect();
    assert_eq!(names, mann, "skin joints are not the 27 MANN joints in order");
    let tris = model.triangle_count();
    assert!((5_000..=20_000).contains(&tris), "{tris} triangles, expected 5–20 k");

    let verts = &model.primitives[0].vertices;
    let mut multi = 0;
    for v in verts {
        let sum: f32 = v.weights.iter().sum();
        assert!((sum - 1.0).abs() < 1e-4, "weights sum to {sum}");
        if v.weights.iter().filter(|&&w| w > 0.0).count() > 1 {
            multi += 1;
        }
    }
    // Smooth skinning: a good share of vertices blend several joints.
    assert!(multi * 4 > verts.len(), "only {multi} of {} vertices blend joints", verts.len());

    // Chest deeper than belly: the underside near the front legs sits lower
    // than the underside at mid-body.
    let underside = |z0: f32, z1: f32| {
        verts
            .iter()
            .map(|v| Vec3::from_array(v.position))
            .filter(|p| p.z > z0 && p.z < z1 && p.x.abs() < 0.03 && p.y > 0.2)
            .map(|p| p.y)
            .fold(f32::INFINITY, f32::min)
    };
    let chest = underside(0.25, 0.32);
    let belly = underside(0.05, 0.12);
    assert!(belly - chest > 0.04, "chest bottom {chest:.3} m is not well below belly bottom {belly:.3} m");

    // Colour regions: dark nose and pads, light belly, darker coat.
    let colors: Vec<f32> = verts.iter().map(|v| v.color[0] + v.color[1] + v.color[2]).collect();
    assert!(colors.iter().any(|&c| c < 0.1), "no dark (nose/pad) vertices");
    assert!(colors.iter().any(|&c| c > 1.5), "no light (belly/muzzle) vertices");
}

#[test]
fn project_dog_renders_lit_and_its_legs_follow_the_pose() {
    check_renders_as_a_dog(Model::load(project_dog_path()).expect("load assets/dog.glb"));
}

#[test]
fn views_frame_the_dog() {
    let mut snap = snapshot(Model::load(project_dog_path()).expect("load"));
    let rest = snap.model.rest_world();
    for view in [View::Front, View::Side, View::Top, View::ThreeQuarter] {
        let camera = snap.camera(view);
        let (mask, _) = coverage(&mut snap, &rest, &camera);
        let (x0, y0, x1, y1) = bbox(&mask);
        assert!(x0 > 0 && y0 > 0 && x1 < W - 1 && y1 < H - 1, "{view:?}: the dog is cut off ({x0},{y0})–({x1},{y1})");
        assert!(mask.iter().filter(|m| **m).count() > (W * H / 40) as usize, "{view:?}: the dog is tiny");
    }
}
