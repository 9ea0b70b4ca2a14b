//! The body of a frame: footfall-coupled bob, pitch and roll, leaning into
//! turns, gaze, breathing, the legs' lowest segments and bend poles, the
//! shoulder blades and the tail with its lagging tip.

use glam::{Quat, Vec3};

use super::state::{Activity, PawState};
use super::{Director, GRAVITY};
use crate::body::BodyPose;
use crate::gait::Gait;
use crate::posture::Posture;

/// A damped spring on one value (gaze, tail tip).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Spring {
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

impl Director {
    /// The body of this frame in world space, for the pose solver.
    pub(super) fn body(&mut self, posture: &Posture, sway: Vec3) -> BodyPose {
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
