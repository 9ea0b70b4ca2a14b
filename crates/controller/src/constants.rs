//! Gains of the controller (the original demo's values unless noted;
//! each is listed with its source in `docs/controller.md`).

/// Rate at which target direction, velocity, speed and trajectory
/// correction follow the input while the user steers (`TargetGain`).
pub const TARGET_GAIN: f32 = 0.25;
/// … and decay while the user does not (`TargetDecay`).
pub const TARGET_DECAY: f32 = 0.05;
/// Speed PID gains P, I, D (`new PIDController(0.2f, 0.8f, 0f)`).
pub const PID_GAINS: [f32; 3] = [0.2, 0.8, 0.0];
/// Full turn input rotates the target direction this far from the current heading.
pub const TURN_DEG: f32 = 60.0;
/// Turning without moving walks a tight circle at this speed (m/s).
pub const TURN_IN_PLACE_SPEED_MPS: f32 = 2.0 / 3.0;
/// Sideways requests bend forward with speed: fully forward at this speed (m/s).
pub const FORWARD_BLEND_SPEED_MPS: f32 = 6.0;
/// A moving dog always keeps this much forward intent (× the move weight).
pub const MIN_FORWARD: f32 = 0.1;
/// Exponents of the future blend toward the targets: 1 − (1 − w)^bias for
/// positions, directions and velocities (w: 0 now … 1 at the last point).
pub const BLEND_BIAS_POSITION: f32 = 0.75;
pub const BLEND_BIAS_DIRECTION: f32 = 1.25;
pub const BLEND_BIAS_VELOCITY: f32 = 1.0;
/// Per-frame rate at which the current point's action weights move toward
/// the request (`Style.Transition`, default 0.1); the last future point
/// takes the request at once, the points between in proportion.
pub const ACTION_TRANSITION: f32 = 0.1;
/// Sit, stand and lie are only granted below this speed (m/s).
pub const STATIC_ACTION_MAX_SPEED_MPS: f32 = 0.5;
/// A jump needs at least this speed (m/s) and a trajectory straighter than
/// `JUMP_MAX_CURVATURE` (0..1, half a turn = 1); before, the dog runs.
pub const JUMP_MIN_SPEED_MPS: f32 = 0.5;
pub const JUMP_MAX_CURVATURE: f32 = 0.25;
/// Run-up speed of a requested jump (m/s), at least: the synthetic
/// corpus' running jumps start above 1.8 m/s (this project's choice).
pub const JUMP_RUN_SPEED_MPS: f32 = 2.0;
/// Root-motion damping: the update is scaled by
/// min((1 − idle)^0.25, (1 − sit − stand − lie)^0.5).
pub const ROOT_DAMPING_IDLE_EXP: f32 = 0.25;
pub const ROOT_DAMPING_STATIC_EXP: f32 = 0.5;
/// New joint position = lerp(old + velocity·dt, predicted, 0.5).
pub const POSE_BLEND: f32 = 0.5;
/// Idle frames run on reset to settle the network from its mean pose (this project's choice).
pub const WARMUP_FRAMES: usize = 120;
