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

/// `Snapshot::render_masks` covers what the dog draws over the sky (the
/// tests' own measure: pixels that differ from the empty scene), from a
/// camera framed on the skeleton that keeps the whole dog in view; the IoU
/// of a mask with itself is 1 and with the dog moved aside far below.
#[test]
fn masks_cover_what_the_dog_draws_from_a_camera_on_its_skeleton() {
    let mut snap = snapshot(Model::load(project_dog_path()).expect("load"));
    let rest = snap.model.rest_world();
    let joints: Vec<_> = snap.model.skins[0].joints.iter().map(|&j| rest[j].w_axis.truncate()).collect();
    for view in [View::Side, View::Front] {
        let camera = renderer::Snapshot::camera_on_skeleton(view, &joints, 0.15);
        let moved: Vec<_> =
            rest.iter().map(|m| renderer::glam::Mat4::from_translation(renderer::glam::Vec3::X * 0.3) * *m).collect();
        let masks = snap.render_masks(&[(&rest, camera), (&moved, camera)]).expect("masks");
        let (drawn, _) = coverage(&mut snap, &rest, &camera);
        let mask: Vec<bool> = masks[0].pixels().map(|p| p.0[0] == 255).collect();
        assert!(masks[0].pixels().all(|p| p.0[0] == 0 || p.0[0] == 255), "{view:?}: a mask is black and white");
        let both = mask.iter().zip(&drawn).filter(|(a, b)| **a && **b).count();
        let either = mask.iter().zip(&drawn).filter(|(a, b)| **a || **b).count();
        assert!(both as f32 > 0.95 * either as f32, "{view:?}: mask and drawn pixels overlap {both} of {either}");
        let (x0, y0, x1, y1) = bbox(&mask);
        assert!(x0 > 0 && y0 > 0 && x1 < W - 1 && y1 < H - 1, "{view:?}: the dog is cut off ({x0},{y0})–({x1},{y1})");
        assert!(mask.iter().filter(|m| **m).count() > (W * H / 40) as usize, "{view:?}: the dog is tiny");
        assert_eq!(renderer::Snapshot::mask_iou(&masks[0], &masks[0]), Some(1.0));
        let aside = renderer::Snapshot::mask_iou(&masks[0], &masks[1]).expect("both cover pixels");
        assert!(aside < 0.9, "{view:?}: IoU {aside} with the dog 0.3 m aside");
    }
}
