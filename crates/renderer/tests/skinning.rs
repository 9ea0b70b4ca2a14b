//! Skinning correctness: a vertex weighted fully to one joint follows that
//! joint's transform exactly, in the CPU reference and on the GPU.

mod common;

use common::*;
use renderer::glam::{Mat4, Quat, Vec3};
use renderer::{DebugLines, Model, OrbitCamera, Pose, PoseBinding, skin_position};

/// Two joints (`Root` at the origin, `Bone` 0.5 m above it); a red square
/// of 0.2 m around `Bone`, weighted fully to it.
fn square_on_a_bone() -> Vec<u8> {
    let c = Vec3::new(0.0, 0.5, 0.0);
    let h = 0.1;
    let mut bin: Vec<u8> = Vec::new();
    let mut f32s = |xs: &[f32]| xs.iter().for_each(|x| bin.extend_from_slice(&x.to_le_bytes()));
    for (x, y) in [(-h, -h), (h, -h), (h, h), (-h, h)] {
        f32s(&[c.x + x, c.y + y, c.z]);
    }
    for _ in 0..4 {
        f32s(&[0.0, 0.0, 1.0]);
    }
    for _ in 0..4 {
        f32s(&[1.0, 0.0, 0.0, 1.0]);
    }
    for _ in 0..4 {
        f32s(&[1.0, 0.0, 0.0, 0.0]);
    }
    f32s(&Mat4::IDENTITY.to_cols_array());
    f32s(&Mat4::from_translation(-c).to_cols_array());
    for _ in 0..4 {
        for j in [1u16, 0, 0, 0] {
            bin.extend_from_slice(&j.to_le_bytes());
        }
    }
    for i in [0u32, 1, 2, 0, 2, 3] {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    // Byte offsets: positions 0, normals 48, colours 96, weights 160,
    // inverse binds 224, joints 352, indices 384; 408 bytes in all.
    let json = r#"{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0,2]}],
        "nodes":[{"name":"Root","children":[1]},{"name":"Bone","translation":[0,0.5,0]},{"name":"Square","mesh":0,"skin":0}],
        "skins":[{"joints":[0,1],"inverseBindMatrices":5}],
        "meshes":[{"primitives":[{"attributes":{"POSITION":0,"NORMAL":1,"COLOR_0":2,"WEIGHTS_0":3,"JOINTS_0":4},"indices":6}]}],
        "accessors":[
          {"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[-0.1,0.4,0],"max":[0.1,0.6,0]},
          {"bufferView":1,"componentType":5126,"count":4,"type":"VEC3"},
          {"bufferView":2,"componentType":5126,"count":4,"type":"VEC4"},
          {"bufferView":3,"componentType":5126,"count":4,"type":"VEC4"},
          {"bufferView":5,"componentType":5123,"count":4,"type":"VEC4"},
          {"bufferView":4,"componentType":5126,"count":2,"type":"MAT4"},
          {"bufferView":6,"componentType":5125,"count":6,"type":"SCALAR"}],
        "bufferViews":[
          {"buffer":0,"byteOffset":0,"byteLength":48},
          {"buffer":0,"byteOffset":48,"byteLength":48},
          {"buffer":0,"byteOffset":96,"byteLength":64},
          {"buffer":0,"byteOffset":160,"byteLength":64},
          {"buffer":0,"byteOffset":224,"byteLength":128},
          {"buffer":0,"byteOffset":352,"byteLength":32},
          {"buffer":0,"byteOffset":384,"byteLength":24}],
        "buffers":[{"byteLength":408}]}"#;
    glb(json, &bin)
}

fn bone_pose() -> Mat4 {
    Mat4::from_scale_rotation_translation(Vec3::splat(1.5), Quat::from_rotation_z(0.6), Vec3::new(0.7, 0.6, 0.1))
}

#[test]
fn fully_weighted_vertices_follow_their_joint_on_the_cpu() {
    // On the project dog: every vertex with a single joint keeps its offset
    // in that joint's frame under an arbitrary pose.
    let model = Model::load(project_dog_path()).expect("load");
    let mut locals = model.rest_locals();
    for (i, l) in locals.iter_mut().enumerate() {
        *l *= Mat4::from_quat(Quat::from_euler(renderer::glam::EulerRot::XYZ, 0.1 * i as f32, -0.05 * i as f32, 0.2));
    }
    let posed = model.world_from_locals(&locals);
    let bind = model.rest_world();
    let mut palette = Vec::new();
    model.palette_from_world(&posed, Mat4::IDENTITY, &mut palette);
    let mut checked = 0;
    for v in &model.primitives[0].vertices {
        if v.weights[0] != 1.0 {
            continue;
        }
        let node = model.skins[0].joints[v.joints[0] as usize];
        let local = bind[node].inverse().transform_point3(Vec3::from_array(v.position));
        let expected = posed[node].transform_point3(local);
        let got = skin_position(v, &palette);
        assert!(got.distance(expected) < 1e-5, "vertex at {:?}: {got} != {expected}", v.position);
        checked += 1;
    }
    assert!(checked > 100, "only {checked} single-joint vertices");
}

#[test]
fn fully_weighted_square_follows_its_joint_on_the_gpu() {
    let model = Model::from_slice(&square_on_a_bone(), "square.glb").expect("load square");
    let names = vec!["Root".to_string(), "Bone".to_string()];
    let pose = Pose::new(names.clone(), vec![Mat4::IDENTITY, bone_pose()]);
    let binding = PoseBinding::new(&model, &names, &[]).expect("bind");
    let mut world = Vec::new();
    binding.node_world(&model, &pose.world, &mut world);

    let mut snap = snapshot(model);
    snap.ground = false;
    let camera = OrbitCamera {
        target: Vec3::new(0.3, 0.5, 0.0),
        yaw_rad: 0.0,
        pitch_rad: 0.0,
        distance_m: 3.0,
        ..Default::default()
    };
    let image = snap.render(&world, &camera, &DebugLines::default()).expect("render");

    // Where the square's corners must be: the joint's transform applied to
    // their offsets from the joint at bind.
    let corners: Vec<(f32, f32)> = [(-0.1, -0.1), (0.1, -0.1), (0.1, 0.1), (-0.1, 0.1)]
        .iter()
        .map(|&(x, y)| project(&camera, bone_pose().transform_point3(Vec3::new(x, y, 0.0))))
        .collect();
    let (cx, cy) = corners.iter().fold((0.0, 0.0), |a, c| (a.0 + c.0 / 4.0, a.1 + c.1 / 4.0));
    let red = |x: f32, y: f32| {
        let p = image.get_pixel(x.round() as u32, y.round() as u32).0;
        p[0] > 120 && p[1] < 60 && p[2] < 60
    };
    assert!(red(cx, cy), "no red at the posed square's centre ({cx:.1}, {cy:.1})");
    // Just inside each corner is red, just outside is not.
    for &(x, y) in &corners {
        let (ix, iy) = (x + (cx - x) * 0.12, y + (cy - y) * 0.12);
        let (ox, oy) = (x - (cx - x) * 0.12, y - (cy - y) * 0.12);
        assert!(red(ix, iy), "inside corner ({ix:.1}, {iy:.1}) is not red");
        assert!(!red(ox, oy), "outside corner ({ox:.1}, {oy:.1}) is red");
    }
    // And the bind position is empty now.
    let (bx, by) = project(&camera, Vec3::new(0.0, 0.5, 0.0));
    assert!(!red(bx, by), "the square is still at its bind position");
}
