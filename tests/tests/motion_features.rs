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
    let Some(data) = mann_tests::shared_data("real_mann_dog_rows_have_the_networks_width") else { return };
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
