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
///
/// The action keys (Space, V, R, F) act while held, as in the original.
/// With [`Keyboard::set_toggle_actions`] they become toggles instead: a
/// press starts the action, a second press of the same key ends it, and a
/// press of another action key switches to that one.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Keyboard {
    held: u16,
    toggle_actions: bool,
    /// The action a toggle press started (toggle mode only).
    latched: Option<Action>,
}

/// The action keys, in the order they win when several are held.
const ACTION_KEYS: [(Key, Action); 4] =
    [(Key::Space, Action::Jump), (Key::V, Action::Sit), (Key::F, Action::Lie), (Key::R, Action::Stand)];

impl Keyboard {
    pub fn new() -> Self {
        Self::default()
    }

    /// A key went down (`true`) or up. Auto-repeated presses of a held key
    /// are not new presses, so they do not flip a toggle.
    pub fn set(&mut self, key: Key, down: bool) {
        if down
            && !self.is_down(key)
            && self.toggle_actions
            && let Some(&(_, action)) = ACTION_KEYS.iter().find(|(k, _)| *k == key)
        {
            self.latched = if self.latched == Some(action) { None } else { Some(action) };
        }
        if down {
            self.held |= key.bit();
        } else {
            self.held &= !key.bit();
        }
    }

    pub fn is_down(&self, key: Key) -> bool {
        self.held & key.bit() != 0
    }

    /// Releases every key (e.g. when the window loses focus). A toggled
    /// action stays on: it is not a held key.
    pub fn clear(&mut self) {
        self.held = 0;
    }

    /// Whether the action keys toggle (see [`Keyboard`]) rather than act while held.
    pub fn toggle_actions(&self) -> bool {
        self.toggle_actions
    }

    /// Switches between held and toggled action keys; either way the dog
    /// starts from no toggled action.
    pub fn set_toggle_actions(&mut self, on: bool) {
        self.toggle_actions = on;
        self.latched = None;
    }

    /// The action a toggle started and no second press has ended yet.
    pub fn toggled_action(&self) -> Option<Action> {
        self.latched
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
        let action = if self.toggle_actions {
            self.latched
        } else {
            ACTION_KEYS.into_iter().find(|(key, _)| k(*key)).map(|(_, a)| a)
        };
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

    #[test]
    fn action_keys_act_while_held_or_toggle_on_presses() {
        let mut kb = Keyboard::new();
        assert!(!kb.toggle_actions(), "held, as in the original, by default");
        kb.set(Key::V, true);
        assert_eq!(kb.signal().action, Some(Action::Sit));
        kb.set(Key::V, false);
        assert_eq!(kb.signal().action, None, "held mode: releasing V ends sitting");

        kb.set_toggle_actions(true);
        kb.set(Key::V, true);
        // Auto-repeat sends more presses of the held key: not a second press.
        kb.set(Key::V, true);
        kb.set(Key::V, false);
        assert_eq!(kb.signal().action, Some(Action::Sit), "one press sits, and the dog stays seated");
        assert_eq!(kb.toggled_action(), Some(Action::Sit));
        kb.set(Key::W, true);
        assert_eq!(kb.signal().action, Some(Action::Sit), "other keys leave the toggle alone");
        kb.set(Key::F, true);
        kb.set(Key::F, false);
        assert_eq!(kb.signal().action, Some(Action::Lie), "another action key switches to its action");
        kb.clear();
        assert_eq!(kb.signal().action, Some(Action::Lie), "losing focus releases keys, not the toggle");
        kb.set(Key::F, true);
        assert_eq!(kb.signal().action, None, "a second press stands the dog up again");
        kb.set(Key::F, false);
        kb.set(Key::Space, true);
        kb.set_toggle_actions(false);
        assert_eq!(kb.toggled_action(), None);
        assert_eq!(kb.signal().action, Some(Action::Jump), "back in held mode the held key acts");
    }
}
