//! What a character shows: its network, pose, root, trajectory, contacts
//! and timings, read-only (and its options, to tune).

use std::sync::Arc;

use glam::{Mat4, Quat, Vec3};
use mann_core::{Mann, ModelKind};
use motion::{ActionWeights, MANN_JOINTS};
use terrain::Terrain;

use super::Character;
use crate::settings::CharacterOptions;
use crate::trajectory::{ROOT_POINT, TrajectoryView};

impl Character {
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

    /// Whether [`coast`](Self::coast) has a prediction to carry on.
    pub fn can_coast(&self) -> bool {
        self.last_prediction.is_some()
    }

    /// Height of the ground under the dog's body (m; the adapted pose's
    /// filtered ground plane under its middle, 0 on flat ground): where a
    /// camera following the dog looks.
    pub fn ground_height_m(&self) -> f32 {
        if self.terrain.is_some() { self.display.ground.centre_m } else { 0.0 }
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
        &self.display.positions
    }
    /// World transforms for skinning: rotation from the predicted axes (aimed
    /// along the displayed bones), translation the displayed joint position.
    pub fn joint_world_matrices(&self) -> &[Mat4] {
        &self.display.matrices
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
        &self.display.rotations
    }
    /// The network's own joint positions (before post-processing).
    pub fn network_joint_positions(&self) -> &[Vec3] {
        &self.net.positions
    }
    pub fn parents(&self) -> &[Option<usize>] {
        &self.rig.parents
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
        self.targets.direction
    }
    pub fn target_velocity(&self) -> Vec3 {
        self.targets.velocity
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
        self.display.locks.map(|l| l.contact())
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
    /// Frames that were rejected ([`StepRejected`](crate::StepRejected): mostly network output
    /// that was not finite or out of range) since the last reset (0 for a
    /// sound model).
    pub fn rejected_frames(&self) -> u64 {
        self.rejected_frames
    }
}
