//! `PoseBinding::for_skeleton`: a skeleton with its own joint frames and
//! proportions drives the project dog through its standing pose.

mod common;

use renderer::glam::{Mat3, Mat4, Vec3};
use renderer::{Model, PoseBinding};

const NAMES: [&str; 6] = ["Hips", "Spine1", "Head", "LeftArm", "LeftForeArm", "RightUpLeg"];

fn dog() -> Model {
    Model::load(common::project_dog_path()).expect("load assets/dog.glb")
}

/// The dog's bind posture in another joint-frame convention: each joint
/// turned by its own rotation, and every joint 2 cm higher.
fn foreign_standing(model: &Model) -> Vec<Mat4> {
    let rest = model.rest_world();
    NAMES
        .iter()
        .enumerate()
        .map(|(i, n)| {
            Mat4::from_translation(Vec3::Y * 0.02)
                * rest[model.node_index(n).unwrap()]
                * Mat4::from_rotation_x(0.4 * i as f32 + 0.2)
        })
        .collect()
}

#[test]
fn the_standing_pose_shows_the_bind_orientations_at_the_skeletons_joints() {
    let model = dog();
    let standing = foreign_standing(&model);
    let binding = PoseBinding::for_skeleton(&model, &NAMES, &standing).expect("bind");
    assert_eq!(binding.driven_nodes(), NAMES.len());
    let rest = model.rest_world();
    let mut world = Vec::new();
    binding.node_world(&model, &standing, &mut world);
    for (n, s) in NAMES.iter().zip(&standing) {
        let i = model.node_index(n).unwrap();
        // Orientation of the bind pose, position of the skeleton's joint.
        let want = Mat4::from_cols(rest[i].x_axis, rest[i].y_axis, rest[i].z_axis, s.w_axis);
        assert!(world[i].abs_diff_eq(want, 1e-5), "{n}: {} vs {want}", world[i]);
    }
    // A joint the skeleton does not drive follows its parent rigidly.
    let neck = model.node_index("Neck").unwrap();
    let spine1 = model.node_index("Spine1").unwrap();
    let local = rest[spine1].inverse() * rest[neck];
    assert!(world[neck].abs_diff_eq(world[spine1] * local, 1e-5));

    // Turning the skeleton's hips turns the dog's hips the same way, about
    // the skeleton's hip joint.
    let mut turned = standing.clone();
    turned[0] = standing[0] * Mat4::from_rotation_z(0.3);
    binding.node_world(&model, &turned, &mut world);
    let hips = model.node_index("Hips").unwrap();
    let rotation = |m: Mat4| Mat3::from_mat4(m);
    let moved = rotation(world[hips]) * rotation(rest[hips]).inverse();
    let expected = rotation(turned[0]) * rotation(standing[0]).inverse();
    assert!(moved.abs_diff_eq(expected, 1e-5), "{moved} vs {expected}");
    assert!(!moved.abs_diff_eq(Mat3::IDENTITY, 0.1), "the hips did not turn");
    assert!(world[hips].w_axis.abs_diff_eq(turned[0].w_axis, 1e-6));
}

#[test]
fn a_standing_pose_of_another_length_is_an_error_naming_the_model() {
    let model = dog();
    let standing = foreign_standing(&model);
    let e = PoseBinding::for_skeleton(&model, &NAMES, &standing[..3]).unwrap_err().to_string();
    assert!(e.contains("dog.glb") && e.contains("6 joint names but 3"), "{e}");
    let e = PoseBinding::for_skeleton(&model, &["Wing", "Beak"], &standing[..2]).unwrap_err().to_string();
    assert!(e.contains("none of the pose's 2 joints"), "{e}");
}
