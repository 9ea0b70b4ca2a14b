//! The crowd: one network shared by every dog, one batch evaluation per
//! frame, deterministic steering that keeps dogs apart, varied and inside
//! the world; and the two halves of a frame equal to `step`.

use std::sync::Arc;

use controller::{
    Action, Behaviour, Character, CharacterOptions, ControlSignal, ControllerError, Crowd, CrowdSettings, Gait,
    MAX_DOGS, StepRejected, body_gap_m,
};
use glam::{Vec2, Vec3};
use mann_core::{Mann, MannConfig, MannParameters, Precision};

fn small_model(seed: u64) -> Arc<Mann> {
    Arc::new(Mann::new(&MannParameters::random(MannConfig::paper_io(4, 32), seed), Precision::F32).unwrap())
}

/// The built-in (trained) model, if present.
fn built_in() -> Option<Arc<Mann>> {
    let path = test_support::built_in_model(controller::default_model_path())?;
    let params = mann_core::io::load_model(&path).expect("the built-in model loads");
    Some(Arc::new(Mann::new(&params, Precision::F32).unwrap()))
}

fn roots(crowd: &Crowd) -> Vec<Vec3> {
    crowd.dogs().iter().map(Character::root_position).collect()
}

fn run(model: &Arc<Mann>, seed: u64, threads: usize, dogs: usize, frames: usize) -> Vec<Vec3> {
    let settings = CrowdSettings { seed, threads, behaviour: Behaviour::Wander, ..CrowdSettings::default() };
    let mut crowd = Crowd::new(model.clone(), CharacterOptions::default(), settings).unwrap();
    crowd.resize(dogs, Vec3::ZERO).unwrap();
    for _ in 0..frames {
        crowd.step(None);
    }
    roots(&crowd)
}

#[test]
fn a_crowd_is_deterministic_for_a_seed_and_a_thread_count() {
    let model = small_model(3);
    for threads in [1, 2] {
        let a = run(&model, 11, threads, 6, 90);
        let b = run(&model, 11, threads, 6, 90);
        assert_eq!(a, b, "{threads} threads");
        let c = run(&model, 12, threads, 6, 90);
        assert_ne!(a, c, "{threads} threads: another seed gives another crowd");
    }
}

#[test]
fn prepare_then_apply_is_step() {
    let model = small_model(5);
    let mut a = Character::new(model.clone(), CharacterOptions::default()).unwrap();
    let mut b = a.clone();
    // One network for both: shared, not copied.
    assert!(Arc::ptr_eq(a.model(), b.model()));
    let mut scratch = model.scratch();
    let mut row = vec![0.0; b.input_len()];
    let mut out = vec![0.0; b.output_len()];
    let mut gate = vec![0.0; b.experts()];
    let s = ControlSignal { move_dir: Vec2::new(0.2, 1.0), turn: 0.3, gait: Gait::Trot, action: None };
    for _ in 0..60 {
        let ra = a.step(&s);
        b.prepare(&s, &mut row).unwrap();
        model.evaluate(&row, &mut out, &mut gate, &mut scratch).unwrap();
        let rb = b.apply(&out, &gate);
        assert_eq!(ra.is_ok(), rb.is_ok());
        assert_eq!(a.root_position(), b.root_position());
        assert_eq!(a.joint_positions(), b.joint_positions());
        assert_eq!(a.gating_weights(), b.gating_weights());
    }
}

#[test]
fn unusable_frames_are_reported_and_keep_the_state() {
    let mut c = Character::new(small_model(6), CharacterOptions::default()).unwrap();
    let (i, o, k) = (c.input_len(), c.output_len(), c.experts());
    // A row of the wrong length cannot be encoded: zeroed, and the frame's apply says so.
    let mut short = vec![1.0; i - 1];
    assert_eq!(c.prepare(&ControlSignal::IDLE, &mut short), Err(StepRejected::Encode));
    assert!(short.iter().all(|&v| v == 0.0));
    assert_eq!(c.apply(&vec![0.0; o], &vec![1.0 / k as f32; k]), Err(StepRejected::Encode));
    // A diverged output leaves root and gating as they were.
    let mut row = vec![0.0; i];
    c.prepare(&ControlSignal::IDLE, &mut row).unwrap();
    let (root, gating) = (c.root_position(), c.gating_weights().to_vec());
    let mut bad = vec![0.0; o];
    bad[7] = f32::NAN;
    assert_eq!(c.apply(&bad, &vec![0.5; k]), Err(StepRejected::Diverged));
    assert_eq!(c.root_position(), root);
    assert_eq!(c.gating_weights(), &gating[..]);
    // Output of the wrong length.
    c.prepare(&ControlSignal::IDLE, &mut row).unwrap();
    assert!(matches!(c.apply(&vec![0.0; o + 1], &vec![0.5; k]), Err(StepRejected::Evaluate(_))));
    assert_eq!(c.rejected_frames(), 3);
    assert_eq!(c.frame(), 3);
}

#[test]
fn crowd_limits_and_model_swaps() {
    let model = small_model(7);
    let mut crowd = Crowd::new(model.clone(), CharacterOptions::default(), CrowdSettings::default()).unwrap();
    assert!(crowd.is_empty());
    let e = crowd.resize(MAX_DOGS + 1, Vec3::ZERO).unwrap_err();
    assert!(matches!(e, ControllerError::TooManyDogs { .. }), "{e}");
    assert!(e.to_string().contains(&MAX_DOGS.to_string()), "{e}");
    crowd.resize(5, Vec3::new(3.0, 0.0, -2.0)).unwrap();
    assert_eq!(crowd.len(), 5);
    for d in crowd.dogs() {
        assert!(Arc::ptr_eq(d.model(), &model));
        let p = d.root_position();
        assert!(Vec2::new(p.x - 3.0, p.z + 2.0).length() <= 6.0 + 1e-3, "spawned at {p}");
    }
    crowd.step(None);
    // A model that does not fit the controller is refused; every dog keeps the old one.
    let wrong = Arc::new(
        Mann::new(
            &MannParameters::random(MannConfig { outputs: 300, ..MannConfig::paper_io(4, 32) }, 1),
            Precision::F32,
        )
        .unwrap(),
    );
    assert!(crowd.set_model(wrong).is_err());
    assert!(crowd.dogs().iter().all(|d| Arc::ptr_eq(d.model(), &model)));
    // A fitting one (another K) replaces it for every dog.
    let other = Arc::new(Mann::new(&MannParameters::random(MannConfig::paper_io(6, 32), 2), Precision::F32).unwrap());
    crowd.set_model(other.clone()).unwrap();
    assert!(crowd.dogs().iter().all(|d| Arc::ptr_eq(d.model(), &other) && d.gating_weights().len() == 6));
    let report = crowd.step(None);
    assert_eq!(report.dogs, 5);
    assert!(crowd.dogs().iter().all(|d| d.gating_weights().len() == 6));
    crowd.resize(2, Vec3::ZERO).unwrap();
    assert_eq!(crowd.step(None).dogs, 2);
}

/// The built-in model: a pack follows a trotting leader for 15 s, then
/// wanders for 35 s (a dog jumps every 10–45 s when nobody is close, so a
/// shorter run may see no jump). Dogs keep apart, stay finite and in the world, move
/// differently (their expert blends differ), and now and then sit, lie,
/// stand or jump.
#[test]
fn a_pack_follows_keeps_apart_and_varies() {
    let Some(model) = built_in() else { return };
    let dogs = 10;
    let settings = CrowdSettings { seed: 4, threads: 2, world_half_extent_m: 25.0, ..CrowdSettings::default() };
    let mut crowd = Crowd::new(model.clone(), CharacterOptions::default(), settings).unwrap();
    let mut leader = Character::new(model, CharacterOptions::default()).unwrap();
    crowd.resize(dogs, Vec3::ZERO).unwrap();
    let trot = ControlSignal { move_dir: Vec2::Y, turn: 0.15, gait: Gait::Trot, action: None };
    let mut min_separation = f32::INFINITY;
    let mut min_body_gap = f32::INFINITY;
    let mut actions = [0.0f32; 6];
    let mut blend_spread = 0.0f32;
    let mut follow_distance = Vec::new();
    for frame in 0..3000 {
        let wander = frame >= 900;
        if wander {
            crowd.set_behaviour(Behaviour::Wander);
        } else {
            leader.step(&trot).unwrap();
        }
        let r = crowd.step(if wander { None } else { Some(&leader) });
        assert_eq!(r.rejected, 0, "frame {frame}");
        min_separation = min_separation.min(r.min_separation_m);
        min_body_gap = min_body_gap.min(r.min_body_gap_m);
        // The report's measure, recomputed here from the displayed joints
        // of every pair, the leader included.
        let all: Vec<&Character> = crowd.dogs().iter().chain((!wander).then_some(&leader)).collect();
        for i in 0..all.len() {
            for j in i + 1..all.len() {
                let g = body_gap_m(all[i].joint_positions(), all[j].joint_positions());
                assert!(
                    g >= r.min_body_gap_m - 1e-5,
                    "frame {frame}: dogs {i}, {j} {g} m apart, report {}",
                    r.min_body_gap_m
                );
            }
        }
        for d in crowd.dogs() {
            let a = d.action_weights();
            for (m, v) in actions.iter_mut().zip(a.iter()) {
                *m = m.max(*v);
            }
            let p = d.root_position();
            assert!(p.is_finite() && p.x.abs() <= 25.0 + 1e-3 && p.z.abs() <= 25.0 + 1e-3, "dog at {p}");
        }
        if frame % 60 == 59 {
            // Expert blends differ between dogs: the largest pairwise L1 distance.
            let g: Vec<&[f32]> = crowd.dogs().iter().map(|d| d.gating_weights()).collect();
            for i in 0..g.len() {
                for j in i + 1..g.len() {
                    let l1: f32 = g[i].iter().zip(g[j]).map(|(a, b)| (a - b).abs()).sum();
                    blend_spread = blend_spread.max(l1);
                }
            }
            if (480..900).contains(&frame) {
                let l = leader.root_position();
                let mean = crowd.dogs().iter().map(|d| d.root_position().distance(l)).sum::<f32>() / dogs as f32;
                follow_distance.push(mean);
            }
        }
    }
    assert!(min_separation >= 0.5, "two dogs came {min_separation} m close");
    assert!(min_body_gap >= 0.0, "two dogs' bodies overlapped by {} m", -min_body_gap);
    assert!(min_body_gap < 0.5, "the pack never came close ({min_body_gap} m): the check saw nothing");
    assert!(blend_spread > 0.2, "expert blends in lockstep (largest L1 difference {blend_spread})");
    // A loose pack: on average within a few metres of the trotting leader.
    let worst = follow_distance.iter().cloned().fold(0.0f32, f32::max);
    assert!(worst < 8.0, "the pack trails the leader by {worst} m on average");
    for a in [Action::Move, Action::Jump] {
        assert!(actions[a.index()] > 0.5, "no dog did {a:?} (max weight {})", actions[a.index()]);
    }
    let resting = [Action::Sit, Action::Lie, Action::Stand].map(|a| actions[a.index()]);
    assert!(resting.iter().any(|&w| w > 0.5), "no dog sat, lay or stood (max weights {resting:?})");
    let gaits: std::collections::HashSet<_> = crowd.steering().iter().map(|s| s.gait()).collect();
    assert!(gaits.len() >= 2, "every dog prefers {gaits:?}");
}

/// A dense pack (the built-in model, 48 dogs closing on a walking leader):
/// no two bodies overlap, measured on the displayed joints. Without the
/// body pass, roots alone kept apart, heads reach into the dog in front.
#[test]
fn a_dense_pack_keeps_bodies_apart() {
    let Some(model) = built_in() else { return };
    let settings = CrowdSettings { seed: 9, threads: 2, spawn_radius_m: 2.0, ..CrowdSettings::default() };
    let mut crowd = Crowd::new(model.clone(), CharacterOptions::default(), settings).unwrap();
    let mut leader = Character::new(model, CharacterOptions::default()).unwrap();
    crowd.resize(48, Vec3::ZERO).unwrap();
    let walk = ControlSignal { move_dir: Vec2::Y, turn: 0.1, gait: Gait::Walk, action: None };
    let (mut min_gap, mut pushes) = (f32::INFINITY, 0);
    for frame in 0..600 {
        leader.step(&walk).unwrap();
        let r = crowd.step(Some(&leader));
        pushes += r.separated_pairs;
        let all: Vec<&Character> = crowd.dogs().iter().chain([&leader]).collect();
        for i in 0..all.len() {
            for j in i + 1..all.len() {
                let g = body_gap_m(all[i].joint_positions(), all[j].joint_positions());
                assert!(g >= r.min_body_gap_m - 1e-5, "frame {frame}: the report missed dogs {i}, {j}");
                min_gap = min_gap.min(g);
            }
        }
    }
    assert!(pushes > 0, "the pack never needed a push: not a dense test");
    assert!(min_gap >= 0.0, "two bodies overlapped by {} m", -min_gap);
}

/// Dogs crowded into a small world keep apart at its edge too: the edge is
/// applied within the separation passes (clamping after them pressed dogs
/// at the edge into each other).
#[test]
fn a_crowd_pressed_against_the_world_edge_keeps_apart() {
    let Some(model) = built_in() else { return };
    let settings = CrowdSettings {
        seed: 2,
        threads: 2,
        behaviour: Behaviour::Wander,
        world_half_extent_m: 2.5,
        ..CrowdSettings::default()
    };
    let mut crowd = Crowd::new(model, CharacterOptions::default(), settings).unwrap();
    crowd.resize(20, Vec3::ZERO).unwrap();
    let (mut min_gap, mut min_root, mut returned) = (f32::INFINITY, f32::INFINITY, 0);
    for _ in 0..400 {
        let r = crowd.step(None);
        returned += r.returned;
        min_root = min_root.min(r.min_separation_m);
        min_gap = min_gap.min(r.min_body_gap_m);
        for d in crowd.dogs() {
            let p = d.root_position();
            assert!(p.x.abs() <= 2.5 + 1e-4 && p.z.abs() <= 2.5 + 1e-4, "a dog left the world: {p}");
        }
    }
    assert!(returned > 0, "no dog reached the edge: not an edge test");
    assert!(min_root >= 0.5, "roots came {min_root} m close");
    assert!(min_gap >= 0.0, "two bodies overlapped by {} m", -min_gap);
}

/// The leader stepped in the crowd's batch moves as it does stepped alone
/// (the same network, summed in another order), is followed, and works
/// with no dogs at all.
#[test]
fn a_leader_in_the_batch_moves_as_it_does_alone() {
    let Some(model) = built_in() else { return };
    let mut alone = Character::new(model.clone(), CharacterOptions::default()).unwrap();
    let mut batched = alone.clone();
    let mut crowd = Crowd::new(model, CharacterOptions::default(), CrowdSettings::default()).unwrap();
    let trot = ControlSignal { move_dir: Vec2::Y, turn: 0.2, gait: Gait::Trot, action: None };
    for frame in 0..240 {
        if frame == 60 {
            crowd.resize(6, Vec3::new(0.0, 0.0, -3.0)).unwrap();
        }
        let a = alone.step(&trot).unwrap();
        let (b, report) = crowd.step_with_leader(&mut batched, &trot);
        let b = b.unwrap_or_else(|e| panic!("frame {frame}: {e}"));
        assert_eq!(a.frame, b.frame);
        assert_eq!(report.rejected, 0);
        let d = alone.root_position().distance(batched.root_position());
        assert!(d < 2e-3, "frame {frame}: {d} m apart");
        let g: f32 = alone.gating_weights().iter().zip(batched.gating_weights()).map(|(x, y)| (x - y).abs()).sum();
        assert!(g < 1e-3, "frame {frame}: gating weights differ by {g}");
    }
    assert!(alone.root_position().length() > 3.0, "the leader trotted");
    let near =
        crowd.dogs().iter().map(|d| d.root_position().distance(batched.root_position())).fold(f32::INFINITY, f32::min);
    assert!(near < 6.0, "the pack did not follow the batched leader (nearest {near} m)");
}

/// Levels of detail: the network steps only the dogs whose turn it is
/// (within the budget's rows), the others coast without a rejected frame
/// and without a jump, the selected dog steps every frame, and with fixed
/// planning costs the crowd is deterministic for a seed.
#[test]
fn levels_of_detail_step_fewer_dogs_and_coasting_dogs_move_smoothly() {
    let Some(model) = built_in() else { return };
    // 0.1 ms a row, nothing per dog, 1.2 ms: 12 rows a frame for 32 dogs.
    let lod = controller::LodSettings {
        budget_ms: Some(1.2),
        fixed_costs_ms: Some((0.1, 0.0)),
        distances_m: vec![2.0, 4.0, 6.0, 8.0],
        ..Default::default()
    };
    let settings =
        || CrowdSettings { seed: 5, behaviour: Behaviour::Wander, lod: lod.clone(), ..CrowdSettings::default() };
    let run = |frames: usize| {
        let mut crowd = Crowd::new(model.clone(), CharacterOptions::default(), settings()).unwrap();
        crowd.resize(32, Vec3::ZERO).unwrap();
        crowd.set_selected(Some(3));
        let mut tracks = vec![Vec::new(); 32];
        let mut reports = Vec::new();
        for _ in 0..frames {
            let r = crowd.step(None);
            reports.push(r);
            for (t, d) in tracks.iter_mut().zip(crowd.dogs()) {
                t.push(d.root_position());
            }
        }
        (crowd, tracks, reports)
    };
    let (crowd, tracks, reports) = run(240);
    let intervals: Vec<u32> = (0..32).map(|i| crowd.update_interval(i)).collect();
    assert_eq!(intervals[3], 1, "the selected dog steps every frame");
    assert!(intervals.iter().any(|&i| i >= 4), "a budget of 12 rows for 32 dogs lengthens intervals: {intervals:?}");
    for r in &reports[1..] {
        assert_eq!(r.rejected, 0, "coasting is not a rejected frame");
        assert!(r.stepped <= 16, "{} dogs stepped with a budget of 12 rows", r.stepped);
        assert_eq!(r.per_interval.iter().sum::<usize>(), 32);
        assert_eq!(r.budget_ms, 1.2);
    }
    let mean_stepped = reports.iter().map(|r| r.stepped).sum::<usize>() as f32 / reports.len() as f32;
    assert!(mean_stepped <= 12.5, "{mean_stepped} rows a frame on average");
    // No jump: coasting dogs' roots move as smoothly as stepping ones' (the
    // largest change of per-frame displacement, which the separation pass
    // also causes, compared with every dog stepped every frame).
    let worst_jump = |t: &Vec<Vec3>| {
        let steps: Vec<Vec3> = t.windows(2).map(|w| w[1] - w[0]).collect();
        steps.windows(2).map(|w| (w[1] - w[0]).length()).fold(0.0, f32::max)
    };
    let mut full = Crowd::new(
        model.clone(),
        CharacterOptions::default(),
        CrowdSettings { lod: controller::LodSettings::off(), ..settings() },
    )
    .unwrap();
    full.resize(32, Vec3::ZERO).unwrap();
    let mut full_tracks = vec![Vec::new(); 32];
    for _ in 0..240 {
        full.step(None);
        for (t, d) in full_tracks.iter_mut().zip(full.dogs()) {
            t.push(d.root_position());
        }
    }
    let reference = full_tracks.iter().map(worst_jump).fold(0.0, f32::max);
    for (i, t) in tracks.iter().enumerate() {
        let worst = worst_jump(t);
        eprintln!("dog {i} interval {} worst jump {worst:.4} m (every frame: {reference:.4})", intervals[i]);
        assert!(
            worst <= 1.5 * reference + 0.002,
            "dog {i} (interval {}): displacement jumps by {worst} m in a frame",
            intervals[i]
        );
        assert!(t.iter().all(|p| p.is_finite()));
    }
    // Deterministic with fixed costs; and off, every dog steps every frame.
    let (_, again, _) = run(240);
    assert_eq!(tracks, again);
    let mut off = Crowd::new(model.clone(), CharacterOptions::default(), CrowdSettings::default()).unwrap();
    off.resize(32, Vec3::ZERO).unwrap();
    let r = off.step(None);
    assert_eq!((r.stepped, r.per_interval[0], r.budget_ms), (32, 32, 0.0));
    // Bad settings are refused before any frame.
    let bad = controller::LodSettings { intervals: vec![2, 4], distances_m: vec![1.0], ..Default::default() };
    let e = Crowd::new(model, CharacterOptions::default(), CrowdSettings { lod: bad, ..CrowdSettings::default() });
    assert!(matches!(e, Err(ControllerError::Lod(_))), "{e:?}");
}
