//! The character loop on a PFNN (an untrained one of the dog's schema): the
//! phase travels in the input row, advances by the predicted increment, and
//! a crowd runs it as the single character does.

use std::sync::Arc;

use controller::{
    Action, Behaviour, Character, CharacterOptions, ControlSignal, Crowd, CrowdSettings, Gait, MAX_PHASE_STEP,
};
use glam::{Vec2, Vec3};
use mann_core::{Mann, MannConfig, MannParameters, ModelKind, Precision};

/// A PFNN whose phase increment is about `increment` cycles per frame (its
/// output normaliser: mean `increment`, a small spread).
fn pfnn(seed: u64, increment: f32) -> Arc<Mann> {
    let mut p = MannParameters::random(MannConfig::paper_pfnn(32), seed);
    let last = p.y_mean.len() - 1;
    (p.y_mean[last], p.y_std[last]) = (increment, increment.abs() * 0.1);
    Arc::new(Mann::new(&p, Precision::F32).unwrap())
}

fn walk(frame: usize) -> ControlSignal {
    let action = (frame / 90 % 3 == 2).then_some(Action::Sit);
    let move_dir = if action.is_some() { Vec2::ZERO } else { Vec2::new(0.0, 1.0) };
    ControlSignal { move_dir, turn: if frame % 200 < 50 { 0.5 } else { 0.0 }, gait: Gait::Trot, action }
}

fn finite(c: &Character) -> bool {
    c.joint_positions().iter().all(|p| p.is_finite())
        && c.gating_weights().iter().all(|g| g.is_finite())
        && c.root_position().is_finite()
}

#[test]
fn a_pfnn_character_carries_and_advances_its_phase() {
    let model = pfnn(1, 0.03);
    let mut c = Character::new(model.clone(), CharacterOptions::default()).unwrap();
    assert_eq!(c.kind(), ModelKind::Pfnn);
    assert_eq!((c.input_len(), c.output_len(), c.experts()), (481, 364, 4));
    // Reset starts the phase at 0 and the warm-up advances it by about 120 × 0.03.
    let settled = c.phase().unwrap();
    assert!((0.0..1.0).contains(&settled), "{settled}");
    let mut fresh = Character::new(model.clone(), CharacterOptions::default()).unwrap();
    fresh.reset();
    assert_eq!(fresh.phase(), Some(settled), "reset is deterministic");
    assert_ne!(settled, 0.0, "the warm-up advanced the phase");

    // `prepare` appends the phase, raw, after the 480 features.
    let mut row = vec![f32::NAN; c.input_len()];
    let mut probe = c.clone();
    probe.prepare(&walk(0), &mut row).unwrap();
    assert_eq!(row[480], settled);
    assert!(row.iter().all(|v| v.is_finite()));

    let mut travelled = 0.0f32;
    for frame in 0..300 {
        let before = c.phase().unwrap();
        c.step(&walk(frame)).unwrap();
        let after = c.phase().unwrap();
        assert!((0.0..1.0).contains(&after), "frame {frame}: {after}");
        let step = (after - before).rem_euclid(1.0);
        assert!(step <= MAX_PHASE_STEP + 1e-6, "frame {frame}: {before} → {after}");
        travelled += step;
        assert!(finite(&c), "frame {frame}");
        let sum: f32 = c.gating_weights().iter().sum();
        assert!((sum - 1.0).abs() < 1e-4, "the Catmull-Rom coefficients sum to one: {sum}");
    }
    assert_eq!(c.rejected_frames(), 0);
    // About 0.03 cycles a frame for 300 frames: 9 cycles.
    assert!((7.0..11.0).contains(&travelled), "{travelled} cycles");
    // The coefficients are those of the phase the frame was evaluated at.
    let mut row = vec![0.0; c.input_len()];
    let p = c.phase().unwrap();
    c.prepare(&walk(0), &mut row).unwrap();
    let (mut out, mut gating) = (vec![0.0; c.output_len()], vec![0.0; 4]);
    model.evaluate(&row, &mut out, &mut gating, &mut model.scratch()).unwrap();
    assert_eq!(gating, mann_core::catmull_rom_weights(p));
    c.apply(&out, &gating).unwrap();
    assert_eq!(c.gating_weights(), &gating[..]);

    // `place` moves the dog, pose and phase together.
    let p = c.phase();
    c.place(Vec3::new(3.0, 0.0, -2.0), Vec3::X);
    assert_eq!(c.phase(), p);
}

#[test]
fn a_negative_or_absurd_increment_holds_or_is_clamped() {
    let mut backwards = Character::new(pfnn(2, -0.05), CharacterOptions::default()).unwrap();
    assert_eq!(backwards.phase(), Some(0.0), "a phase that would run backwards holds");
    let mut racing = Character::new(pfnn(2, 0.4), CharacterOptions::default()).unwrap();
    for frame in 0..30 {
        backwards.step(&walk(frame)).unwrap();
        let before = racing.phase().unwrap();
        racing.step(&walk(frame)).unwrap();
        let step = (racing.phase().unwrap() - before).rem_euclid(1.0);
        assert!((step - MAX_PHASE_STEP).abs() < 1e-5, "clamped to a quarter cycle: {step}");
    }
    assert_eq!(backwards.phase(), Some(0.0));
}

#[test]
fn a_crowd_runs_a_pfnn_and_switches_kinds() {
    let model = pfnn(3, 0.02);
    let settings = CrowdSettings { seed: 4, threads: 2, behaviour: Behaviour::Wander, ..CrowdSettings::default() };
    let mut crowd = Crowd::new(model.clone(), CharacterOptions::default(), settings).unwrap();
    crowd.resize(5, Vec3::ZERO).unwrap();
    let start: Vec<f32> = crowd.dogs().iter().map(|d| d.phase().unwrap()).collect();
    for _ in 0..120 {
        crowd.step(None);
    }
    for (d, p0) in crowd.dogs().iter().zip(&start) {
        assert!(finite(d));
        assert_eq!(d.rejected_frames(), 0);
        let p = d.phase().unwrap();
        assert!((0.0..1.0).contains(&p));
        assert!((p - p0).abs() > 1e-3, "the phase moved: {p0} → {p}");
    }
    // A dog of the crowd steps as one character with the same signal sequence would:
    // the batch row carries the phase as `step`'s own row does.
    let mut alone = crowd.dogs()[0].clone();
    let mut row = vec![0.0; alone.input_len()];
    let (mut out, mut gating) = (vec![0.0; alone.output_len()], vec![0.0; alone.experts()]);
    let mut twin = alone.clone();
    alone.step(&walk(0)).unwrap();
    twin.prepare(&walk(0), &mut row).unwrap();
    model.evaluate(&row, &mut out, &mut gating, &mut model.scratch()).unwrap();
    twin.apply(&out, &gating).unwrap();
    assert_eq!(alone.phase(), twin.phase());
    assert_eq!(alone.joint_positions(), twin.joint_positions());

    // To a MANN and back: buffers follow the model, the phase goes and comes back at 0.
    let mann = Arc::new(Mann::new(&MannParameters::random(MannConfig::paper_io(4, 32), 9), Precision::F32).unwrap());
    crowd.set_model(mann).unwrap();
    crowd.step(None);
    assert!(crowd.dogs().iter().all(|d| d.phase().is_none() && d.experts() == 4 && d.input_len() == 480));
    crowd.set_model(model).unwrap();
    assert!(crowd.dogs().iter().all(|d| d.phase() == Some(0.0) && d.input_len() == 481));
    crowd.step(None);
    assert!(crowd.dogs().iter().all(|d| finite(d) && d.phase().unwrap() > 0.0));
}

#[test]
fn a_mann_character_has_no_phase() {
    let p = MannParameters::random(MannConfig::paper_io(4, 32), 1);
    let c = Character::new(Mann::new(&p, Precision::F32).unwrap(), CharacterOptions::default()).unwrap();
    assert_eq!((c.kind(), c.phase(), c.input_len(), c.output_len()), (ModelKind::Mann, None, 480, 363));
}

#[test]
fn a_pfnn_without_its_phase_output_is_refused() {
    // A PFNN with the MANN's 363 outputs has no phase increment.
    let p = MannParameters::random(MannConfig::pfnn(480, 363, 16), 1);
    let e = Character::new(Mann::new(&p, Precision::F32).unwrap(), CharacterOptions::default()).unwrap_err();
    let text = e.to_string();
    assert!(text.contains("364 outputs") && text.contains("PFNN"), "{text}");
}
