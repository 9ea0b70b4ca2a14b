//! An orbit camera around a target point that can follow a moving target.

use glam::{Mat4, Vec3};

/// View and projection of one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraMatrices {
    pub view: Mat4,
    pub proj: Mat4,
    pub eye: Vec3,
}

/// Orbit camera: yaw around +Y, pitch above the horizon, distance to the target.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbitCamera {
    pub target: Vec3,
    /// 0 looks along −Z (the camera sits on +Z of the target).
    pub yaw_rad: f32,
    pub pitch_rad: f32,
    pub distance_m: f32,
    pub fov_y_rad: f32,
    pub near_m: f32,
    pub far_m: f32,
}

impl Default for OrbitCamera {
    fn default() -> Self {
        OrbitCamera {
            target: Vec3::new(0.0, 0.35, 0.0),
            yaw_rad: 0.9,
            pitch_rad: 0.3,
            distance_m: 2.2,
            fov_y_rad: 40f32.to_radians(),
            near_m: 0.05,
            far_m: 200.0,
        }
    }
}

impl OrbitCamera {
    pub fn eye(&self) -> Vec3 {
        let (sy, cy) = self.yaw_rad.sin_cos();
        let (sp, cp) = self.pitch_rad.sin_cos();
        self.target + self.distance_m * Vec3::new(sy * cp, sp, cy * cp)
    }

    pub fn matrices(&self, aspect: f32) -> CameraMatrices {
        let eye = self.eye();
        CameraMatrices {
            view: glam::camera::rh::view::look_at_mat4(eye, self.target, Vec3::Y),
            proj: glam::camera::rh::proj::directx::perspective(
                self.fov_y_rad,
                aspect.max(1e-3),
                self.near_m,
                self.far_m,
            ),
            eye,
        }
    }

    /// Rotates around the target; pitch stays short of the poles.
    pub fn orbit(&mut self, d_yaw_rad: f32, d_pitch_rad: f32) {
        self.yaw_rad += d_yaw_rad;
        self.pitch_rad = (self.pitch_rad + d_pitch_rad).clamp(-1.45, 1.45);
    }

    /// Multiplies the distance (`factor` < 1 moves closer).
    pub fn zoom(&mut self, factor: f32) {
        self.distance_m = (self.distance_m * factor).clamp(0.2, 100.0);
    }

    /// Moves the target towards `point` with a critically-damped-like
    /// exponential approach (time constant `tau_s`), so following is smooth
    /// at any frame rate.
    pub fn follow(&mut self, point: Vec3, dt_s: f32, tau_s: f32) {
        let a = 1.0 - (-dt_s / tau_s.max(1e-4)).exp();
        self.target += (point - self.target) * a;
    }

    /// Frames an axis-aligned box from the current direction.
    pub fn frame_box(&mut self, lo: Vec3, hi: Vec3) {
        self.target = (lo + hi) * 0.5;
        let radius = (hi - lo).length() * 0.5;
        self.distance_m = radius / (self.fov_y_rad * 0.5).sin() * 1.05;
    }
}
