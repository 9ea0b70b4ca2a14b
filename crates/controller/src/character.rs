//! The character loop, one 60 Hz frame per [`Character::step`]: control →
//! future trajectory and action weights → `mann-2018` input → network →
//! root, trajectory and pose update → post-processing. Follows the
//! original AI4Animation MANN demo (`BioAnimation_Wolf`); every constant is
//! listed with its source in `docs/controller.md`.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use glam::{Mat4, Quat, Vec2, Vec3};
use mann_core::{Mann, ModelKind, Precision, Scratch, ShapeError};
use motion::features::{
    self, CURRENT_SAMPLE, FUTURE_SAMPLES, FutureSample, INPUT_DIM, InputFeatures, OUTPUT_DIM, OutputFeatures,
    RootUpdate, SAMPLE_STEP, SCHEMA, TRAJECTORY_SAMPLES, TrajectorySample,
};
use motion::{Action, ActionWeights, JointPose, MANN_FPS, MANN_JOINTS, RootFrame};
use terrain::Terrain;

use crate::bones::{self, JOINTS, Rig};
use crate::contact::PawLock;
use crate::ground::{self, GroundState, Surface};
use crate::input::ControlSignal;
use crate::post;
use crate::settings::PostSettings;
use crate::trajectory::{FUTURE_POINTS, POINTS, ROOT_POINT, TrajectoryPoint, TrajectoryView};
use crate::{ControllerError, Gait};

/// Gains of the controller (the original demo's values unless noted).
pub mod constants {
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
}
use constants::*;

/// Output values beyond this (metres, m/s, degrees/s) mean the network diverged.
const MAX_OUTPUT_MAGNITUDE: f32 = 1e4;

/// The largest phase increment a PFNN frame may apply (cycles per frame): a
/// quarter cycle, i.e. one whole control point per frame (a 15 Hz stride, far
/// beyond any gait); a larger prediction is clamped to it.
pub const MAX_PHASE_STEP: f32 = 0.25;

/// Post-processing switches and settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CharacterOptions {
    /// Lock paws in contact with leg IK.
    pub ik: bool,
    /// Show bones with the skeleton's lengths (directions from the network).
    pub fixed_bone_lengths: bool,
    pub post: PostSettings,
    /// Weight of the predicted position in the network's own pose state:
    /// each joint becomes lerp(old + velocity·dt, predicted, `pose_blend`)
    /// (0: velocities integrated only, 1: predicted positions only;
    /// default [`POSE_BLEND`](constants::POSE_BLEND), the original's 0.5).
    pub pose_blend: f32,
}

impl Default for CharacterOptions {
    fn default() -> Self {
        CharacterOptions { ik: true, fixed_bone_lengths: true, post: PostSettings::default(), pose_blend: POSE_BLEND }
    }
}

/// The original's PID controller on speed.
#[derive(Debug, Clone, Copy, Default)]
struct Pid {
    integrator: f32,
    last_error: f32,
}

impl Pid {
    fn update(&mut self, target: f32, current: f32, dt: f32) -> f32 {
        let [p, i, d] = PID_GAINS;
        let error = target - current;
        self.integrator += error * dt;
        let diff = (error - self.last_error) / dt;
        self.last_error = error;
        error * p + self.integrator * i + diff * d
    }
    fn reset(&mut self) {
        *self = Pid::default();
    }
}

/// The network's own pose state (fed back every frame; post-processing never touches it).
#[derive(Debug, Clone, Copy)]
struct NetPose {
    positions: [Vec3; JOINTS],
    forwards: [Vec3; JOINTS],
    ups: [Vec3; JOINTS],
    velocities: [Vec3; JOINTS],
}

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
    /// [`Character::coast`] before any network output was applied.
    #[error("no prediction to coast on (the network has not run yet)")]
    NoPrediction,
}

/// A frame that was applied.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    /// Frames stepped since the last reset, this one included.
    pub frame: u64,
    /// Wall time of this frame's network evaluation (ms; a crowd's share per dog).
    pub network_ms: f32,
    /// Wall time of this frame's post-processing (ms).
    pub postprocess_ms: f32,
}

/// One dog driven by a MANN or a PFNN (whose gait phase is part of its state).
#[derive(Clone)]
pub struct Character {
    /// Shared: a crowd holds one copy of the weights.
    model: Arc<Mann>,
    scratch: Scratch,
    options: CharacterOptions,
    rig: Rig,
    parents: [Option<usize>; JOINTS],
    /// The input row of the one-dog [`Character::step`] (the model's row length).
    input: Vec<f32>,
    output: Vec<f32>,
    /// Gating weights of the last applied frame.
    gating: Vec<f32>,
    /// [`Character::step`]'s evaluation target, copied to `gating` when applied.
    gating_eval: Vec<f32>,
    /// Why the last `prepare` failed, until `apply` completes that frame.
    pending: Option<StepRejected>,
    /// A PFNN's gait phase in [0, 1) (input of the next frame); 0 for a MANN.
    phase: f32,
    points: Box<[TrajectoryPoint; POINTS]>,
    target_direction: Vec3,
    target_velocity: Vec3,
    /// The heading to keep while there is no turn input (captured when turning stops).
    held_heading: Option<Vec3>,
    trajectory_correction: f32,
    pid: Pid,
    net: NetPose,
    net_prev_positions: [Vec3; JOINTS],
    locks: [PawLock; 4],
    positions: [Vec3; JOINTS],
    rotations: [Quat; JOINTS],
    matrices: [Mat4; JOINTS],
    /// `matrices` at the end of the last `reset`.
    standing: [Mat4; JOINTS],
    last_network_ms: f32,
    last_postprocess_ms: f32,
    frame: u64,
    rejected_frames: u64,
    /// The ground the pose is adapted to after the network (`None`: the flat
    /// plane y = 0). Shared, so a crowd holds one copy.
    terrain: Option<Arc<Terrain>>,
    /// The last applied prediction (and a PFNN's phase increment), which a
    /// frame without the network ([`Character::coast`]) extrapolates.
    last_prediction: Option<Box<OutputFeatures>>,
    last_phase_step: f32,
    /// The terrain adaptation's filtered ground samples.
    ground: GroundState,
}

impl std::fmt::Debug for Character {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Character")
            .field("experts", &self.model.config().experts)
            .field("root", &self.root_position())
            .field("frame", &self.frame)
            .finish_non_exhaustive()
    }
}

fn lerp(a: f32, b: f32, t: f32) -> f32 {
    a + (b - a) * t.clamp(0.0, 1.0)
}

fn lerp3(a: Vec3, b: Vec3, t: f32) -> Vec3 {
    a.lerp(b, t.clamp(0.0, 1.0))
}

fn horizontal(v: Vec3) -> Vec3 {
    Vec3::new(v.x, 0.0, v.z)
}

/// Rotates a world vector about +Y so that a facing turns `deg` degrees to
/// the right (the dog's right is forward × up; see `RootFrame`).
fn turn_right(v: Vec3, deg: f32) -> Vec3 {
    Quat::from_rotation_y(-deg.to_radians()) * v
}

impl Character {
    /// Wraps a network that follows the `mann-2018` schema (480 inputs, 363
    /// outputs, the 27 MANN joints; a PFNN has the phase as one more input
    /// and its increment as one more output); any other model is an error
    /// naming the mismatch. The network is shared, never copied: pass an `Arc<Mann>`
    /// to give many characters one set of weights (a `Mann` is wrapped).
    pub fn new(model: impl Into<Arc<Mann>>, options: CharacterOptions) -> Result<Character, ControllerError> {
        let model = model.into();
        check_model(&model)?;
        let (i, o, k) = row_sizes(&model);
        let mut c = Character {
            scratch: model.scratch(),
            model,
            options,
            rig: Rig::mann(),
            parents: [None; JOINTS],
            input: vec![0.0; i],
            output: vec![0.0; o],
            gating: vec![1.0 / k as f32; k],
            gating_eval: vec![1.0 / k as f32; k],
            pending: None,
            phase: 0.0,
            points: Box::new([TrajectoryPoint::standing(Vec3::ZERO, Vec3::Z); POINTS]),
            target_direction: Vec3::Z,
            target_velocity: Vec3::ZERO,
            held_heading: None,
            trajectory_correction: 1.0,
            pid: Pid::default(),
            net: NetPose {
                positions: [Vec3::ZERO; JOINTS],
                forwards: [Vec3::Z; JOINTS],
                ups: [Vec3::Y; JOINTS],
                velocities: [Vec3::ZERO; JOINTS],
            },
            net_prev_positions: [Vec3::ZERO; JOINTS],
            locks: [PawLock::default(); 4],
            positions: [Vec3::ZERO; JOINTS],
            rotations: [Quat::IDENTITY; JOINTS],
            matrices: [Mat4::IDENTITY; JOINTS],
            standing: [Mat4::IDENTITY; JOINTS],
            last_network_ms: 0.0,
            last_postprocess_ms: 0.0,
            frame: 0,
            rejected_frames: 0,
            terrain: None,
            ground: GroundState::default(),
            last_prediction: None,
            last_phase_step: 0.0,
        };
        c.parents = c.rig.parents;
        c.reset();
        Ok(c)
    }

    /// Loads a project model file or an original AI4Animation parameter folder.
    pub fn load(path: &Path, options: CharacterOptions) -> Result<Character, ControllerError> {
        if !path.exists() {
            return Err(ControllerError::MissingModel { path: path.to_path_buf() });
        }
        let params = mann_core::io::load_model(path)?;
        let model = Mann::new(&params, Precision::F32).map_err(|e| e.at(path))?;
        Character::new(model, options).map_err(|e| match e {
            ControllerError::Schema(m) => ControllerError::Schema(format!("{}: {m}", path.display())),
            other => other,
        })
    }

    /// The dog standing idle at the origin, facing +z: the network starts
    /// from its training set's mean pose and settles for a moment with idle input.
    pub fn reset(&mut self) {
        let start = TrajectoryPoint::standing(Vec3::ZERO, Vec3::Z);
        self.points.fill(start);
        self.target_direction = Vec3::Z;
        self.target_velocity = Vec3::ZERO;
        self.held_heading = None;
        self.trajectory_correction = 1.0;
        self.pid.reset();
        self.locks = [PawLock::default(); 4];
        // Settle and take the standing pose on flat ground, whatever the
        // terrain: the standing pose binds skinned characters.
        let terrain = self.terrain.take();
        // The mean output pose is in the root frame of its frame: here the origin.
        let mean = self.model.output_mean();
        let root = start.root();
        let mut y = features::decode_output(&mean[..OUTPUT_DIM]).unwrap_or_default();
        for j in 0..JOINTS {
            let p = &mut y.joints[j];
            p.velocity = Vec3::ZERO;
            let w = features::joint_from_local(&root, p);
            self.net.positions[j] = w.position;
            self.net.forwards[j] = w.forward.try_normalize().unwrap_or(Vec3::Z);
            self.net.ups[j] = w.up.try_normalize().unwrap_or(Vec3::Y);
            self.net.velocities[j] = Vec3::ZERO;
        }
        self.net_prev_positions = self.net.positions;
        let k = self.gating.len() as f32;
        self.gating.fill(1.0 / k);
        // The warm-up advances a PFNN's phase from 0 along with its pose;
        // its last frame is the prediction a first coast carries on.
        self.phase = 0.0;
        self.last_prediction = None;
        for _ in 0..WARMUP_FRAMES {
            // A rejected warm-up frame keeps the mean pose; `rejected_frames` is cleared below.
            let _ = self.step(&ControlSignal::IDLE);
        }
        self.recentre();
        // Paws of the settled idle pose stand on the ground: their mean height is the ground level.
        let paws = motion::skeleton::mann::PAWS;
        let ground = paws.iter().map(|&p| self.net.positions[p].y).sum::<f32>() / paws.len() as f32;
        self.options.post.ground_m = if ground.is_finite() { ground.clamp(0.0, 0.08) } else { 0.0 };
        self.locks = [PawLock::default(); 4];
        self.postprocess();
        self.standing = self.matrices;
        self.terrain = terrain;
        self.ground.reset();
        if self.terrain.is_some() {
            self.locks = [PawLock::default(); 4];
            self.postprocess();
        }
        self.frame = 0;
        self.rejected_frames = 0;
    }

    /// Moves and turns everything so that the root is at the origin facing +z.
    fn recentre(&mut self) {
        let root = self.points[ROOT_POINT].root();
        let to_local = |p: Vec3| {
            let l = root.point_to_local(p);
            // `RootFrame` local is x right (−x world for +z facing): back to world axes.
            Vec3::new(-l.x, l.y, l.z)
        };
        let vec_local = |v: Vec3| {
            let l = root.vector_to_local(v);
            Vec3::new(-l.x, l.y, l.z)
        };
        for p in self.points.iter_mut() {
            p.position = to_local(p.position);
            p.direction = vec_local(p.direction);
            p.velocity = vec_local(p.velocity);
        }
        self.target_direction = vec_local(self.target_direction);
        self.held_heading = self.held_heading.map(vec_local);
        self.target_velocity = vec_local(self.target_velocity);
        for j in 0..JOINTS {
            self.net.positions[j] = to_local(self.net.positions[j]);
            self.net.forwards[j] = vec_local(self.net.forwards[j]);
            self.net.ups[j] = vec_local(self.net.ups[j]);
            self.net.velocities[j] = vec_local(self.net.velocities[j]);
            self.net_prev_positions[j] = to_local(self.net_prev_positions[j]);
        }
    }

    /// Exactly one 60 Hz frame: [`prepare`](Self::prepare), evaluate this
    /// character's network, [`apply`](Self::apply). Allocates nothing. A
    /// frame whose output is unusable is reported (and counted in
    /// [`rejected_frames`](Self::rejected_frames)); the dog then keeps its
    /// previous trajectory and pose.
    pub fn step(&mut self, control: &ControlSignal) -> Result<StepReport, StepRejected> {
        let mut input = std::mem::take(&mut self.input);
        let prepared = self.prepare(control, &mut input);
        self.input = input;
        if prepared.is_err() {
            return self.apply(&[], &[]);
        }
        let started = Instant::now();
        let evaluated = self.model.evaluate(&self.input, &mut self.output, &mut self.gating_eval, &mut self.scratch);
        self.last_network_ms = started.elapsed().as_secs_f32() * 1000.0;
        if let Err(e) = evaluated {
            self.pending = None;
            return self.finish(Err(StepRejected::Evaluate(e)));
        }
        let (output, gating) = (std::mem::take(&mut self.output), std::mem::take(&mut self.gating_eval));
        let applied = self.apply(&output, &gating);
        (self.output, self.gating_eval) = (output, gating);
        applied
    }

    /// The first half of a frame: the control signal becomes the future
    /// trajectory and action weights, and the network input is encoded into
    /// `row` ([`input_len`](Self::input_len) values, e.g. one row of a
    /// crowd's batch). Allocates nothing. Follow with exactly one
    /// [`apply`](Self::apply) (or [`skip_network`](Self::skip_network)); if
    /// this fails, `row` is zeroed (harmless to evaluate) and the `apply`
    /// that completes the frame reports the failure.
    pub fn prepare(&mut self, control: &ControlSignal, row: &mut [f32]) -> Result<(), StepRejected> {
        self.predict_trajectory(control);
        let current_root = self.points[ROOT_POINT].root();
        let previous_root = self.points[ROOT_POINT - 1].root();
        let input = self.network_input(&current_root, &previous_root);
        // (`step` lends its own row here, so the length comes from the model.)
        let encoded = if row.len() == self.model.row_inputs() {
            if self.model.kind() == ModelKind::Pfnn {
                // The PFNN's phase follows the features, raw.
                row[INPUT_DIM] = self.phase;
            }
            features::encode_input(&input, &mut row[..INPUT_DIM]).map_err(|_| StepRejected::Encode)
        } else {
            Err(StepRejected::Encode)
        };
        if encoded.is_err() {
            row.fill(0.0);
        }
        self.pending = encoded.clone().err();
        encoded
    }

    /// The second half of a frame: the network's `output` row
    /// ([`output_len`](Self::output_len) values) and `gating` weights
    /// ([`experts`](Self::experts) values) for the input the last
    /// [`prepare`](Self::prepare) wrote move the root, the trajectory and the
    /// network's pose; then post-processing. Allocates nothing. An output
    /// that cannot be used (or a failed `prepare`) completes the frame
    /// without it and is returned as the error.
    pub fn apply(&mut self, output: &[f32], gating: &[f32]) -> Result<StepReport, StepRejected> {
        let outcome = match self.pending.take() {
            Some(failed) => Err(failed),
            None => self.animate(output, gating),
        };
        self.finish(outcome)
    }

    /// Completes a prepared frame without a network output (e.g. the
    /// crowd's evaluation failed): as a rejected [`apply`](Self::apply).
    pub fn skip_network(&mut self, reason: StepRejected) -> StepRejected {
        self.pending = None;
        match self.finish(Err(reason)) {
            Err(reason) => reason,
            Ok(_) => unreachable!("finish keeps the outcome"),
        }
    }

    /// Post-processing and the frame count, whatever the network did.
    fn finish(&mut self, outcome: Result<(), StepRejected>) -> Result<StepReport, StepRejected> {
        self.postprocess();
        self.frame += 1;
        if let Err(e) = &outcome {
            if self.rejected_frames == 0 {
                tracing::warn!("frame {} rejected ({e}); keeping the previous state", self.frame);
            }
            self.rejected_frames += 1;
        }
        outcome.map(|()| StepReport {
            frame: self.frame,
            network_ms: self.last_network_ms,
            postprocess_ms: self.last_postprocess_ms,
        })
    }

    /// Bytes one character of `model` holds: its own struct plus its heap
    /// (trajectory, rows, the one-dog scratch, the last prediction that
    /// coasting carries on); the network is shared and
    /// not counted. An upper estimate (the scratch rounded up to whole chunks).
    pub fn bytes_for(model: &Mann) -> usize {
        let c = model.config();
        let pad = |v: usize| v.div_ceil(16) * 16 + 16;
        let rows = model.row_inputs() + c.outputs + 2 * c.experts;
        let scratch = pad(c.inputs)
            + 2 * pad(c.hidden)
            + c.experts * pad(c.hidden.max(c.outputs))
            + pad(c.gating_inputs())
            + 2 * pad(c.gating_hidden)
            + pad(c.experts);
        std::mem::size_of::<Character>()
            + std::mem::size_of::<[TrajectoryPoint; POINTS]>()
            + std::mem::size_of::<OutputFeatures>()
            + (rows + scratch) * 4
    }

    /// The network time a crowd attributes to this dog's last frame.
    pub(crate) fn set_last_network_ms(&mut self, ms: f32) {
        self.last_network_ms = ms;
    }

    /// Values of the network's input row (the model's
    /// [`row_inputs`](Mann::row_inputs): 480 for a `mann-2018` MANN, 481
    /// for a PFNN, whose phase comes last).
    pub fn input_len(&self) -> usize {
        self.model.row_inputs()
    }
    /// Values of the network's output row (the model's; 363 for a
    /// `mann-2018` MANN, 364 for a PFNN, whose phase increment comes last).
    pub fn output_len(&self) -> usize {
        self.model.config().outputs
    }
    /// Number of experts K (gating weights per frame; a PFNN's 4 control points).
    pub fn experts(&self) -> usize {
        self.gating.len()
    }
    /// MANN or PFNN.
    pub fn kind(&self) -> ModelKind {
        self.model.kind()
    }
    /// A PFNN's gait phase in [0, 1), the input of the next frame (`None` for a MANN).
    pub fn phase(&self) -> Option<f32> {
        (self.model.kind() == ModelKind::Pfnn).then_some(self.phase)
    }

    /// Replaces the network (e.g. a newly trained model) from the next
    /// frame on; the dog keeps its place, trajectory and pose, which the new
    /// network continues from. A model that does not fit is an error and
    /// the old one stays.
    pub fn set_model(&mut self, model: impl Into<Arc<Mann>>) -> Result<(), ControllerError> {
        let model = model.into();
        check_model(&model)?;
        let (i, o, k) = row_sizes(&model);
        if k != self.gating.len() {
            self.gating = vec![1.0 / k as f32; k];
        }
        self.gating_eval = self.gating.clone();
        self.input = vec![0.0; i];
        self.output = vec![0.0; o];
        self.scratch = model.scratch();
        if model.kind() != self.model.kind() {
            // The pose carries over, a phase cannot: a new PFNN starts its cycle at 0.
            self.phase = 0.0;
        }
        self.model = model;
        self.pending = None;
        Ok(())
    }

    /// Teleports the dog: root at `position` (its height ignored: the
    /// ground decides) facing `facing` (horizontal), trajectory and the
    /// network's pose moved along; held paws let go.
    pub fn place(&mut self, position: Vec3, facing: Vec3) {
        let facing = horizontal(facing).try_normalize().unwrap_or(Vec3::Z);
        let root = self.points[ROOT_POINT];
        let turn = Quat::from_rotation_arc(horizontal(root.direction).try_normalize().unwrap_or(Vec3::Z), facing);
        let pivot = horizontal(root.position);
        let target = horizontal(position);
        let point = |p: Vec3| turn * (p - pivot) + target;
        for p in self.points.iter_mut() {
            p.position = point(p.position);
            p.direction = turn * p.direction;
            p.velocity = turn * p.velocity;
        }
        self.target_direction = turn * self.target_direction;
        self.held_heading = self.held_heading.map(|h| turn * h);
        self.target_velocity = turn * self.target_velocity;
        for j in 0..JOINTS {
            self.net.positions[j] = point(self.net.positions[j]);
            self.net.forwards[j] = turn * self.net.forwards[j];
            self.net.ups[j] = turn * self.net.ups[j];
            self.net.velocities[j] = turn * self.net.velocities[j];
            self.net_prev_positions[j] = point(self.net_prev_positions[j]);
        }
        self.locks = [PawLock::default(); 4];
        self.ground.reset();
        self.postprocess();
    }

    /// Shifts the dog horizontally by `offset` (a crowd keeping dogs apart
    /// or inside the world): trajectory, network pose, held paws and the
    /// displayed pose move together, so nothing jumps. Allocates nothing.
    pub fn translate(&mut self, offset: Vec3) {
        let d = horizontal(offset);
        if !d.is_finite() || d == Vec3::ZERO {
            return;
        }
        for p in self.points.iter_mut() {
            p.position += d;
        }
        for j in 0..JOINTS {
            self.net.positions[j] += d;
            self.net_prev_positions[j] += d;
            self.positions[j] += d;
            self.matrices[j].w_axis += d.extend(0.0);
        }
        for lock in &mut self.locks {
            lock.translate(Vec2::new(d.x, d.z));
        }
    }

    fn curvature(&self) -> f32 {
        // Summed signed turning angle of the 10-frame polyline, half a turn = 1 (the original's GetCurvature).
        let mut sum = 0.0f32;
        let mut i = SAMPLE_STEP;
        while i + SAMPLE_STEP < POINTS {
            let a = horizontal(self.points[i].position - self.points[i - SAMPLE_STEP].position);
            let b = horizontal(self.points[i + SAMPLE_STEP].position - self.points[i].position);
            if a.length_squared() > 1e-10 && b.length_squared() > 1e-10 {
                sum += a.cross(b).y.atan2(a.dot(b)).to_degrees();
            }
            i += SAMPLE_STEP;
        }
        (sum.abs() / 180.0).clamp(0.0, 1.0)
    }

    /// The original's `PredictTrajectory`: the request becomes targets, and
    /// the future trajectory and its action weights blend toward them.
    fn predict_trajectory(&mut self, control: &ControlSignal) {
        let intent = self.intent(control);
        self.ease_targets(&intent);
        self.blend_future_toward_targets();
        self.blend_future_actions(&intent.styles, intent.gain);
    }

    /// What the dog should do this frame: the desired velocity, turn and
    /// action styles, from the control signal, the current motion and the
    /// speed PID.
    fn intent(&mut self, control: &ControlSignal) -> Intent {
        let current = self.points[ROOT_POINT];
        let speed = current.velocity.length();
        let deflection = if control.move_dir.is_finite() { control.move_dir.length().min(1.0) } else { 0.0 };
        let mut turn = if control.turn.is_finite() { control.turn.clamp(-1.0, 1.0) } else { 0.0 };
        let requested = control.requested_action();
        let moving = deflection > 0.0 || turn != 0.0;
        let mut styles = requested_styles(moving, requested);
        // A jump request steers too (it needs a run-up); sit/stand/lie only decay.
        let steering = moving || requested == Some(Action::Jump);
        let gain = if steering { TARGET_GAIN } else { TARGET_DECAY };

        let curvature = self.curvature();
        let speed_bias = self.speed_bias(control.gait, deflection, turn, &current.actions, speed, curvature);
        let mut local_velocity = desired_local_velocity(control.move_dir, speed_bias, turn, speed);
        if styles[Action::Jump] == 0.0 {
            styles[Action::Move] = styles[Action::Move].max(speed.clamp(0.0, 1.0).powi(2));
            if styles[Action::Move] > 0.0 {
                local_velocity.z = local_velocity.z.max(MIN_FORWARD * styles[Action::Move]);
            }
        } else {
            // A jump runs straight ahead; until it is granted, the dog runs up to it.
            local_velocity = Vec3::new(0.0, 0.0, speed_bias);
            turn = 0.0;
            let jump_now = curvature <= JUMP_MAX_CURVATURE && speed >= JUMP_MIN_SPEED_MPS;
            styles = ActionWeights::default();
            styles[if jump_now { Action::Jump } else { Action::Move }] = 1.0;
        }
        if (styles[Action::Sit] > 0.0 || styles[Action::Stand] > 0.0 || styles[Action::Lie] > 0.0)
            && speed > STATIC_ACTION_MAX_SPEED_MPS
        {
            styles[Action::Sit] = 0.0;
            styles[Action::Stand] = 0.0;
            styles[Action::Lie] = 0.0;
        }
        Intent { local_velocity, turn, styles, gain }
    }

    /// The speed the desired velocity aims for: the current action mix
    /// weighted by each action's speed (the original's `PoolBias`), plus the
    /// PID on the speed error while not turning.
    fn speed_bias(
        &mut self,
        gait: Gait,
        deflection: f32,
        turn: f32,
        actions: &ActionWeights,
        speed: f32,
        curvature: f32,
    ) -> f32 {
        let gait_speed = gait.speed_mps() * if deflection > 0.0 { deflection } else { 1.0 };
        let jump_speed = gait.speed_mps().max(JUMP_RUN_SPEED_MPS);
        let mix_speed = actions[Action::Move] * gait_speed + actions[Action::Jump] * jump_speed;
        let mut speed_bias = mix_speed;
        if turn == 0.0 {
            speed_bias += self.pid.update(lerp(mix_speed, speed, curvature), speed, 1.0 / MANN_FPS);
        } else {
            self.pid.reset();
        }
        speed_bias
    }

    /// Eases the target direction, target velocity and trajectory
    /// correction toward the intent.
    fn ease_targets(&mut self, intent: &Intent) {
        let heading = self.points[ROOT_POINT].direction;
        // Without turn input the heading is held where turning stopped: the
        // original followed the current heading, which lets the network's
        // small yaw bias drift the dog off a straight line.
        let goal_direction = if intent.turn != 0.0 {
            self.held_heading = None;
            turn_right(heading, intent.turn * TURN_DEG)
        } else {
            *self.held_heading.get_or_insert(heading)
        };
        let eased_direction = lerp3(self.target_direction, goal_direction, intent.gain);
        self.target_direction = horizontal(eased_direction).try_normalize().unwrap_or(heading);
        let target_frame = RootFrame { position: Vec3::ZERO, forward: self.target_direction };
        let goal_velocity = target_frame.vector_from_local(intent.local_velocity);
        self.target_velocity = lerp3(self.target_velocity, goal_velocity, intent.gain);
        // |move.normalized| as in Unity, which treats lengths below 1e-5 as zero.
        let moving_intent = if intent.local_velocity.length() > 1e-5 { 1.0 } else { 0.0 };
        let goal_correction = f32::max(moving_intent, intent.turn.abs());
        self.trajectory_correction = lerp(self.trajectory_correction, goal_correction, intent.gain);
    }

    /// Future points: blended toward the targets, more so further ahead.
    fn blend_future_toward_targets(&mut self) {
        let dt = 1.0 / MANN_FPS;
        let mut previous_old = self.points[ROOT_POINT].position;
        let mut previous_new = previous_old;
        for i in ROOT_POINT + 1..POINTS {
            let ahead = future_weight(i);
            let position_blend = future_blend(ahead, BLEND_BIAS_POSITION);
            let direction_blend = future_blend(ahead, BLEND_BIAS_DIRECTION);
            let velocity_blend = future_blend(ahead, BLEND_BIAS_VELOCITY);
            let p = &mut self.points[i];
            let old = p.position;
            // One point per 60 Hz frame (the original used 1/50 here, which
            // stretched the future by 20 % against its 60 Hz training data).
            let step = lerp3(old - previous_old, self.target_velocity * dt, position_blend);
            previous_old = old;
            previous_new += step;
            p.position = previous_new;
            p.direction = horizontal(lerp3(p.direction, self.target_direction, direction_blend))
                .try_normalize()
                .unwrap_or(p.direction);
            p.velocity = lerp3(p.velocity, self.target_velocity, velocity_blend);
        }
    }

    /// Action weights move toward the requested styles, at once at the last
    /// point and by `ACTION_TRANSITION` per frame at the current one; the
    /// desired speeds follow the target speed.
    fn blend_future_actions(&mut self, styles: &ActionWeights, gain: f32) {
        let target_speed = self.target_velocity.length();
        for i in ROOT_POINT..POINTS {
            let rate = ACTION_TRANSITION + (1.0 - ACTION_TRANSITION) * future_weight(i);
            let p = &mut self.points[i];
            for (weight, style) in p.actions.iter_mut().zip(styles.iter()) {
                *weight = lerp(*weight, *style, rate);
            }
            p.actions.normalise();
            p.speed = lerp(p.speed, target_speed, gain);
        }
    }

    /// The original's `Animate`: moves the root, the trajectory and the
    /// network's pose by the network's prediction, if usable.
    fn animate(&mut self, output: &[f32], gating: &[f32]) -> Result<(), StepRejected> {
        let prediction = self.check_output(output, gating)?;
        let phase_step = if self.model.kind() == ModelKind::Pfnn { output[OUTPUT_DIM] } else { 0.0 };
        self.animate_with(&prediction, phase_step);
        match &mut self.last_prediction {
            Some(last) => **last = prediction,
            // Once per character (its first frame); never again per frame.
            None => self.last_prediction = Some(Box::new(prediction)),
        }
        self.last_phase_step = phase_step;
        Ok(())
    }

    /// One frame without the network, for a crowd dog that the animation
    /// budget updates only every few frames: the control signal moves the
    /// trajectory and actions as in [`prepare`](Self::prepare), and the last
    /// prediction stands in for the network's output, its joints carried
    /// on by their predicted velocities (relative to the root) for one more
    /// frame, so the root keeps its speed and turn and the legs keep
    /// swinging. Everything the next real frame reads (trajectory, the
    /// network's pose) is what this frame shows, so no jump appears when
    /// the network takes over again. Post-processing runs as in every frame.
    /// Not a rejected frame. Allocates nothing. Without a prediction yet (a
    /// character that never stepped) the frame keeps the previous pose.
    pub fn coast(&mut self, control: &ControlSignal) -> Result<StepReport, StepRejected> {
        self.predict_trajectory(control);
        self.pending = None;
        let Some(mut prediction) = self.last_prediction.take() else {
            return self.finish(Err(StepRejected::NoPrediction));
        };
        let root_velocity = Vec3::new(prediction.root_update.dx_mps, 0.0, prediction.root_update.dz_mps);
        for joint in prediction.joints.iter_mut() {
            joint.position += (joint.velocity - root_velocity) / MANN_FPS;
        }
        self.animate_with(&prediction, self.last_phase_step);
        self.last_prediction = Some(prediction);
        self.finish(Ok(()))
    }

    /// Whether [`coast`](Self::coast) has a prediction to carry on.
    pub fn can_coast(&self) -> bool {
        self.last_prediction.is_some()
    }

    /// The root, trajectory and network pose moved by one decoded prediction.
    fn animate_with(&mut self, prediction: &OutputFeatures, phase_step: f32) {
        let current_root = self.points[ROOT_POINT].root();
        // Past: shift by one frame.
        self.points.copy_within(1..=ROOT_POINT, 0);
        let root_step = self.move_root(&current_root, &prediction.root_update);
        let next_root = self.points[ROOT_POINT].root();
        self.carry_future(&next_root, root_step);
        self.correct_future(&next_root, &prediction.trajectory);
        self.integrate_pose(&current_root, &prediction.joints);
        if self.model.kind() == ModelKind::Pfnn {
            self.phase = advance_phase(self.phase, phase_step);
        }
    }

    /// The network input: every 10th trajectory point in the current root,
    /// the network's previous pose in the previous root.
    fn network_input(&self, current_root: &RootFrame, previous_root: &RootFrame) -> InputFeatures {
        let mut input = InputFeatures::default();
        let xz = |v: Vec3| Vec2::new(v.x, v.z);
        for (i, sample) in input.trajectory.iter_mut().enumerate() {
            let p = &self.points[i * SAMPLE_STEP];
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
                position: self.net.positions[j],
                forward: self.net.forwards[j],
                up: self.net.ups[j],
                velocity: self.net.velocities[j],
            };
            *local = features::joint_to_local(previous_root, &world);
        }
        input
    }

    /// Checks and decodes the network's output; takes its gating weights.
    fn check_output(&mut self, output: &[f32], gating: &[f32]) -> Result<OutputFeatures, StepRejected> {
        let check = |buffer, expected, found| {
            if expected == found { Ok(()) } else { Err(StepRejected::Evaluate(ShapeError { buffer, expected, found })) }
        };
        check("output", self.model.config().outputs, output.len())?;
        check("gating", self.gating.len(), gating.len())?;
        // A diverging network (e.g. untrained weights) must not poison the state.
        if !output.iter().chain(gating).all(|v| v.is_finite() && v.abs() < MAX_OUTPUT_MAGNITUDE) {
            return Err(StepRejected::Diverged);
        }
        let prediction = features::decode_output(&output[..OUTPUT_DIM]).map_err(|_| StepRejected::Decode)?;
        self.gating.copy_from_slice(gating);
        Ok(prediction)
    }

    /// Moves the current point by the predicted root update, damped while
    /// idle or in a static action.
    fn move_root(&mut self, current_root: &RootFrame, root_update: &RootUpdate) -> RootStep {
        let a = self.points[ROOT_POINT].actions;
        let damping = (1.0 - a[Action::Idle])
            .max(0.0)
            .powf(ROOT_DAMPING_IDLE_EXP)
            .min((1.0 - a[Action::Sit] - a[Action::Stand] - a[Action::Lie]).max(0.0).powf(ROOT_DAMPING_STATIC_EXP));
        let translation = Vec3::new(root_update.dx_mps, 0.0, root_update.dz_mps) * (damping / MANN_FPS);
        let turn_deg = root_update.dyaw_deg_per_s * damping / MANN_FPS;
        let world_step = current_root.vector_from_local(translation);
        let p = &mut self.points[ROOT_POINT];
        p.position = current_root.point_from_local(translation);
        p.direction = turn_right(p.direction, turn_deg).normalize();
        p.velocity = world_step * MANN_FPS;
        RootStep { translation, turn_deg }
    }

    /// Future points are carried along with the root.
    fn carry_future(&mut self, next_root: &RootFrame, root_step: RootStep) {
        let world_step = next_root.vector_from_local(root_step.translation);
        for p in self.points[ROOT_POINT + 1..].iter_mut() {
            p.position += world_step;
            p.direction = turn_right(p.direction, root_step.turn_deg);
            // The original added the root velocity here; turning the velocity with the facing keeps it meaningful.
            p.velocity = turn_right(p.velocity, root_step.turn_deg);
        }
    }

    /// Future points are corrected toward the network's predicted samples
    /// (interpolated between samples; half integrated velocity, half
    /// predicted position), by the trajectory correction.
    fn correct_future(&mut self, next_root: &RootFrame, predicted: &[FutureSample; FUTURE_SAMPLES]) {
        let correction = self.trajectory_correction;
        for i in ROOT_POINT + 1..POINTS {
            let before = i / SAMPLE_STEP;
            let after = i.div_ceil(SAMPLE_STEP).min(TRAJECTORY_SAMPLES - 1);
            let between = (i % SAMPLE_STEP) as f32 / SAMPLE_STEP as f32;
            let (position0, direction0, velocity0) = predicted_in_world(next_root, predicted, before);
            let (position1, direction1, velocity1) = predicted_in_world(next_root, predicted, after);
            let predicted_position = position0.lerp(position1, between);
            let predicted_direction = direction0.lerp(direction1, between).normalize_or_zero();
            let predicted_velocity = velocity0.lerp(velocity1, between);
            let p = &mut self.points[i];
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
    fn integrate_pose(&mut self, current_root: &RootFrame, predicted: &[JointPose; JOINTS]) {
        self.net_prev_positions = self.net.positions;
        let blend = self.options.pose_blend.clamp(0.0, 1.0);
        let n = &mut self.net;
        for (j, local) in predicted.iter().enumerate() {
            let world = features::joint_from_local(current_root, local);
            n.positions[j] = (n.positions[j] + world.velocity / MANN_FPS).lerp(world.position, blend);
            n.forwards[j] = world.forward.try_normalize().unwrap_or(n.forwards[j]);
            n.ups[j] = world.up.try_normalize().unwrap_or(n.ups[j]);
            n.velocities[j] = world.velocity;
        }
    }

    fn postprocess(&mut self) {
        let started = Instant::now();
        let n = &self.net;
        for j in 0..JOINTS {
            self.rotations[j] = bones::rotation_from_axes(n.forwards[j], n.ups[j]);
        }
        if self.options.fixed_bone_lengths {
            bones::fix_bone_lengths(&self.rig, &n.positions, &self.rotations, &mut self.positions);
        } else {
            self.positions = n.positions;
        }
        bones::aim_rotations(&self.rig, &self.positions, &mut self.rotations);
        if let Some(t) = self.terrain.as_deref() {
            let root = &self.points[ROOT_POINT];
            ground::adapt(&mut self.ground, t, root.direction, root.velocity, &mut self.positions, &mut self.rotations);
        }
        post::lock_paws(
            &self.options.post,
            &mut self.locks,
            &self.net.positions,
            &self.net_prev_positions,
            self.options.ik,
            &Surface::new(self.terrain.as_deref()),
            &mut self.positions,
            &mut self.rotations,
        );
        for j in 0..JOINTS {
            self.matrices[j] = Mat4::from_rotation_translation(self.rotations[j], self.positions[j]);
        }
        self.last_postprocess_ms = started.elapsed().as_secs_f32() * 1000.0;
    }

    /// Sets the ground the displayed pose stands on (`None`: flat ground at
    /// y = 0), from the next step on. The network's own state never sees
    /// it: the pose is adapted after the network (body height, pitch and
    /// roll from the ground under the legs, paws placed on it by leg IK;
    /// see docs/controller.md).
    pub fn set_terrain(&mut self, terrain: Option<Arc<Terrain>>) {
        self.terrain = terrain;
        // Held paws keep their place (x, z); their height comes from the new ground next step.
        self.ground.reset();
    }
    /// Height of the ground under the dog's body (m; the adapted pose's
    /// filtered ground plane under its middle, 0 on flat ground): where a
    /// camera following the dog looks.
    pub fn ground_height_m(&self) -> f32 {
        if self.terrain.is_some() { self.ground.centre_m } else { 0.0 }
    }
    /// The ground the displayed pose stands on, if not flat.
    pub fn terrain(&self) -> Option<&Arc<Terrain>> {
        self.terrain.as_ref()
    }

    pub fn options(&self) -> &CharacterOptions {
        &self.options
    }
    pub fn options_mut(&mut self) -> &mut CharacterOptions {
        &mut self.options
    }
    /// The shared network.
    pub fn model(&self) -> &Arc<Mann> {
        &self.model
    }
    /// The 27 joints in network order.
    pub fn joint_names(&self) -> &'static [&'static str] {
        &MANN_JOINTS
    }
    /// World positions (metres, y up) after post-processing.
    pub fn joint_positions(&self) -> &[Vec3] {
        &self.positions
    }
    /// World transforms for skinning: rotation from the predicted axes (aimed
    /// along the displayed bones), translation the displayed joint position.
    pub fn joint_world_matrices(&self) -> &[Mat4] {
        &self.matrices
    }
    /// [`joint_world_matrices`](Self::joint_world_matrices) right after the
    /// last [`reset`](Self::reset): standing idle at the origin, facing +z.
    /// A glTF character is bound to the controller's joints through this
    /// posture, which its bind pose shows, since its joint frames need not
    /// follow the motion crate's convention.
    pub fn standing_world_matrices(&self) -> &[Mat4] {
        &self.standing
    }
    /// World rotations of the joints (as in `joint_world_matrices`).
    pub fn joint_rotations(&self) -> &[Quat] {
        &self.rotations
    }
    /// The network's own joint positions (before post-processing).
    pub fn network_joint_positions(&self) -> &[Vec3] {
        &self.net.positions
    }
    pub fn parents(&self) -> &[Option<usize>] {
        &self.parents
    }
    pub fn root_position(&self) -> Vec3 {
        self.points[ROOT_POINT].position
    }
    /// Heading in radians, positive to the right of +z (as the features' yaw).
    pub fn root_yaw_rad(&self) -> f32 {
        let d = self.points[ROOT_POINT].direction;
        // Right of +z is −x in this right-handed world.
        (-d.x).atan2(d.z)
    }
    pub fn root_direction(&self) -> Vec3 {
        self.points[ROOT_POINT].direction
    }
    pub fn speed_mps(&self) -> f32 {
        self.points[ROOT_POINT].velocity.length()
    }
    pub fn trajectory(&self) -> TrajectoryView<'_> {
        TrajectoryView::new(&self.points)
    }
    pub fn target_direction(&self) -> Vec3 {
        self.target_direction
    }
    pub fn target_velocity(&self) -> Vec3 {
        self.target_velocity
    }
    /// Action weights of the current trajectory point (idle, move, jump, sit, stand, lie).
    pub fn action_weights(&self) -> ActionWeights {
        self.points[ROOT_POINT].actions
    }
    /// The K expert blending weights of the last evaluation.
    pub fn gating_weights(&self) -> &[f32] {
        &self.gating
    }
    /// Paw contacts: LeftHandSite, RightHandSite, LeftFootSite, RightFootSite.
    pub fn contacts(&self) -> [bool; 4] {
        self.locks.map(|l| l.contact())
    }
    /// Wall time of the last network evaluation (the original's "ms for NN").
    pub fn last_network_ms(&self) -> f32 {
        self.last_network_ms
    }
    /// Wall time of the last post-processing (rotations, bone lengths,
    /// terrain adaptation, paw locking), milliseconds.
    pub fn last_postprocess_ms(&self) -> f32 {
        self.last_postprocess_ms
    }
    /// Frames stepped since the last reset.
    pub fn frame(&self) -> u64 {
        self.frame
    }
    /// Frames that were rejected ([`StepRejected`]: mostly network output
    /// that was not finite or out of range) since the last reset (0 for a
    /// sound model).
    pub fn rejected_frames(&self) -> u64 {
        self.rejected_frames
    }
}

/// What the dog should do in one frame, before easing.
struct Intent {
    /// Desired velocity in the dog's frame (x right, z forward), m/s.
    local_velocity: Vec3,
    /// Turn input in [−1, 1] (0 while a jump runs straight).
    turn: f32,
    /// The action weights the future blends toward (one-hot per request).
    styles: ActionWeights,
    /// How fast the targets follow: `TARGET_GAIN` while steering, else `TARGET_DECAY`.
    gain: f32,
}

/// The root's motion in one frame, in the current root's frame.
#[derive(Debug, Clone, Copy)]
struct RootStep {
    translation: Vec3,
    /// Positive turns right.
    turn_deg: f32,
}

/// The request as one-hot action styles (several may be on, as with the
/// original's keys); idle only when nothing is asked.
fn requested_styles(moving: bool, requested: Option<Action>) -> ActionWeights {
    let mut styles = ActionWeights::default();
    styles[Action::Move] = if moving { 1.0 } else { 0.0 };
    if let Some(a) = requested {
        styles[a.index()] = 1.0;
    }
    if !moving && requested.is_none() {
        styles[Action::Idle] = 1.0;
    }
    styles
}

/// Desired velocity in the dog's frame (x right, z forward): the stick
/// direction at the speed bias; turning without moving walks a tight
/// circle, sideways requests bend forward with speed.
fn desired_local_velocity(move_dir: Vec2, speed_bias: f32, turn: f32, speed: f32) -> Vec3 {
    let direction = if move_dir.is_finite() { Vec3::new(move_dir.x, 0.0, move_dir.y) } else { Vec3::ZERO };
    let velocity = speed_bias * direction.normalize_or_zero();
    if velocity.length_squared() == 0.0 && turn != 0.0 {
        TURN_IN_PLACE_SPEED_MPS * Vec3::Z
    } else if velocity.z == 0.0 && turn != 0.0 {
        speed_bias * Vec3::new(velocity.x, 0.0, 1.0).normalize()
    } else {
        lerp3(velocity, speed_bias * Vec3::Z, speed / FORWARD_BLEND_SPEED_MPS)
    }
}

/// How far ahead trajectory point `i` is: 0 at the current point, 1 at the last.
fn future_weight(i: usize) -> f32 {
    (i - ROOT_POINT) as f32 / FUTURE_POINTS as f32
}

/// Blend toward the targets at future weight `ahead`: 1 − (1 − ahead)^bias.
fn future_blend(ahead: f32, bias: f32) -> f32 {
    1.0 - (1.0 - ahead).powf(bias)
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

/// Input row, output row and gating lengths of a model's frame.
fn row_sizes(model: &Mann) -> (usize, usize, usize) {
    let c = model.config();
    (model.row_inputs(), c.outputs, c.experts)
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
