//! Posing a model each frame (binding → node world transforms → matrix
//! palette) allocates nothing once its buffers have grown: counted with
//! `allocation-counter` (this thread's allocations).

mod common;

use renderer::glam::{Mat4, Quat};
use renderer::{Model, PoseBinding};

#[test]
fn posing_a_frame_allocates_nothing() {
    let model = Model::load(common::project_dog_path()).expect("load assets/dog.glb");
    let names = ["Hips", "Spine1", "Neck", "Head", "LeftArm", "RightUpLeg", "Tail"];
    let rest = model.rest_world();
    let standing: Vec<Mat4> = names.iter().map(|n| rest[model.node_index(n).unwrap()]).collect();
    let binding = PoseBinding::for_skeleton(&model, &names, &standing).expect("bind");
    let (mut node_world, mut palette) = (Vec::new(), Vec::new());
    let mut pose = standing.clone();
    binding.node_world(&model, &pose, &mut node_world);
    model.palette_from_world(&node_world, Mat4::IDENTITY, &mut palette);

    let counted = allocation_counter::measure(|| {
        for frame in 0..100 {
            for (m, s) in pose.iter_mut().zip(&standing) {
                *m = *s * Mat4::from_quat(Quat::from_rotation_z(0.01 * frame as f32));
            }
            binding.node_world(&model, &pose, &mut node_world);
            model.palette_from_world(&node_world, Mat4::IDENTITY, &mut palette);
        }
    });
    assert_eq!(counted.count_total, 0, "100 posed frames allocated {} times", counted.count_total);
    // And the loop did pose the model: the last frame differs from the rest.
    assert!(node_world.iter().zip(&rest).any(|(a, b)| !a.abs_diff_eq(*b, 1e-3)));
}
