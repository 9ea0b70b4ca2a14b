//! Paw simulation: root motion, gait phase and blends, planted stance paws,
//! swing arcs to their footfalls, and the stepper that keeps a standing,
//! sitting or lying dog's paws under it.

use glam::{Quat, Vec3};

use super::Director;
use super::state::{Activity, JumpStage, PawState, SwingTarget};
use crate::gait::{Gait, GaitPattern, MAX_STANCE_M, blend_offsets, stride_frequency_hz};
use crate::posture::{self, PAW_HEIGHT_M, Posture};

impl Director {
    /// Root speed and turning towards their targets (not in flight), then the root moves.
    pub(super) fn update_root(&mut self, dt: f32) {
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

    pub(super) fn in_flight(&self) -> bool {
        self.jump.is_some_and(|j| j.stage == JumpStage::Flight)
    }

    pub(super) fn gait_active(&self) -> bool {
        self.activity == Activity::Move && self.jump.is_none_or(|j| j.stage == JumpStage::Crouch) && self.speed > 0.03
    }

    /// The gait for the speed, the blend of its phase offsets and duty factor, and the stride phase.
    pub(super) fn update_gait(&mut self, dt: f32) {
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

    /// The ground-truth phase of each fore paw: its stride phase (0 at its
    /// touchdown) while the gait runs, held while it does not. It never runs
    /// backwards: a footfall pattern still blending while the dog stands
    /// moves the paw phases without a step; once the gait runs again the
    /// truth locks back onto the paw with a time constant of half a stride
    /// (running at most twice the paw's rate, or pausing) instead of jumping.
    pub(super) fn update_truth_phase(&mut self, dt: f32) {
        let signed = |x: f32| x - x.round();
        let active = self.gait_active();
        let gain = (2.0 * stride_frequency_hz(self.speed, self.duty) * dt).min(0.5);
        for i in 0..2 {
            let paw = self.paw_phase(i);
            let step = signed(paw - self.truth_paw_prev[i]);
            let error = signed(self.truth_paw_prev[i] - self.truth_phase[i]);
            self.truth_paw_prev[i] = paw;
            if active {
                let inc = (step + gain * error).max(0.0);
                self.truth_phase[i] = motion::phase::wrap_phase(self.truth_phase[i] + inc);
            }
        }
    }

    /// Paw `i`'s phase within its own stride (0 at touchdown).
    pub(super) fn paw_phase(&self, i: usize) -> f32 {
        (self.phase - self.offsets[i]).rem_euclid(1.0)
    }

    pub(super) fn paw_position(&self, i: usize) -> Vec3 {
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
                let mut rest = posture::SQUARE.lerp(&posture::locomotion(self.speed), 1.0).paw(i);
                if !self.gait_active() {
                    rest = posture.paw(i);
                }
                rest.y = 0.0;
                let p = root + Quat::from_rotation_y(yaw) * (rest + Vec3::Z * self.speed * stance_s * 0.5);
                Vec3::new(p.x, PAW_HEIGHT_M, p.z)
            }
        }
    }

    /// Lifts, swings and plants the paws: by the gait's phase while moving, by the posture otherwise.
    pub(super) fn update_paws(&mut self, dt: f32, posture: &Posture) {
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
                        let trailing = local.z < posture.paw(i).z - MAX_STANCE_M * 0.5 - 0.03;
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
    pub(super) fn step_paws(&mut self, posture: &Posture) {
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
}
