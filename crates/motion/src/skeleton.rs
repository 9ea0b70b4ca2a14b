//! Skeletons: joint names, parents and rest offsets, and the 27-joint MANN dog.

use glam::Vec3;

/// A joint hierarchy. Joints are stored parents-before-children, so a single
/// forward pass computes forward kinematics.
#[derive(Debug, Clone, PartialEq)]
pub struct Skeleton {
    pub names: Vec<String>,
    /// `None` for the root.
    pub parents: Vec<Option<usize>>,
    /// Rest translation from the parent joint, in the parent's frame (metres).
    pub offsets: Vec<Vec3>,
}

/// The 27 joints of the MANN network, in the network's order (which is also
/// the depth-first order of the original BVH files).
pub const MANN_JOINTS: [&str; 27] = [
    "Hips",
    "Spine",
    "Spine1",
    "Neck",
    "Head",
    "HeadSite",
    "LeftShoulder",
    "LeftArm",
    "LeftForeArm",
    "LeftHand",
    "LeftHandSite",
    "RightShoulder",
    "RightArm",
    "RightForeArm",
    "RightHand",
    "RightHandSite",
    "LeftUpLeg",
    "LeftLeg",
    "LeftFoot",
    "LeftFootSite",
    "RightUpLeg",
    "RightLeg",
    "RightFoot",
    "RightFootSite",
    "Tail",
    "Tail1",
    "Tail1Site",
];

pub mod mann;

const MANN_PARENTS: [Option<usize>; 27] = [
    None,
    Some(0),
    Some(1),
    Some(2),
    Some(3),
    Some(4),
    Some(2),
    Some(6),
    Some(7),
    Some(8),
    Some(9),
    Some(2),
    Some(11),
    Some(12),
    Some(13),
    Some(14),
    Some(0),
    Some(16),
    Some(17),
    Some(18),
    Some(0),
    Some(20),
    Some(21),
    Some(22),
    Some(0),
    Some(24),
    Some(25),
];

/// Rest offsets of the MANN dog in metres, right-handed: the OFFSETs of
/// `mocap/mann-dog/D1_*.bvh` (identical in all four files) divided by 100
/// with X negated (the files are left-handed). Bones point along +X at rest.
// The digits are the files' own (they print 22.499999 cm), kept for traceability.
#[allow(clippy::excessive_precision)]
const MANN_OFFSETS: [[f32; 3]; 27] = [
    [0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0],
    [0.19, 0.0, 0.0],
    [0.22499999, 0.00600006, 0.0],
    [0.14, 0.00030878, 0.0],
    [0.17, -0.00000009, 0.00000001],
    [0.19799997, 0.03700007, 0.04299999],
    [0.08, -0.00000002, -0.00000001],
    [0.15199999, 0.0, 0.0],
    [0.17799999, 0.0, 0.0],
    [0.072, 0.0, 0.0],
    [0.19799997, 0.03700004, -0.04300001],
    [0.08, 0.00151654, 0.00000001],
    [0.152, 0.0, 0.0],
    [0.17799999, 0.0, 0.0],
    [0.072, 0.0, 0.0],
    [0.05984253, -0.07665994, 0.04788795],
    [0.16, 0.0, 0.0],
    [0.17999999, 0.0, 0.0],
    [0.00000006, -0.108, 0.00000005],
    [0.05984254, -0.0766598, -0.04788785],
    [0.16, 0.0, 0.0],
    [0.17999999, 0.0, 0.0],
    [0.00000002, -0.108, 0.00000001],
    [0.0683696, -0.00722571, 0.0],
    [0.12, 0.00000002, 0.00000005],
    [0.12, 0.0, 0.0],
];

impl Skeleton {
    /// The 27-joint MANN dog with the real dog's rest proportions (hips
    /// stand about 0.46 m high in its clips).
    pub fn mann() -> Self {
        Skeleton {
            names: MANN_JOINTS.iter().map(|s| s.to_string()).collect(),
            parents: MANN_PARENTS.to_vec(),
            offsets: MANN_OFFSETS.iter().map(|o| Vec3::from_array(*o)).collect(),
        }
    }

    pub fn len(&self) -> usize {
        self.names.len()
    }

    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    pub fn children(&self, joint: usize) -> impl Iterator<Item = usize> + '_ {
        self.parents.iter().enumerate().filter(move |(_, p)| **p == Some(joint)).map(|(i, _)| i)
    }

    /// Length of the bone from the joint's parent to the joint.
    pub fn bone_length(&self, joint: usize) -> f32 {
        self.offsets[joint].length()
    }

    /// The joint that swaps with `joint` under left/right mirroring
    /// (`Left*` ↔ `Right*`, anything else maps to itself).
    pub fn mirror_of(&self, joint: usize) -> usize {
        let name = &self.names[joint];
        let other = if let Some(rest) = name.strip_prefix("Left") {
            format!("Right{rest}")
        } else if let Some(rest) = name.strip_prefix("Right") {
            format!("Left{rest}")
        } else {
            return joint;
        };
        self.index_of(&other).unwrap_or(joint)
    }

    /// World positions of the rest pose (all local rotations identity).
    pub fn rest_positions(&self) -> Vec<Vec3> {
        let mut out: Vec<Vec3> = Vec::with_capacity(self.len());
        for j in 0..self.len() {
            let p = self.parents[j].map(|p| out[p]).unwrap_or(Vec3::ZERO);
            out.push(p + self.offsets[j]);
        }
        out
    }
}
