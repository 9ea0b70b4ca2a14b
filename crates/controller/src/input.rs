//! Control signals and the keyboard: what the user asks the dog to do, in
//! the dog's own frame (x right, y forward), independent of any window
//! library.

use glam::Vec2;
use motion::Action;

/// Locomotion gait level: `motion`'s [`Gait`]. Its [`Gait::speed_mps`] is
/// what the target velocity aims for at full stick deflection (or a held
/// key); [`Gait::Pace`], the default, is what no modifier gives, as in the
/// original demo.
pub use motion::Gait;

/// What the user asks for in one frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlSignal {
    /// Desired motion relative to the dog's heading: x right, y forward, each
    /// in [−1, 1]. Its length (clamped to 1) scales the gait speed, so an
    /// analogue stick gives speed from deflection.
    pub move_dir: Vec2,
    /// Turning, in [−1, 1]; +1 turns right.
    pub turn: f32,
    pub gait: Gait,
    /// A requested action: `Jump`, `Sit`, `Stand` or `Lie` (`None`:
    /// locomotion or idle, from `move_dir`). `Idle`/`Move` are treated as `None`.
    pub action: Option<Action>,
}

impl ControlSignal {
    /// Standing still.
    pub const IDLE: ControlSignal = ControlSignal { move_dir: Vec2::ZERO, turn: 0.0, gait: Gait::Pace, action: None };

    /// The requested action, if it is one the controller acts on.
    pub fn requested_action(&self) -> Option<Action> {
        self.action.filter(|a| matches!(a, Action::Jump | Action::Sit | Action::Stand | Action::Lie))
    }
}

/// Keys of the original demo's layout, independent of the window library.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Key {
    W,
    A,
    S,
    D,
    Q,
    E,
    LeftAlt,
    LeftCtrl,
    LeftShift,
    Space,
    V,
    R,
    F,
}

impl Key {
    pub const ALL: [Key; 13] = [
        Key::W,
        Key::A,
        Key::S,
        Key::D,
        Key::Q,
        Key::E,
        Key::LeftAlt,
        Key::LeftCtrl,
        Key::LeftShift,
        Key::Space,
        Key::V,
        Key::R,
        Key::F,
    ];

    fn bit(self) -> u16 {
        1 << (self as u16)
    }
}

/// Which keys are held; [`Keyboard::signal`] maps them like the original
/// demo: W forward, A/D sideways, S stop, Q/E turn, Left-Alt walk, no
/// modifier pace, Left-Ctrl trot, Left-Shift canter, Space jump, V sit,
/// R stand (rear up), F lie.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Keyboard {
    held: u16,
}

impl Keyboard {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn set(&mut self, key: Key, down: bool) {
        if down {
            self.held |= key.bit();
        } else {
            self.held &= !key.bit();
        }
    }

    pub fn is_down(&self, key: Key) -> bool {
        self.held & key.bit() != 0
    }

    /// Releases every key (e.g. when the window loses focus).
    pub fn clear(&mut self) {
        self.held = 0;
    }

    pub fn signal(&self) -> ControlSignal {
        let k = |key| self.is_down(key);
        let mut move_dir = Vec2::ZERO;
        if k(Key::W) {
            move_dir.y += 1.0;
        }
        if k(Key::A) {
            move_dir.x -= 1.0;
        }
        if k(Key::D) {
            move_dir.x += 1.0;
        }
        // S is "stop" in this project (the original walked backwards, which a dog does not).
        if k(Key::S) {
            move_dir = Vec2::ZERO;
        }
        let mut turn = 0.0;
        if k(Key::Q) {
            turn -= 1.0;
        }
        if k(Key::E) {
            turn += 1.0;
        }
        // The fastest held modifier wins.
        let gait = if k(Key::LeftShift) {
            Gait::Canter
        } else if k(Key::LeftCtrl) {
            Gait::Trot
        } else if k(Key::LeftAlt) {
            Gait::Walk
        } else {
            Gait::Pace
        };
        let action =
            [(Key::Space, Action::Jump), (Key::V, Action::Sit), (Key::F, Action::Lie), (Key::R, Action::Stand)]
                .into_iter()
                .find(|(key, _)| k(*key))
                .map(|(_, a)| a);
        ControlSignal { move_dir, turn, gait, action }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_map_like_the_original_demo() {
        let mut kb = Keyboard::new();
        assert_eq!(kb.signal(), ControlSignal::IDLE);
        kb.set(Key::W, true);
        kb.set(Key::D, true);
        kb.set(Key::E, true);
        kb.set(Key::LeftCtrl, true);
        let s = kb.signal();
        assert_eq!(s.move_dir, Vec2::new(1.0, 1.0));
        assert_eq!(s.turn, 1.0);
        assert_eq!(s.gait, Gait::Trot);
        kb.set(Key::LeftShift, true);
        assert_eq!(kb.signal().gait, Gait::Canter);
        kb.set(Key::S, true);
        assert_eq!(kb.signal().move_dir, Vec2::ZERO);
        kb.set(Key::V, true);
        assert_eq!(kb.signal().action, Some(Action::Sit));
        kb.set(Key::Space, true);
        assert_eq!(kb.signal().action, Some(Action::Jump));
        kb.clear();
        assert_eq!(kb.signal(), ControlSignal::IDLE);
        kb.set(Key::LeftAlt, true);
        kb.set(Key::Q, true);
        assert_eq!((kb.signal().gait, kb.signal().turn), (Gait::Walk, -1.0));
        kb.set(Key::LeftAlt, false);
        assert_eq!(kb.signal().gait, Gait::Pace);
    }
}
