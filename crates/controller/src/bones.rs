//! The display pose's geometry, on the MANN rig: joint rotations from the
//! network's axes, the skeleton's bone lengths, rotations aimed along the
//! displayed bones, and two-bone leg IK. The tools the post-processing
//! (`post`) and the terrain adaptation (`ground`) share.

use glam::{Mat3, Quat, Vec3};
use motion::{Leg, LegIk, MANN_JOINTS, Skeleton};

pub const JOINTS: usize = MANN_JOINTS.len();

/// A joint's world rotation from its forward (local +Z) and up (local +Y)
/// axes, orthonormalised around forward (as Unity's `LookRotation`).
pub fn rotation_from_axes(forward: Vec3, up: Vec3) -> Quat {
    let f = forward.try_normalize().unwrap_or(Vec3::Z);
    let x = up.cross(f).try_normalize().unwrap_or_else(|| f.any_orthonormal_vector());
    let y = f.cross(x);
    Quat::from_mat3(&Mat3::from_cols(x, y, f)).normalize()
}

/// Skeleton facts the post-processing needs, computed once.
#[derive(Debug, Clone)]
pub struct Rig {
    pub parents: [Option<usize>; JOINTS],
    pub offsets: [Vec3; JOINTS],
    pub lengths: [f32; JOINTS],
    /// The one child whose bone the joint's rotation must point along, for
    /// joints with exactly one non-zero-length child bone.
    pub aim_child: [Option<usize>; JOINTS],
}

impl Rig {
    pub fn mann() -> Self {
        let s = Skeleton::mann();
        let mut parents = [None; JOINTS];
        let mut offsets = [Vec3::ZERO; JOINTS];
        let mut lengths = [0.0; JOINTS];
        for j in 0..JOINTS {
            parents[j] = s.parents[j];
            offsets[j] = s.offsets[j];
            lengths[j] = s.offsets[j].length();
        }
        let mut aim_child = [None; JOINTS];
        for (p, aim) in aim_child.iter_mut().enumerate() {
            let mut kids = (0..JOINTS).filter(|&c| parents[c] == Some(p) && lengths[c] > 1e-6);
            if let (Some(c), None) = (kids.next(), kids.next()) {
                *aim = Some(c);
            }
        }
        Rig { parents, offsets, lengths, aim_child }
    }
}

/// Positions with the skeleton's bone lengths: each bone keeps the network's
/// direction (parent → child) and gets its rest length, parents first.
pub fn fix_bone_lengths(rig: &Rig, raw: &[Vec3; JOINTS], rot: &[Quat; JOINTS], out: &mut [Vec3; JOINTS]) {
    out[0] = raw[0];
    for j in 1..JOINTS {
        let p = rig.parents[j].unwrap_or(0);
        let len = rig.lengths[j];
        if len < 1e-6 {
            out[j] = out[p];
            continue;
        }
        let dir = (raw[j] - raw[p]).try_normalize().unwrap_or_else(|| (rot[p] * rig.offsets[j]) / len);
        out[j] = out[p] + dir * len;
    }
}

/// Turns each joint with a single child bone so that its rest offset points
/// along the displayed bone: skinned meshes then follow the positions.
pub fn aim_rotations(rig: &Rig, pos: &[Vec3; JOINTS], rot: &mut [Quat; JOINTS]) {
    for p in 0..JOINTS {
        if let Some(c) = rig.aim_child[p] {
            let from = (rot[p] * rig.offsets[c]).try_normalize();
            let to = (pos[c] - pos[p]).try_normalize();
            if let (Some(from), Some(to)) = (from, to) {
                rot[p] = (Quat::from_rotation_arc(from, to) * rot[p]).normalize();
            }
        }
    }
}

/// Two-bone IK on one leg ([`LegIk`]): moves the paw site to `goal` by
/// bending the upper two bones in their current plane (the top joint stays
/// put, the lowest segment stays rigid), and turns the rotations of the top
/// and middle joints with their bones.
pub fn solve_leg(leg: &Leg, goal: Vec3, pos: &mut [Vec3; JOINTS], rot: &mut [Quat; JOINTS]) {
    let (a, b, c) = (pos[leg.top], pos[leg.mid], pos[leg.low]);
    let (l1, l2) = ((b - a).length(), (c - b).length());
    if l1 < 1e-6 || l2 < 1e-6 {
        return;
    }
    let solved = LegIk {
        top_ws: a,
        paw_target_ws: goal,
        foot_ws: pos[leg.site] - c,
        upper_len_m: l1,
        lower_len_m: l2,
        // The knee stays on the side it was.
        pole_ws: b - a,
        // A little slack at full stretch, where the knee direction is undefined.
        max_reach_m: l1 + l2 - 1e-4,
    }
    .solve();
    let turn = |from: Vec3, to: Vec3| match (from.try_normalize(), to.try_normalize()) {
        (Some(f), Some(t)) => Quat::from_rotation_arc(f, t),
        _ => Quat::IDENTITY,
    };
    rot[leg.top] = (turn(b - a, solved.mid_ws - a) * rot[leg.top]).normalize();
    rot[leg.mid] = (turn(c - b, solved.low_ws - solved.mid_ws) * rot[leg.mid]).normalize();
    pos[leg.mid] = solved.mid_ws;
    pos[leg.low] = solved.low_ws;
    pos[leg.site] = solved.paw_ws;
}

#[cfg(test)]
mod tests {
    use super::*;
    use motion::LEGS;

    #[test]
    fn axes_round_trip() {
        let q = Quat::from_euler(glam::EulerRot::YXZ, 0.3, -0.7, 1.1);
        let back = rotation_from_axes(q * Vec3::Z, q * Vec3::Y);
        assert!(back.angle_between(q) < 1e-4, "{back} vs {q}");
    }

    #[test]
    fn leg_ik_reaches_the_goal_and_keeps_lengths() {
        let rig = Rig::mann();
        let mut pos = [Vec3::ZERO; JOINTS];
        let mut rot = [Quat::IDENTITY; JOINTS];
        // A bent hind leg hanging from the hip.
        pos[16] = Vec3::new(0.0, 0.45, 0.0);
        pos[17] = Vec3::new(0.0, 0.32, 0.09);
        pos[18] = Vec3::new(0.0, 0.15, 0.03);
        pos[19] = Vec3::new(0.0, 0.04, 0.05);
        let lens = [(pos[17] - pos[16]).length(), (pos[18] - pos[17]).length(), (pos[19] - pos[18]).length()];
        let goal = pos[19] + Vec3::new(0.03, -0.02, -0.04);
        solve_leg(&LEGS[2], goal, &mut pos, &mut rot);
        assert!((pos[19] - goal).length() < 1e-4, "paw at {} not {goal}", pos[19]);
        let after = [(pos[17] - pos[16]).length(), (pos[18] - pos[17]).length(), (pos[19] - pos[18]).length()];
        for (a, b) in lens.iter().zip(after) {
            assert!((a - b).abs() < 1e-4);
        }
        // The knee stays in front (+z) of the hip→hock line, as it was.
        assert!(pos[17].z > 0.04, "knee flipped: {}", pos[17]);
        let _ = rig;
    }

    #[test]
    fn bone_lengths_are_fixed_along_the_network_directions() {
        let rig = Rig::mann();
        let rest = Skeleton::mann().rest_positions();
        let mut raw = [Vec3::ZERO; JOINTS];
        for j in 0..JOINTS {
            raw[j] = rest[j] * 1.2 + Vec3::new(0.0, 0.5, 0.0);
        }
        let rot = [Quat::IDENTITY; JOINTS];
        let mut out = [Vec3::ZERO; JOINTS];
        fix_bone_lengths(&rig, &raw, &rot, &mut out);
        for j in 1..JOINTS {
            let p = rig.parents[j].unwrap();
            assert!(((out[j] - out[p]).length() - rig.lengths[j]).abs() < 1e-5, "{}", MANN_JOINTS[j]);
        }
    }
}
