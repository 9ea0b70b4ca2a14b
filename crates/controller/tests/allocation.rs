//! `Character::step` must not allocate: counted with a global allocator.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use controller::{Action, Character, CharacterOptions, ControlSignal, Gait};
use glam::Vec2;
use mann_core::{Mann, MannConfig, MannParameters, Precision};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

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
    c.step(&signals[0]);
    for ik in [true, false] {
        c.options_mut().ik = ik;
        c.options_mut().fixed_bone_lengths = ik;
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        for i in 0..400 {
            c.step(&signals[(i / 100) % signals.len()]);
        }
        let n = ALLOCATIONS.load(Ordering::SeqCst) - before;
        assert_eq!(n, 0, "400 steps (ik {ik}) allocated {n} times");
    }
    assert_eq!(c.frame(), 801);
}
