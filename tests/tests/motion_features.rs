//! The motion crate's `mann-2018` features line up with mann-core's network:
//! the gating indices pick the current speed and actions and the four paw
//! velocities, and real rows have the network's dimensions.

use mann_core::{MannConfig, PAPER_GATING_INDICES};
use motion::features::{ClipFeatures, INPUT_DIM, OUTPUT_DIM, encode_input, input_names};
use motion::{ActionLabels, BvhImport, LabelRules, RootTrajectory, read_bvh};

#[test]
fn gating_indices_select_speed_actions_and_paw_velocities() {
    let names: Vec<String> = input_names().iter().map(|n| n.to_string()).collect();
    let picked: Vec<&str> = PAPER_GATING_INDICES.iter().map(|&i| names[i].as_str()).collect();
    let mut expected = Vec::new();
    for paw in ["LeftHandSite", "RightHandSite", "LeftFootSite", "RightFootSite"] {
        for c in ["x", "y", "z"] {
            expected.push(format!("joint[{paw}].velocity.{c}"));
        }
    }
    for f in ["speed", "idle", "move", "jump", "sit", "stand", "lie"] {
        expected.push(format!("trajectory[6].{f}"));
    }
    assert_eq!(picked, expected);
    let paper = MannConfig::paper();
    assert_eq!((paper.inputs, paper.outputs), (INPUT_DIM, OUTPUT_DIM));
}

#[test]
fn real_mann_dog_rows_have_the_networks_width() {
    let Some(data) = test_support::shared_data("real_mann_dog_rows_have_the_networks_width") else { return };
    let clip = read_bvh(&data.join("mocap/mann-dog/D1_004_KAN01_001.bvh"), &BvhImport::mann_dog()).unwrap();
    let kin = clip.kinematics();
    let root = RootTrajectory::from_kinematics(&kin);
    let labels = ActionLabels::detect(&kin, &root, &LabelRules::default());
    let features = ClipFeatures { kinematics: &kin, root: &root, labels: &labels };
    let mut row = vec![0.0; MannConfig::paper().inputs];
    let t = features.row_frames().start + 100;
    encode_input(&features.input(t), &mut row).unwrap();
    let gating: Vec<f32> = PAPER_GATING_INDICES.iter().map(|&i| row[i]).collect();
    // The last 6 gating inputs are action weights: they sum to 1.
    assert!((gating[13..].iter().sum::<f32>() - 1.0).abs() < 1e-4, "{gating:?}");
    assert!(gating[12] >= 0.0);
}

#[test]
fn real_rows_drive_the_reference_network_and_decode() {
    use mann_core::io::load_ai4animation;
    use mann_core::{Mann, Precision};
    use motion::features::{OUTPUT_DIM, decode_output};
    let Some(data) = test_support::shared_data("real_rows_drive_the_reference_network_and_decode") else { return };
    let params = load_ai4animation(&data.join("mann-reference/ai4animation-k4-h64"), None).unwrap();
    let net = Mann::new(&params, Precision::F32).unwrap();
    let clip = read_bvh(&data.join("mocap/mann-dog/D1_004_KAN01_001.bvh"), &BvhImport::mann_dog()).unwrap();
    let kin = clip.kinematics();
    let root = RootTrajectory::from_kinematics(&kin);
    let labels = ActionLabels::detect(&kin, &root, &LabelRules::default());
    let features = ClipFeatures { kinematics: &kin, root: &root, labels: &labels };
    let mut x = vec![0.0; INPUT_DIM];
    let mut y = vec![0.0; OUTPUT_DIM];
    let mut gating = vec![0.0; params.config.experts];
    let mut scratch = net.scratch();
    let mut seen: Vec<Vec<f32>> = Vec::new();
    // A sitting frame and a standing frame gate the experts differently.
    for action in [motion::Action::Sit, motion::Action::Idle] {
        let t = features.row_frames().find(|&t| labels.hard[t] == action && labels.dominant(t) == action).unwrap();
        encode_input(&features.input(t), &mut x).unwrap();
        net.evaluate(&x, &mut y, &mut gating, &mut scratch).unwrap();
        let decoded = decode_output(&y).unwrap();
        assert!(decoded.joints.iter().all(|j| j.position.is_finite() && j.velocity.is_finite()));
        assert!((gating.iter().sum::<f32>() - 1.0).abs() < 1e-4);
        seen.push(gating.clone());
    }
    let diff: f32 = seen[0].iter().zip(&seen[1]).map(|(a, b)| (a - b).abs()).sum();
    assert!(diff > 1e-4, "sit and idle rows gate the same: {seen:?}");
}
