//! The paw contact detector and the displayed paw's lock on synthetic paw
//! trajectories, and the built-in model's displayed paws at a walk measured
//! from positions alone (`motion::stances`).

use controller::{Character, CharacterOptions, ControlSignal, Gait, PawContact, PawLock, PostSettings};
use glam::{Vec2, Vec3};
use motion::MANN_FPS;
use motion::rig::LEGS;
use motion::stances::{StanceRules, measure_paw};

const GROUND: f32 = 0.02;

/// A paw stepping at `hz` with the body moving at `speed` along +z: planted
/// for `duty` of each cycle, sliding `slide_m` over the stance and wobbling
/// `bounce_m` up and back down in its middle (a sine), then swinging forward
/// in an arch of `lift_m`. Returns (positions, body speed) per frame.
fn stepping(seconds: f32, hz: f32, duty: f32, lift_m: f32, slide_m: f32, bounce_m: f32, speed: f32) -> Vec<Vec3> {
    let n = (seconds * MANN_FPS) as usize;
    let stride = speed / hz;
    let mut z = 0.0;
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let phase = (k as f32 / MANN_FPS * hz).fract();
        let y = if phase < duty {
            let s = phase / duty;
            z += slide_m / (duty / hz * MANN_FPS);
            GROUND + bounce_m * (std::f32::consts::PI * s).sin().powi(2)
        } else {
            let s = (phase - duty) / (1.0 - duty);
            // The swing covers the stride and takes back the stance's slide; it eases in and out.
            let ds = 0.5 * (1.0 - (std::f32::consts::PI * s).cos());
            let prev_s = ((phase - duty - hz / MANN_FPS) / (1.0 - duty)).max(0.0);
            let prev_ds = 0.5 * (1.0 - (std::f32::consts::PI * prev_s).cos());
            z += (stride - slide_m) * (ds - prev_ds);
            GROUND + lift_m * (std::f32::consts::PI * s).sin()
        };
        out.push(Vec3::new(0.1, y, z));
    }
    out
}

fn settings() -> PostSettings {
    PostSettings { ground_m: GROUND, ..PostSettings::default() }
}

/// Runs one paw lock over a trajectory (displayed = network paw before locking);
/// returns the goals and the contact per frame.
fn lock(paw: &[Vec3], body_speed: f32) -> (Vec<Vec3>, Vec<bool>) {
    let s = settings();
    let mut l = PawLock::default();
    let mut goals = Vec::new();
    let mut contacts = Vec::new();
    for k in 0..paw.len() {
        let prev = paw[k.saturating_sub(1)];
        goals.push(l.step(&s, paw[k], prev, body_speed, paw[k], |_| GROUND));
        contacts.push(l.contact());
    }
    (goals, contacts)
}

fn touchdowns(contacts: &[bool]) -> usize {
    contacts.windows(2).filter(|w| w[1] && !w[0]).count() + usize::from(contacts.first() == Some(&true))
}

#[test]
fn a_wobbling_stance_is_one_stance() {
    // A walk (1.5 steps/s, 60 % duty): the planted paw wobbles 8 mm up and
    // back within each stance, below the lift-off height but far above the
    // 5 mm the measures call low.
    let paw = stepping(6.0, 1.5, 0.6, 0.05, 0.0, 0.008, 0.7);
    let (_, contacts) = lock(&paw, 0.7);
    assert_eq!(touchdowns(&contacts), 9, "one touchdown per step: {contacts:?}");
    // Without the wobble the same steps.
    let still = stepping(6.0, 1.5, 0.6, 0.05, 0.0, 0.0, 0.7);
    assert_eq!(touchdowns(&lock(&still, 0.7).1), 9);
}

#[test]
fn a_bump_above_the_lift_off_height_does_not_touch_down_again_at_once() {
    // A paw planted for 2 s lifts 1.5 cm for 0.12 s at 1 s and puts itself
    // back: released, it is not planted again before the re-arm time-out
    // (it never rose to the re-arm height), and it is planted again after it.
    let rules = settings().detector;
    let paw: Vec<Vec3> = (0..120)
        .map(|k| {
            let t = k as f32 / MANN_FPS;
            let bump = ((t - 1.0) / 0.12).clamp(0.0, 1.0);
            Vec3::new(0.0, GROUND + 0.015 * (std::f32::consts::PI * bump).sin(), 0.0)
        })
        .collect();
    let (_, contacts) = lock(&paw, 0.0);
    let lift_off = (1..120).find(|&k| !contacts[k] && contacts[k - 1]).expect("the bump releases the paw");
    let again = (lift_off..120).find(|&k| contacts[k]).expect("planted again");
    assert_eq!(touchdowns(&contacts), 2, "{contacts:?}");
    let off_s = (again - lift_off) as f32 / MANN_FPS;
    assert!(off_s >= rules.rearm_timeout_s - 1.0 / MANN_FPS, "planted again after {off_s} s");
}

#[test]
fn a_sliding_paw_is_held_from_touchdown_to_lift_off() {
    // The network's paw slides 4 cm per stance; the displayed paw must not.
    let paw = stepping(6.0, 1.5, 0.6, 0.05, 0.04, 0.0, 0.7);
    let (goals, contacts) = lock(&paw, 0.7);
    let mut worst = 0.0f32;
    for k in 1..goals.len() {
        if contacts[k] && contacts[k - 1] {
            let step = Vec2::new(goals[k].x - goals[k - 1].x, goals[k].z - goals[k - 1].z).length();
            worst = worst.max(step);
        }
    }
    assert!(worst < 1e-6, "a held paw moved {worst} m in a frame");
    // And measured from the displayed positions alone, it does not slide.
    let heights: Vec<f32> = goals.iter().map(|g| g.y).collect();
    let xz: Vec<Vec2> = goals.iter().map(|g| Vec2::new(g.x, g.z)).collect();
    let m = measure_paw(&heights[60..], &xz[60..], MANN_FPS, &StanceRules::default());
    assert!(m.stances >= 7, "{m:?}");
    assert!(m.slide_max_m < 0.005, "{m:?}");
    // The network's own paw slides by the same measure.
    let raw = measure_paw(
        &paw[60..].iter().map(|p| p.y).collect::<Vec<_>>(),
        &paw[60..].iter().map(|p| Vec2::new(p.x, p.z)).collect::<Vec<_>>(),
        MANN_FPS,
        &StanceRules::default(),
    );
    assert!(raw.slide_mean_m > 0.03, "{raw:?}");
}

#[test]
fn lift_off_hands_the_paw_back_smoothly() {
    // 6 cm of slide per stance are taken back after lift-off (0.15 s,
    // smoothstepped). The displayed paw never moves faster than the
    // network's paw does at its fastest, and its velocity never changes
    // much faster than the network paw's: no jump, no pop.
    let paw = stepping(6.0, 1.5, 0.6, 0.05, 0.06, 0.0, 0.7);
    let (goals, contacts) = lock(&paw, 0.7);
    let steps = |p: &[Vec3]| p.windows(2).map(|w| w[1] - w[0]).collect::<Vec<_>>();
    let (shown, net) = (steps(&goals), steps(&paw));
    let fastest = |s: &[Vec3]| s.iter().map(|d| d.length()).fold(0.0f32, f32::max);
    let sharpest = |s: &[Vec3]| s.windows(2).map(|w| (w[1] - w[0]).length()).fold(0.0f32, f32::max);
    eprintln!(
        "fastest step: shown {} net {}; sharpest velocity change: shown {} net {}",
        fastest(&shown),
        fastest(&net),
        sharpest(&shown),
        sharpest(&net)
    );
    // (The same hand-over as a lerp from anchor to network paw over the
    // release time steps 6.2 cm in a frame here and changes velocity by 2.8 cm a frame.)
    assert!(fastest(&shown) <= fastest(&net) + 0.01, "{} against {}", fastest(&shown), fastest(&net));
    assert!(sharpest(&shown) <= sharpest(&net) + 0.005, "{} against {}", sharpest(&shown), sharpest(&net));
    // Released paws catch up with the network's: within 10 % of the gap after the
    // release time, within 2 mm before the next touchdown.
    let release = (settings().release_s * MANN_FPS).round() as usize;
    for k in 1..goals.len() {
        if contacts[k - 1] && !contacts[k] {
            let gap = (goals[k] - paw[k]).length();
            assert!(gap > 0.03, "a stance that slid 6 cm leaves a gap: {gap}");
            let after = (goals[k + release] - paw[k + release]).length();
            assert!(after < 0.1 * gap, "{after} m left of {gap} m after the release");
            let next = (k..goals.len()).find(|&f| contacts[f]).unwrap_or(goals.len() - 1);
            let left = (goals[next - 1] - paw[next - 1]).length();
            assert!(left < 0.002, "{left} m left at the next touchdown");
        }
    }
}

#[test]
fn a_paw_skimming_the_ground_fast_does_not_touch_down() {
    // A standing body (speed 0) whose paw sweeps 3 mm above its stance level at 1 m/s.
    let s = settings();
    let mut d = PawContact::default();
    let mut y = GROUND;
    let mut z = 0.0;
    let mut prev = Vec3::new(0.0, y, z);
    // Planted first, then lifted 5 cm to re-arm.
    for k in 0..120 {
        if k >= 30 {
            y = GROUND + 0.05 * ((k - 30) as f32 / 30.0).min(1.0);
        }
        let p = Vec3::new(0.0, y, z);
        d.update(&s.detector, &s.thresholds, s.ground_m, p, prev, 0.0, 1.0 / MANN_FPS);
        prev = p;
    }
    assert!(!d.contact());
    for _ in 0..30 {
        z += 1.0 / MANN_FPS;
        let p = Vec3::new(0.0, GROUND + 0.003, z);
        assert!(
            !d.update(&s.detector, &s.thresholds, s.ground_m, p, prev, 0.0, 1.0 / MANN_FPS),
            "touched down at z = {z}"
        );
        prev = p;
    }
    // Stopping there is a touchdown.
    let p = Vec3::new(0.0, GROUND + 0.003, z + 0.001);
    assert!(d.update(&s.detector, &s.thresholds, s.ground_m, p, prev, 0.0, 1.0 / MANN_FPS));
}

#[test]
fn the_built_in_model_plants_its_paws_at_a_walk() {
    let Some(path) = test_support::built_in_model(controller::default_model_path()) else { return };
    let mut c = Character::load(&path, CharacterOptions::default()).expect("the built-in model loads");
    let walk = ControlSignal { move_dir: Vec2::Y, gait: Gait::Walk, ..ControlSignal::IDLE };
    // 2 s to settle into the walk, then 4 s measured.
    for _ in 0..120 {
        let _ = c.step(&walk);
    }
    let mut frames = Vec::new();
    for _ in 0..240 {
        let _ = c.step(&walk);
        frames.push(LEGS.map(|leg| c.joint_positions()[leg.site]));
    }
    for (i, leg) in LEGS.iter().enumerate() {
        let heights: Vec<f32> = frames.iter().map(|f| f[i].y).collect();
        let xz: Vec<Vec2> = frames.iter().map(|f| Vec2::new(f[i].x, f[i].z)).collect();
        let m = measure_paw(&heights, &xz, MANN_FPS, &StanceRules::default());
        eprintln!("{}: {m:?}", leg.name);
        assert!(m.stances >= 4, "{}: {m:?}", leg.name);
        assert!(m.slide_mean_m <= 0.01, "{}: slides {} cm per stance", leg.name, m.slide_mean_m * 100.0);
    }
}
