//! The leg IK shared by the generator (`quadruped-synth`), retargeting
//! ([`retarget`](mod@crate::retarget)) and the controller's display
//! post-processing.
//!
//! * the four leg chains ([`LEGS`], [`Leg`]; their home is
//!   [`skeleton::mann`](crate::skeleton::mann), re-exported here for the
//!   callers that name them through `rig`);
//! * [`LegIk`]: two-bone IK of one leg with a rigid foot, a pole vector that
//!   picks the bend, and the result's reach and miss reported, after
//!   ozz-animation's `IKTwoBoneJob`;
//! * [`align`]: the rotation that takes a joint's rest aim and lateral axes
//!   onto wanted ones.

use glam::{Mat3, Quat, Vec3};

pub use crate::skeleton::mann::{LEGS, Leg, find_paw_sites};

/// Each joint's lateral axis in its own frame (the joint-space direction of
/// the body's left) on the MANN captures, so that solved joints get the
/// twist, hence the forward/up axes, of the real dog: measured with
/// [`calibrate_rest_laterals`](crate::retarget::calibrate_rest_laterals)
/// over the four `mocap/mann-dog/D1_*.bvh` clips (sites and unused entries: +Z).
pub const REST_LATERALS: [[f32; 3]; 27] = include!("rest_laterals.in");

/// Two-bone IK of one leg: the top joint stays, the middle joint bends
/// towards the pole, the foot segment (lower joint → paw site) is moved
/// rigidly so that the paw lands on its target.
///
/// Every position and direction is in one frame, the caller's (world space,
/// `_ws`, in all callers of this workspace); lengths are metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegIk {
    /// Position of the chain's fixed top joint (shoulder or hip).
    pub top_ws: Vec3,
    /// Where the paw site should go.
    pub paw_target_ws: Vec3,
    /// The foot segment, kept as it is: lower joint (wrist, hock) → paw site.
    pub foot_ws: Vec3,
    /// Bone lengths top → middle and middle → lower joint.
    pub upper_len_m: f32,
    pub lower_len_m: f32,
    /// Where the middle joint bends to; only its part perpendicular to the
    /// line from the top joint to the lower joint counts.
    pub pole_ws: Vec3,
    /// The longest top → lower joint distance the solver uses (at most
    /// `upper_len_m + lower_len_m`): the slack kept at full stretch, where
    /// the bend direction becomes undefined.
    pub max_reach_m: f32,
}

/// The solved leg.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegIkSolution {
    /// New positions of the middle joint, the lower joint and the paw site.
    pub mid_ws: Vec3,
    pub low_ws: Vec3,
    pub paw_ws: Vec3,
    /// Distance from the paw to its target (m).
    pub miss_m: f32,
    /// The lower joint's goal lay within reach (neither beyond `max_reach_m`
    /// nor closer than the fully folded leg); when it did not, the leg points
    /// at it as far as it goes and `miss_m` says by how much it falls short.
    pub reached: bool,
}

impl LegIk {
    /// Folded closer than this to the bone length difference, the bend
    /// direction is undefined.
    const FOLD_SLACK_M: f32 = 1e-4;

    pub fn solve(&self) -> LegIkSolution {
        let (l1, l2) = (self.upper_len_m, self.lower_len_m);
        let top = self.top_ws;
        let low_goal = self.paw_target_ws - self.foot_ws;
        let to_goal = low_goal - top;
        // The target on the top joint leaves no direction: hang the leg down.
        let u = to_goal.try_normalize().unwrap_or(Vec3::NEG_Y);
        let goal_dist = to_goal.length();
        let min = (l1 - l2).abs() + Self::FOLD_SLACK_M;
        // A degenerate leg (a bone shorter than the slack) must not panic in `clamp`.
        let max = self.max_reach_m.max(min);
        let dist = goal_dist.clamp(min, max);
        let pole = self.pole_ws;
        let v = (pole - u * pole.dot(u)).try_normalize().unwrap_or_else(|| u.any_orthonormal_vector());
        // Law of cosines: the middle joint's distance along and across the top → goal line.
        let along = (l1 * l1 - l2 * l2 + dist * dist) / (2.0 * dist);
        let across = (l1 * l1 - along * along).max(0.0).sqrt();
        let mid = top + u * along + v * across;
        let low = top + u * dist;
        let paw = low + self.foot_ws;
        LegIkSolution {
            mid_ws: mid,
            low_ws: low,
            paw_ws: paw,
            miss_m: (paw - self.paw_target_ws).length(),
            reached: (min..=max).contains(&goal_dist),
        }
    }
}

/// Rotation taking the rest frame (aim `rest_aim`, lateral `rest_lateral`)
/// onto (aim `aim`, lateral `lateral`): the aim axes match exactly, the
/// laterals as far as they are perpendicular to the aims. `None` when an aim
/// is zero or a lateral parallel to its aim.
pub fn align(rest_aim: Vec3, rest_lateral: Vec3, aim: Vec3, lateral: Vec3) -> Option<Quat> {
    let basis = |x: Vec3, y: Vec3| -> Option<Mat3> {
        let x = x.try_normalize()?;
        let y = (y - x * y.dot(x)).try_normalize()?;
        Some(Mat3::from_cols(x, y, x.cross(y)))
    };
    let from = basis(rest_aim, rest_lateral)?;
    let to = basis(aim, lateral)?;
    Some(Quat::from_mat3(&(to * from.transpose())).normalize())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hind_leg(target: Vec3) -> LegIk {
        LegIk {
            top_ws: Vec3::new(0.0, 0.45, 0.0),
            paw_target_ws: target,
            foot_ws: Vec3::new(0.0, -0.1, 0.02),
            upper_len_m: 0.16,
            lower_len_m: 0.18,
            pole_ws: Vec3::Z,
            max_reach_m: 0.34 - 1e-4,
        }
    }

    #[test]
    fn a_reachable_paw_lands_on_its_target_with_the_bones_kept() {
        let ik = hind_leg(Vec3::new(0.03, 0.05, 0.06));
        let s = ik.solve();
        assert!(s.reached);
        assert!(s.miss_m < 1e-5 && (s.paw_ws - ik.paw_target_ws).length() < 1e-5, "{s:?}");
        assert!(((s.mid_ws - ik.top_ws).length() - 0.16).abs() < 1e-5);
        assert!(((s.low_ws - s.mid_ws).length() - 0.18).abs() < 1e-5);
        assert_eq!(s.paw_ws - s.low_ws, ik.foot_ws);
        // The knee bends towards the pole (+Z), off the top → hock line.
        let line = (s.low_ws - ik.top_ws).normalize();
        let off = (s.mid_ws - ik.top_ws) - line * (s.mid_ws - ik.top_ws).dot(line);
        assert!(off.z > 0.02, "{off}");
        let flipped = LegIk { pole_ws: Vec3::NEG_Z, ..ik }.solve();
        assert!(flipped.mid_ws.z < s.mid_ws.z && flipped.miss_m < 1e-5);
    }

    #[test]
    fn a_paw_out_of_reach_is_reported_with_its_miss() {
        let ik = hind_leg(Vec3::new(0.0, -0.4, 0.1));
        let s = ik.solve();
        assert!(!s.reached);
        let expected = (ik.paw_target_ws - ik.foot_ws - ik.top_ws).length() - ik.max_reach_m;
        assert!((s.miss_m - expected).abs() < 1e-4, "{} vs {expected}", s.miss_m);
        // Stretched straight at the goal.
        assert!(((s.low_ws - ik.top_ws).length() - ik.max_reach_m).abs() < 1e-5);
        let folded = hind_leg(ik.top_ws + ik.foot_ws).solve();
        assert!(!folded.reached && folded.paw_ws.is_finite());
    }

    #[test]
    fn align_maps_the_rest_axes_onto_the_wanted_ones() {
        let (a, l) = (Vec3::X, Vec3::Z);
        let (d, m) = (Vec3::new(0.0, -1.0, 0.2).normalize(), Vec3::new(1.0, 0.0, 0.0));
        let q = align(a, l, d, m).unwrap();
        assert!((q * a - d).length() < 1e-5);
        let m_perp = (m - d * m.dot(d)).normalize();
        assert!((q * l - m_perp).length() < 1e-5);
        assert_eq!(align(Vec3::ZERO, l, d, m), None);
        assert_eq!(align(a, a, d, m), None);
    }
}
