//! Structural tests of the character loop on untrained networks (random
//! weights, same schema): sizes, errors, finiteness, determinism, the
//! reference parameter folder.

use controller::{Action, Character, CharacterOptions, ControlSignal, ControllerError, Gait};
use glam::Vec2;
use mann_core::{Mann, MannConfig, MannParameters, Precision};

fn random_character(seed: u64) -> Character {
    let p = MannParameters::random(MannConfig::paper_io(4, 64), seed);
    Character::new(Mann::new(&p, Precision::F32).unwrap(), CharacterOptions::default()).unwrap()
}

/// A deterministic pseudo-random control sequence (changes every ~2 s).
fn random_signal(state: &mut u64) -> ControlSignal {
    let mut next = || {
        *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((*state >> 33) as f32 / (1u64 << 31) as f32) * 2.0 - 1.0
    };
    let gait = Gait::ALL[((next() + 1.0) * 2.0).clamp(0.0, 3.0) as usize];
    let action = match ((next() + 1.0) * 4.0) as usize {
        0 => Some(Action::Jump),
        1 => Some(Action::Sit),
        2 => Some(Action::Lie),
        3 => Some(Action::Stand),
        _ => None,
    };
    let move_dir = if action.is_some() { Vec2::ZERO } else { Vec2::new(next(), next()) };
    ControlSignal { move_dir, turn: next().clamp(-1.0, 1.0), gait, action }
}

#[test]
fn reset_stands_at_the_origin_facing_forward() {
    let c = random_character(1);
    assert_eq!(c.joint_names().len(), 27);
    assert_eq!(c.joint_positions().len(), 27);
    assert_eq!(c.joint_world_matrices().len(), 27);
    assert_eq!(c.parents()[0], None);
    assert_eq!(c.gating_weights().len(), 4);
    assert!(c.root_position().length() < 1e-4, "{}", c.root_position());
    assert!(c.root_yaw_rad().abs() < 1e-4);
    let w = c.action_weights();
    assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-4);
    let t = c.trajectory();
    assert_eq!((t.len(), t.current(), t.points().len()), (12, 6, 111));
}

#[test]
fn the_standing_pose_is_the_pose_right_after_reset() {
    let mut c = random_character(2);
    let standing = c.standing_world_matrices().to_vec();
    assert_eq!(standing, c.joint_world_matrices(), "new() resets");
    let mut state = 5;
    for _ in 0..120 {
        let _ = c.step(&random_signal(&mut state));
    }
    assert_ne!(c.joint_world_matrices(), &standing[..], "the dog moved");
    assert_eq!(c.standing_world_matrices(), &standing[..], "steps keep the standing pose");
    c.reset();
    assert_eq!(c.joint_world_matrices(), &standing[..], "reset is deterministic");
    assert_eq!(c.standing_world_matrices(), &standing[..]);
}

#[test]
fn a_model_of_the_wrong_size_is_a_clear_error() {
    let mut config = MannConfig::paper_io(2, 16);
    config.outputs = 300;
    let p = MannParameters::random(config, 3);
    let e = Character::new(Mann::new(&p, Precision::F32).unwrap(), CharacterOptions::default()).unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, ControllerError::Schema(_)), "{text}");
    assert!(text.contains("363") && text.contains("300"), "{text}");

    let mut p = MannParameters::random(MannConfig::paper_io(2, 16), 3);
    p.info.schema = "pfnn-2017".into();
    let e = Character::new(Mann::new(&p, Precision::F32).unwrap(), CharacterOptions::default()).unwrap_err();
    assert!(e.to_string().contains("pfnn-2017"), "{e}");
}

#[test]
fn a_missing_model_file_is_named() {
    let e = Character::load(std::path::Path::new("/no/such/model.safetensors"), CharacterOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("/no/such/model.safetensors"), "{e}");
}

#[test]
fn long_random_rollout_stays_finite() {
    // 5 minutes of random input on random weights: nothing may turn NaN or
    // fly away, whatever the network says (the trained-model test checks more).
    let mut c = random_character(5);
    let mut state = 42u64;
    let mut signal = ControlSignal::IDLE;
    for f in 0..5 * 60 * 60 {
        if f % 120 == 0 {
            signal = random_signal(&mut state);
        }
        let _ = c.step(&signal);
        let finite = c.joint_positions().iter().all(|p| p.is_finite())
            && c.gating_weights().iter().all(|g| g.is_finite())
            && c.root_position().is_finite()
            && c.joint_world_matrices().iter().all(|m| m.is_finite());
        assert!(finite, "non-finite state at frame {f}");
    }
    let g: f32 = c.gating_weights().iter().sum();
    assert!((g - 1.0).abs() < 1e-3, "gating sums to {g}");
}

#[test]
fn rollouts_are_deterministic() {
    let run = || {
        let mut c = random_character(9);
        let s = ControlSignal { move_dir: Vec2::Y, turn: 0.3, gait: Gait::Trot, action: None };
        for _ in 0..300 {
            let _ = c.step(&s);
        }
        c.joint_positions().to_vec()
    };
    assert_eq!(run(), run());
}

#[test]
fn the_pose_blend_mixes_integrated_velocity_and_predicted_position() {
    // Same state (reset with the default blend), then one step at three blends.
    let s = ControlSignal { move_dir: Vec2::Y, turn: 0.0, gait: Gait::Trot, action: None };
    let step = |blend: f32| {
        let mut c = random_character(12);
        assert_eq!(c.options().pose_blend, controller::constants::POSE_BLEND);
        c.options_mut().pose_blend = blend;
        let _ = c.step(&s);
        c.network_joint_positions().to_vec()
    };
    let (integrated, predicted, quarter) = (step(0.0), step(1.0), step(0.25));
    let apart: f32 = integrated.iter().zip(&predicted).map(|(a, b)| (*a - *b).length()).sum();
    assert!(apart > 1e-3, "velocity and position predictions of an untrained net disagree ({apart})");
    for j in 0..27 {
        let want = integrated[j].lerp(predicted[j], 0.25);
        assert!((quarter[j] - want).length() < 1e-5, "joint {j}: {} vs {want}", quarter[j]);
    }
}

#[test]
fn ik_and_bone_length_switches_change_only_the_display() {
    let mut a = random_character(11);
    let mut b = random_character(11);
    b.options_mut().ik = false;
    b.options_mut().fixed_bone_lengths = false;
    let s = ControlSignal { move_dir: Vec2::Y, turn: 0.0, gait: Gait::Walk, action: None };
    for _ in 0..200 {
        let _ = a.step(&s);
        let _ = b.step(&s);
    }
    // The network state (and so the root) is the same: post-processing does not feed back.
    assert_eq!(a.root_position(), b.root_position());
    assert_eq!(a.network_joint_positions(), b.network_joint_positions());
    assert_eq!(b.joint_positions(), b.network_joint_positions());
    // With fixed bone lengths every bone has the skeleton's length.
    let rest = motion::Skeleton::mann();
    let p = a.joint_positions();
    for j in 1..27 {
        let parent = a.parents()[j].unwrap();
        let len = (p[j] - p[parent]).length();
        assert!((len - rest.bone_length(j)).abs() < 1e-3, "{}: {len} vs {}", rest.names[j], rest.bone_length(j));
    }
}

#[test]
fn runs_the_ai4animation_reference_folder() {
    let Some(root) = test_support::shared_data("runs_the_ai4animation_reference_folder") else { return };
    let dir = root.join("mann-reference/ai4animation-k4-h64");
    let mut c = Character::load(&dir, CharacterOptions::default()).unwrap();
    assert_eq!(c.gating_weights().len(), 4);
    let s = ControlSignal { move_dir: Vec2::Y, turn: 0.0, gait: Gait::Trot, action: None };
    for _ in 0..600 {
        let _ = c.step(&s);
    }
    // Random weights may diverge; the loop must stay finite regardless.
    assert!(c.joint_positions().iter().all(|p| p.is_finite()), "{} frames rejected", c.rejected_frames());
    assert!(c.joint_world_matrices().iter().all(|m| m.is_finite()));
    assert!(c.last_network_ms() > 0.0);
}
