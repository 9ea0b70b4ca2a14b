//! Gamepads through gilrs: left stick moves (speed from deflection), right
//! stick drives the camera, L2/R2 or the d-pad turn, L1 walk, R1 trot,
//! left-stick click canter (none: pace), face buttons request actions
//! (south jump, west sit, north stand, east lie). Hot-plug is handled by
//! [`Gamepads::poll`]; the most recently used pad steers.

use glam::Vec2;
use motion::Action;

use crate::input::{ControlSignal, Gait};

/// Stick deflection below this radius counts as centred (worn sticks rest
/// at up to ~0.15).
pub const STICK_DEADZONE: f32 = 0.2;
/// Trigger travel below this counts as released.
pub const TRIGGER_DEADZONE: f32 = 0.1;

/// A stick vector with a radial deadzone, rescaled so that deflection runs
/// 0..1 from the deadzone's edge to the rim.
pub fn apply_deadzone(v: Vec2, deadzone: f32) -> Vec2 {
    let len = v.length();
    if len <= deadzone || !len.is_finite() {
        return Vec2::ZERO;
    }
    let scaled = ((len - deadzone) / (1.0 - deadzone)).min(1.0);
    v / len * scaled
}

/// Everything a pad's state contributes, read from gilrs or given by a test.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PadState {
    pub left_stick: Vec2,
    pub right_stick: Vec2,
    pub left_trigger2: f32,
    pub right_trigger2: f32,
    pub dpad_left: bool,
    pub dpad_right: bool,
    pub l1: bool,
    pub r1: bool,
    pub left_thumb: bool,
    pub south: bool,
    pub west: bool,
    pub north: bool,
    pub east: bool,
}

impl PadState {
    /// The control signal of this pad state (sticks: y up is forward).
    pub fn signal(&self) -> ControlSignal {
        let move_dir = apply_deadzone(self.left_stick, STICK_DEADZONE);
        let trig = |v: f32| if v > TRIGGER_DEADZONE { v } else { 0.0 };
        let mut turn = trig(self.right_trigger2) - trig(self.left_trigger2);
        if self.dpad_left {
            turn -= 1.0;
        }
        if self.dpad_right {
            turn += 1.0;
        }
        let gait = if self.left_thumb {
            Gait::Canter
        } else if self.r1 {
            Gait::Trot
        } else if self.l1 {
            Gait::Walk
        } else {
            Gait::Pace
        };
        let action = [
            (self.south, Action::Jump),
            (self.west, Action::Sit),
            (self.east, Action::Lie),
            (self.north, Action::Stand),
        ]
        .into_iter()
        .find(|(b, _)| *b)
        .map(|(_, a)| a);
        ControlSignal { move_dir, turn: turn.clamp(-1.0, 1.0), gait, action }
    }

    /// Whether anything is touched (used to pick the active pad).
    pub fn is_active(&self) -> bool {
        self.signal() != ControlSignal::IDLE || apply_deadzone(self.right_stick, STICK_DEADZONE) != Vec2::ZERO
    }
}

/// The connected gamepads. Never fails: without gamepad support (no udev,
/// the `gamepad` feature off) it logs why and stays inert.
pub struct Gamepads {
    #[cfg(feature = "gamepad")]
    gilrs: Option<gilrs::Gilrs>,
    #[cfg(feature = "gamepad")]
    active: Option<gilrs::GamepadId>,
    state: Option<PadState>,
}

impl std::fmt::Debug for Gamepads {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Gamepads").field("state", &self.state).finish_non_exhaustive()
    }
}

impl Default for Gamepads {
    fn default() -> Self {
        Self::new()
    }
}

impl Gamepads {
    #[cfg(feature = "gamepad")]
    pub fn new() -> Self {
        let gilrs = match gilrs::Gilrs::new() {
            Ok(g) => Some(g),
            Err(gilrs::Error::NotImplemented(g)) => {
                tracing::info!("gamepads are not supported on this platform");
                Some(g)
            }
            Err(e) => {
                tracing::warn!("gamepads disabled: {e}");
                None
            }
        };
        if let Some(g) = &gilrs {
            for (_, pad) in g.gamepads() {
                tracing::info!("gamepad connected: {}", pad.name());
            }
        }
        Self { gilrs, active: None, state: None }
    }

    #[cfg(not(feature = "gamepad"))]
    pub fn new() -> Self {
        tracing::info!("built without the `gamepad` feature: gamepads are ignored");
        Self { state: None }
    }

    /// An instance that never reports a pad (tests, headless runs).
    pub fn inert() -> Self {
        Self {
            #[cfg(feature = "gamepad")]
            gilrs: None,
            #[cfg(feature = "gamepad")]
            active: None,
            state: None,
        }
    }

    /// Drains events (connects, disconnects, input) and reads the active pad.
    /// Call once per rendered frame.
    pub fn poll(&mut self) {
        #[cfg(feature = "gamepad")]
        {
            let Some(g) = self.gilrs.as_mut() else { return };
            while let Some(gilrs::Event { id, event, .. }) = g.next_event() {
                match event {
                    gilrs::EventType::Connected => {
                        tracing::info!("gamepad connected: {}", g.gamepad(id).name());
                    }
                    gilrs::EventType::Disconnected => {
                        tracing::info!("gamepad disconnected");
                        if self.active == Some(id) {
                            self.active = None;
                        }
                    }
                    _ => {}
                }
            }
            // The pad in use keeps steering; another pad takes over when it is touched
            // while the current one rests.
            let mut chosen = self.active.filter(|id| g.connected_gamepad(*id).is_some());
            let chosen_active = chosen.is_some_and(|id| read_pad(&g.gamepad(id)).is_active());
            if !chosen_active && let Some((id, _)) = g.gamepads().find(|(_, p)| read_pad(p).is_active()) {
                chosen = Some(id);
            }
            if chosen.is_none() {
                chosen = g.gamepads().next().map(|(id, _)| id);
            }
            self.active = chosen;
            self.state = chosen.map(|id| read_pad(&g.gamepad(id)));
        }
    }

    /// The active pad's control signal; `None` without a pad.
    pub fn signal(&self) -> Option<ControlSignal> {
        self.state.map(|s| s.signal())
    }

    /// The right stick (camera), deadzone applied; zero without a pad.
    pub fn camera_stick(&self) -> Vec2 {
        self.state.map(|s| apply_deadzone(s.right_stick, STICK_DEADZONE)).unwrap_or(Vec2::ZERO)
    }

    pub fn is_connected(&self) -> bool {
        self.state.is_some()
    }
}

#[cfg(feature = "gamepad")]
fn read_pad(pad: &gilrs::Gamepad<'_>) -> PadState {
    use gilrs::{Axis, Button};
    let trigger = |b: Button| pad.button_data(b).map(|d| d.value()).unwrap_or(0.0);
    PadState {
        left_stick: Vec2::new(pad.value(Axis::LeftStickX), pad.value(Axis::LeftStickY)),
        right_stick: Vec2::new(pad.value(Axis::RightStickX), pad.value(Axis::RightStickY)),
        left_trigger2: trigger(Button::LeftTrigger2),
        right_trigger2: trigger(Button::RightTrigger2),
        dpad_left: pad.is_pressed(Button::DPadLeft),
        dpad_right: pad.is_pressed(Button::DPadRight),
        l1: pad.is_pressed(Button::LeftTrigger),
        r1: pad.is_pressed(Button::RightTrigger),
        left_thumb: pad.is_pressed(Button::LeftThumb),
        south: pad.is_pressed(Button::South),
        west: pad.is_pressed(Button::West),
        north: pad.is_pressed(Button::North),
        east: pad.is_pressed(Button::East),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deadzone_and_deflection() {
        assert_eq!(apply_deadzone(Vec2::new(0.1, 0.1), 0.2), Vec2::ZERO);
        let half = apply_deadzone(Vec2::new(0.0, 0.6), 0.2);
        assert!((half.y - 0.5).abs() < 1e-6, "{half}");
        assert!((apply_deadzone(Vec2::new(0.0, 1.0), 0.2).y - 1.0).abs() < 1e-6);
        assert_eq!(apply_deadzone(Vec2::NAN, 0.2), Vec2::ZERO);
    }

    #[test]
    fn pad_state_maps_to_a_signal() {
        let s =
            PadState { left_stick: Vec2::new(0.0, 1.0), r1: true, right_trigger2: 0.5, ..Default::default() }.signal();
        assert_eq!((s.gait, s.turn, s.move_dir), (Gait::Trot, 0.5, Vec2::new(0.0, 1.0)));
        let s = PadState { west: true, dpad_left: true, ..Default::default() }.signal();
        assert_eq!((s.action, s.turn), (Some(Action::Sit), -1.0));
        assert!(!PadState::default().is_active());
    }

    #[test]
    fn new_never_fails() {
        // No pad (and maybe no udev) on CI: an inert instance, not an error.
        let mut pads = Gamepads::new();
        pads.poll();
        if !pads.is_connected() {
            assert_eq!(pads.signal(), None);
            assert_eq!(pads.camera_stick(), Vec2::ZERO);
        }
        assert_eq!(Gamepads::inert().signal(), None);
    }
}
