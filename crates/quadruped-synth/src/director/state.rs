//! The director's state types that its parts share: the plan's activity
//! and jump stages (`plan` sets them, `paws` and `pose` follow them) and
//! each paw's state (`paws` steps it, `plan` lifts paws for a jump, `pose`
//! draws the swing).

use glam::Vec3;
use motion::Action;

/// What the handler asks for next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Activity {
    Idle,
    Move,
    Sit,
    Lie,
    /// Rear up on the hind legs (the `stand` action).
    RearUp,
    /// Jump on the spot.
    Jump,
}

impl Activity {
    /// About how many seconds of its label one episode brings.
    pub(super) fn typical_seconds(self) -> f32 {
        match self {
            Activity::Idle => 4.5,
            Activity::Move => 12.0,
            Activity::Sit => 7.0,
            Activity::Lie => 9.0,
            Activity::RearUp => 2.6,
            Activity::Jump => 1.0,
        }
    }

    /// The action an episode is labelled with.
    pub(super) fn label(self) -> Action {
        match self {
            Activity::Idle => Action::Idle,
            Activity::Move => Action::Move,
            Activity::Sit => Action::Sit,
            Activity::Lie => Action::Lie,
            Activity::RearUp => Action::Stand,
            Activity::Jump => Action::Jump,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum JumpStage {
    Crouch,
    Flight,
    Land,
}

/// A jump in progress: on the spot or running, its stage and the time in it.
#[derive(Debug, Clone, Copy)]
pub(super) struct JumpState {
    pub running: bool,
    pub stage: JumpStage,
    pub t: f32,
    pub crouch_s: f32,
    /// Take-off speed upwards (m/s).
    pub v0: f32,
    pub flight_s: f32,
}

/// Where a swinging paw is heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum SwingTarget {
    /// A footfall of the gait: where the paw must land to pass under its hip mid-stance.
    Gait,
    /// The paw's rest place of the current posture, on the ground.
    Ground,
    /// The paw's place of the current posture in the air (lifted, not bearing weight).
    Air,
}

/// One paw: planted (since a time), swinging (`u` 0..1 of `dur` seconds,
/// arc `height`), or held in the air.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum PawState {
    Planted { at: Vec3, since: f32 },
    Swing { from: Vec3, u: f32, dur: f32, height: f32, target: SwingTarget },
    Air,
}
