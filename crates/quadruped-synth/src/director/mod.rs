//! The director and the simulated dog: a handler's plan of activities (idle,
//! move, sit, lie, rear up, jump) with durations chosen to reach a mode mix,
//! and a per-frame simulation of root motion, gait phase, paw stepping,
//! posture blends and secondary motion, solved onto the MANN skeleton.
//!
//! * [`plan`]: which activity comes next and for how long, and the jumps;
//! * [`paws`]: root motion, gait phase, planted and swinging paws;
//! * [`pose`]: the body of a frame (torso, gaze, legs' poles, tail) with its
//!   footfall-coupled and secondary motion;
//! * [`state`]: the activity, jump and paw states those three share.
//!
//! The director is internal: [`Take::generate`](crate::Take::generate)
//! drives one frame by frame.

use glam::{Quat, Vec3};
use motion::{Action, ActionWeights, MANN_FPS, Skeleton};
use tracing::trace;

use crate::body::{BodyPose, PoseSolver, SolvedPose};
use crate::gait::{Gait, GaitPattern};
use crate::posture::{self, PAW_HEIGHT_M, Posture};
use crate::rng::{Rng, SmoothNoise};

mod paws;
mod plan;
mod pose;
mod state;

use pose::Spring;
use state::{Activity, JumpStage, JumpState, PawState};

const GRAVITY: f32 = 9.81;

/// The posture a blend heads for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PostureTarget {
    /// On all four paws: standing square, or the locomotion posture as the speed rises.
    AllFours,
    Sit,
    Lie,
    /// Reared up on the hind legs (the `stand` action).
    Rearing,
    Crouch,
    Airborne,
}

/// The simulated dog and its director.
pub(crate) struct Director {
    rng: Rng,
    dt: f32,
    t: f32,
    /// Target share of each action, in [`Action::ALL`] order (sum 1).
    shares: [f32; 6],
    solver: PoseSolver,
    // Plan.
    activity: Activity,
    remaining_s: f32,
    finishing: bool,
    /// Seconds of ground-truth label so far (dominant label per frame), in [`Action::ALL`] order.
    time_per_label: [f32; 6],
    // Root.
    root: Vec3,
    yaw: f32,
    speed: f32,
    yaw_rate: f32,
    target_speed: f32,
    target_yaw_rate: f32,
    speed_hold_s: f32,
    curvature: f32,
    curvature_noise: SmoothNoise,
    // Gait.
    gait: Gait,
    right_lead: bool,
    offsets_from: [f32; 4],
    offsets: [f32; 4],
    gait_blend: f32,
    phase: f32,
    duty: f32,
    /// Ground-truth gait phase of the left and right fore paw (see `update_truth_phase`).
    truth_phase: [f32; 2],
    /// The fore paws' stride phases of the previous frame.
    truth_paw_prev: [f32; 2],
    // Posture and labels: a blend from the posture (and labels) at its start to the target's.
    posture_from: Posture,
    posture_to: PostureTarget,
    posture_s: f32,
    posture_dur: f32,
    label_from: ActionWeights,
    root_shift: f32,
    // Paws.
    paws: [PawState; 4],
    last_step_t: [f32; 2],
    jump: Option<JumpState>,
    lift: f32,
    // Secondary motion.
    look_yaw: Spring,
    look_pitch: Spring,
    look_target: (f32, f32),
    look_hold_s: f32,
    sway: [SmoothNoise; 2],
    sway_prev: Vec3,
    tail_tip: Spring,
    tail_wag_amp: f32,
    tail_wag_hz: f32,
    tail_wag_phase: f32,
    /// Which side the tail sweeps to at rest: +1 left, -1 right.
    tail_side: f32,
    turn_in_place_s: f32,
}

impl Director {
    /// A dog standing at the origin, facing a random way; `shares` is the
    /// target share of each action in [`Action::ALL`] order (sum 1).
    pub(crate) fn new(seed: u64, shares: [f32; 6]) -> Self {
        let mut rng = Rng::new(seed);
        let curvature_noise = SmoothNoise::new(&mut rng, 2.5);
        let sway = [SmoothNoise::new(&mut rng, 2.2), SmoothNoise::new(&mut rng, 3.1)];
        let yaw = rng.range(-std::f32::consts::PI, std::f32::consts::PI);
        let square = posture::SQUARE;
        let mut d = Director {
            rng,
            dt: 1.0 / MANN_FPS,
            t: 0.0,
            shares,
            solver: PoseSolver::new(Skeleton::mann()),
            activity: Activity::Idle,
            remaining_s: 2.0,
            finishing: false,
            time_per_label: [0.0; 6],
            root: Vec3::ZERO,
            yaw,
            speed: 0.0,
            yaw_rate: 0.0,
            target_speed: 0.0,
            target_yaw_rate: 0.0,
            speed_hold_s: 0.0,
            curvature: 0.0,
            curvature_noise,
            gait: Gait::Walk,
            right_lead: true,
            offsets_from: Gait::Walk.offsets(true),
            offsets: Gait::Walk.offsets(true),
            gait_blend: 1.0,
            phase: 0.0,
            duty: 0.7,
            truth_phase: [0.0; 2],
            truth_paw_prev: [0.0; 2],
            posture_from: square,
            posture_to: PostureTarget::AllFours,
            posture_s: 1.0,
            posture_dur: 1.0,
            label_from: ActionWeights::one_hot(Action::Idle),
            root_shift: 0.0,
            paws: [PawState::Air; 4],
            last_step_t: [-1.0; 2],
            jump: None,
            lift: 0.0,
            look_yaw: Spring::default(),
            look_pitch: Spring::default(),
            look_target: (0.0, 0.0),
            look_hold_s: 0.0,
            sway,
            sway_prev: Vec3::ZERO,
            tail_tip: Spring::default(),
            tail_wag_amp: 0.0,
            tail_wag_hz: 2.5,
            tail_wag_phase: 0.0,
            tail_side: 1.0,
            turn_in_place_s: 0.0,
        };
        d.truth_phase = [d.paw_phase(0), d.paw_phase(1)];
        d.truth_paw_prev = d.truth_phase;
        let q = d.yaw_quat();
        for i in 0..4 {
            let p = d.root + q * square.paw(i);
            d.paws[i] = PawState::Planted { at: Vec3::new(p.x, PAW_HEIGHT_M, p.z), since: 0.0 };
        }
        d
    }

    /// Simulates the next frame (1/60 s).
    pub(crate) fn step(&mut self) -> Frame {
        let dt = self.dt;
        self.t += dt;
        self.posture_s += dt;
        self.update_plan(dt);
        self.update_jump(dt);
        self.update_root(dt);
        self.update_gait(dt);
        self.update_truth_phase(dt);
        let posture = self.current_posture();
        // Entering a posture moves the hips over the paws (rearing pivots forward).
        let shift = posture.root_shift_z - self.root_shift;
        self.root_shift = posture.root_shift_z;
        self.root += self.forward() * shift;
        let sway = if self.activity == Activity::Move || self.jump.is_some() {
            Vec3::ZERO
        } else {
            let amp = if self.posture_to == PostureTarget::AllFours { 1.0 } else { 0.4 };
            let x = self.sway[0].step(&mut self.rng, dt) * 0.015 * amp;
            let z = self.sway[1].step(&mut self.rng, dt) * 0.01 * amp;
            Vec3::new(x, 0.0, z)
        };
        let q = self.yaw_quat();
        self.root += q * (sway - self.sway_prev);
        self.sway_prev = sway;
        self.update_paws(dt, &posture);
        self.step_paws(&posture);
        let body = self.body(&posture, sway);
        let solved = self.solver.solve(&body);
        if tracing::enabled!(tracing::Level::TRACE) {
            self.trace_missed_paws(&body, &solved);
        }
        let labels = self.labels();
        self.time_per_label[labels.dominant_last_of_ties().index()] += dt;
        let contacts = self.paws.map(|p| matches!(p, PawState::Planted { .. }));
        let gait = if self.activity == Activity::Move && self.jump.is_none() && self.speed > 0.15 {
            Some(self.gait)
        } else {
            None
        };
        Frame {
            hips: solved.positions[0],
            local: solved.local,
            labels,
            contacts,
            gait,
            speed: self.speed,
            phase: self.truth_phase,
        }
    }

    /// Planted paws the leg IK could not reach: where they are against the leg's top joint.
    fn trace_missed_paws(&self, body: &BodyPose, solved: &SolvedPose) {
        let q = self.yaw_quat();
        for (i, leg) in motion::LEGS.iter().enumerate() {
            if solved.paw_miss_m[i] > 0.002 && matches!(self.paws[i], PawState::Planted { .. }) {
                let paw = q.inverse() * (body.paws[i] - self.root);
                let top = q.inverse() * (solved.positions[leg.top] - self.root);
                trace!(
                    t = self.t,
                    leg = leg.name,
                    miss_m = solved.paw_miss_m[i],
                    phase = self.paw_phase(i),
                    duty = self.duty,
                    gait = self.gait.name(),
                    speed_mps = self.speed,
                    paw_z = paw.z,
                    top_z = top.z,
                    top_y = top.y,
                    "planted paw out of reach"
                );
            }
        }
    }

    fn yaw_quat(&self) -> Quat {
        Quat::from_rotation_y(self.yaw)
    }

    fn forward(&self) -> Vec3 {
        Vec3::new(self.yaw.sin(), 0.0, self.yaw.cos())
    }

    fn start_posture(&mut self, to: PostureTarget, dur: f32) {
        self.posture_from = self.current_posture();
        self.label_from = self.current_labels_base();
        self.posture_to = to;
        self.posture_s = 0.0;
        self.posture_dur = dur.max(0.05);
    }

    /// How far the posture blend is, 0..1 (smootherstep of the elapsed share).
    fn posture_blend_weight(&self) -> f32 {
        let x = (self.posture_s / self.posture_dur).clamp(0.0, 1.0);
        x * x * x * (x * (x * 6.0 - 15.0) + 10.0)
    }

    fn target_posture(&self, to: PostureTarget) -> Posture {
        match to {
            PostureTarget::AllFours => {
                let m = (self.speed / 0.6).clamp(0.0, 1.0);
                posture::SQUARE.lerp(&posture::locomotion(self.speed), m)
            }
            PostureTarget::Sit => posture::SIT,
            PostureTarget::Lie => posture::LIE,
            PostureTarget::Rearing => posture::REARING,
            PostureTarget::Crouch => posture::CROUCH,
            PostureTarget::Airborne => posture::AIRBORNE,
        }
    }

    fn current_posture(&self) -> Posture {
        self.posture_from.lerp(&self.target_posture(self.posture_to), self.posture_blend_weight())
    }

    fn target_labels(&self, to: PostureTarget) -> ActionWeights {
        let mut w = ActionWeights::default();
        match to {
            PostureTarget::AllFours | PostureTarget::Crouch | PostureTarget::Airborne => {
                let m = ((self.speed - 0.2) / 0.2).clamp(0.0, 1.0);
                w[Action::Idle] = 1.0 - m;
                w[Action::Move] = m;
            }
            PostureTarget::Sit => w[Action::Sit] = 1.0,
            PostureTarget::Lie => w[Action::Lie] = 1.0,
            PostureTarget::Rearing => w[Action::Stand] = 1.0,
        }
        w
    }

    fn current_labels_base(&self) -> ActionWeights {
        let s = self.posture_blend_weight();
        let to = self.target_labels(self.posture_to);
        ActionWeights(std::array::from_fn(|i| self.label_from[i] + (to[i] - self.label_from[i]) * s))
    }

    /// The frame's ground-truth action weights: the posture blend's, with a jump ramped in and out.
    fn labels(&self) -> ActionWeights {
        let mut w = self.current_labels_base();
        if let Some(j) = &self.jump {
            // From the crouch to the end of the landing, ramped at both ends.
            let total = j.crouch_s + j.flight_s + 0.3;
            let t = match j.stage {
                JumpStage::Crouch => j.t,
                JumpStage::Flight => j.crouch_s + j.t,
                JumpStage::Land => j.crouch_s + j.flight_s + j.t,
            };
            let ramp = 0.12;
            let k = (t / ramp).min((total - t) / ramp).clamp(0.0, 1.0);
            for (i, x) in w.iter_mut().enumerate() {
                *x = *x * (1.0 - k) + if i == Action::Jump.index() { k } else { 0.0 };
            }
        }
        w.normalised()
    }
}

/// One simulated frame.
pub(crate) struct Frame {
    /// World position of the Hips joint (the clip's root translation).
    pub hips: Vec3,
    /// Local joint rotations over the MANN rest offsets.
    pub local: [Quat; 27],
    /// Ground-truth action weights (sum 1).
    pub labels: ActionWeights,
    /// Planted paws, in [`motion::LEGS`] order.
    pub contacts: [bool; 4],
    /// The gait while moving.
    pub gait: Option<Gait>,
    /// Root speed (m/s).
    pub speed: f32,
    /// Ground-truth gait phase of the left and right fore paw, each in [0, 1).
    pub phase: [f32; 2],
}
