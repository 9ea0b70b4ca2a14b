//! Behaviour of the built-in trained model in the character loop: the
//! issue's targets. Uses `assets/models/dog.safetensors`, or the model named
//! by `MANN_MODEL`; without either the tests print that they were skipped.

use std::path::PathBuf;

use controller::{Action, Character, CharacterOptions, ControlSignal, Gait};
use glam::{Vec2, Vec3};

fn model_path() -> Option<PathBuf> {
    test_support::model_path(controller::default_model_path())
}

fn character(ik: bool) -> Option<Character> {
    let path = model_path()?;
    Some(Character::load(&path, CharacterOptions { ik, ..Default::default() }).expect("the trained model loads"))
}

const TROT: ControlSignal = ControlSignal { move_dir: Vec2::Y, turn: 0.0, gait: Gait::Trot, action: None };

fn request(action: Action) -> ControlSignal {
    ControlSignal { action: Some(action), ..ControlSignal::IDLE }
}

fn run(c: &mut Character, s: &ControlSignal, frames: usize) {
    for _ in 0..frames {
        let _ = c.step(s);
    }
}

#[test]
fn trot_reaches_90_percent_of_its_speed_within_1_5_s() {
    let Some(mut c) = character(true) else { return };
    run(&mut c, &ControlSignal::IDLE, 60);
    let reached = (1..=180).find(|_| {
        let _ = c.step(&TROT);
        c.speed_mps() >= 0.9 * Gait::Trot.speed_mps()
    });
    let t = reached.map(|f| f as f32 / 60.0);
    assert!(t.is_some_and(|t| t <= 1.5), "90 % of trot speed reached after {t:?} s (speed now {})", c.speed_mps());
    // And it keeps going straight ahead (+z) at about that speed.
    run(&mut c, &TROT, 240);
    assert!((c.speed_mps() - 2.0).abs() < 0.5, "steady trot at {} m/s", c.speed_mps());
    let d = c.root_direction();
    assert!(d.z > 0.95, "heading drifted to {d}");
}

#[test]
fn sit_and_lie_are_reached_within_2_5_s() {
    let Some(mut c) = character(true) else { return };
    // Real poses (reference-poses.json): sitting hips 0.10 m, head 0.47 m; lying hips 0.17 m, head 0.27 m.
    for (action, max_hips, head) in [(Action::Sit, 0.2, (0.35, 0.6)), (Action::Lie, 0.25, (0.1, 0.38))] {
        c.reset();
        run(&mut c, &ControlSignal::IDLE, 60);
        run(&mut c, &request(action), 150);
        let p = c.joint_positions();
        let (hips, head_y) = (p[0].y, p[4].y);
        assert!(hips < max_hips, "{action:?}: hips at {hips} m after 2.5 s");
        assert!(head_y > head.0 && head_y < head.1, "{action:?}: head at {head_y} m");
        assert!(c.action_weights()[action.index()] > 0.9, "{action:?} weights {:?}", c.action_weights());
        // Static: the root does not slide.
        let before = c.root_position();
        run(&mut c, &request(action), 120);
        assert!((c.root_position() - before).length() < 0.05, "{action:?}: root slid");
    }
}

#[test]
fn sit_is_refused_while_running() {
    let Some(mut c) = character(true) else { return };
    run(&mut c, &TROT, 180);
    let sit_running = ControlSignal { action: Some(Action::Sit), ..TROT };
    run(&mut c, &sit_running, 30);
    assert!(c.action_weights()[Action::Sit.index()] < 0.05, "{:?}", c.action_weights());
}

#[test]
fn paw_locking_keeps_slip_below_2_cm_per_s() {
    let (Some(mut a), Some(mut b)) = (character(true), character(false)) else { return };
    let script = controller::Script::from_json_str(
        r#"{"duration_s": 20, "commands": [{"at_s": 0}, {"at_s": 2, "move": [0, 1], "gait": "walk"},
            {"at_s": 7, "move": [0, 1], "gait": "trot", "turn": 0.4}, {"at_s": 12}, {"at_s": 15, "action": "sit"}]}"#,
    )
    .unwrap();
    let slip = |c: &mut Character| {
        let (mut sum, mut n) = (0.0f32, 0usize);
        let mut prev: Option<([Vec3; 4], [bool; 4])> = None;
        for f in 0..1200 {
            let _ = c.step(&script.signal_at(f as f32 / 60.0));
            let paws = motion::skeleton::mann::PAWS.map(|j| c.joint_positions()[j]);
            let contacts = c.contacts();
            if let Some((pp, pc)) = prev {
                for i in 0..4 {
                    if pc[i] && contacts[i] {
                        sum += Vec2::new(paws[i].x - pp[i].x, paws[i].z - pp[i].z).length() * 60.0;
                        n += 1;
                    }
                }
            }
            prev = Some((paws, contacts));
        }
        (sum / n.max(1) as f32, n)
    };
    let (with_ik, n) = slip(&mut a);
    let (without, _) = slip(&mut b);
    eprintln!(
        "paw slip in contact: {:.2} cm/s with IK, {:.2} cm/s without ({n} samples)",
        with_ik * 100.0,
        without * 100.0
    );
    assert!(n > 1000, "only {n} paw-frames in contact");
    assert!(with_ik <= 0.02, "slip with IK {with_ik} m/s");
    assert!(with_ik < 0.5 * without, "IK does not reduce slip: {with_ik} vs {without}");
}

#[test]
fn experts_are_used_differently_per_mode() {
    let Some(mut c) = character(true) else { return };
    let mean = |c: &mut Character, s: &ControlSignal| {
        c.reset();
        run(c, s, 180);
        let k = c.gating_weights().len();
        let mut m = vec![0.0f32; k];
        for _ in 0..120 {
            let _ = c.step(s);
            m.iter_mut().zip(c.gating_weights()).for_each(|(a, g)| *a += g / 120.0);
        }
        m
    };
    let idle = mean(&mut c, &ControlSignal::IDLE);
    let trot = mean(&mut c, &TROT);
    let sit = mean(&mut c, &request(Action::Sit));
    let l1 = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f32>();
    let (it, is, ts) = (l1(&idle, &trot), l1(&idle, &sit), l1(&trot, &sit));
    eprintln!("gating L1 distances: idle-trot {it:.2}, idle-sit {is:.2}, trot-sit {ts:.2}");
    assert!(it > 0.2 && is > 0.2 && ts > 0.2, "idle {idle:?} trot {trot:?} sit {sit:?}");
}

#[test]
fn ten_minutes_of_random_input_stay_stable() {
    let Some(mut c) = character(true) else { return };
    let mut state = 7u64;
    let mut next = move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 33) as f32 / (1u64 << 31) as f32
    };
    let mut s = ControlSignal::IDLE;
    for f in 0..10 * 60 * 60 {
        if f % 150 == 0 {
            let action =
                [None, None, None, Some(Action::Jump), Some(Action::Sit), Some(Action::Lie), Some(Action::Stand)]
                    [(next() * 7.0) as usize % 7];
            s = ControlSignal {
                move_dir: if action.is_some() { Vec2::ZERO } else { Vec2::new(next() * 2.0 - 1.0, next()) },
                turn: if next() < 0.3 { next() * 2.0 - 1.0 } else { 0.0 },
                gait: Gait::ALL[(next() * 4.0) as usize % 4],
                action,
            };
        }
        let _ = c.step(&s);
        let root = c.root_position();
        let ok = c.joint_positions().iter().all(|p| p.is_finite() && (*p - root).length() < 3.0);
        assert!(ok, "pose exploded or NaN at frame {f}");
    }
    assert_eq!(c.rejected_frames(), 0, "the network diverged on some frames");
    // Not collapsed into an average pose: it still trots and still sits.
    run(&mut c, &ControlSignal::IDLE, 120);
    run(&mut c, &TROT, 240);
    assert!(c.speed_mps() > 1.5, "trots at {} m/s after 10 minutes", c.speed_mps());
    run(&mut c, &ControlSignal::IDLE, 150);
    run(&mut c, &request(Action::Sit), 180);
    assert!(c.joint_positions()[0].y < 0.2, "sits with hips at {} m after 10 minutes", c.joint_positions()[0].y);
}

#[test]
fn turn_plus_one_turns_right() {
    let Some(mut c) = character(true) else { return };
    run(&mut c, &TROT, 120);
    let right = ControlSignal { turn: 1.0, ..TROT };
    run(&mut c, &right, 90);
    // +yaw is to the right; the dog's right of +z is −x in this right-handed world.
    let yaw = c.root_yaw_rad().to_degrees();
    assert!(yaw > 60.0, "yaw after 1.5 s of full right turn: {yaw}°");
    assert!(c.root_position().x < -0.3, "turned toward {}", c.root_position());
}

/// Frames until the jump weight passes 0.5 for a jump requested now (within
/// 4 s), the speed then, and the highest the hips rose within 1.5 s of the
/// request.
fn jump_from_here(c: &mut Character) -> (usize, f32, f32) {
    let jump = request(Action::Jump);
    let hips = |c: &Character| c.joint_positions()[0].y;
    let (mut granted, mut peak) = (None, hips(c));
    for f in 0..240 {
        let _ = c.step(&jump);
        if f < 90 {
            peak = peak.max(hips(c));
        }
        if granted.is_none() && c.action_weights()[Action::Jump.index()] > 0.5 {
            granted = Some((f, c.speed_mps()));
        }
    }
    let (f, speed) = granted.expect("a requested jump happens within 4 s");
    (f, speed, peak)
}

#[test]
fn a_jump_from_standing_comes_within_0_6_s_after_a_step_or_two() {
    let Some(mut c) = character(true) else { return };
    run(&mut c, &ControlSignal::IDLE, 120);
    let standing_hips = c.joint_positions()[0].y;
    let fresh = jump_from_here(&mut c);
    // After a canter and a stop (the speed controller's state from the stop
    // once held the run-up back for 2 s).
    c.reset();
    run(&mut c, &ControlSignal { gait: Gait::Canter, ..TROT }, 180);
    run(&mut c, &ControlSignal::IDLE, 120);
    let after_stop = jump_from_here(&mut c);
    for (what, (f, speed, peak)) in [("fresh", fresh), ("after a canter stop", after_stop)] {
        assert!(f <= 36, "{what}: jump weight 0.5 after {f} frames (> 0.6 s)");
        // Still a short run-up, not a jump on the spot the corpus lacks.
        assert!(speed > 0.5, "{what}: granted at {speed} m/s");
        assert!(peak > standing_hips + 0.1, "{what}: hips rose to {peak} m from {standing_hips} m standing");
    }
}
