//! How a viewer judges paws: slip while in contact and depth below the
//! floor. The generator's quality report and `mann eval` measure with these,
//! so their figures mean the same thing.

use glam::Vec3;

/// Horizontal speed of paws that are in contact in two consecutive frames
/// (a planted paw should not move), summed over paw-frames.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PawSlip {
    /// Sum of the horizontal speeds (m/s) over `samples` paw-frames.
    pub sum_mps: f64,
    pub samples: usize,
    /// The largest horizontal speed seen (m/s).
    pub max_mps: f32,
}

impl PawSlip {
    /// One paw in contact at `prev` and, one frame (`1 / fps` s) later, at `cur`.
    pub fn add(&mut self, prev: Vec3, cur: Vec3, fps: f32) {
        let d = cur - prev;
        let v = (d.x * d.x + d.z * d.z).sqrt() * fps;
        self.sum_mps += v as f64;
        self.samples += 1;
        self.max_mps = self.max_mps.max(v);
    }

    /// The four paws of one frame pair: those in contact in both frames count.
    pub fn add_paws(&mut self, prev: [Vec3; 4], cur: [Vec3; 4], contact_prev: [bool; 4], contact: [bool; 4], fps: f32) {
        for i in 0..4 {
            if contact_prev[i] && contact[i] {
                self.add(prev[i], cur[i], fps);
            }
        }
    }

    /// Pools another measurement (of another clip or script) into this one.
    pub fn merge(&mut self, other: &PawSlip) {
        self.sum_mps += other.sum_mps;
        self.samples += other.samples;
        self.max_mps = self.max_mps.max(other.max_mps);
    }

    /// Mean slip speed (m/s); `None` without samples.
    pub fn mean_mps(&self) -> Option<f64> {
        (self.samples > 0).then(|| self.sum_mps / self.samples as f64)
    }
}

/// Paws below the floor: the deepest and how many paw-frames are deeper
/// than a tolerance.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PawPenetration {
    /// Deepest paw below its floor (m; 0 when none is below).
    pub deepest_m: f32,
    /// Paw-frames more than the tolerance below the floor.
    pub below: usize,
    pub samples: usize,
}

impl PawPenetration {
    /// One paw at height `paw_y`; `floor_m` is the height of a paw standing
    /// on the ground, `tolerance_m` how far below it still counts as on it.
    pub fn add(&mut self, paw_y: f32, floor_m: f32, tolerance_m: f32) {
        let depth = floor_m - paw_y;
        self.deepest_m = self.deepest_m.max(depth);
        self.below += (depth > tolerance_m) as usize;
        self.samples += 1;
    }

    pub fn merge(&mut self, other: &PawPenetration) {
        self.deepest_m = self.deepest_m.max(other.deepest_m);
        self.below += other.below;
        self.samples += other.samples;
    }

    /// Share of paw-frames below the floor (0 without samples).
    pub fn share_below(&self) -> f64 {
        self.below as f64 / self.samples.max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::MANN_FPS;

    #[test]
    fn slip_counts_horizontal_motion_of_paws_in_contact_only() {
        let mut s = PawSlip::default();
        assert_eq!(s.mean_mps(), None);
        let prev = [Vec3::ZERO; 4];
        // Paw 0 slides 1 cm sideways and 5 cm up (height does not count), paw 1 lifts off, paw 2 stays.
        let cur = [Vec3::new(0.01, 0.05, 0.0), Vec3::new(0.5, 0.0, 0.0), Vec3::ZERO, Vec3::new(0.0, 0.0, 0.02)];
        s.add_paws(prev, cur, [true, true, true, false], [true, false, true, true], MANN_FPS);
        assert_eq!(s.samples, 2);
        assert!((s.max_mps - 0.6).abs() < 1e-5, "{}", s.max_mps);
        assert!((s.mean_mps().unwrap() - 0.3).abs() < 1e-5);
        let mut pooled = PawSlip::default();
        pooled.merge(&s);
        pooled.merge(&s);
        assert_eq!((pooled.samples, pooled.max_mps), (4, s.max_mps));
    }

    #[test]
    fn penetration_is_depth_below_the_floor() {
        let mut p = PawPenetration::default();
        for y in [0.03, 0.0195, -0.004, 0.02] {
            p.add(y, 0.02, 0.001);
        }
        assert!((p.deepest_m - 0.024).abs() < 1e-6);
        assert_eq!((p.below, p.samples), (1, 4));
        assert!((p.share_below() - 0.25).abs() < 1e-12);
        let mut none = PawPenetration::default();
        none.add(0.5, 0.0, 0.0);
        assert_eq!(none.deepest_m, 0.0);
    }
}
