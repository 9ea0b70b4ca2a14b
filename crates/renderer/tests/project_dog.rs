//! The committed project dog (`assets/dog.glb`) renders lit, its legs
//! follow a pose, and every camera preset frames it (lavapipe). The model
//! itself is tested where it is generated (`crates/dog-asset`).

mod common;

use common::*;
use renderer::{Model, View};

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
