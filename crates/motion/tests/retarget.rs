//! Rig maps and retargeting onto the MANN dog, on the real Labrador clips.

mod common;

use common::*;
use motion::skeleton::mann;
use motion::{ContactThresholds, FootContacts, MANN_JOINTS, RigMap, Skeleton, retarget};

#[test]
fn labrador_map_names_real_joints_and_ignores_helpers() {
    let Some(data) = shared_data("labrador_map_names_real_joints_and_ignores_helpers") else { return };
    let map = labrador_map();
    assert_eq!(map.joints.len(), 27);
    let source = labrador_source(&data, "dog_idle_002", &map);
    for (target, src) in &map.joints {
        assert!(MANN_JOINTS.contains(&target.as_str()));
        assert!(source.skeleton.index_of(src).is_some(), "{src} is not in the Labrador rig");
    }
    for helper in ["Bip01_Footsteps", "Dog_Jaw", "Dog_LeftArmor002", "Dog_RightArmor001", "Dog_LeftTail005"] {
        assert!(source.skeleton.index_of(helper).is_some());
        assert!(map.is_ignored(helper), "{helper} should be ignored");
    }
    assert!(!map.is_ignored("b_LeftLeg1"));
    // A map that drives a MANN joint with an ignored helper is rejected.
    let mut bad = map.clone();
    bad.joints.insert("Tail1".into(), "Dog_LeftTail003".into());
    assert!(bad.validate().is_err());
    let mut missing = map.clone();
    missing.joints.remove("Neck");
    assert!(missing.validate().unwrap_err().contains("Neck"));
}

#[test]
fn retargeting_keeps_the_mann_bone_lengths() {
    let Some(data) = shared_data("retargeting_keeps_the_mann_bone_lengths") else { return };
    let clip = labrador_clip(&data, "dog_quad_walkrun_001");
    let mann_dog = Skeleton::mann();
    assert_eq!(clip.skeleton, mann_dog);
    let k = clip.kinematics();
    for f in 0..clip.frames() {
        for (j, name) in MANN_JOINTS.iter().enumerate().skip(1) {
            let p = mann_dog.parents[j].unwrap();
            let len = (k.position(f, j) - k.position(f, p)).length();
            assert!((len - mann_dog.bone_length(j)).abs() < 1e-4, "frame {f} {name}: {len}");
        }
    }
}

/// Share of frames × paws whose contact state agrees between the source
/// paws (scaled like the root) and the retargeted MANN paws.
fn contact_agreement(data: &std::path::Path, name: &str) -> f32 {
    let map = labrador_map();
    let source = labrador_source(data, name, &map);
    let target = retarget(&source, &map).unwrap();
    let paws = [
        map.joints["LeftHandSite"].as_str(),
        map.joints["RightHandSite"].as_str(),
        map.joints["LeftFootSite"].as_str(),
        map.joints["RightFootSite"].as_str(),
    ]
    .map(|n| source.skeleton.index_of(n).unwrap());
    let thresholds = ContactThresholds::default();
    let a = FootContacts::detect_joints(&source.kinematics().scaled(map.scale), paws, &thresholds);
    let b = FootContacts::detect(&target.kinematics(), &thresholds);
    let mut agree = 0;
    for (x, y) in a.frames.iter().zip(&b.frames) {
        agree += x.iter().zip(y).filter(|(p, q)| p == q).count();
    }
    agree as f32 / (4 * a.len()) as f32
}

#[test]
fn retargeting_preserves_foot_contacts() {
    let Some(data) = shared_data("retargeting_preserves_foot_contacts") else { return };
    for name in ["dog_quad_walkrun_001", "dog_idle_002", "dog_jump_002"] {
        let agreement = contact_agreement(&data, name);
        eprintln!("{name}: paw contact agreement {:.1} %", agreement * 100.0);
        assert!(agreement > 0.85, "{name}: contacts agree in only {:.1} % of paw-frames", agreement * 100.0);
    }
}

#[test]
fn paws_of_retargeted_clips_reach_the_ground() {
    let Some(data) = shared_data("paws_of_retargeted_clips_reach_the_ground") else { return };
    let clip = labrador_clip(&data, "dog_idle_002");
    let k = clip.kinematics();
    for paw in mann::PAWS {
        let low = percentile((0..clip.frames()).map(|f| k.position(f, paw).y).collect(), 0.1);
        assert!((-0.02..0.06).contains(&low), "{}: 10th percentile height {low}", MANN_JOINTS[paw]);
    }
    let hips = percentile((0..clip.frames()).map(|f| k.position(f, mann::HIPS).y).collect(), 0.5);
    assert!((0.38..0.52).contains(&hips), "retargeted hips at {hips} m");
}

#[test]
fn identity_retargeting_of_a_mann_clip_reproduces_it() {
    let Some(data) = shared_data("identity_retargeting_of_a_mann_clip_reproduces_it") else { return };
    let clip = mann_clip(&data, "D1_001_KAN01_001");
    let same = retarget(&clip, &RigMap::identity()).unwrap();
    let (a, b) = (clip.kinematics(), same.kinematics());
    let mut worst = 0.0f32;
    let mut axis_deg = 0.0f32;
    for f in 0..clip.frames() {
        for j in 0..27 {
            worst = worst.max((a.position(f, j) - b.position(f, j)).length());
            axis_deg += a.joint_pose(f, j).up.angle_between(b.joint_pose(f, j).up).to_degrees();
        }
    }
    axis_deg /= (27 * clip.frames()) as f32;
    assert!(worst < 1e-3, "positions differ by {worst} m");
    // Twist comes from the calibrated lateral, not the capture: close, not exact.
    assert!(axis_deg < 15.0, "joint up axes differ by {axis_deg}° on average");
}

#[test]
fn rig_maps_read_from_json_as_from_toml_and_bad_files_name_the_problem() {
    let map = labrador_map();
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("labrador.json");
    std::fs::write(&json, serde_json::to_string_pretty(&map).unwrap()).unwrap();
    assert_eq!(RigMap::read(&json).unwrap(), map);
    // Malformed and incomplete maps: errors naming the file and the problem.
    let broken = dir.path().join("broken.json");
    std::fs::write(&broken, "{\"scale\": 0.01, \"joints\": ").unwrap();
    let e = RigMap::read(&broken).unwrap_err().to_string();
    assert!(e.starts_with(&broken.display().to_string()) && e.contains("invalid rig map"), "{e}");
    let mut partial = map.clone();
    partial.joints.remove("LeftFootSite");
    let partial_path = dir.path().join("partial.json");
    std::fs::write(&partial_path, serde_json::to_string(&partial).unwrap()).unwrap();
    let e = RigMap::read(&partial_path).unwrap_err().to_string();
    assert!(e.contains("partial.json") && e.contains("LeftFootSite"), "{e}");
}
