//! `Character::step` must not allocate: counted with `allocation-counter`
//! (this thread's allocations; the character steps on the calling thread).

use controller::{Action, Character, CharacterOptions, ControlSignal, Gait};
use glam::Vec2;
use mann_core::{Mann, MannConfig, MannParameters, Precision};

#[test]
fn step_allocates_nothing() {
    let p = MannParameters::random(MannConfig::paper_io(4, 64), 7);
    let model = Mann::new(&p, Precision::F32).unwrap();
    let mut c = Character::new(model, CharacterOptions::default()).unwrap();
    let signals = [
        ControlSignal { move_dir: Vec2::new(0.3, 1.0), turn: 0.5, gait: Gait::Trot, action: None },
        ControlSignal { move_dir: Vec2::ZERO, turn: 0.0, gait: Gait::Pace, action: Some(Action::Sit) },
        ControlSignal { move_dir: Vec2::Y, turn: 0.0, gait: Gait::Canter, action: Some(Action::Jump) },
        ControlSignal::IDLE,
    ];
    // Warm up (lazy feature detection and the like), then count.
    let _ = c.step(&signals[0]);
    for ik in [true, false] {
        c.options_mut().ik = ik;
        c.options_mut().fixed_bone_lengths = ik;
        let counted = allocation_counter::measure(|| {
            for i in 0..400 {
                let _ = c.step(&signals[(i / 100) % signals.len()]);
            }
        });
        let n = counted.count_total;
        assert_eq!(n, 0, "400 steps (ik {ik}) allocated {n} times");
    }
    // On terrain, the adaptation allocates nothing either.
    c.set_terrain(Some(std::sync::Arc::new(controller::Terrain::built_in(terrain::BuiltIn::Hills))));
    for ik in [true, false] {
        c.options_mut().ik = ik;
        let counted = allocation_counter::measure(|| {
            for i in 0..400 {
                let _ = c.step(&signals[(i / 100) % signals.len()]);
            }
        });
        let n = counted.count_total;
        assert_eq!(n, 0, "400 steps on terrain (ik {ik}) allocated {n} times");
    }
    assert_eq!(c.frame(), 1601);
}

/// A crowd frame (steering, prepare, one batch evaluation, apply, keeping
/// dogs apart) allocates nothing either, on the calling thread or with workers.
#[test]
fn crowd_step_allocates_nothing() {
    let p = MannParameters::random(MannConfig::paper_io(4, 64), 9);
    let model = std::sync::Arc::new(Mann::new(&p, Precision::F32).unwrap());
    let mut leader = Character::new(model.clone(), CharacterOptions::default()).unwrap();
    for threads in [1, 2] {
        let settings = controller::CrowdSettings { threads, ..Default::default() };
        let mut crowd = controller::Crowd::new(model.clone(), CharacterOptions::default(), settings).unwrap();
        crowd.resize(16, glam::Vec3::ZERO).unwrap();
        crowd.set_terrain(Some(std::sync::Arc::new(controller::Terrain::built_in(terrain::BuiltIn::Hills))));
        let trot = ControlSignal { move_dir: Vec2::Y, turn: 0.2, gait: Gait::Trot, action: None };
        crowd.step(Some(&leader));
        let counted = allocation_counter::measure(|| {
            for i in 0..300 {
                let _ = leader.step(&trot);
                let behaviour = if i < 150 { controller::Behaviour::Follow } else { controller::Behaviour::Wander };
                crowd.set_behaviour(behaviour);
                crowd.step(Some(&leader));
            }
        });
        let n = counted.count_total;
        assert_eq!(n, 0, "300 crowd frames ({threads} threads) allocated {n} times");
    }
}
