//! MANN features, schema `mann-2018`: the paper's 480-d input and 363-d
//! output, in the original order and units (see `docs/features.md`).
//!
//! Encoding and decoding walk the same field order ([`visit_input`],
//! [`visit_output`]), so they cannot disagree, and [`input_names`] /
//! [`output_names`] document every index from that same walk.

use std::ops::Range;

use glam::{Vec2, Vec3};
use thiserror::Error;

use crate::clip::{JointPose, Kinematics};
use crate::labels::{Action, ActionLabels, ActionWeights};
use crate::root::{RootFrame, RootTrajectory};
use crate::skeleton::MANN_JOINTS;

pub const SCHEMA: &str = "mann-2018";
pub const INPUT_DIM: usize = 480;
pub const OUTPUT_DIM: usize = 363;
/// 12 trajectory samples, every 10th of 111 points at 60 Hz (60 past, the
/// current frame, 50 future), as in the paper.
pub const TRAJECTORY_SAMPLES: usize = 12;
pub const SAMPLE_STEP: usize = 10;
/// Index of the current frame's sample.
pub const CURRENT_SAMPLE: usize = 6;
/// Output trajectory: the current and five future samples of the next frame.
pub const FUTURE_SAMPLES: usize = 6;
pub const JOINTS: usize = 27;
/// Frames of history and future a row needs around its frame `t`
/// (60 before; the output's last sample is 50 after `t + 1`).
pub const PAST_FRAMES: usize = (CURRENT_SAMPLE) * SAMPLE_STEP;
pub const FUTURE_FRAMES: usize = (TRAJECTORY_SAMPLES - 1 - CURRENT_SAMPLE) * SAMPLE_STEP + 1;

/// One input trajectory sample in the current root's frame (x right, z forward).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TrajectorySample {
    pub position: Vec2,
    pub direction: Vec2,
    /// m/s.
    pub velocity: Vec2,
    /// m/s.
    pub speed: f32,
    pub actions: ActionWeights,
}

/// One output trajectory sample of the next frame, in the next frame's root.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FutureSample {
    pub position: Vec2,
    pub direction: Vec2,
    pub velocity: Vec2,
}

/// Motion of the root from one frame to the next, in the first frame's root, per second.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RootUpdate {
    pub dx_mps: f32,
    /// Positive turns right.
    pub dyaw_deg_per_s: f32,
    pub dz_mps: f32,
}

/// The network input of frame `t`.
#[derive(Debug, Clone, PartialEq)]
pub struct InputFeatures {
    pub trajectory: [TrajectorySample; TRAJECTORY_SAMPLES],
    /// Joints of frame `t` in the root of frame `t − 1`.
    pub joints: [JointPose; JOINTS],
}

/// The network output for frame `t`.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputFeatures {
    pub trajectory: [FutureSample; FUTURE_SAMPLES],
    /// Joints of frame `t + 1` in the root of frame `t`.
    pub joints: [JointPose; JOINTS],
    pub root_update: RootUpdate,
}

const ZERO_POSE: JointPose =
    JointPose { position: Vec3::ZERO, forward: Vec3::ZERO, up: Vec3::ZERO, velocity: Vec3::ZERO };

impl Default for InputFeatures {
    fn default() -> Self {
        InputFeatures { trajectory: [TrajectorySample::default(); TRAJECTORY_SAMPLES], joints: [ZERO_POSE; JOINTS] }
    }
}

impl Default for OutputFeatures {
    fn default() -> Self {
        OutputFeatures {
            trajectory: [FutureSample::default(); FUTURE_SAMPLES],
            joints: [ZERO_POSE; JOINTS],
            root_update: RootUpdate::default(),
        }
    }
}

#[derive(Debug, Error, PartialEq)]
pub enum FeatureError {
    #[error("a {schema} {what} row has {expected} values, found {found}")]
    Length { schema: &'static str, what: &'static str, expected: usize, found: usize },
}

/// Where a value sits: `trajectory[6].speed`, `joint[LeftHandSite].velocity.x`…
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FeatureName {
    pub group: &'static str,
    pub item: usize,
    pub field: &'static str,
    pub component: &'static str,
}

impl std::fmt::Display for FeatureName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let item = if self.group == "joint" { MANN_JOINTS[self.item].to_string() } else { self.item.to_string() };
        write!(f, "{}[{}].{}", self.group, item, self.field)?;
        if !self.component.is_empty() {
            write!(f, ".{}", self.component)?;
        }
        Ok(())
    }
}

fn name(group: &'static str, item: usize, field: &'static str, component: &'static str) -> FeatureName {
    FeatureName { group, item, field, component }
}

fn visit_xz(
    v: &mut Vec2,
    group: &'static str,
    item: usize,
    field: &'static str,
    f: &mut impl FnMut(FeatureName, &mut f32),
) {
    f(name(group, item, field, "x"), &mut v.x);
    f(name(group, item, field, "z"), &mut v.y);
}

fn visit_joint(p: &mut JointPose, item: usize, f: &mut impl FnMut(FeatureName, &mut f32)) {
    for (field, v) in
        [("position", &mut p.position), ("forward", &mut p.forward), ("up", &mut p.up), ("velocity", &mut p.velocity)]
    {
        f(name("joint", item, field, "x"), &mut v.x);
        f(name("joint", item, field, "y"), &mut v.y);
        f(name("joint", item, field, "z"), &mut v.z);
    }
}

/// Every input value in row order: 12 samples × 13 interleaved values, then
/// 27 joints × 12.
pub fn visit_input(x: &mut InputFeatures, mut f: impl FnMut(FeatureName, &mut f32)) {
    for (i, s) in x.trajectory.iter_mut().enumerate() {
        visit_xz(&mut s.position, "trajectory", i, "position", &mut f);
        visit_xz(&mut s.direction, "trajectory", i, "direction", &mut f);
        visit_xz(&mut s.velocity, "trajectory", i, "velocity", &mut f);
        f(name("trajectory", i, "speed", ""), &mut s.speed);
        for (a, w) in Action::ALL.iter().zip(s.actions.iter_mut()) {
            f(name("trajectory", i, a.name(), ""), w);
        }
    }
    for (j, p) in x.joints.iter_mut().enumerate() {
        visit_joint(p, j, &mut f);
    }
}

/// Every output value in row order: 6 samples × 6, 27 joints × 12, root update.
pub fn visit_output(y: &mut OutputFeatures, mut f: impl FnMut(FeatureName, &mut f32)) {
    for (i, s) in y.trajectory.iter_mut().enumerate() {
        let item = CURRENT_SAMPLE + i;
        visit_xz(&mut s.position, "trajectory", item, "position", &mut f);
        visit_xz(&mut s.direction, "trajectory", item, "direction", &mut f);
        visit_xz(&mut s.velocity, "trajectory", item, "velocity", &mut f);
    }
    for (j, p) in y.joints.iter_mut().enumerate() {
        visit_joint(p, j, &mut f);
    }
    let r = &mut y.root_update;
    f(name("root", 0, "dx", ""), &mut r.dx_mps);
    f(name("root", 0, "dyaw_deg", ""), &mut r.dyaw_deg_per_s);
    f(name("root", 0, "dz", ""), &mut r.dz_mps);
}

pub fn input_names() -> Vec<FeatureName> {
    let mut out = Vec::with_capacity(INPUT_DIM);
    visit_input(&mut InputFeatures::default(), |n, _| out.push(n));
    out
}

pub fn output_names() -> Vec<FeatureName> {
    let mut out = Vec::with_capacity(OUTPUT_DIM);
    visit_output(&mut OutputFeatures::default(), |n, _| out.push(n));
    out
}

fn check(what: &'static str, expected: usize, found: usize) -> Result<(), FeatureError> {
    if expected == found { Ok(()) } else { Err(FeatureError::Length { schema: SCHEMA, what, expected, found }) }
}

pub fn encode_input(x: &InputFeatures, out: &mut [f32]) -> Result<(), FeatureError> {
    check("input", INPUT_DIM, out.len())?;
    let mut x = x.clone();
    let mut i = 0;
    visit_input(&mut x, |_, v| {
        out[i] = *v;
        i += 1;
    });
    Ok(())
}

pub fn decode_input(row: &[f32]) -> Result<InputFeatures, FeatureError> {
    check("input", INPUT_DIM, row.len())?;
    let mut x = InputFeatures::default();
    let mut i = 0;
    visit_input(&mut x, |_, v| {
        *v = row[i];
        i += 1;
    });
    Ok(x)
}

pub fn encode_output(y: &OutputFeatures, out: &mut [f32]) -> Result<(), FeatureError> {
    check("output", OUTPUT_DIM, out.len())?;
    let mut y = y.clone();
    let mut i = 0;
    visit_output(&mut y, |_, v| {
        out[i] = *v;
        i += 1;
    });
    Ok(())
}

pub fn decode_output(row: &[f32]) -> Result<OutputFeatures, FeatureError> {
    check("output", OUTPUT_DIM, row.len())?;
    let mut y = OutputFeatures::default();
    let mut i = 0;
    visit_output(&mut y, |_, v| {
        *v = row[i];
        i += 1;
    });
    Ok(y)
}

fn xz(v: Vec3) -> Vec2 {
    Vec2::new(v.x, v.z)
}

/// A joint pose seen from a root (position relative, axes and velocity rotated).
pub fn joint_to_local(root: &RootFrame, p: &JointPose) -> JointPose {
    JointPose {
        position: root.point_to_local(p.position),
        forward: root.vector_to_local(p.forward),
        up: root.vector_to_local(p.up),
        velocity: root.vector_to_local(p.velocity),
    }
}

/// The inverse of [`joint_to_local`].
pub fn joint_from_local(root: &RootFrame, p: &JointPose) -> JointPose {
    JointPose {
        position: root.point_from_local(p.position),
        forward: root.vector_from_local(p.forward),
        up: root.vector_from_local(p.up),
        velocity: root.vector_from_local(p.velocity),
    }
}

/// Features of one MANN-skeleton clip: its kinematics, root and labels.
pub struct ClipFeatures<'a> {
    pub kinematics: &'a Kinematics,
    pub root: &'a RootTrajectory,
    pub labels: &'a ActionLabels,
}

impl ClipFeatures<'_> {
    /// Frames that have a full row (history and future inside the clip).
    pub fn row_frames(&self) -> Range<usize> {
        let n = self.kinematics.frames();
        PAST_FRAMES..n.saturating_sub(FUTURE_FRAMES).max(PAST_FRAMES)
    }

    fn sample(&self, at: &RootFrame, k: usize) -> (Vec2, Vec2, Vec2) {
        let r = &self.root.frames[k];
        (
            xz(at.point_to_local(r.position)),
            xz(at.vector_to_local(r.forward)),
            xz(at.vector_to_local(self.root.velocity(k))),
        )
    }

    /// The input row of frame `t` (`t` in [`Self::row_frames`]).
    pub fn input(&self, t: usize) -> InputFeatures {
        let at = self.root.frames[t];
        let prev = self.root.frames[t - 1];
        let mut x = InputFeatures::default();
        for (i, s) in x.trajectory.iter_mut().enumerate() {
            let k = t + i * SAMPLE_STEP - PAST_FRAMES;
            let (position, direction, velocity) = self.sample(&at, k);
            *s = TrajectorySample {
                position,
                direction,
                velocity,
                speed: self.root.speed_mps(k),
                actions: self.labels.weights[k],
            };
        }
        for (j, p) in x.joints.iter_mut().enumerate() {
            *p = joint_to_local(&prev, &self.kinematics.joint_pose(t, j));
        }
        x
    }

    /// The output row of frame `t`: the next frame's trajectory, joints and root motion.
    pub fn output(&self, t: usize) -> OutputFeatures {
        let at = self.root.frames[t];
        let next = self.root.frames[t + 1];
        let mut y = OutputFeatures::default();
        for (i, s) in y.trajectory.iter_mut().enumerate() {
            let (position, direction, velocity) = self.sample(&next, t + 1 + i * SAMPLE_STEP);
            *s = FutureSample { position, direction, velocity };
        }
        for (j, p) in y.joints.iter_mut().enumerate() {
            *p = joint_to_local(&at, &self.kinematics.joint_pose(t + 1, j));
        }
        let d = at.point_to_local(next.position) * self.root.fps;
        y.root_update =
            RootUpdate { dx_mps: d.x, dyaw_deg_per_s: at.yaw_to_deg(next.forward) * self.root.fps, dz_mps: d.z };
        y
    }
}
