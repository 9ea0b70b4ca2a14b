//! Root, paw contacts, action labels and mirroring on the real clips.

mod common;

use common::*;
use glam::Vec3;
use motion::skeleton::mann;
use motion::{Action, ActionLabels, Clip, ContactThresholds, FootContacts, LabelRules, RootTrajectory};

fn labels(clip: &Clip) -> ActionLabels {
    let k = clip.kinematics();
    ActionLabels::detect(&k, &RootTrajectory::from_kinematics(&k), &LabelRules::default())
}

fn report(name: &str, l: &ActionLabels) {
    let shares: Vec<String> =
        l.shares().iter().map(|(a, s)| format!("{} {:.0} %", a.name(), s.share * 100.0)).collect();
    eprintln!("{name}: {}", shares.join(", "));
}

#[test]
fn mann_dog_clips_get_the_documented_actions() {
    let Some(data) = shared_data("mann_dog_clips_get_the_documented_actions") else { return };
    let l = labels(&mann_clip(&data, "D1_003_KAN01_001"));
    report("D1_003", &l);
    assert!(l.share(Action::Sit) > 0.95, "D1_003 sits throughout");
    let l = labels(&mann_clip(&data, "D1_004_KAN01_001"));
    report("D1_004", &l);
    let sit = l.share(Action::Sit);
    assert!((0.55..0.85).contains(&sit), "D1_004 sits about 70 %, labelled {sit}");
    assert!(l.share(Action::Idle) + l.share(Action::Move) > 0.15, "D1_004 also stands");
    let l = labels(&mann_clip(&data, "D1_005_KAN01_001"));
    report("D1_005", &l);
    let lie = l.share(Action::Lie);
    assert!((0.65..0.92).contains(&lie), "D1_005 lies about 80 %, labelled {lie}");
    // D1_001 stands on four legs (idle, small steps): no sitting, lying or rearing.
    let l = labels(&mann_clip(&data, "D1_001_KAN01_001"));
    report("D1_001", &l);
    assert!(l.share(Action::Idle) + l.share(Action::Move) > 0.95);
    assert!(l.share(Action::Idle) > l.share(Action::Move));
}

#[test]
fn labrador_clips_get_the_documented_actions() {
    let Some(data) = shared_data("labrador_clips_get_the_documented_actions") else { return };
    for name in ["dog_quad_walkrun_001", "dog_quad_walkrun_005", "dog_quad_walkrun_006"] {
        let l = labels(&labrador_clip(&data, name));
        report(name, &l);
        assert!(l.share(Action::Move) > 0.5, "{name} is mostly move");
        assert!(l.share(Action::Lie) + l.share(Action::Stand) < 0.02, "{name}");
    }
    let l = labels(&labrador_clip(&data, "dog_jump_002"));
    report("dog_jump_002", &l);
    // Jumps: runs of at least 0.3 s labelled jump.
    let mut runs = 0;
    let mut len = 0;
    for f in 0..l.len() {
        if l.hard[f] == Action::Jump {
            len += 1;
        } else {
            if len >= 18 {
                runs += 1;
            }
            len = 0;
        }
    }
    assert!(runs >= 2, "dog_jump_002 should contain jumps, found {runs}");
    for name in ["dog_quad_walkrun_001", "dog_idle_002"] {
        let l = labels(&labrador_clip(&data, name));
        assert!(l.share(Action::Jump) < 0.1, "{name}: {} jump", l.share(Action::Jump));
    }
}

#[test]
fn action_weights_are_soft_over_a_quarter_second() {
    let Some(data) = shared_data("action_weights_are_soft_over_a_quarter_second") else { return };
    let l = labels(&mann_clip(&data, "D1_004_KAN01_001"));
    let mut transitions = 0;
    for f in 1..l.len() {
        let sum: f32 = l.weights[f].iter().sum();
        assert!((sum - 1.0).abs() < 1e-4, "weights of frame {f} sum to {sum}");
        if l.hard[f] != l.hard[f - 1] {
            transitions += 1;
            // Around a change the weights blend: neither action is at 1.
            let w = l.weights[f];
            assert!(w[l.hard[f].index()] < 1.0 && w[l.hard[f - 1].index()] > 0.0);
        }
    }
    assert!(transitions >= 2, "D1_004 has sit ↔ stand transitions");
    // A blend lasts about 0.25 s: count frames with no weight at 1.
    let blended = l.weights.iter().filter(|w| w.iter().all(|x| *x < 0.999)).count();
    let per_transition = blended as f32 / transitions as f32 / 60.0;
    assert!((0.1..=0.3).contains(&per_transition), "blends last {per_transition} s per change");
}

#[test]
fn root_is_on_the_ground_under_the_hips_facing_the_head() {
    let Some(data) = shared_data("root_is_on_the_ground_under_the_hips_facing_the_head") else { return };
    let clip = mann_clip(&data, "D1_001_KAN01_001");
    let k = clip.kinematics();
    let root = RootTrajectory::from_kinematics(&k);
    assert_eq!(root.len(), clip.frames());
    let mut offsets = Vec::new();
    for f in 0..clip.frames() {
        let r = root.frames[f];
        assert_eq!(r.position.y, 0.0);
        assert!((r.forward.length() - 1.0).abs() < 1e-4 && r.forward.y == 0.0);
        let hips = k.position(f, mann::HIPS);
        offsets.push(Vec3::new(hips.x - r.position.x, 0.0, hips.z - r.position.z).length());
        let head = k.position(f, mann::HEAD) - hips;
        assert!(head.dot(r.forward) > 0.2, "frame {f}: the head is not ahead of the root");
        // The root frame: x right, so Left* joints have negative x.
        assert!(r.point_to_local(k.position(f, mann::LEFT_UP_LEG)).x < 0.0);
        let p = Vec3::new(0.3, 0.2, -0.1);
        assert!((r.point_from_local(r.point_to_local(p)) - p).length() < 1e-5);
    }
    // Smoothing lags the hips a little (most at the clip ends, where the window is one-sided).
    assert!(percentile(offsets.clone(), 0.95) < 0.02, "root strays from the hips");
    assert!(percentile(offsets, 1.0) < 0.1, "root strays from the hips");
    // Smoothed: the facing turns less per frame than the raw body axis would jitter.
    let max_turn =
        (1..root.len()).map(|f| root.frames[f].forward.angle_between(root.frames[f - 1].forward)).fold(0.0, f32::max);
    assert!(max_turn.to_degrees() < 3.0, "root turns {}° in one frame", max_turn.to_degrees());
}

#[test]
fn paw_contacts_have_hysteresis_and_follow_the_gait() {
    let Some(data) = shared_data("paw_contacts_have_hysteresis_and_follow_the_gait") else { return };
    let sitting = mann_clip(&data, "D1_003_KAN01_001");
    let c = FootContacts::detect(&sitting.kinematics(), &ContactThresholds::default());
    let planted = c.frames.iter().filter(|p| p.iter().all(|x| *x)).count();
    assert!(planted as f32 > 0.95 * c.len() as f32, "a sitting dog keeps its paws down");
    let walking = labrador_clip(&data, "dog_quad_walkrun_001");
    let k = walking.kinematics();
    let t = ContactThresholds::default();
    let c = FootContacts::detect(&k, &t);
    for paw in 0..4 {
        let duty = c.frames.iter().filter(|p| p[paw]).count() as f32 / c.len() as f32;
        assert!((0.2..0.7).contains(&duty), "paw {paw}: duty factor {duty}");
        let switches = (1..c.len()).filter(|&f| c.frames[f][paw] != c.frames[f - 1][paw]).count();
        assert!(switches >= 10, "paw {paw} should step repeatedly, switched {switches} times");
    }
    // Without hysteresis (on = off thresholds) the state flickers more.
    let tight = ContactThresholds { height_off_m: t.height_on_m, speed_off_mps: t.speed_on_mps, ..t };
    let c2 = FootContacts::detect(&k, &tight);
    let count = |c: &FootContacts| {
        (1..c.len()).map(|f| (0..4).filter(|&p| c.frames[f][p] != c.frames[f - 1][p]).count()).sum::<usize>()
    };
    assert!(count(&c2) > count(&c), "hysteresis should remove flicker");
}

#[test]
fn mirroring_swaps_sides_and_twice_is_identity() {
    let Some(data) = shared_data("mirroring_swaps_sides_and_twice_is_identity") else { return };
    let clip = mann_clip(&data, "D1_004_KAN01_001");
    let twice = clip.mirrored().mirrored();
    assert_eq!(clip.rotations, twice.rotations);
    assert_eq!(clip.translations, twice.translations);
    let mirror = clip.mirrored();
    let (k, km) = (clip.kinematics(), mirror.kinematics());
    let reflect = |p: Vec3| Vec3::new(p.x, p.y, -p.z);
    let mut worst = 0.0f32;
    for f in 0..clip.frames() {
        for j in 0..27 {
            let other = clip.skeleton.mirror_of(j);
            worst = worst.max((km.position(f, j) - reflect(k.position(f, other))).length());
        }
    }
    // The MANN rest pose is symmetric to 1.5 mm (RightArm's offset).
    assert!(worst < 5e-3, "mirrored positions off by {worst} m");
    // The mirror image is still a dog with its left on the left.
    let root = RootTrajectory::from_kinematics(&km);
    let f = clip.frames() / 2;
    assert!(root.frames[f].point_to_local(km.position(f, mann::LEFT_UP_LEG)).x < 0.0);
    // Labels do not change under mirroring.
    let (a, b) = (labels(&clip), labels(&mirror));
    let same = a.hard.iter().zip(&b.hard).filter(|(x, y)| x == y).count();
    assert!(same as f32 > 0.98 * a.len() as f32);
}
