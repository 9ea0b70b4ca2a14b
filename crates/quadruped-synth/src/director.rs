//! The director and the simulated dog: a handler's plan of activities (idle,
//! move, sit, lie, rear up, jump) with durations chosen to reach a mode mix,
//! and a per-frame simulation of root motion, gait phase, paw stepping,
//! posture blends and secondary motion, solved onto the MANN skeleton.

use glam::{Quat, Vec3};
use motion::{ActionWeights, Clip, MANN_FPS, Skeleton};
use tracing::debug;

use crate::body::{BodyPose, PoseSolver};
use crate::gait::{Gait, blend_offsets, stride_frequency_hz};
use crate::posture::{self, PAW_HEIGHT_M, Posture};
use crate::rng::{Rng, SmoothNoise};
use crate::take::{ModeMix, Take, TakeConfig};

const GRAVITY: f32 = 9.81;
const IDLE: usize = motion::Action::Idle as usize;
const MOVE: usize = motion::Action::Move as usize;
const JUMP: usize = motion::Action::Jump as usize;
const SIT: usize = motion::Action::Sit as usize;
const STAND: usize = motion::Action::Stand as usize;
const LIE: usize = motion::Action::Lie as usize;

/// What the handler asks for next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Activity {
    Idle,
    Move,
    Sit,
    Lie,
    /// Rear up on the hind legs.
    Stand,
    /// Jump on the spot.
    Jump,
}

impl Activity {
    /// About how many seconds of its label one episode brings.
    fn typical_seconds(self) -> f32 {
        match self {
            Activity::Idle => 4.5,
            Activity::Move => 12.0,
            Activity::Sit => 7.0,
            Activity::Lie => 9.0,
            Activity::Stand => 2.6,
            Activity::Jump => 1.0,
        }
    }

    fn label(self) -> usize {
        match self {
            Activity::Idle => IDLE,
            Activity::Move => MOVE,
            Activity::Sit => SIT,
            Activity::Lie => LIE,
            Activity::Stand => STAND,
            Activity::Jump => JUMP,
        }
    }
}

/// The posture a blend heads for; `Standing` follows the current speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PostureTarget {
    Standing,
    Sit,
    Lie,
    Stand,
    Crouch,
    Airborne,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum SwingTarget {
    /// A footfall of the gait: where the paw must land to pass under its hip mid-stance.
    Gait,
    /// The paw's rest place of the current posture, on the ground.
    Ground,
    /// The paw's place of the current posture in the air (lifted, not bearing weight).
    Air,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum PawState {
    Planted { at: Vec3, since: f32 },
    Swing { from: Vec3, u: f32, dur: f32, height: f32, target: SwingTarget },
    Air,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum JumpStage {
    Crouch,
    Flight,
    Land,
}

#[derive(Debug, Clone, Copy)]
struct JumpState {
    running: bool,
    stage: JumpStage,
    t: f32,
    crouch_s: f32,
    v0: f32,
    flight_s: f32,
}

/// A damped spring on one value (gaze, tail tip).
#[derive(Debug, Clone, Copy, Default)]
struct Spring {
    x: f32,
    v: f32,
}

impl Spring {
    fn step(&mut self, target: f32, omega: f32, zeta: f32, dt: f32) -> f32 {
        let a = omega * omega * (target - self.x) - 2.0 * zeta * omega * self.v;
        self.v += a * dt;
        self.x += self.v * dt;
        self.x
    }
}

/// The simulated dog and its director.
pub struct Director {
    rng: Rng,
    dt: f32,
    t: f32,
    mix: ModeMix,
    solver: PoseSolver,
    // Plan.
    activity: Activity,
    remaining_s: f32,
    finishing: bool,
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
    // Posture and labels.
    posture_from: Posture,
    posture_to: PostureTarget,
    posture_s: f32,
    posture_dur: f32,
    label_from: ActionWeights,
    label_to: PostureTarget,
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
    pub fn new(seed: u64, mix: ModeMix) -> Self {
        let mut rng = Rng::new(seed);
        let curvature_noise = SmoothNoise::new(&mut rng, 2.5);
        let sway = [SmoothNoise::new(&mut rng, 2.2), SmoothNoise::new(&mut rng, 3.1)];
        let yaw = rng.range(-std::f32::consts::PI, std::f32::consts::PI);
        let standing = posture::STANDING;
        let mut d = Director {
            rng,
            dt: 1.0 / MANN_FPS,
            t: 0.0,
            mix,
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
            posture_from: standing,
            posture_to: PostureTarget::Standing,
            posture_s: 1.0,
            posture_dur: 1.0,
            label_from: [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            label_to: PostureTarget::Standing,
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
        let q = d.yaw_quat();
        for i in 0..4 {
            let p = d.root + q * standing.paw(i);
            d.paws[i] = PawState::Planted { at: Vec3::new(p.x, PAW_HEIGHT_M, p.z), since: 0.0 };
        }
        d
    }

    /// Generate a take of `config.seconds`.
    pub fn run(seed: u64, config: &TakeConfig) -> Take {
        let mut d = Director::new(seed, config.mix);
        let frames = (config.seconds * MANN_FPS).round().max(1.0) as usize;
        let skeleton = Skeleton::mann();
        let mut clip = Clip::rest(skeleton, MANN_FPS, frames);
        let mut take = Take {
            clip: Clip::rest(Skeleton::mann(), MANN_FPS, 0),
            labels: Vec::with_capacity(frames),
            contacts: Vec::with_capacity(frames),
            gaits: Vec::with_capacity(frames),
            speed_mps: Vec::with_capacity(frames),
        };
        for f in 0..frames {
            let frame = d.step();
            clip.translations[f * 27] = frame.hips;
            clip.rotations[f * 27..(f + 1) * 27].copy_from_slice(&frame.local);
            take.labels.push(frame.labels);
            take.contacts.push(frame.contacts);
            take.gaits.push(frame.gait);
            take.speed_mps.push(frame.speed);
        }
        take.clip = clip;
        take
    }

    fn yaw_quat(&self) -> Quat {
        Quat::from_rotation_y(self.yaw)
    }

    fn forward(&self) -> Vec3 {
        Vec3::new(self.yaw.sin(), 0.0, self.yaw.cos())
    }

    /// Seconds of ground-truth label so far (dominant label per frame).
    pub fn time_per_label(&self) -> [f32; 6] {
        self.time_per_label
    }

    fn family(&self) -> PostureTarget {
        self.posture_to
    }

    fn start_posture(&mut self, to: PostureTarget, dur: f32) {
        self.posture_from = self.current_posture();
        self.label_from = self.current_labels_base();
        self.posture_to = to;
        self.label_to = to;
        self.posture_s = 0.0;
        self.posture_dur = dur.max(0.05);
    }

    fn blend_s(&self) -> f32 {
        let x = (self.posture_s / self.posture_dur).clamp(0.0, 1.0);
        x * x * x * (x * (x * 6.0 - 15.0) + 10.0)
    }

    fn target_posture(&self, to: PostureTarget) -> Posture {
        match to {
            PostureTarget::Standing => {
                let m = (self.speed / 0.6).clamp(0.0, 1.0);
                posture::STANDING.lerp(&posture::locomotion(self.speed), m)
            }
            PostureTarget::Sit => posture::SIT,
            PostureTarget::Lie => posture::LIE,
            PostureTarget::Stand => posture::STAND,
            PostureTarget::Crouch => posture::CROUCH,
            PostureTarget::Airborne => posture::AIRBORNE,
        }
    }

    fn current_posture(&self) -> Posture {
        self.posture_from.lerp(&self.target_posture(self.posture_to), self.blend_s())
    }

    fn target_labels(&self, to: PostureTarget) -> ActionWeights {
        let mut w = [0.0; 6];
        match to {
            PostureTarget::Standing | PostureTarget::Crouch | PostureTarget::Airborne => {
                let m = ((self.speed - 0.2) / 0.2).clamp(0.0, 1.0);
                w[IDLE] = 1.0 - m;
                w[MOVE] = m;
            }
            PostureTarget::Sit => w[SIT] = 1.0,
            PostureTarget::Lie => w[LIE] = 1.0,
            PostureTarget::Stand => w[STAND] = 1.0,
        }
        w
    }

    fn current_labels_base(&self) -> ActionWeights {
        let s = self.blend_s();
        let to = self.target_labels(self.label_to);
        std::array::from_fn(|i| self.label_from[i] + (to[i] - self.label_from[i]) * s)
    }

    // ---------------------------------------------------------------- plan

    /// Seconds each label is short of its share, looking 10 s ahead.
    fn deficit(&self) -> [f32; 6] {
        let total: f32 = self.time_per_label.iter().sum::<f32>() + 10.0;
        let share = self.mix.shares();
        std::array::from_fn(|i| (share[i] * total - self.time_per_label[i]).max(0.0) + 0.05 * share[i] * 10.0)
    }

    fn choose_next(&mut self) {
        let deficit = self.deficit();
        let from = self.family();
        let prev = self.activity;
        // Which activities can follow which posture (getting up goes through Idle).
        let allowed: Vec<Activity> = match from {
            PostureTarget::Sit => vec![Activity::Idle, Activity::Lie],
            PostureTarget::Lie => vec![Activity::Idle, Activity::Sit],
            _ => vec![Activity::Idle, Activity::Move, Activity::Sit, Activity::Lie, Activity::Stand, Activity::Jump],
        };
        let weights: Vec<f32> = allowed
            .iter()
            .map(|a| {
                if *a == prev && matches!(a, Activity::Idle | Activity::Move) {
                    return 0.0;
                }
                // Seconds short over the seconds one episode brings: how many
                // episodes are missing, so short rare modes (jump, stand) keep up.
                deficit[a.label()] / a.typical_seconds()
            })
            .collect();
        let next = allowed[self.rng.pick(&weights)];
        self.begin(next);
    }

    fn begin(&mut self, next: Activity) {
        let from = self.family();
        debug!(t = self.t, ?next, "activity");
        self.activity = next;
        self.finishing = false;
        match next {
            Activity::Idle => {
                // Idle also fills every getting-up: keep it to what idle is short of.
                self.remaining_s = self.rng.range(2.0, 7.0).min(self.deficit()[IDLE].max(1.5));
                let dur = match from {
                    PostureTarget::Sit => 0.8,
                    PostureTarget::Lie => 1.3,
                    PostureTarget::Stand => 0.7,
                    _ => 0.4,
                };
                if from != PostureTarget::Standing {
                    self.start_posture(PostureTarget::Standing, dur);
                }
                self.tail_wag_amp = if self.rng.chance(0.6) { self.rng.range(0.2, 0.6) } else { 0.0 };
                self.tail_wag_hz = self.rng.range(2.0, 3.5);
                self.turn_in_place_s = if self.rng.chance(0.35) { self.rng.range(0.6, 1.6) } else { 0.0 };
                self.target_yaw_rate = if self.rng.chance(0.5) { 0.9 } else { -0.9 };
            }
            Activity::Move => {
                // Long runs overshoot the share of move (a take ends mid-run):
                // cap a run at what move is short of.
                self.remaining_s = self.rng.range(8.0, 25.0).min(self.deficit()[MOVE].max(2.0) + 4.0);
                self.speed_hold_s = 0.0;
                self.tail_wag_amp = self.rng.range(0.05, 0.2);
            }
            Activity::Sit => {
                self.remaining_s = self.rng.range(4.0, 11.0).min(self.deficit()[SIT].max(3.0));
                let dur = if from == PostureTarget::Lie { 1.0 } else { 1.1 };
                self.start_posture(PostureTarget::Sit, dur);
                self.tail_wag_amp = if self.rng.chance(0.4) { self.rng.range(0.15, 0.4) } else { 0.0 };
                self.tail_side = if self.rng.chance(0.5) { 1.0 } else { -1.0 };
            }
            Activity::Lie => {
                self.remaining_s = self.rng.range(6.0, 14.0).min(self.deficit()[LIE].max(4.0));
                let dur = if from == PostureTarget::Sit { 1.2 } else { 1.6 };
                self.start_posture(PostureTarget::Lie, dur);
                self.tail_wag_amp = 0.0;
            }
            Activity::Stand => {
                self.remaining_s = self.rng.range(1.5, 3.0);
                self.start_posture(PostureTarget::Stand, 0.8);
                self.tail_wag_amp = self.rng.range(0.2, 0.5);
            }
            Activity::Jump => {
                self.remaining_s = 10.0;
                self.start_jump(false);
            }
        }
    }

    fn start_jump(&mut self, running: bool) {
        let crouch_s = if running { 0.18 } else { 0.4 };
        let v0 = if running { self.rng.range(1.5, 2.0) } else { self.rng.range(1.9, 2.5) };
        self.jump =
            Some(JumpState { running, stage: JumpStage::Crouch, t: 0.0, crouch_s, v0, flight_s: 2.0 * v0 / GRAVITY });
        self.start_posture(PostureTarget::Crouch, crouch_s * 0.9);
        if !running {
            // Dogs jump on the spot with a little forward drift.
            self.target_speed = 0.0;
        }
    }

    // ---------------------------------------------------------------- step

    fn step(&mut self) -> FrameOut {
        let dt = self.dt;
        self.t += dt;
        self.posture_s += dt;
        self.update_plan(dt);
        self.update_jump(dt);
        self.update_root(dt);
        self.update_gait(dt);
        let posture = self.current_posture();
        // Entering a posture moves the hips over the paws (rearing pivots forward).
        let shift = posture.root_shift_z - self.root_shift;
        self.root_shift = posture.root_shift_z;
        self.root += self.forward() * shift;
        let sway = if self.activity == Activity::Move || self.jump.is_some() {
            Vec3::ZERO
        } else {
            let amp = if self.family() == PostureTarget::Standing { 1.0 } else { 0.4 };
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
        if std::env::var("SYNTH_DEBUG").is_ok() {
            for i in 0..4 {
                if solved.paw_miss_m[i] > 0.002 && matches!(self.paws[i], PawState::Planted { .. }) {
                    let local = q.inverse() * (body.paws[i] - self.root);
                    let top = q.inverse() * (solved.positions[crate::body::joint::LEGS[i][0]] - self.root);
                    eprintln!(
                        "miss paw {i} {:.3} phase {:.2} duty {:.2} gait {:?} v {:.2} paw z {:.3} top z {:.3} y {:.3}",
                        solved.paw_miss_m[i],
                        self.paw_phase(i),
                        self.duty,
                        self.gait,
                        self.speed,
                        local.z,
                        top.z,
                        top.y
                    );
                }
            }
        }
        let labels = self.labels();
        let dominant = (0..6).max_by(|&a, &b| labels[a].total_cmp(&labels[b])).unwrap_or(0);
        self.time_per_label[dominant] += dt;
        let contacts = self.paws.map(|p| matches!(p, PawState::Planted { .. }));
        let gait = if self.activity == Activity::Move && self.jump.is_none() && self.speed > 0.15 {
            Some(self.gait)
        } else {
            None
        };
        FrameOut { hips: solved.positions[0], local: solved.local, labels, contacts, gait, speed: self.speed }
    }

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
                *x = *x * (1.0 - k) + if i == JUMP { k } else { 0.0 };
            }
        }
        let sum: f32 = w.iter().sum();
        w.map(|x| x / sum.max(1e-6))
    }

    fn update_plan(&mut self, dt: f32) {
        self.remaining_s -= dt;
        match self.activity {
            Activity::Move => {
                if self.remaining_s <= 0.0 {
                    self.finishing = true;
                }
                if self.finishing {
                    self.target_speed = 0.0;
                    self.target_yaw_rate = 0.0;
                    if self.speed < 0.02 && self.jump.is_none() {
                        self.choose_next();
                    }
                    return;
                }
                self.speed_hold_s -= dt;
                if self.speed_hold_s <= 0.0 {
                    self.speed_hold_s = self.rng.range(1.5, 5.0);
                    let gait = Gait::ALL[self.rng.pick(&[0.34, 0.14, 0.32, 0.2])];
                    let spread = 1.0 + 0.12 * self.rng.normal().clamp(-2.0, 2.0);
                    self.target_speed = gait.default_speed_mps() * spread;
                    self.curvature = if self.rng.chance(0.25) {
                        self.rng.range(-1.5, 1.5) / (1.0 + self.target_speed)
                    } else {
                        self.rng.range(-0.3, 0.3)
                    };
                }
                let wander = self.curvature_noise.step(&mut self.rng, dt) * 0.35;
                let mut kappa = self.curvature + wander;
                // Stay within about 25 m of the origin: curve back home when far.
                let to_home = -self.root;
                if to_home.length() > 25.0 {
                    let f = self.forward();
                    let side = f.cross(Vec3::Y).dot(to_home);
                    kappa += if side < 0.0 { 0.4 } else { -0.4 };
                }
                let max_rate = 2.0 / (1.0 + 0.3 * self.speed);
                self.target_yaw_rate = (kappa * self.speed.max(0.3)).clamp(-max_rate, max_rate);
                // A running jump, when jumps are short of their share.
                let share = self.mix.shares()[JUMP];
                let total: f32 = self.time_per_label.iter().sum::<f32>() + 1.0;
                let behind = self.time_per_label[JUMP] < share * total;
                if self.jump.is_none() && self.speed > 1.8 && behind && self.rng.chance(dt * 0.25) {
                    self.start_jump(true);
                }
            }
            Activity::Jump => {
                if self.jump.is_none() {
                    self.choose_next();
                }
            }
            Activity::Idle => {
                self.target_speed = 0.0;
                if self.turn_in_place_s > 0.0 {
                    self.turn_in_place_s -= dt;
                } else {
                    self.target_yaw_rate = 0.0;
                }
                if self.remaining_s <= 0.0 && self.speed < 0.05 {
                    self.choose_next();
                }
            }
            _ => {
                self.target_speed = 0.0;
                self.target_yaw_rate = 0.0;
                if self.remaining_s <= 0.0 {
                    if self.activity == Activity::Stand {
                        self.begin(Activity::Idle);
                    } else {
                        self.choose_next();
                    }
                }
            }
        }
    }

    fn update_jump(&mut self, dt: f32) {
        let Some(mut j) = self.jump else {
            self.lift = 0.0;
            return;
        };
        j.t += dt;
        match j.stage {
            JumpStage::Crouch => {
                if j.t >= j.crouch_s {
                    j.stage = JumpStage::Flight;
                    j.t = 0.0;
                    self.start_posture(PostureTarget::Airborne, 0.18);
                    if !j.running {
                        self.speed = self.rng.range(0.5, 1.4);
                        self.target_speed = self.speed;
                    }
                    for i in 0..4 {
                        let from = self.paw_position(i);
                        // Hind paws push off last.
                        let dur = if i < 2 { 0.12 } else { 0.18 };
                        self.paws[i] = PawState::Swing { from, u: 0.0, dur, height: 0.0, target: SwingTarget::Air };
                    }
                }
            }
            JumpStage::Flight => {
                self.lift = (j.v0 * j.t - 0.5 * GRAVITY * j.t * j.t).max(0.0);
                let left = j.flight_s - j.t;
                // Reach for the ground shortly before touching down, fore paws first.
                for i in 0..4 {
                    let lead = if i < 2 { 0.16 } else { 0.12 };
                    if left <= lead && matches!(self.paws[i], PawState::Air) {
                        let from = self.paw_position(i);
                        self.paws[i] =
                            PawState::Swing { from, u: 0.0, dur: left.max(dt), height: 0.0, target: SwingTarget::Gait };
                    }
                }
                if j.t >= j.flight_s {
                    self.lift = 0.0;
                    j.stage = JumpStage::Land;
                    j.t = 0.0;
                    self.start_posture(PostureTarget::Crouch, 0.12);
                    if !j.running {
                        self.target_speed = 0.0;
                    }
                }
            }
            JumpStage::Land => {
                if j.t >= 0.12 && self.posture_to == PostureTarget::Crouch {
                    self.start_posture(PostureTarget::Standing, 0.35);
                }
                if j.t >= 0.3 {
                    self.jump = None;
                    if self.activity == Activity::Jump {
                        self.remaining_s = 0.0;
                    }
                    return;
                }
            }
        }
        self.jump = Some(j);
    }

    fn in_flight(&self) -> bool {
        self.jump.is_some_and(|j| j.stage == JumpStage::Flight)
    }

    fn update_root(&mut self, dt: f32) {
        if !self.in_flight() {
            // A dog brakes hard in the stance after a hop, within its legs' reach.
            let hop_landing = self.jump.is_some_and(|j| j.stage == JumpStage::Land && !j.running);
            let accel = if self.target_speed > self.speed {
                2.0
            } else if hop_landing {
                8.0
            } else {
                3.0
            };
            let dv = (self.target_speed - self.speed).clamp(-accel * dt, accel * dt);
            self.speed = (self.speed + dv).max(0.0);
            let rate_acc = 4.0 * dt;
            let turning =
                (self.activity == Activity::Idle && self.turn_in_place_s > 0.0) || self.activity == Activity::Move;
            let target_rate = if turning { self.target_yaw_rate } else { 0.0 };
            self.yaw_rate += (target_rate - self.yaw_rate).clamp(-rate_acc, rate_acc);
        }
        self.yaw += self.yaw_rate * dt;
        let f = self.forward();
        self.root += f * self.speed * dt;
    }

    fn gait_active(&self) -> bool {
        self.activity == Activity::Move && self.jump.is_none_or(|j| j.stage == JumpStage::Crouch) && self.speed > 0.03
    }

    fn update_gait(&mut self, dt: f32) {
        let next = Gait::for_speed(self.speed, self.gait);
        if next != self.gait {
            self.offsets_from = self.offsets;
            self.gait = next;
            if next == Gait::Canter {
                // Lead with the inside fore leg in a turn.
                self.right_lead = if self.yaw_rate.abs() > 0.2 { self.yaw_rate < 0.0 } else { self.rng.chance(0.5) };
            }
            self.gait_blend = 0.0;
        }
        let freq = stride_frequency_hz(self.speed, self.duty);
        self.gait_blend = (self.gait_blend + dt * freq / 0.75).min(1.0);
        self.offsets = blend_offsets(self.offsets_from, self.gait.offsets(self.right_lead), self.gait_blend);
        let duty = self.gait.duty_factor(self.speed);
        self.duty += (duty - self.duty) * (dt * 3.0).min(1.0);
        if self.gait_active() {
            self.phase = (self.phase + freq * dt).rem_euclid(1.0);
        }
    }

    fn paw_phase(&self, i: usize) -> f32 {
        (self.phase - self.offsets[i]).rem_euclid(1.0)
    }

    fn paw_position(&self, i: usize) -> Vec3 {
        match self.paws[i] {
            PawState::Planted { at, .. } => at,
            PawState::Swing { from, u, height, target, .. } => {
                let to = self.swing_target(i, target, u);
                let s = u * u * (3.0 - 2.0 * u);
                from.lerp(to, s) + Vec3::Y * height * (std::f32::consts::PI * u).sin()
            }
            PawState::Air => self.air_target(i),
        }
    }

    fn air_target(&self, i: usize) -> Vec3 {
        let p = self.current_posture().paw(i) + Vec3::Y * self.lift;
        self.root + self.yaw_quat() * p
    }

    /// Where a swinging paw is heading.
    fn swing_target(&self, i: usize, target: SwingTarget, u: f32) -> Vec3 {
        let posture = self.current_posture();
        match target {
            SwingTarget::Air => self.air_target(i),
            SwingTarget::Ground => {
                let p = self.root + self.yaw_quat() * posture.paw(i);
                Vec3::new(p.x, PAW_HEIGHT_M, p.z)
            }
            SwingTarget::Gait => {
                let PawState::Swing { dur, .. } = self.paws[i] else {
                    return self.paw_position(i);
                };
                let left = (1.0 - u) * dur;
                let yaw = self.yaw + self.yaw_rate * left;
                let mid_yaw = self.yaw + self.yaw_rate * left * 0.5;
                let root = self.root + Vec3::new(mid_yaw.sin(), 0.0, mid_yaw.cos()) * self.speed * left;
                // Land ahead of the hip by half the stance so the paw passes under it mid-stance.
                let stance_s =
                    if self.gait_active() { self.duty / stride_frequency_hz(self.speed, self.duty) } else { 0.0 };
                let mut rest = posture::STANDING.lerp(&posture::locomotion(self.speed), 1.0).paw(i);
                if !self.gait_active() {
                    rest = posture.paw(i);
                }
                rest.y = 0.0;
                let p = root + Quat::from_rotation_y(yaw) * (rest + Vec3::Z * self.speed * stance_s * 0.5);
                Vec3::new(p.x, PAW_HEIGHT_M, p.z)
            }
        }
    }

    fn update_paws(&mut self, dt: f32, posture: &Posture) {
        let gait_active = self.gait_active();
        let freq = stride_frequency_hz(self.speed, self.duty);
        let stance_s = self.duty / freq;
        let q = self.yaw_quat();
        for i in 0..4 {
            let girdle = i / 2;
            match self.paws[i] {
                PawState::Planted { at, since } => {
                    // Landing from a hop blends the posture out of the air: the paws must
                    // stay down, not bounce up while the blend's contact is below 0.9. (After
                    // a running jump they are re-placed instead: planted, they would drag.)
                    let hop_landing = self.jump.is_some_and(|j| j.stage == JumpStage::Land && !j.running);
                    let wants_air = posture.contact(i) < 0.9 && !hop_landing;
                    if wants_air && !self.in_flight() {
                        self.paws[i] =
                            PawState::Swing { from: at, u: 0.0, dur: 0.3, height: 0.0, target: SwingTarget::Air };
                        continue;
                    }
                    let s = self.paw_phase(i);
                    if gait_active {
                        // Lift at the end of the stance phase, or early when the paw trails too far
                        // behind (a gait change can stretch a stance).
                        let local = q.inverse() * (at - self.root);
                        let trailing = local.z < posture.paw(i).z - crate::gait::MAX_STANCE_M * 0.5 - 0.03;
                        if (s >= self.duty || trailing) && self.t - since > 0.4 * stance_s {
                            let dur = ((1.0 - s) / freq).max(0.12);
                            let height = (0.04 + 0.015 * self.speed).min(0.09) * if i < 2 { 1.0 } else { 0.85 };
                            self.paws[i] = PawState::Swing { from: at, u: 0.0, dur, height, target: SwingTarget::Gait };
                        }
                        continue;
                    }
                    // Standing, sitting, lying: the stepper below moves it.
                }
                PawState::Swing { from, u, dur, height, target } => {
                    let u2 = u + dt / dur;
                    if u2 >= 1.0 {
                        let end = self.swing_target(i, target, 1.0);
                        self.paws[i] = match target {
                            SwingTarget::Air => PawState::Air,
                            _ => PawState::Planted { at: Vec3::new(end.x, PAW_HEIGHT_M, end.z), since: self.t },
                        };
                        if target == SwingTarget::Ground {
                            self.last_step_t[girdle] = self.t;
                        }
                    } else {
                        self.paws[i] = PawState::Swing { from, u: u2, dur, height, target };
                    }
                }
                PawState::Air => {
                    if posture.contact(i) >= 0.5
                        && !self.in_flight()
                        && self.jump.is_none_or(|j| j.stage != JumpStage::Flight)
                    {
                        let from = self.air_target(i);
                        self.paws[i] =
                            PawState::Swing { from, u: 0.0, dur: 0.3, height: 0.0, target: SwingTarget::Ground };
                    }
                }
            }
        }
    }

    /// Standing, sitting, lying: per girdle, step the paw farthest from
    /// where the posture puts it, one paw per girdle at a time.
    fn step_paws(&mut self, posture: &Posture) {
        if self.gait_active() || self.jump.is_some() {
            return;
        }
        let q = self.yaw_quat();
        for girdle in 0..2 {
            let pair = girdle * 2..girdle * 2 + 2;
            if self.paws[pair.clone()].iter().any(|p| matches!(p, PawState::Swing { .. }))
                || self.t - self.last_step_t[girdle] < 0.12
            {
                continue;
            }
            let mut best: Option<(usize, f32, Vec3)> = None;
            for i in pair {
                let PawState::Planted { at, .. } = self.paws[i] else { continue };
                if posture.contact(i) < 0.5 {
                    continue;
                }
                let rest = self.root + q * posture.paw(i);
                let off = Vec3::new(rest.x - at.x, 0.0, rest.z - at.z).length();
                if off > 0.06 && best.is_none_or(|b| off > b.1) {
                    best = Some((i, off, at));
                }
            }
            if let Some((i, off, at)) = best {
                let dur = (0.22 + off * 0.4).min(0.4);
                self.paws[i] = PawState::Swing { from: at, u: 0.0, dur, height: 0.035, target: SwingTarget::Ground };
                self.last_step_t[girdle] = self.t;
            }
        }
    }

    // ---------------------------------------------------------------- body

    fn body(&mut self, posture: &Posture, sway: Vec3) -> BodyPose {
        let dt = self.dt;
        let q = self.yaw_quat();
        let deg = f32::to_radians;
        // Footfall-coupled bob, pitch and roll, faded in with speed.
        let (mut bob, mut pitch, mut roll) = (0.0, 0.0, 0.0);
        if self.gait_active() {
            let tau = std::f32::consts::TAU;
            let k = (self.speed / 0.4).clamp(0.0, 1.0);
            let mid = self.duty * 0.5;
            let p = self.phase;
            let (a_bob, a_pitch, a_roll, twice) = match self.gait {
                Gait::Walk => (0.008, 1.5, 2.0, true),
                Gait::Pace => (0.01, 1.0, 5.0, true),
                Gait::Trot => (0.014, 1.5, 1.0, true),
                Gait::Canter => (0.03, 6.0, 1.5, false),
            };
            let n = if twice { 2.0 } else { 1.0 };
            bob = -a_bob * (tau * n * (p - mid)).cos() * k;
            pitch = deg(a_pitch) * (tau * (p - mid)).sin() * k;
            roll = deg(a_roll) * (tau * (p - mid)).cos() * k;
        }
        // Lean into turns (left turn: left side down).
        roll -= (self.speed * self.yaw_rate / GRAVITY).atan() * 0.6;
        roll -= sway.x * 3.0;
        let bend = (self.yaw_rate * 0.22).clamp(-0.35, 0.35);
        // Gaze: look around when not moving, ahead into the turn when moving.
        self.look_hold_s -= dt;
        if self.look_hold_s <= 0.0 {
            self.look_hold_s = self.rng.range(1.0, 4.0);
            let wide = if self.activity == Activity::Move { 0.15 } else { 0.8 };
            self.look_target = (self.rng.range(-wide, wide), self.rng.range(-0.25, 0.2));
        }
        let look_yaw = self.look_yaw.step(self.look_target.0 + bend * 1.5, 7.0, 0.9, dt);
        let look_pitch = self.look_pitch.step(self.look_target.1, 6.0, 0.9, dt);
        let breathe = deg(0.8) * (std::f32::consts::TAU * 0.33 * self.t).sin();

        let dir = |elev: f32, yaw: f32| q * Vec3::new(yaw.sin() * elev.cos(), elev.sin(), yaw.cos() * elev.cos());
        let hips_y = posture.hips_y + bob + self.lift;
        let hips = self.root + Vec3::Y * hips_y;
        let body_rot = q * Quat::from_rotation_y(bend * 0.3) * Quat::from_rotation_z(roll);
        let pelvis = body_rot
            * Quat::from_rotation_x(-(deg(posture.pelvis_pitch_deg) + pitch))
            * Quat::from_rotation_y(std::f32::consts::FRAC_PI_2);
        let spine_dir = dir(deg(posture.spine_deg) + pitch * 0.5, bend * 0.5);
        let chest_dir = dir(deg(posture.chest_deg) + breathe - pitch * 0.3, bend);
        // The head rides steady: the neck takes up the body's bob.
        let steady = -bob / 0.3;
        let neck_dir = dir(deg(posture.neck_deg) + look_pitch * 0.5 + steady, bend * 1.2 + look_yaw * 0.55);
        let head_dir = dir(deg(posture.head_deg) + look_pitch, bend * 1.2 + look_yaw);
        let left = q * Quat::from_rotation_z(roll) * Vec3::X;
        let fore_left = Quat::from_axis_angle(Vec3::Y, bend) * left;
        let hind_left = pelvis * Vec3::Z;
        let chest_up = chest_dir.cross(fore_left).normalize_or_zero();
        let scapula_rest = |side: f32| (fore_left * 0.45 * side - chest_up * 0.5 + chest_dir * 0.74).normalize();

        let mut paws = [Vec3::ZERO; 4];
        let mut low_dirs = [Vec3::NEG_Y; 4];
        let mut poles = [Vec3::ZERO; 4];
        for i in 0..4 {
            paws[i] = self.paw_position(i);
            let mut low = deg(posture.low_deg(i));
            if let PawState::Swing { u, height, .. } = self.paws[i]
                && height > 0.0
            {
                // Paws flex back in swing.
                low -= deg(if i < 2 { 80.0 } else { 35.0 }) * (std::f32::consts::PI * u).sin();
            }
            low_dirs[i] = q * Vec3::new(0.0, -low.cos(), low.sin());
            let side = if i % 2 == 0 { 1.0 } else { -1.0 };
            poles[i] = if i < 2 {
                -chest_dir
            } else {
                q * Vec3::new(side * posture.knee_out, posture.knee_up, 1.0).normalize()
            };
        }
        // The shoulder blades rotate with the fore legs, lengthening their reach.
        let arm_z = posture.fore_z + 0.04;
        let scapula = |i: usize| {
            let side = if i == 0 { 1.0 } else { -1.0 };
            let local = q.inverse() * (paws[i] - self.root);
            let swing = ((local.z - arm_z) * 1.6).clamp(-0.5, 0.5) * posture.fore_contact;
            Quat::from_axis_angle(fore_left, -swing) * scapula_rest(side)
        };
        // Tail: carriage from the posture, wag and a lagging tip.
        self.tail_wag_phase += dt * self.tail_wag_hz;
        let wag = self.tail_wag_amp * (std::f32::consts::TAU * self.tail_wag_phase).sin();
        let base_yaw = wag - bend * 0.8 + roll * 0.5 + self.tail_side * deg(posture.tail_side_deg);
        let tip_yaw = self.tail_tip.step(base_yaw * 1.4, 14.0, 0.35, dt);
        let tail_dir = |elev: f32, yaw: f32| q * Vec3::new(yaw.sin() * elev.cos(), elev.sin(), -yaw.cos() * elev.cos());
        let tail_dirs = [
            tail_dir(deg(posture.tail_deg) - bob * 4.0, base_yaw),
            tail_dir(deg(posture.tail_tip_deg) + bob * 6.0, tip_yaw),
        ];
        BodyPose {
            hips,
            pelvis,
            spine_dir,
            chest_dir,
            neck_dir,
            head_dir,
            fore_left,
            hind_left,
            scapula_dir: [scapula(0), scapula(1)],
            paws,
            low_dirs,
            poles,
            tail_dirs,
        }
    }
}

struct FrameOut {
    hips: Vec3,
    local: [Quat; 27],
    labels: ActionWeights,
    contacts: [bool; 4],
    gait: Option<Gait>,
    speed: f32,
}
