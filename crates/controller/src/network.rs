//! The character's side of the network: which models fit (`mann-2018`, a
//! MANN or a PFNN), the network's own pose state that it is fed back
//! ([`NetPose`]), encoding a frame's input row and decoding (and refusing)
//! its output row, and a PFNN's phase. Why a frame could not use the
//! network is a [`StepRejected`].

use glam::{Vec2, Vec3};
use mann_core::{Mann, ModelKind, ShapeError};
use motion::features::{
    self, INPUT_DIM, InputFeatures, OUTPUT_DIM, OutputFeatures, SAMPLE_STEP, SCHEMA, TrajectorySample,
};
use motion::{JointPose, MANN_JOINTS, RootFrame};

use crate::ControllerError;
use crate::bones::JOINTS;
use crate::trajectory::{POINTS, TrajectoryPoint};

/// Output values beyond this (metres, m/s, degrees/s) mean the network diverged.
const MAX_OUTPUT_MAGNITUDE: f32 = 1e4;

/// The largest phase increment a PFNN frame may apply (cycles per frame): a
/// quarter cycle, i.e. one whole control point per frame (a 15 Hz stride, far
/// beyond any gait); a larger prediction is clamped to it.
pub const MAX_PHASE_STEP: f32 = 0.25;

/// A frame whose network output could not be used: the character keeps
/// its previous trajectory and pose (post-processing still runs, the frame
/// counts) and says which stage refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum StepRejected {
    /// The input row could not be encoded (e.g. a row slice of the wrong length).
    #[error("the network input could not be encoded")]
    Encode,
    /// The network was not evaluated (wrong buffer sizes, or the crowd's evaluation failed).
    #[error("network evaluation failed: {0}")]
    Evaluate(ShapeError),
    /// The output row could not be decoded.
    #[error("the network output could not be decoded")]
    Decode,
    /// The output is not finite or beyond any plausible value (e.g. untrained weights).
    #[error("the network output is not finite or out of range")]
    Diverged,
    /// [`Character::coast`](crate::Character::coast) before any network output was applied.
    #[error("no prediction to coast on (the network has not run yet)")]
    NoPrediction,
}

/// The network's own pose state (fed back every frame; post-processing never touches it).
#[derive(Debug, Clone, Copy)]
pub(crate) struct NetPose {
    pub positions: [Vec3; JOINTS],
    pub forwards: [Vec3; JOINTS],
    pub ups: [Vec3; JOINTS],
    pub velocities: [Vec3; JOINTS],
    /// `positions` one frame before (the paw locking's speeds).
    pub previous_positions: [Vec3; JOINTS],
}

impl NetPose {
    /// All joints at the origin, facing +z.
    pub(crate) const ORIGIN: NetPose = NetPose {
        positions: [Vec3::ZERO; JOINTS],
        forwards: [Vec3::Z; JOINTS],
        ups: [Vec3::Y; JOINTS],
        velocities: [Vec3::ZERO; JOINTS],
        previous_positions: [Vec3::ZERO; JOINTS],
    };

    /// The training set's mean pose (the model's mean output, which is in
    /// the root frame of its frame) placed at `root`, at rest.
    pub(crate) fn mean(model: &Mann, root: &RootFrame) -> NetPose {
        let mean = model.output_mean();
        let mut y = features::decode_output(&mean[..OUTPUT_DIM]).unwrap_or_default();
        let mut net = NetPose::ORIGIN;
        for j in 0..JOINTS {
            let p = &mut y.joints[j];
            p.velocity = Vec3::ZERO;
            let w = features::joint_from_local(root, p);
            net.positions[j] = w.position;
            net.forwards[j] = w.forward.try_normalize().unwrap_or(Vec3::Z);
            net.ups[j] = w.up.try_normalize().unwrap_or(Vec3::Y);
            net.velocities[j] = Vec3::ZERO;
        }
        net.previous_positions = net.positions;
        net
    }

    /// Moves the pose rigidly: positions by `point`, axes and velocities by `vector`.
    pub(crate) fn map(&mut self, point: impl Fn(Vec3) -> Vec3, vector: impl Fn(Vec3) -> Vec3) {
        for j in 0..JOINTS {
            self.positions[j] = point(self.positions[j]);
            self.forwards[j] = vector(self.forwards[j]);
            self.ups[j] = vector(self.ups[j]);
            self.velocities[j] = vector(self.velocities[j]);
            self.previous_positions[j] = point(self.previous_positions[j]);
        }
    }
}

/// The network input: every 10th trajectory point in the current root,
/// the network's previous pose in the previous root.
pub(crate) fn input_features(
    points: &[TrajectoryPoint; POINTS],
    net: &NetPose,
    current_root: &RootFrame,
    previous_root: &RootFrame,
) -> InputFeatures {
    let mut input = InputFeatures::default();
    let xz = |v: Vec3| Vec2::new(v.x, v.z);
    for (i, sample) in input.trajectory.iter_mut().enumerate() {
        let p = &points[i * SAMPLE_STEP];
        *sample = TrajectorySample {
            position: xz(current_root.point_to_local(p.position)),
            direction: xz(current_root.vector_to_local(p.direction)),
            velocity: xz(current_root.vector_to_local(p.velocity)),
            speed: p.speed,
            actions: p.actions,
        };
    }
    for (j, local) in input.joints.iter_mut().enumerate() {
        let world = JointPose {
            position: net.positions[j],
            forward: net.forwards[j],
            up: net.ups[j],
            velocity: net.velocities[j],
        };
        *local = features::joint_to_local(previous_root, &world);
    }
    input
}

/// Encodes `input` (and a PFNN's `phase`) into `row`, which must have the
/// model's row length; on failure `row` is zeroed (harmless to evaluate).
pub(crate) fn encode_row(model: &Mann, phase: f32, input: &InputFeatures, row: &mut [f32]) -> Result<(), StepRejected> {
    let encoded = if row.len() == model.row_inputs() {
        if model.kind() == ModelKind::Pfnn {
            // The PFNN's phase follows the features, raw.
            row[INPUT_DIM] = phase;
        }
        features::encode_input(input, &mut row[..INPUT_DIM]).map_err(|_| StepRejected::Encode)
    } else {
        Err(StepRejected::Encode)
    };
    if encoded.is_err() {
        row.fill(0.0);
    }
    encoded
}

/// Checks and decodes the network's `output` row and its `experts` gating
/// weights: the sizes, then that no value diverged, then the features.
pub(crate) fn decode_output(
    model: &Mann,
    experts: usize,
    output: &[f32],
    gating: &[f32],
) -> Result<OutputFeatures, StepRejected> {
    let check = |buffer, expected, found| {
        if expected == found { Ok(()) } else { Err(StepRejected::Evaluate(ShapeError { buffer, expected, found })) }
    };
    check("output", model.config().outputs, output.len())?;
    check("gating", experts, gating.len())?;
    // A diverging network (e.g. untrained weights) must not poison the state.
    if !output.iter().chain(gating).all(|v| v.is_finite() && v.abs() < MAX_OUTPUT_MAGNITUDE) {
        return Err(StepRejected::Diverged);
    }
    features::decode_output(&output[..OUTPUT_DIM]).map_err(|_| StepRejected::Decode)
}

/// A PFNN's predicted phase increment in a checked `output` row (0 for a MANN).
pub(crate) fn phase_step(model: &Mann, output: &[f32]) -> f32 {
    if model.kind() == ModelKind::Pfnn { output[OUTPUT_DIM] } else { 0.0 }
}

/// A PFNN's next phase: `phase` advanced by the predicted `increment`
/// (cycles per frame), wrapped into [0, 1). The phase only runs forward, as
/// in training (increments in [0, 0.5)): a negative increment holds it and
/// one beyond [`MAX_PHASE_STEP`] is clamped to it.
pub(crate) fn advance_phase(phase: f32, increment: f32) -> f32 {
    let step = if increment.is_finite() { increment.clamp(0.0, MAX_PHASE_STEP) } else { 0.0 };
    let next = (phase + step).rem_euclid(1.0);
    // f32 rounding can make `rem_euclid` return 1.0 itself.
    if next < 1.0 { next } else { 0.0 }
}

/// Input row, output row and gating lengths of a model's frame.
pub(crate) fn row_sizes(model: &Mann) -> (usize, usize, usize) {
    let c = model.config();
    (model.row_inputs(), c.outputs, c.experts)
}

/// Whether `model` fits the controller: the `mann-2018` schema's row
/// lengths (one more each for a PFNN) and, where the file names them, its
/// schema and the 27 MANN joints in network order.
pub(crate) fn check_model(model: &Mann) -> Result<(), ControllerError> {
    let c = model.config();
    // A PFNN predicts its phase increment after the schema's outputs.
    let outputs = OUTPUT_DIM + usize::from(model.kind() == ModelKind::Pfnn);
    if c.inputs != INPUT_DIM || c.outputs != outputs {
        return Err(ControllerError::Schema(format!(
            "the {SCHEMA} schema needs {INPUT_DIM} inputs and {outputs} outputs for a {}, the model has {} and {}",
            model.kind().describe(),
            c.inputs,
            c.outputs
        )));
    }
    let info = model.info();
    if !info.schema.is_empty() && info.schema != SCHEMA {
        return Err(ControllerError::Schema(format!("the model's schema is `{}`, expected `{SCHEMA}`", info.schema)));
    }
    if !info.joint_names.is_empty() && info.joint_names.iter().map(String::as_str).ne(MANN_JOINTS.iter().copied()) {
        return Err(ControllerError::Schema(format!(
            "the model's joints {:?} are not the 27 MANN joints in network order",
            info.joint_names
        )));
    }
    Ok(())
}
