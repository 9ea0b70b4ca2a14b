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
    let f32s = |xs: &[[f32; 4]], n: usize| -> Vec<u8> {
        xs.iter().flat_map(|x| &x[..n]).flat_map(|x| x.to_le_bytes()).collect()
    };
    let corners = [(-h, -h), (h, -h), (h, h), (-h, h)].map(|(x, y)| [c.x + x, c.y + y, c.z, 0.0]);
    let inverse_binds = [Mat4::IDENTITY, Mat4::from_translation(-c)].map(|m| m.to_cols_array());
    let views = [
        f32s(&corners, 3),
        f32s(&[[0.0, 0.0, 1.0, 0.0]; 4], 3),
        f32s(&[[1.0, 0.0, 0.0, 1.0]; 4], 4),
        f32s(&[[1.0, 0.0, 0.0, 0.0]; 4], 4),
        inverse_binds.iter().flatten().flat_map(|x| x.to_le_bytes()).collect(),
        [1u16, 0, 0, 0].repeat(4).iter().flat_map(|j| j.to_le_bytes()).collect(),
        [0u32, 1, 2, 0, 2, 3].iter().flat_map(|i| i.to_le_bytes()).collect(),
    ];
    let (bin, buffer_views) = pack_views(&views);
    let accessor = |view: usize, component: u32, count: usize, ty: &str| {
        format!(r#"{{"bufferView":{view},"componentType":{component},"count":{count},"type":"{ty}"}}"#)
    };
    let mut position = accessor(0, 5126, 4, "VEC3");
    position.insert_str(position.len() - 1, r#","min":[-0.1,0.4,0],"max":[0.1,0.6,0]"#);
    let accessors = [
        position,
        accessor(1, 5126, 4, "VEC3"),
        accessor(2, 5126, 4, "VEC4"),
        accessor(3, 5126, 4, "VEC4"),
        accessor(4, 5126, 2, "MAT4"),
        accessor(5, 5123, 4, "VEC4"),
        accessor(6, 5125, 6, "SCALAR"),
    ];
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0,2]}}],
        "nodes":[{{"name":"Root","children":[1]}},{{"name":"Bone","translation":[0,0.5,0]}},{{"name":"Square","mesh":0,"skin":0}}],
        "skins":[{{"joints":[0,1],"inverseBindMatrices":4}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"NORMAL":1,"COLOR_0":2,"WEIGHTS_0":3,"JOINTS_0":5}},"indices":6}}]}}],
        "accessors":[{}],{buffer_views}}}"#,
        accessors.join(",")
    );
    glb(&json, &bin)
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
