//! The gait phase from paw contacts on the real clips: it runs through the
//! Labrador's locomotion, holds while the MANN dog sits, lies or stands, and
//! a mirrored clip's phase is the original's right fore paw's.

mod common;

use common::*;
use motion::phase::{GaitPhase, PhaseRules, touchdowns};
use motion::{Clip, FootContacts};

/// Share of frames whose phase advances, and the cycles per second where it does.
fn report(name: &str, p: &GaitPhase) -> (f32, f32) {
    let moving: Vec<f32> = (0..p.len() - 1).map(|f| p.increment(f)).filter(|&d| d > 0.0).collect();
    let share = moving.len() as f32 / p.len() as f32;
    let hz = if moving.is_empty() { 0.0 } else { percentile(moving.clone(), 0.5) * 60.0 };
    eprintln!("{name}: phase advances in {:.0} % of frames, median {hz:.2} cycles/s", share * 100.0);
    (share, hz)
}

/// The right fore paw's phase of `clip`, from the same contacts as `from_clip` uses for the left.
fn right_fore(clip: &Clip, rules: &PhaseRules) -> GaitPhase {
    let kin = clip.kinematics();
    let contact: Vec<bool> = FootContacts::detect(&kin, &rules.contacts).frames.iter().map(|c| c[1]).collect();
    let hips: Vec<[f32; 2]> = (0..kin.frames()).map(|f| kin.position(f, 0)).map(|p| [p.x, p.z]).collect();
    GaitPhase::from_touchdowns(&contact, &hips, kin.fps, rules)
}

#[test]
fn phase_runs_through_real_locomotion_and_its_mirror() {
    let Some(data) = shared_data("phase_runs_through_real_locomotion_and_its_mirror") else { return };
    let rules = PhaseRules::default();
    for name in ["dog_quad_walkrun_001", "dog_quad_walkrun_005", "dog_quad_walkrun_006"] {
        let clip = labrador_clip(&data, name);
        let phase = GaitPhase::from_clip(&clip.kinematics(), &rules);
        phase.check().unwrap_or_else(|(f, m)| panic!("{name} frame {f}: {m}"));
        let (share, hz) = report(name, &phase);
        assert!(share > 0.4, "{name}: the phase runs through most of the locomotion");
        assert!((1.0..4.0).contains(&hz), "{name}: {hz} strides per second");
        let mirrored = GaitPhase::from_clip(&clip.mirrored().kinematics(), &rules);
        let expected = right_fore(&clip, &rules);
        let same = (0..phase.len()).filter(|&f| (mirrored.phase[f] - expected.phase[f]).abs() < 1e-4).count();
        assert!(same as f32 > 0.99 * phase.len() as f32, "{name}: mirror is the right fore paw's ({same} frames)");
        assert_ne!(mirrored, phase, "{name}: the mirror has a phase of its own");
    }
}

#[test]
fn phase_holds_while_the_real_dog_sits_lies_or_stands() {
    let Some(data) = shared_data("phase_holds_while_the_real_dog_sits_lies_or_stands") else { return };
    let rules = PhaseRules::default();
    for (name, most) in
        [("D1_001_KAN01_001", 0.1), ("D1_003_KAN01_001", 0.0), ("D1_004_KAN01_001", 0.1), ("D1_005_KAN01_001", 0.1)]
    {
        let clip = mann_clip(&data, name);
        let kin = clip.kinematics();
        let phase = GaitPhase::from_clip(&kin, &rules);
        phase.check().unwrap();
        let contact: Vec<bool> = FootContacts::detect(&kin, &rules.contacts).frames.iter().map(|c| c[0]).collect();
        eprintln!("{name}: {} left fore touchdowns", touchdowns(&contact, rules.min_swing_frames).len());
        let (share, _) = report(name, &phase);
        assert!(share <= most, "{name}: the phase advances in {share} of the frames");
    }
}
