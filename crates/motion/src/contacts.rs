//! Paw contacts: height and speed thresholds with hysteresis.

use crate::clip::Kinematics;
use crate::skeleton::mann;

/// When a paw touches the ground. Heights are above the paw's own ground
/// level (its 5th-percentile height over the clip, so a rig whose paw joint
/// sits above the sole still works); a paw enters contact below the `on`
/// thresholds and leaves above the `off` thresholds (hysteresis).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactThresholds {
    pub height_on_m: f32,
    pub height_off_m: f32,
    pub speed_on_mps: f32,
    pub speed_off_mps: f32,
}

/// A paw within this height of its ground level (m) may enter contact: the
/// training labels' entry height, which every other contact rule (the gait
/// phase, the stride calibration, the app's "planted" strip) shares so that
/// all of them call the same paw planted.
pub const PLANTED_HEIGHT_M: f32 = 0.035;
/// A paw in contact stays so up to this height above its ground level (m):
/// above [`PLANTED_HEIGHT_M`], so that a paw skimming the ground does not
/// flicker in and out (hysteresis).
pub const LIFTED_HEIGHT_M: f32 = 0.05;

impl Default for ContactThresholds {
    fn default() -> Self {
        ContactThresholds::LABELS
    }
}

impl ContactThresholds {
    /// The training labels' thresholds (the default).
    pub const LABELS: ContactThresholds = ContactThresholds {
        height_on_m: PLANTED_HEIGHT_M,
        height_off_m: LIFTED_HEIGHT_M,
        speed_on_mps: 0.3,
        speed_off_mps: 0.5,
    };
    /// Height first, with a lenient speed gate: a retargeted paw skids a
    /// little at a run and would lose contact under the labels' 0.3 m/s
    /// (the gait phase's [`PhaseRules`](crate::PhaseRules) and the stride
    /// calibration in `docs/synthetic-data.md`).
    pub const HEIGHT_FIRST: ContactThresholds = ContactThresholds {
        height_on_m: PLANTED_HEIGHT_M,
        height_off_m: LIFTED_HEIGHT_M,
        speed_on_mps: 0.8,
        speed_off_mps: 1.2,
    };

    /// The contact state one frame later, for a paw that `was` in contact
    /// and is now `height_m` above its ground level moving at `speed_mps`:
    /// it enters below both `on` thresholds and stays until either `off`
    /// threshold is exceeded.
    pub fn next(&self, was: bool, height_m: f32, speed_mps: f32) -> bool {
        if was {
            height_m <= self.height_off_m && speed_mps <= self.speed_off_mps
        } else {
            height_m < self.height_on_m && speed_mps < self.speed_on_mps
        }
    }
}

/// Contact state of the four paws per frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FootContacts {
    pub frames: Vec<[bool; 4]>,
}

impl FootContacts {
    /// Contacts of a MANN-skeleton clip.
    pub fn detect(kin: &Kinematics, thresholds: &ContactThresholds) -> Self {
        Self::detect_joints(kin, mann::PAWS, thresholds)
    }

    /// Contacts of four paw joints of any skeleton (left hand, right hand,
    /// left foot, right foot).
    pub fn detect_joints(kin: &Kinematics, paws: [usize; 4], thresholds: &ContactThresholds) -> Self {
        let n = kin.frames();
        let mut frames = vec![[false; 4]; n];
        for (i, &paw) in paws.iter().enumerate() {
            let ground = paw_ground_level(kin, paw);
            let mut on = false;
            for (f, state) in frames.iter_mut().enumerate() {
                let h = kin.position(f, paw).y - ground;
                // Central difference: a paw at rest between two moving frames is not in contact.
                let (a, b) = (f.saturating_sub(1), (f + 1).min(n.saturating_sub(1)));
                let speed = if b > a {
                    (kin.position(b, paw) - kin.position(a, paw)).length() * kin.fps / (b - a) as f32
                } else {
                    0.0
                };
                on = thresholds.next(on, h, speed);
                state[i] = on;
            }
        }
        FootContacts { frames }
    }

    pub fn len(&self) -> usize {
        self.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    pub fn count(&self, frame: usize) -> usize {
        self.frames[frame].iter().filter(|c| **c).count()
    }
}

/// A paw's ground level: its 5th-percentile height over the clip, clamped
/// to 0–8 cm (a paw that never comes lower is not on the ground).
pub fn paw_ground_level(kin: &Kinematics, paw: usize) -> f32 {
    let mut h: Vec<f32> = (0..kin.frames()).map(|f| kin.position(f, paw).y).collect();
    if h.is_empty() {
        return 0.0;
    }
    h.sort_by(|a, b| a.total_cmp(b));
    h[h.len() / 20].clamp(0.0, 0.08)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hysteresis() {
        let t = ContactThresholds::default();
        assert!(t.next(false, 0.02, 0.1));
        assert!(!t.next(false, 0.04, 0.1));
        assert!(!t.next(false, 0.02, 0.4));
        assert!(t.next(true, 0.04, 0.4));
        assert!(!t.next(true, 0.06, 0.1));
        assert!(!t.next(true, 0.02, 0.6));
    }
}
