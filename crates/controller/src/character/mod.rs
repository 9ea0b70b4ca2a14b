//! The character loop, one 60 Hz frame per [`Character::step`], in three
//! steps: [`prepare`](Character::prepare) (control → future trajectory and
//! action weights, `intent`; → `mann-2018` input row, `network`), the
//! network, and [`apply`](Character::apply) (output row → root, trajectory
//! and network pose, `integrate`; → post-processing, `post`). Follows the
//! original AI4Animation MANN demo (`BioAnimation_Wolf`); every constant is
//! listed with its source in `docs/controller.md`. What a character shows
//! (pose, root, trajectory, timings) is read through the accessors in `view`.

use std::path::Path;
use std::sync::Arc;
use web_time::Instant;

use glam::{Mat4, Quat, Vec3};
use mann_core::{Mann, ModelKind, Precision, Scratch};
use motion::MANN_FPS;
use motion::features::OutputFeatures;
use terrain::Terrain;

use crate::ControllerError;
use crate::bones::{JOINTS, Rig};
use crate::constants::WARMUP_FRAMES;
use crate::input::ControlSignal;
use crate::integrate;
use crate::intent::Targets;
use crate::network::{self, NetPose, StepRejected, check_model, row_sizes};
use crate::post::DisplayPose;
use crate::settings::CharacterOptions;
use crate::trajectory::{POINTS, ROOT_POINT, TrajectoryPoint, horizontal};

mod view;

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
    targets: Targets,
    net: NetPose,
    display: DisplayPose,
    /// `display.matrices` at the end of the last `reset`.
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
            input: vec![0.0; i],
            output: vec![0.0; o],
            gating: vec![1.0 / k as f32; k],
            gating_eval: vec![1.0 / k as f32; k],
            pending: None,
            phase: 0.0,
            points: Box::new([TrajectoryPoint::standing(Vec3::ZERO, Vec3::Z); POINTS]),
            targets: Targets::default(),
            net: NetPose::ORIGIN,
            display: DisplayPose::origin(),
            standing: [Mat4::IDENTITY; JOINTS],
            last_network_ms: 0.0,
            last_postprocess_ms: 0.0,
            frame: 0,
            rejected_frames: 0,
            terrain: None,
            last_prediction: None,
            last_phase_step: 0.0,
        };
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
        self.targets = Targets::default();
        self.display.release_paws();
        // Settle and take the standing pose on flat ground, whatever the
        // terrain: the standing pose binds skinned characters.
        let terrain = self.terrain.take();
        // The mean output pose is in the root frame of its frame: here the origin.
        self.net = NetPose::mean(&self.model, &start.root());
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
        self.display.release_paws();
        self.postprocess();
        self.standing = self.display.matrices;
        self.terrain = terrain;
        self.display.ground.reset();
        if self.terrain.is_some() {
            self.display.release_paws();
            self.postprocess();
        }
        self.frame = 0;
        self.rejected_frames = 0;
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
        self.targets.predict(&mut self.points, control);
        let current_root = self.points[ROOT_POINT].root();
        let previous_root = self.points[ROOT_POINT - 1].root();
        let input = network::input_features(&self.points, &self.net, &current_root, &previous_root);
        // (`step` lends its own row here, so the length comes from the model.)
        let encoded = network::encode_row(&self.model, self.phase, &input, row);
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
        self.targets.predict(&mut self.points, control);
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

    /// The original's `Animate`: moves the root, the trajectory and the
    /// network's pose by the network's prediction, if usable.
    fn animate(&mut self, output: &[f32], gating: &[f32]) -> Result<(), StepRejected> {
        let prediction = network::decode_output(&self.model, self.gating.len(), output, gating)?;
        self.gating.copy_from_slice(gating);
        let phase_step = network::phase_step(&self.model, output);
        self.animate_with(&prediction, phase_step);
        match &mut self.last_prediction {
            Some(last) => **last = prediction,
            // Once per character (its first frame); never again per frame.
            None => self.last_prediction = Some(Box::new(prediction)),
        }
        self.last_phase_step = phase_step;
        Ok(())
    }

    /// The root, trajectory and network pose moved by one decoded prediction.
    fn animate_with(&mut self, prediction: &OutputFeatures, phase_step: f32) {
        let (correction, blend) = (self.targets.correction, self.options.pose_blend);
        integrate::advance(&mut self.points, &mut self.net, correction, blend, prediction);
        if self.model.kind() == ModelKind::Pfnn {
            self.phase = network::advance_phase(self.phase, phase_step);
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

    /// The display pose from the network's, timed.
    fn postprocess(&mut self) {
        let started = Instant::now();
        let root = &self.points[ROOT_POINT];
        let terrain = self.terrain.as_deref();
        self.display.update(&self.rig, &self.options, &self.net, terrain, root.direction, root.velocity);
        self.last_postprocess_ms = started.elapsed().as_secs_f32() * 1000.0;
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

    /// Sets the ground the displayed pose stands on (`None`: flat ground at
    /// y = 0), from the next step on. The network's own state never sees
    /// it: the pose is adapted after the network (body height, pitch and
    /// roll from the ground under the legs, paws placed on it by leg IK;
    /// see docs/controller.md).
    pub fn set_terrain(&mut self, terrain: Option<Arc<Terrain>>) {
        self.terrain = terrain;
        // Held paws keep their place (x, z); their height comes from the new ground next step.
        self.display.ground.reset();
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
        self.move_rigidly(|p| turn * (p - pivot) + target, |v| turn * v);
        self.display.release_paws();
        self.display.ground.reset();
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
            self.net.previous_positions[j] += d;
        }
        self.display.translate(d);
    }

    /// Moves and turns everything so that the root is at the origin facing +z.
    fn recentre(&mut self) {
        let root = self.points[ROOT_POINT].root();
        // `RootFrame` local is x right (−x world for +z facing): back to world axes.
        let to_local = |p: Vec3| mirror_x(root.point_to_local(p));
        let vec_local = |v: Vec3| mirror_x(root.vector_to_local(v));
        self.move_rigidly(to_local, vec_local);
    }

    /// The trajectory, the targets and the network's pose moved by `point`
    /// (positions) and `vector` (directions, velocities, axes).
    fn move_rigidly(&mut self, point: impl Fn(Vec3) -> Vec3, vector: impl Fn(Vec3) -> Vec3) {
        for p in self.points.iter_mut() {
            p.position = point(p.position);
            p.direction = vector(p.direction);
            p.velocity = vector(p.velocity);
        }
        self.targets.map_vectors(&vector);
        self.net.map(point, vector);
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
}

/// A root-local vector (x right) in world axes (x left of a +z facing).
fn mirror_x(l: Vec3) -> Vec3 {
    Vec3::new(-l.x, l.y, l.z)
}
