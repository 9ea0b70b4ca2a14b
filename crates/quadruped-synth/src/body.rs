//! The pose solver: from a body description in world space (pelvis frame,
//! bone directions of spine, neck, head and tail, paw targets) to local
//! joint rotations on the MANN skeleton. Every joint gets a rotation only,
//! over the skeleton's rest offsets, so forward kinematics keeps the bone
//! lengths exactly; the legs are solved by `motion`'s leg IK ([`LegIk`]),
//! the foot segment first swung into reach.

use glam::{Quat, Vec3};
use motion::Skeleton;
use motion::rig::{LegIk, REST_LATERALS, align};
use motion::{LEGS, Leg};

/// The body of one frame, in world space.
#[derive(Debug, Clone, Copy)]
pub struct BodyPose {
    pub hips: Vec3,
    /// World rotation of the Hips joint.
    pub pelvis: Quat,
    /// Unit directions of the bones Spine→Spine1, Spine1→Neck, Neck→Head, Head→HeadSite.
    pub spine_dir: Vec3,
    pub chest_dir: Vec3,
    pub neck_dir: Vec3,
    pub head_dir: Vec3,
    /// The body's left at the shoulders and at the hips (twist of the bones).
    pub fore_left: Vec3,
    pub hind_left: Vec3,
    /// Shoulder blade directions (LeftShoulder→LeftArm, RightShoulder→RightArm).
    pub scapula_dir: [Vec3; 2],
    /// Paw site targets and lowest-segment directions (towards the paw).
    pub paws: [Vec3; 4],
    pub low_dirs: [Vec3; 4],
    /// Where each elbow or knee bends to.
    pub poles: [Vec3; 4],
    pub tail_dirs: [Vec3; 2],
}

/// Solves [`BodyPose`]s on the MANN skeleton. Built once per take.
#[derive(Debug, Clone)]
pub struct PoseSolver {
    skeleton: Skeleton,
    /// Rest direction from each joint to the child it aims at, in its own frame.
    rest_aim: [Vec3; 27],
    rest_lateral: [Vec3; 27],
}

/// Result of one solve: local rotations (the clip's) and world positions.
#[derive(Debug, Clone, Copy)]
pub struct SolvedPose {
    pub local: [Quat; 27],
    pub world_rot: [Quat; 27],
    pub positions: [Vec3; 27],
    /// How far each paw ended from its target (non-zero only when out of reach).
    pub paw_miss_m: [f32; 4],
}

impl PoseSolver {
    pub fn new(skeleton: Skeleton) -> Self {
        let mut rest_aim = [Vec3::X; 27];
        for (j, aim) in rest_aim.iter_mut().enumerate() {
            // Sites and the Hips have no aim; every other joint aims at its only
            // chained child (the first child in the skeleton's order).
            if let Some(c) = skeleton.children(j).next() {
                *aim = skeleton.offsets[c].try_normalize().unwrap_or(Vec3::X);
            }
        }
        // The real dog's twist per joint, as retargeting measured it.
        let rest_lateral = REST_LATERALS.map(Vec3::from_array);
        PoseSolver { skeleton, rest_aim, rest_lateral }
    }

    pub fn skeleton(&self) -> &Skeleton {
        &self.skeleton
    }

    pub fn solve(&self, body: &BodyPose) -> SolvedPose {
        use motion::skeleton::mann::{HEAD, HIPS, LEFT_SHOULDER, NECK, RIGHT_SHOULDER, SPINE, SPINE1, TAIL, TAIL1};
        let sk = &self.skeleton;
        let mut world_rot = [Quat::IDENTITY; 27];
        let mut pos = [Vec3::ZERO; 27];
        let mut dir: [Option<Vec3>; 27] = [None; 27];
        let mut paw_miss_m = [0.0; 4];
        dir[SPINE] = Some(body.spine_dir);
        dir[SPINE1] = Some(body.chest_dir);
        dir[NECK] = Some(body.neck_dir);
        dir[HEAD] = Some(body.head_dir);
        dir[LEFT_SHOULDER] = Some(body.scapula_dir[0]);
        dir[RIGHT_SHOULDER] = Some(body.scapula_dir[1]);
        dir[TAIL] = Some(body.tail_dirs[0]);
        dir[TAIL1] = Some(body.tail_dirs[1]);
        world_rot[HIPS] = body.pelvis.normalize();
        pos[HIPS] = body.hips;
        for j in 1..sk.len() {
            let p = sk.parents[j].unwrap_or(0);
            pos[j] = pos[p] + world_rot[p] * sk.offsets[j];
            if let Some(i) = LEGS.iter().position(|l| l.top == j) {
                let leg = &LEGS[i];
                let (dirs, miss) = self.leg_ik(leg, pos[j], body.paws[i], body.low_dirs[i], body.poles[i]);
                paw_miss_m[i] = miss;
                for (k, d) in [leg.top, leg.mid, leg.low].into_iter().zip(dirs) {
                    dir[k] = Some(d);
                }
            }
            let lateral = if j <= 15 { body.fore_left } else { body.hind_left };
            world_rot[j] = match dir[j] {
                Some(d) => align(self.rest_aim[j], self.rest_lateral[j], d, lateral).unwrap_or(world_rot[p]),
                None => world_rot[p],
            };
        }
        let mut local = [Quat::IDENTITY; 27];
        local[HIPS] = world_rot[HIPS];
        for j in 1..sk.len() {
            let p = sk.parents[j].unwrap_or(0);
            local[j] = (world_rot[p].inverse() * world_rot[j]).normalize();
        }
        SolvedPose { local, world_rot, positions: pos, paw_miss_m }
    }

    /// 3-segment leg IK: the lowest segment keeps its given direction (bent
    /// towards the top when the paw is far), the upper two bend towards the
    /// pole. Returns the three bone directions and how far the paw misses.
    fn leg_ik(&self, leg: &Leg, top: Vec3, paw: Vec3, low_dir: Vec3, pole: Vec3) -> ([Vec3; 3], f32) {
        let sk = &self.skeleton;
        let (l1, l2, l3) = (sk.bone_length(leg.mid), sk.bone_length(leg.low), sk.bone_length(leg.site));
        let max_upper = (l1 + l2) * 0.995;
        let mut d3 = low_dir.try_normalize().unwrap_or(Vec3::NEG_Y);
        let straight = (paw - top).try_normalize().unwrap_or(Vec3::NEG_Y);
        // A paw far from the top: swing the lowest segment into line until the ankle is in reach.
        for _ in 0..12 {
            if (paw - d3 * l3 - top).length() <= max_upper {
                break;
            }
            d3 = d3.lerp(straight, 0.3).normalize();
        }
        let solved = LegIk {
            top_ws: top,
            paw_target_ws: paw,
            foot_ws: d3 * l3,
            upper_len_m: l1,
            lower_len_m: l2,
            pole_ws: pole,
            max_reach_m: max_upper,
        }
        .solve();
        ([solved.mid_ws - top, solved.low_ws - solved.mid_ws, d3], solved.miss_m)
    }
}
