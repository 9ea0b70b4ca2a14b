//! Malformed or unsupported glTF files are typed errors that name the file
//! and the problem; nothing panics. Well-formed scenes load as written (node
//! transforms, several primitives per mesh, materials, rigid meshes).

mod common;

use common::glb;
use renderer::{GltfError, Model};

/// One triangle: positions (36 B), joints u16×4 (24 B), weights (48 B), indices (12 B).
fn triangle_bin(joint: u16, index: u32) -> Vec<u8> {
    let mut bin = Vec::new();
    for p in [[0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
        for x in p {
            bin.extend_from_slice(&x.to_le_bytes());
        }
    }
    for _ in 0..3 {
        for j in [joint, 0, 0, 0] {
            bin.extend_from_slice(&j.to_le_bytes());
        }
    }
    for _ in 0..3 {
        for w in [1f32, 0.0, 0.0, 0.0] {
            bin.extend_from_slice(&w.to_le_bytes());
        }
    }
    for i in [0u32, 1, index] {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    bin
}

fn triangle_json(mode: u32, skinned: bool) -> String {
    let attributes = if skinned { r#""POSITION":0,"JOINTS_0":1,"WEIGHTS_0":2"# } else { r#""POSITION":0"# };
    let skin = if skinned { r#","skin":0"# } else { "" };
    format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0,1]}}],
        "nodes":[{{"name":"Bone"}},{{"mesh":0{skin}}}],
        "skins":[{{"joints":[0]}}],
        "meshes":[{{"primitives":[{{"attributes":{{{attributes}}},"indices":3,"mode":{mode}}}]}}],
        "accessors":[
          {{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
          {{"bufferView":1,"componentType":5123,"count":3,"type":"VEC4"}},
          {{"bufferView":2,"componentType":5126,"count":3,"type":"VEC4"}},
          {{"bufferView":3,"componentType":5125,"count":3,"type":"SCALAR"}}],
        "bufferViews":[
          {{"buffer":0,"byteOffset":0,"byteLength":36}},
          {{"buffer":0,"byteOffset":36,"byteLength":24}},
          {{"buffer":0,"byteOffset":60,"byteLength":48}},
          {{"buffer":0,"byteOffset":108,"byteLength":12}}],
        "buffers":[{{"byteLength":120}}]}}"#
    )
}

fn error(bytes: &[u8], name: &str) -> String {
    let err: GltfError = Model::from_slice(bytes, name).expect_err("must be rejected");
    let msg = err.to_string();
    assert!(msg.contains(name), "the error does not name the file: {msg}");
    msg
}

#[test]
fn a_well_formed_triangle_loads() {
    // The fixture itself is valid, so the failures below come from the one defect each.
    let model = Model::from_slice(&glb(&triangle_json(4, true), &triangle_bin(0, 2)), "ok.glb").expect("valid");
    assert_eq!(model.triangle_count(), 1);
}

#[test]
fn garbage_and_truncated_files_are_read_errors() {
    let msg = error(b"this is not a glTF file", "garbage.glb");
    assert!(msg.contains("cannot read glTF"), "{msg}");
    let dog = std::fs::read(common::project_dog_path()).expect("assets/dog.glb");
    let msg = error(&dog[..200], "truncated.glb");
    assert!(msg.contains("cannot read glTF"), "{msg}");
}

#[test]
fn a_glb_declaring_less_than_its_header_is_an_error() {
    // Found by the `gltf` fuzz target: the gltf crate's GLB reader subtracts
    // the header size from the declared length without a check.
    let mut bytes = glb(&triangle_json(4, true), &triangle_bin(0, 2));
    for declared in [0u32, 2, 11] {
        bytes[8..12].copy_from_slice(&declared.to_le_bytes());
        let msg = error(&bytes, "short.glb");
        assert!(msg.contains("declares") && msg.contains("12-byte header"), "{msg}");
    }
}

#[test]
fn non_triangle_primitives_are_unsupported() {
    let msg = error(&glb(&triangle_json(1, true), &triangle_bin(0, 2)), "lines.glb");
    assert!(msg.contains("mode") && msg.contains("only triangle lists"), "{msg}");
}

#[test]
fn out_of_range_joints_and_indices_are_named() {
    let msg = error(&glb(&triangle_json(4, true), &triangle_bin(5, 2)), "joints.glb");
    assert!(msg.contains("joint 5") && msg.contains("the skin has 1"), "{msg}");
    let msg = error(&glb(&triangle_json(4, false), &triangle_bin(0, 7)), "indices.glb");
    assert!(msg.contains("index 7 is out of range for 3 vertices"), "{msg}");
}

#[test]
fn a_file_without_meshes_is_rejected() {
    let json = r#"{"asset":{"version":"2.0"},"nodes":[{"name":"Empty"}]}"#;
    let msg = error(&glb(json, &[]), "empty.glb");
    assert!(msg.contains("no mesh"), "{msg}");
}

/// A rigid (unskinned) mesh of two primitives with their own materials under
/// a parent node with translation, rotation and scale.
fn two_primitives_under_a_parent() -> Vec<u8> {
    let json = r#"{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],
        "nodes":[{"name":"Parent","translation":[1,2,3],"rotation":[0,0.7071068,0,0.7071068],"scale":[2,2,2],"children":[1]},
                 {"name":"Child","translation":[0,0,1],"mesh":0}],
        "materials":[{"pbrMetallicRoughness":{"baseColorFactor":[1,0,0,1]}},{"pbrMetallicRoughness":{"baseColorFactor":[0,0,1,1]}}],
        "meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":3,"material":0},
                                 {"attributes":{"POSITION":0},"material":1}]}],
        "accessors":[
          {"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]},
          {"bufferView":1,"componentType":5123,"count":3,"type":"VEC4"},
          {"bufferView":2,"componentType":5126,"count":3,"type":"VEC4"},
          {"bufferView":3,"componentType":5125,"count":3,"type":"SCALAR"}],
        "bufferViews":[
          {"buffer":0,"byteOffset":0,"byteLength":36},
          {"buffer":0,"byteOffset":36,"byteLength":24},
          {"buffer":0,"byteOffset":60,"byteLength":48},
          {"buffer":0,"byteOffset":108,"byteLength":12}],
        "buffers":[{"byteLength":120}]}"#;
    glb(json, &triangle_bin(0, 2))
}

#[test]
fn rigid_primitives_follow_their_node_through_the_hierarchy() {
    use renderer::glam::{Mat4, Quat, Vec3};
    let model = Model::from_slice(&two_primitives_under_a_parent(), "scene.glb").expect("valid");
    assert_eq!(model.primitives.len(), 2, "both primitives of the mesh are drawn");
    assert_eq!(model.triangle_count(), 2);
    // The second primitive has no indices: one triangle from its three vertices.
    assert_eq!(model.primitives[1].indices, [0, 1, 2]);
    let colors: Vec<_> = model.primitives.iter().map(|p| model.materials[p.material.unwrap()].base_color).collect();
    assert_eq!(colors[0].x, 1.0);
    assert_eq!(colors[1].z, 1.0);
    // Both share the mesh node's one rigid palette slot.
    assert_eq!(model.palette.len(), 1);
    assert_eq!(model.primitives[0].vertices[0].joints[0], model.primitives[1].vertices[0].joints[0]);

    let parent = Mat4::from_scale_rotation_translation(
        Vec3::splat(2.0),
        Quat::from_rotation_y(std::f32::consts::FRAC_PI_2),
        Vec3::new(1.0, 2.0, 3.0),
    );
    let child = parent * Mat4::from_translation(Vec3::Z);
    let world = model.rest_world();
    assert!(world[1].abs_diff_eq(child, 1e-5), "child world {}", world[1]);
    let mut palette = Vec::new();
    model.palette_from_world(&world, Mat4::IDENTITY, &mut palette);
    for (v, p) in model.primitives[0].vertices.iter().zip([Vec3::ZERO, Vec3::X, Vec3::Y]) {
        let got = renderer::skin_position(v, &palette);
        assert!((got - child.transform_point3(p)).length() < 1e-5, "{got} vs {}", child.transform_point3(p));
    }
    // Moving the parent moves the rigid mesh with it.
    let mut locals = model.rest_locals();
    locals[0] = Mat4::from_translation(Vec3::new(0.0, 5.0, 0.0)) * locals[0];
    model.palette_from_world(&model.world_from_locals(&locals), Mat4::IDENTITY, &mut palette);
    let moved = renderer::skin_position(&model.primitives[1].vertices[0], &palette);
    assert!((moved - (child.transform_point3(Vec3::ZERO) + Vec3::Y * 5.0)).length() < 1e-5, "{moved}");
}
