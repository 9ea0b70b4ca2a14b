//! The plan: which activity comes next and for how long (by how far each
//! action is short of its target share), and the stages of a jump.

use glam::Vec3;
use motion::Action;
use tracing::debug;

use super::state::{Activity, JumpStage, JumpState, PawState, SwingTarget};
use super::{Director, GRAVITY, PostureTarget};
use crate::gait::Gait;

impl Director {
    /// Seconds each label is short of its share, looking 10 s ahead.
    fn deficit(&self) -> [f32; 6] {
        let total: f32 = self.time_per_label.iter().sum::<f32>() + 10.0;
        let share = self.shares;
        std::array::from_fn(|i| (share[i] * total - self.time_per_label[i]).max(0.0) + 0.05 * share[i] * 10.0)
    }

    fn choose_next(&mut self) {
        let deficit = self.deficit();
        let from = self.posture_to;
        let prev = self.activity;
        // Which activities can follow which posture (getting up goes through Idle).
        let allowed: Vec<Activity> = match from {
            PostureTarget::Sit => vec![Activity::Idle, Activity::Lie],
            PostureTarget::Lie => vec![Activity::Idle, Activity::Sit],
            _ => vec![Activity::Idle, Activity::Move, Activity::Sit, Activity::Lie, Activity::RearUp, Activity::Jump],
        };
        let weights: Vec<f32> = allowed
            .iter()
            .map(|a| {
                if *a == prev && matches!(a, Activity::Idle | Activity::Move) {
                    return 0.0;
                }
                // Seconds short over the seconds one episode brings: how many
                // episodes are missing, so short rare modes (jump, stand) keep up.
                deficit[a.label().index()] / a.typical_seconds()
            })
            .collect();
        let next = allowed[self.rng.pick(&weights)];
        self.begin(next);
    }

    fn begin(&mut self, next: Activity) {
        let from = self.posture_to;
        debug!(t = self.t, ?next, "activity");
        self.activity = next;
        self.finishing = false;
        match next {
            Activity::Idle => {
                // Idle also fills every getting-up: keep it to what idle is short of.
                self.remaining_s = self.rng.range(2.0, 7.0).min(self.deficit()[Action::Idle.index()].max(1.5));
                let dur = match from {
                    PostureTarget::Sit => 0.8,
                    PostureTarget::Lie => 1.3,
                    PostureTarget::Rearing => 0.7,
                    _ => 0.4,
                };
                if from != PostureTarget::AllFours {
                    self.start_posture(PostureTarget::AllFours, dur);
                }
                self.tail_wag_amp = if self.rng.chance(0.6) { self.rng.range(0.2, 0.6) } else { 0.0 };
                self.tail_wag_hz = self.rng.range(2.0, 3.5);
                self.turn_in_place_s = if self.rng.chance(0.35) { self.rng.range(0.6, 1.6) } else { 0.0 };
                self.target_yaw_rate = if self.rng.chance(0.5) { 0.9 } else { -0.9 };
            }
            Activity::Move => {
                // Long runs overshoot the share of move (a take ends mid-run):
                // cap a run at what move is short of.
                self.remaining_s = self.rng.range(8.0, 25.0).min(self.deficit()[Action::Move.index()].max(2.0) + 4.0);
                self.speed_hold_s = 0.0;
                self.tail_wag_amp = self.rng.range(0.05, 0.2);
            }
            Activity::Sit => {
                self.remaining_s = self.rng.range(4.0, 11.0).min(self.deficit()[Action::Sit.index()].max(3.0));
                let dur = if from == PostureTarget::Lie { 1.0 } else { 1.1 };
                self.start_posture(PostureTarget::Sit, dur);
                self.tail_wag_amp = if self.rng.chance(0.4) { self.rng.range(0.15, 0.4) } else { 0.0 };
                self.tail_side = if self.rng.chance(0.5) { 1.0 } else { -1.0 };
            }
            Activity::Lie => {
                self.remaining_s = self.rng.range(6.0, 14.0).min(self.deficit()[Action::Lie.index()].max(4.0));
                let dur = if from == PostureTarget::Sit { 1.2 } else { 1.6 };
                self.start_posture(PostureTarget::Lie, dur);
                self.tail_wag_amp = 0.0;
            }
            Activity::RearUp => {
                self.remaining_s = self.rng.range(1.5, 3.0);
                self.start_posture(PostureTarget::Rearing, 0.8);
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

    /// Counts down the activity and chooses the next; while moving, the speed and curvature episodes.
    pub(super) fn update_plan(&mut self, dt: f32) {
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
                    self.target_speed = gait.speed_mps() * spread;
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
                let share = self.shares[Action::Jump.index()];
                let total: f32 = self.time_per_label.iter().sum::<f32>() + 1.0;
                let behind = self.time_per_label[Action::Jump.index()] < share * total;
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
                    if self.activity == Activity::RearUp {
                        self.begin(Activity::Idle);
                    } else {
                        self.choose_next();
                    }
                }
            }
        }
    }

    /// Advances a jump through crouch, flight and landing.
    pub(super) fn update_jump(&mut self, dt: f32) {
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
                    self.start_posture(PostureTarget::AllFours, 0.35);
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
}
