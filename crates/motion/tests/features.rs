//! MANN features, schema `mann-2018`: layout, encode/decode, real rows.

mod common;

use common::*;
use glam::{Vec2, Vec3};
use motion::features::*;
use motion::skeleton::mann;
use motion::{ActionLabels, LabelRules, MANN_JOINTS, RootTrajectory};

#[test]
fn layout_has_the_papers_dimensions_and_indices() {
    let inputs = input_names();
    let outputs = output_names();
    assert_eq!(inputs.len(), INPUT_DIM);
    assert_eq!(outputs.len(), OUTPUT_DIM);
    assert_eq!((INPUT_DIM, OUTPUT_DIM), (480, 363));
    let s = |i: usize| inputs[i].to_string();
    // The gating network's inputs in the paper: current speed and actions, paw velocities.
    assert_eq!(s(84), "trajectory[6].speed");
    let actions: Vec<String> = (85..=90).map(s).collect();
    assert_eq!(actions, ["idle", "move", "jump", "sit", "stand", "lie"].map(|a| format!("trajectory[6].{a}")).to_vec());
    assert_eq!(s(0), "trajectory[0].position.x");
    assert_eq!(s(13), "trajectory[1].position.x");
    assert_eq!(s(155), "trajectory[11].lie");
    assert_eq!(s(156), "joint[Hips].position.x");
    for (start, joint) in [(285, "LeftHandSite"), (345, "RightHandSite"), (393, "LeftFootSite"), (441, "RightFootSite")]
    {
        for (k, c) in ["x", "y", "z"].iter().enumerate() {
            assert_eq!(s(start + k), format!("joint[{joint}].velocity.{c}"));
        }
    }
    assert_eq!(s(479), "joint[Tail1Site].velocity.z");
    let o = |i: usize| outputs[i].to_string();
    assert_eq!(o(0), "trajectory[6].position.x");
    assert_eq!(o(35), "trajectory[11].velocity.z");
    assert_eq!(o(36), "joint[Hips].position.x");
    assert_eq!(o(359), "joint[Tail1Site].velocity.z");
    assert_eq!([o(360), o(361), o(362)], ["root[0].dx", "root[0].dyaw_deg", "root[0].dz"]);
    // Every name is distinct.
    let mut all: Vec<String> = inputs.iter().map(|n| n.to_string()).collect();
    all.sort();
    all.dedup();
    assert_eq!(all.len(), INPUT_DIM);
}

#[test]
fn encode_then_decode_gives_the_same_values() {
    let row: Vec<f32> = (0..INPUT_DIM).map(|i| (i as f32 * 0.37).sin()).collect();
    let x = decode_input(&row).unwrap();
    assert_eq!(x.trajectory[6].speed, row[84]);
    assert_eq!(x.joints[10].velocity, Vec3::new(row[285], row[286], row[287]));
    let mut back = vec![0.0; INPUT_DIM];
    encode_input(&x, &mut back).unwrap();
    assert_eq!(row, back);
    let row: Vec<f32> = (0..OUTPUT_DIM).map(|i| (i as f32 * 0.91).cos()).collect();
    let y = decode_output(&row).unwrap();
    assert_eq!(y.root_update.dyaw_deg_per_s, row[361]);
    assert_eq!(y.trajectory[0].position, Vec2::new(row[0], row[1]));
    let mut back = vec![0.0; OUTPUT_DIM];
    encode_output(&y, &mut back).unwrap();
    assert_eq!(row, back);
    assert!(decode_input(&row).is_err());
    assert!(encode_output(&y, &mut [0.0; 10]).is_err());
}

#[test]
fn real_rows_decode_back_to_the_pose() {
    let Some(data) = shared_data("real_rows_decode_back_to_the_pose") else { return };
    let clip = labrador_clip(&data, "dog_quad_walkrun_001");
    let kin = clip.kinematics();
    let root = RootTrajectory::from_kinematics(&kin);
    let labels = ActionLabels::detect(&kin, &root, &LabelRules::default());
    let features = ClipFeatures { kinematics: &kin, root: &root, labels: &labels };
    let frames = features.row_frames();
    assert_eq!(frames.start, 60);
    assert_eq!(frames.end, clip.frames() - 51);
    let mut x_row = vec![0.0; INPUT_DIM];
    let mut y_row = vec![0.0; OUTPUT_DIM];
    let mut moving = 0;
    for t in frames.clone().step_by(41) {
        encode_input(&features.input(t), &mut x_row).unwrap();
        encode_output(&features.output(t), &mut y_row).unwrap();
        assert!(x_row.iter().chain(&y_row).all(|v| v.is_finite()));
        let x = decode_input(&x_row).unwrap();
        let y = decode_output(&y_row).unwrap();
        // The current sample is the root itself.
        assert!(x.trajectory[6].position.length() < 1e-5);
        assert!((x.trajectory[6].direction - Vec2::new(0.0, 1.0)).length() < 1e-5);
        assert!((x.trajectory[6].actions.iter().sum::<f32>() - 1.0).abs() < 1e-4);
        // Joints go back to the world through the previous root (input) and current root (output).
        for (j, name) in MANN_JOINTS.iter().enumerate() {
            let world = joint_from_local(&root.frames[t - 1], &x.joints[j]);
            assert!((world.position - kin.position(t, j)).length() < 1e-4, "{name}");
            assert!((world.velocity - kin.velocity(t, j)).length() < 1e-3);
            let next = joint_from_local(&root.frames[t], &y.joints[j]);
            assert!((next.position - kin.position(t + 1, j)).length() < 1e-4);
        }
        // Left paws on the root frame's negative x (x is right), hips about 0.3–0.5 m up.
        assert!(x.joints[mann::LEFT_UP_LEG].position.x < x.joints[mann::RIGHT_UP_LEG].position.x);
        assert!((0.25..0.6).contains(&x.joints[mann::HIPS].position.y));
        // The root update integrates to the next root.
        let r = y.root_update;
        let next = root.frames[t].point_from_local(Vec3::new(r.dx_mps, 0.0, r.dz_mps) / 60.0);
        assert!((next - root.frames[t + 1].position).length() < 1e-4);
        if r.dz_mps > 0.5 {
            moving += 1;
        }
        // Speed in the trajectory is the root's speed.
        assert!((x.trajectory[6].speed - x.trajectory[6].velocity.length()).abs() < 1e-3);
    }
    assert!(moving > 3, "a walk/run clip moves forward");
}

#[test]
fn turning_right_has_positive_yaw_like_the_original() {
    // A root walking a circle clockwise seen from above (turning to its right).
    use motion::RootFrame;
    let frames: Vec<RootFrame> = (0..3)
        .map(|i| {
            let a = i as f32 * 0.05;
            // Clockwise from above in a right-handed +Y-up world: the facing rotates by −a about +Y.
            let forward = Vec3::new(-a.sin(), 0.0, a.cos());
            RootFrame { position: Vec3::ZERO, forward }
        })
        .collect();
    let yaw = frames[0].yaw_to_deg(frames[1].forward);
    assert!(yaw > 0.0, "turning right gives {yaw}°");
    assert!((yaw - 0.05f32.to_degrees()).abs() < 1e-3);
    // The dog's right (−X when facing +Z in this world) is the root frame's +x.
    assert!(frames[0].vector_to_local(Vec3::NEG_X).x > 0.99);
}

#[test]
fn docs_index_tables_match_the_code() {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/features.md")).unwrap();
    let (input_part, output_part) = doc.split_once("### Output (363)\n\n| index").expect("output table");
    let rows = |text: &str| -> Vec<(usize, String)> {
        text.lines()
            .filter_map(|l| {
                let mut cells = l.strip_prefix("| ")?.split(" | ");
                let i = cells.next()?.trim().parse().ok()?;
                let name = cells.next()?.trim_end_matches(" |").trim_matches('`').to_string();
                Some((i, name))
            })
            .collect()
    };
    let table_in = rows(input_part.split_once("### Input (480)\n\n| index").expect("input table").1);
    let table_out = rows(output_part);
    let names_in: Vec<(usize, String)> = input_names().iter().map(|n| n.to_string()).enumerate().collect();
    let names_out: Vec<(usize, String)> = output_names().iter().map(|n| n.to_string()).enumerate().collect();
    assert_eq!(
        table_in, names_in,
        "docs/features.md input table is stale (cargo run -p motion --example feature_layout)"
    );
    assert_eq!(table_out, names_out, "docs/features.md output table is stale");
}
