//! The character root: hips projected to the ground, facing the body's
//! horizontal forward direction, smoothed over time.

use glam::Vec3;

use crate::clip::Kinematics;
use crate::skeleton::mann;

/// Standard deviation of the Gaussian that smooths root position and facing
/// (0.1 s at 60 Hz): removes the gait's sway but keeps turns.
pub const ROOT_SMOOTHING_SIGMA_S: f32 = 0.1;

/// A root transform: a point on the ground and a horizontal unit facing.
///
/// Its local frame follows the original MANN (Unity) convention: x right,
/// y up, z forward. In this project's right-handed world that frame is a
/// mirror image, which is what makes the feature values equal the
/// original's for the same motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RootFrame {
    pub position: Vec3,
    pub forward: Vec3,
}

impl RootFrame {
    pub fn right(&self) -> Vec3 {
        self.forward.cross(Vec3::Y)
    }

    /// World point → root frame (x right, y up, z forward).
    pub fn point_to_local(&self, p: Vec3) -> Vec3 {
        self.vector_to_local(p - self.position)
    }

    /// World direction or velocity → root frame.
    pub fn vector_to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.right()), v.y, v.dot(self.forward))
    }

    pub fn point_from_local(&self, l: Vec3) -> Vec3 {
        self.position + self.vector_from_local(l)
    }

    pub fn vector_from_local(&self, l: Vec3) -> Vec3 {
        self.right() * l.x + Vec3::Y * l.y + self.forward * l.z
    }

    /// Yaw of a world facing seen from this root, in degrees, positive to
    /// the right (as the original's Unity yaw).
    pub fn yaw_to_deg(&self, forward: Vec3) -> f32 {
        let l = self.vector_to_local(forward);
        l.x.atan2(l.z).to_degrees()
    }
}

/// The root of every frame of a clip.
#[derive(Debug, Clone, PartialEq)]
pub struct RootTrajectory {
    pub fps: f32,
    pub frames: Vec<RootFrame>,
}

impl RootTrajectory {
    /// Root of every frame of a MANN-skeleton clip.
    pub fn from_kinematics(kin: &Kinematics) -> Self {
        let n = kin.frames();
        let mut positions = Vec::with_capacity(n);
        let mut facings = Vec::with_capacity(n);
        let mut last = Vec3::Z;
        for f in 0..n {
            let p = |j| kin.position(f, j);
            let hips = p(mann::HIPS);
            positions.push(Vec3::new(hips.x, 0.0, hips.z));
            // Left × up is forward; the spine direction helps when the dog
            // lies on its side, the lateral when it rears (spine vertical).
            let left =
                (p(mann::LEFT_SHOULDER) - p(mann::RIGHT_SHOULDER)) + (p(mann::LEFT_UP_LEG) - p(mann::RIGHT_UP_LEG));
            let from_lateral = horizontal(left.cross(Vec3::Y)).normalize_or_zero();
            let from_spine = horizontal(p(mann::NECK) - hips).normalize_or_zero();
            let facing = (from_lateral + from_spine).try_normalize().unwrap_or(last);
            last = facing;
            facings.push(facing);
        }
        let sigma = ROOT_SMOOTHING_SIGMA_S * kin.fps;
        let positions = gaussian_smooth(&positions, sigma);
        let facings = gaussian_smooth(&facings, sigma);
        let frames = positions
            .into_iter()
            .zip(facings)
            .map(|(position, f)| RootFrame { position, forward: horizontal(f).try_normalize().unwrap_or(Vec3::Z) })
            .collect();
        RootTrajectory { fps: kin.fps, frames }
    }

    pub fn len(&self) -> usize {
        self.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Root velocity in m/s (world, horizontal), by backward difference.
    pub fn velocity(&self, frame: usize) -> Vec3 {
        if self.frames.len() < 2 {
            return Vec3::ZERO;
        }
        let (a, b) = if frame == 0 { (0, 1) } else { (frame - 1, frame) };
        (self.frames[b].position - self.frames[a].position) * self.fps
    }

    pub fn speed_mps(&self, frame: usize) -> f32 {
        self.velocity(frame).length()
    }
}

fn horizontal(v: Vec3) -> Vec3 {
    Vec3::new(v.x, 0.0, v.z)
}

/// Gaussian smoothing with the window clamped at the ends.
pub fn gaussian_smooth(values: &[Vec3], sigma: f32) -> Vec<Vec3> {
    if sigma <= 0.0 || values.is_empty() {
        return values.to_vec();
    }
    let radius = (3.0 * sigma).ceil() as isize;
    let weights: Vec<f32> = (-radius..=radius).map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp()).collect();
    let n = values.len() as isize;
    (0..n)
        .map(|t| {
            let mut sum = Vec3::ZERO;
            let mut wsum = 0.0;
            for (k, w) in (-radius..=radius).zip(&weights) {
                let i = t + k;
                if (0..n).contains(&i) {
                    sum += values[i as usize] * *w;
                    wsum += w;
                }
            }
            sum / wsum
        })
        .collect()
}
