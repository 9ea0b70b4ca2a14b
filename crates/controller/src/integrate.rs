//! The root integration (the original's `Animate`, after the network): one
//! decoded prediction moves the root (damped while idle or in a static
//! action), carries the future trajectory along and corrects it toward the
//! predicted samples, and integrates the network's own pose.

use glam::{Vec2, Vec3};
use motion::features::{
    CURRENT_SAMPLE, FUTURE_SAMPLES, FutureSample, OutputFeatures, RootUpdate, SAMPLE_STEP, TRAJECTORY_SAMPLES,
};
use motion::{Action, JointPose, MANN_FPS, RootFrame, features};

use crate::bones::JOINTS;
use crate::constants::{ROOT_DAMPING_IDLE_EXP, ROOT_DAMPING_STATIC_EXP};
use crate::network::NetPose;
use crate::trajectory::{POINTS, ROOT_POINT, TrajectoryPoint, horizontal, lerp3, turn_right, turn_right_rotation};

/// Moves the trajectory (past shifted by a frame, the root, the future) and
/// the network's pose `net` by `prediction`; the future follows the
/// predicted samples by `correction` (0..1), each joint the predicted
/// position by `pose_blend` (see `CharacterOptions::pose_blend`).
pub(crate) fn advance(
    points: &mut [TrajectoryPoint; POINTS],
    net: &mut NetPose,
    correction: f32,
    pose_blend: f32,
    prediction: &OutputFeatures,
) {
    let current_root = points[ROOT_POINT].root();
    // Past: shift by one frame.
    points.copy_within(1..=ROOT_POINT, 0);
    let root_step = move_root(points, &current_root, &prediction.root_update);
    let next_root = points[ROOT_POINT].root();
    carry_future(points, &next_root, root_step);
    correct_future(points, correction, &next_root, &prediction.trajectory);
    integrate_pose(net, pose_blend, &current_root, &prediction.joints);
}

/// The root's motion in one frame, in the current root's frame.
#[derive(Debug, Clone, Copy)]
struct RootStep {
    translation: Vec3,
    /// Positive turns right.
    turn_deg: f32,
}

/// Moves the current point by the predicted root update, damped while
/// idle or in a static action.
fn move_root(points: &mut [TrajectoryPoint; POINTS], current_root: &RootFrame, root_update: &RootUpdate) -> RootStep {
    let a = points[ROOT_POINT].actions;
    let damping = (1.0 - a[Action::Idle])
        .max(0.0)
        .powf(ROOT_DAMPING_IDLE_EXP)
        .min((1.0 - a[Action::Sit] - a[Action::Stand] - a[Action::Lie]).max(0.0).powf(ROOT_DAMPING_STATIC_EXP));
    let translation = Vec3::new(root_update.dx_mps, 0.0, root_update.dz_mps) * (damping / MANN_FPS);
    let turn_deg = root_update.dyaw_deg_per_s * damping / MANN_FPS;
    let world_step = current_root.vector_from_local(translation);
    let p = &mut points[ROOT_POINT];
    p.position = current_root.point_from_local(translation);
    p.direction = turn_right(p.direction, turn_deg).normalize();
    p.velocity = world_step * MANN_FPS;
    RootStep { translation, turn_deg }
}

/// Future points are carried along with the root.
fn carry_future(points: &mut [TrajectoryPoint; POINTS], next_root: &RootFrame, root_step: RootStep) {
    let world_step = next_root.vector_from_local(root_step.translation);
    // One rotation for all the points (as `turn_right`, built once).
    let turn = turn_right_rotation(root_step.turn_deg);
    for p in points[ROOT_POINT + 1..].iter_mut() {
        p.position += world_step;
        p.direction = turn * p.direction;
        // The original added the root velocity here; turning the velocity with the facing keeps it meaningful.
        p.velocity = turn * p.velocity;
    }
}

/// Future points are corrected toward the network's predicted samples
/// (interpolated between samples; half integrated velocity, half
/// predicted position), by the trajectory correction.
fn correct_future(
    points: &mut [TrajectoryPoint; POINTS],
    correction: f32,
    next_root: &RootFrame,
    predicted: &[FutureSample; FUTURE_SAMPLES],
) {
    // The predicted samples in world space, once (each point reads two).
    let world: [(Vec3, Vec3, Vec3); TRAJECTORY_SAMPLES - CURRENT_SAMPLE] =
        std::array::from_fn(|k| predicted_in_world(next_root, predicted, CURRENT_SAMPLE + k));
    for (i, p) in points.iter_mut().enumerate().skip(ROOT_POINT + 1) {
        let before = i / SAMPLE_STEP;
        let after = i.div_ceil(SAMPLE_STEP).min(TRAJECTORY_SAMPLES - 1);
        let between = (i % SAMPLE_STEP) as f32 / SAMPLE_STEP as f32;
        let (position0, direction0, velocity0) = world[before - CURRENT_SAMPLE];
        let (position1, direction1, velocity1) = world[after - CURRENT_SAMPLE];
        let predicted_position = position0.lerp(position1, between);
        let predicted_direction = direction0.lerp(direction1, between).normalize_or_zero();
        let predicted_velocity = velocity0.lerp(velocity1, between);
        let integrated = (p.position + predicted_velocity / MANN_FPS).lerp(predicted_position, 0.5);
        p.position = lerp3(p.position, integrated, correction);
        p.direction =
            horizontal(lerp3(p.direction, predicted_direction, correction)).try_normalize().unwrap_or(p.direction);
        p.velocity = lerp3(p.velocity, predicted_velocity, correction);
    }
}

/// The network's pose: each joint its integrated velocity blended with
/// the predicted position (by `pose_blend`, half and half by default);
/// axes and velocities as predicted.
fn integrate_pose(net: &mut NetPose, pose_blend: f32, current_root: &RootFrame, predicted: &[JointPose; JOINTS]) {
    net.previous_positions = net.positions;
    let blend = pose_blend.clamp(0.0, 1.0);
    let n = net;
    for (j, local) in predicted.iter().enumerate() {
        let world = features::joint_from_local(current_root, local);
        n.positions[j] = (n.positions[j] + world.velocity / MANN_FPS).lerp(world.position, blend);
        n.forwards[j] = world.forward.try_normalize().unwrap_or(n.forwards[j]);
        n.ups[j] = world.up.try_normalize().unwrap_or(n.ups[j]);
        n.velocities[j] = world.velocity;
    }
}

/// Position, direction and velocity of predicted sample `sample` (a
/// trajectory sample index, current or later) in world space.
fn predicted_in_world(
    next_root: &RootFrame,
    predicted: &[FutureSample; FUTURE_SAMPLES],
    sample: usize,
) -> (Vec3, Vec3, Vec3) {
    let s = &predicted[(sample - CURRENT_SAMPLE).min(FUTURE_SAMPLES - 1)];
    let v3 = |v: Vec2| Vec3::new(v.x, 0.0, v.y);
    (
        next_root.point_from_local(v3(s.position)),
        next_root.vector_from_local(v3(s.direction).normalize_or_zero()),
        next_root.vector_from_local(v3(s.velocity)),
    )
}
