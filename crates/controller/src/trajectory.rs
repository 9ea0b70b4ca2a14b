//! The root trajectory at 60 Hz: 60 past points, the current one and 50
//! future ones (111, as in the original demo), in world space. The network
//! sees every 10th point (12 samples). Also the small ground-plane helpers
//! (clamped lerps, horizontal parts, turns about +Y) its points move by.

use glam::{Quat, Vec3};
use motion::ActionWeights;
use motion::features::{CURRENT_SAMPLE, SAMPLE_STEP, TRAJECTORY_SAMPLES};

/// Points of the full-rate trajectory: 60 past, the current, 50 future.
pub const POINTS: usize = (TRAJECTORY_SAMPLES - 1) * SAMPLE_STEP + 1;
/// Index of the current point.
pub const ROOT_POINT: usize = CURRENT_SAMPLE * SAMPLE_STEP;
/// Future points after the current one.
pub const FUTURE_POINTS: usize = POINTS - 1 - ROOT_POINT;

/// One trajectory point (world, metres, y = 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryPoint {
    pub position: Vec3,
    /// Horizontal unit facing.
    pub direction: Vec3,
    /// m/s, horizontal.
    pub velocity: Vec3,
    /// Desired (future) or past desired speed, m/s.
    pub speed: f32,
    pub actions: ActionWeights,
}

impl TrajectoryPoint {
    pub const fn standing(position: Vec3, direction: Vec3) -> Self {
        TrajectoryPoint {
            position,
            direction,
            velocity: Vec3::ZERO,
            speed: 0.0,
            actions: ActionWeights([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        }
    }

    pub fn root(&self) -> motion::RootFrame {
        motion::RootFrame { position: Vec3::new(self.position.x, 0.0, self.position.z), forward: self.direction }
    }
}

/// A read-only view of the trajectory for drawing and inspection.
#[derive(Debug, Clone, Copy)]
pub struct TrajectoryView<'a> {
    points: &'a [TrajectoryPoint; POINTS],
}

impl<'a> TrajectoryView<'a> {
    pub(crate) fn new(points: &'a [TrajectoryPoint; POINTS]) -> Self {
        Self { points }
    }

    /// Number of network samples (12).
    pub fn len(&self) -> usize {
        TRAJECTORY_SAMPLES
    }

    pub fn is_empty(&self) -> bool {
        false
    }

    /// Index of the current sample (6): samples before it are past, after it future.
    pub fn current(&self) -> usize {
        CURRENT_SAMPLE
    }

    /// Sample `i` (0..12) of what the network sees.
    pub fn sample(&self, i: usize) -> &'a TrajectoryPoint {
        &self.points[(i * SAMPLE_STEP).min(POINTS - 1)]
    }

    pub fn position(&self, i: usize) -> Vec3 {
        self.sample(i).position
    }

    pub fn direction(&self, i: usize) -> Vec3 {
        self.sample(i).direction
    }

    pub fn velocity(&self, i: usize) -> Vec3 {
        self.sample(i).velocity
    }

    pub fn speed(&self, i: usize) -> f32 {
        self.sample(i).speed
    }

    pub fn actions(&self, i: usize) -> ActionWeights {
        self.sample(i).actions
    }

    /// Every one of the 111 points at 60 Hz (60 past, current, 50 future).
    pub fn points(&self) -> &'a [TrajectoryPoint] {
        self.points
    }
}

/// `a` toward `b` by `t`, clamped to 0..1.
pub(crate) fn lerp(a: f32, b: f32, t: f32) -> f32 {
    a + (b - a) * t.clamp(0.0, 1.0)
}

/// `a` toward `b` by `t`, clamped to 0..1.
pub(crate) fn lerp3(a: Vec3, b: Vec3, t: f32) -> Vec3 {
    a.lerp(b, t.clamp(0.0, 1.0))
}

/// The vector on the ground plane (y = 0).
pub(crate) fn horizontal(v: Vec3) -> Vec3 {
    Vec3::new(v.x, 0.0, v.z)
}

/// Rotates a world vector about +Y so that a facing turns `deg` degrees to
/// the right (the dog's right is forward × up; see `RootFrame`).
pub(crate) fn turn_right(v: Vec3, deg: f32) -> Vec3 {
    turn_right_rotation(deg) * v
}

/// The rotation [`turn_right`] applies, for turning many vectors alike.
pub(crate) fn turn_right_rotation(deg: f32) -> Quat {
    Quat::from_rotation_y(-deg.to_radians())
}
