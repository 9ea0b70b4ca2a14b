//! The project's generated dog: its skeleton agrees with the motion crate's
//! MANN skeleton, generation is deterministic and matches the committed
//! `assets/dog.glb`, the model has a dog's shape, a baked coat (an atlas
//! without overlaps, albedo, normal and roughness maps) and smooth weights,
//! and bad input is a typed error.

use std::path::PathBuf;

use dog_asset::{DogError, DogMesh, SkeletonDesc, encode_glb, make_dog_glb, mann_standing_skeleton};
use glam::{Mat4, Vec3, Vec4};
use motion::{MANN_JOINTS, Skeleton};
use renderer::Model;

fn project_dog_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/dog.glb")
}

#[test]
fn the_standing_skeleton_is_the_mann_skeleton_with_its_bone_lengths() {
    let skel = mann_standing_skeleton();
    let mann = Skeleton::mann();
    assert_eq!(skel.names, mann.names);
    assert_eq!(skel.parents, mann.parents);
    skel.validate().expect("valid");
    for j in 1..skel.names.len() {
        let p = skel.parents[j].unwrap();
        let length = skel.position(j).distance(skel.position(p));
        // The posture table is rounded to 0.1 mm.
        assert!(
            (length - mann.bone_length(j)).abs() < 1e-4,
            "{}: bone {length:.5} m in the posture, {:.5} m in motion's skeleton",
            skel.names[j],
            mann.bone_length(j)
        );
    }
    // Each joint's frame aims the axis that motion's rest offset of its first
    // child points along (+X, or −Y for the paws of the hind legs); Hips and
    // Spine take their frames from the capture's convention instead.
    for j in 2..skel.names.len() {
        let Some(c) = mann.children(j).next() else { continue };
        if mann.offsets[c].length() < 1e-6 {
            continue;
        }
        let rest_axis = mann.offsets[c].normalize();
        let aimed = (skel.position(c) - skel.position(j)).normalize();
        let local = skel.bind_world[j].inverse().transform_vector3(aimed);
        assert!(
            local.dot(rest_axis) > 0.999,
            "{}: bone along local {local}, motion's rest offset along {rest_axis}",
            skel.names[j]
        );
    }
}

#[test]
fn generation_is_deterministic_and_matches_the_committed_asset() {
    let skel = mann_standing_skeleton();
    let a = make_dog_glb(&skel).expect("build dog");
    let b = make_dog_glb(&skel).expect("build dog");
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
    assert_eq!(names, MANN_JOINTS, "skin joints are not the 27 MANN joints in order");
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

    // Colour regions, read from the coat's albedo where each vertex maps:
    // dark nose and pads, light belly, darker coat.
    let material = &model.materials[model.primitives[0].material.expect("the dog has a material")];
    let albedo = &model.textures[material.base_color_texture.expect("the coat has an albedo map")];
    let linear = |b: u8| (f32::from(b) / 255.0).powf(2.2);
    let colors: Vec<f32> = verts
        .iter()
        .map(|v| {
            let x = ((v.uv[0] * albedo.width as f32) as u32).min(albedo.width - 1);
            let y = ((v.uv[1] * albedo.height as f32) as u32).min(albedo.height - 1);
            let i = ((y * albedo.width + x) * 4) as usize;
            (0..3).map(|c| linear(albedo.rgba[i + c])).sum()
        })
        .collect();
    assert!(colors.iter().any(|&c| c < 0.1), "no dark (nose/pad) vertices");
    assert!(colors.iter().any(|&c| c > 1.5), "no light (belly/muzzle) vertices");
}

#[test]
fn the_coat_is_an_atlas_without_overlaps_and_maps_that_read_as_fur() {
    let mesh = dog_asset::build_mesh(&mann_standing_skeleton()).expect("build dog");
    let coat = mesh.coat.as_ref().expect("the generated dog has a coat");
    assert_eq!((coat.size, coat.albedo.len()), (dog_asset::COAT_SIZE, (coat.size * coat.size * 4) as usize));
    assert_eq!(mesh.uvs.len(), mesh.positions.len());
    for (t, n) in mesh.tangents.iter().zip(&mesh.normals) {
        assert!((t.truncate().length() - 1.0).abs() < 1e-3 && t.truncate().dot(*n).abs() < 1e-3, "tangent {t}");
        assert!(t.w.abs() == 1.0, "bitangent sign {}", t.w);
    }
    // Every texel centre lies in at most one triangle (charts neither
    // overlap nor fold), and the charts fill a good part of the atlas.
    let side = coat.size as usize;
    let mut hits = vec![0u8; side * side];
    for t in mesh.indices.chunks_exact(3) {
        let uv = [0, 1, 2].map(|k| mesh.uvs[t[k] as usize] * coat.size as f32);
        assert!(
            uv.iter().all(|p| p.cmpge(glam::Vec2::ZERO).all() && p.cmple(glam::Vec2::splat(coat.size as f32)).all())
        );
        let area = (uv[1] - uv[0]).perp_dot(uv[2] - uv[0]);
        let (lo, hi) = (uv[0].min(uv[1]).min(uv[2]).floor(), uv[0].max(uv[1]).max(uv[2]).ceil());
        for y in lo.y as usize..(hi.y as usize).min(side) {
            for x in lo.x as usize..(hi.x as usize).min(side) {
                let q = glam::Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                let w0 = (uv[1] - q).perp_dot(uv[2] - q) / area;
                let w1 = (uv[2] - q).perp_dot(uv[0] - q) / area;
                if w0 > 1e-3 && w1 > 1e-3 && 1.0 - w0 - w1 > 1e-3 {
                    hits[y * side + x] += 1;
                }
            }
        }
    }
    let covered = hits.iter().filter(|&&h| h > 0).count();
    let overlapping = hits.iter().filter(|&&h| h > 1).count();
    assert!(covered * 10 > side * side * 3, "the charts cover {covered} of {} texels", side * side);
    assert!(overlapping * 1000 < covered, "{overlapping} of {covered} texels lie in two triangles");
    // The normal map tilts the light across strands (not flat), around the
    // surface normal (its mean points out of the surface).
    let normals: Vec<Vec3> = coat
        .normal
        .chunks_exact(4)
        .map(|t| Vec3::new(t[0] as f32, t[1] as f32, t[2] as f32) / 127.5 - Vec3::ONE)
        .collect();
    let tilted = normals.iter().filter(|n| n.z < 0.985).count();
    let mean: Vec3 = normals.iter().copied().sum::<Vec3>() / normals.len() as f32;
    assert!(tilted * 10 > covered, "only {tilted} texels tilt the normal more than 10°");
    assert!(mean.z > 0.95 && mean.x.abs() < 0.05 && mean.y.abs() < 0.05, "mean normal {mean}");
    // Fur is rough; the nose and pads are glossier.
    let rough: Vec<u8> = coat.roughness.chunks_exact(4).map(|t| t[1]).collect();
    assert!(rough.iter().filter(|&&r| r == 255).count() * 2 > covered, "most of the coat is fully rough");
    assert!(rough.iter().any(|&r| r < 180), "no glossy (nose, pad) texels");
}

fn two_joints() -> SkeletonDesc {
    SkeletonDesc {
        names: vec!["Root".into(), "Bone".into()],
        parents: vec![None, Some(0)],
        bind_world: vec![Mat4::IDENTITY, Mat4::from_translation(Vec3::Y * 0.5)],
    }
}

fn triangle(joint: u16) -> DogMesh {
    DogMesh {
        positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y],
        normals: vec![Vec3::Z; 3],
        colors: vec![Vec4::ONE; 3],
        joints: vec![[joint, 0, 0, 0]; 3],
        weights: vec![[1.0, 0.0, 0.0, 0.0]; 3],
        indices: vec![0, 1, 2],
        ..Default::default()
    }
}

#[test]
fn a_hand_made_mesh_encodes_and_loads_with_its_skin() {
    let glb = encode_glb(&two_joints(), &triangle(1)).expect("encode");
    let model = Model::from_slice(&glb, "triangle.glb").expect("the renderer loads it");
    assert_eq!(model.triangle_count(), 1);
    assert_eq!(model.skins[0].joints.len(), 2);
    let bone = model.node_index("Bone").unwrap();
    assert!(model.rest_world()[bone].abs_diff_eq(Mat4::from_translation(Vec3::Y * 0.5), 1e-6));
}

#[test]
fn bad_skeletons_and_meshes_are_typed_errors() {
    let mut skel = mann_standing_skeleton();
    skel.names[0] = "Pelvis".into();
    match make_dog_glb(&skel) {
        Err(DogError::MissingJoint { joint }) => assert_eq!(joint, "Hips"),
        other => panic!("expected a missing joint, got {:?}", other.map(|b| b.len())),
    }

    let mut skel = two_joints();
    skel.parents.pop();
    assert!(matches!(encode_glb(&skel, &triangle(1)), Err(DogError::SkeletonShape { parents: 1, .. })));
    let mut skel = two_joints();
    skel.parents = vec![Some(1), None];
    assert!(matches!(encode_glb(&skel, &triangle(1)), Err(DogError::ParentOrder { .. })));
    let mut skel = two_joints();
    skel.bind_world[1] = Mat4::ZERO;
    assert!(matches!(encode_glb(&skel, &triangle(1)), Err(DogError::BindTransform { joint }) if joint == "Bone"));
    let mut skel = two_joints();
    skel.names[1] = "Bo\"ne".into();
    assert!(matches!(encode_glb(&skel, &triangle(1)), Err(DogError::JointName { .. })));

    let mut mesh = triangle(1);
    mesh.normals.pop();
    let e = encode_glb(&two_joints(), &mesh).unwrap_err();
    assert!(matches!(e, DogError::AttributeCount { attribute: "normals", count: 2, vertices: 3 }), "{e}");
    let mut mesh = triangle(1);
    mesh.indices[2] = 3;
    assert!(matches!(encode_glb(&two_joints(), &mesh), Err(DogError::Indices { indices: 3, vertices: 3 })));
    assert!(matches!(encode_glb(&two_joints(), &triangle(2)), Err(DogError::JointIndex { joint: 2, joints: 2 })));
    // A coat without texture coordinates, or with maps of the wrong size.
    let coat = dog_asset::CoatMaps { size: 2, albedo: vec![0; 16], normal: vec![0; 16], roughness: vec![0; 16] };
    let mut mesh = DogMesh { coat: Some(coat.clone()), ..triangle(1) };
    let e = encode_glb(&two_joints(), &mesh).unwrap_err();
    assert!(matches!(e, DogError::Coat { .. }) && e.to_string().contains("texture coordinates"), "{e}");
    mesh.uvs = vec![glam::Vec2::ZERO; 3];
    mesh.tangents = vec![Vec4::X; 3];
    assert!(encode_glb(&two_joints(), &mesh).is_ok(), "a well-formed coat encodes");
    mesh.coat = Some(dog_asset::CoatMaps { normal: vec![0; 12], ..coat });
    let e = encode_glb(&two_joints(), &mesh).unwrap_err();
    assert!(e.to_string().contains("2 × 2 RGBA texels"), "{e}");
    mesh.uvs.pop();
    let e = encode_glb(&two_joints(), &mesh).unwrap_err();
    assert!(matches!(e, DogError::AttributeCount { attribute: "texture coordinates", count: 2, vertices: 3 }), "{e}");

    // A skeleton kilometres across would need a grid too large to allocate.
    let mut skel = mann_standing_skeleton();
    for m in &mut skel.bind_world[24..] {
        m.w_axis.z -= 2_000.0;
    }
    assert!(matches!(make_dog_glb(&skel), Err(DogError::TooLarge { .. })));
}
