//! The skeleton the dog is sculpted around, and the MANN dog's standing
//! bind posture (joint names and parents from [`motion::Skeleton::mann`]).

use glam::{Mat3, Mat4, Quat, Vec3};

use crate::DogError;

/// A skeleton in its bind posture: what the dog is sculpted around.
#[derive(Clone, Debug, PartialEq)]
pub struct SkeletonDesc {
    pub names: Vec<String>,
    /// Parents come before children.
    pub parents: Vec<Option<usize>>,
    /// World transform of each joint in the bind posture (metres, y up).
    pub bind_world: Vec<Mat4>,
}

impl SkeletonDesc {
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    pub fn position(&self, joint: usize) -> Vec3 {
        self.bind_world[joint].w_axis.truncate()
    }

    /// Checks what sculpting and encoding rely on: one parent and one bind
    /// transform per name, parents before children, invertible finite bind
    /// transforms, names that can be written into glTF's JSON as they are.
    pub fn validate(&self) -> Result<(), DogError> {
        let n = self.names.len();
        if n == 0 || self.parents.len() != n || self.bind_world.len() != n {
            return Err(DogError::SkeletonShape {
                names: n,
                parents: self.parents.len(),
                bind_world: self.bind_world.len(),
            });
        }
        for (j, name) in self.names.iter().enumerate() {
            if name.is_empty() || name.chars().any(|c| c == '"' || c == '\\' || c.is_control()) {
                return Err(DogError::JointName { name: name.clone() });
            }
            if let Some(p) = self.parents[j]
                && p >= j
            {
                return Err(DogError::ParentOrder { joint: name.clone(), parent: p });
            }
            let m = self.bind_world[j];
            if !m.is_finite() || m.determinant().abs() < 1e-12 {
                return Err(DogError::BindTransform { joint: name.clone() });
            }
        }
        Ok(())
    }
}

/// Bind posture of the left side and the midline, metres, right-handed,
/// y up, facing +z, the dog's left at +x. Directions of the bones come from
/// the real dog's averaged idle pose (`poses/reference-poses.json`, mirrored
/// and left/right symmetrised), lengths from the MANN skeleton's rest
/// offsets (rounded to 0.1 mm; a test checks them against
/// [`motion::Skeleton::mann`]); the neck is raised 25° and the tail lifted
/// for a more alert silhouette.
pub(crate) const MANN_STANDING_LEFT: [(&str, [f32; 3]); 18] = [
    ("Hips", [0.0, 0.4626, 0.0]),
    ("Spine", [0.0, 0.4626, 0.0]),
    ("Spine1", [0.0, 0.4337, 0.1878]),
    ("Neck", [0.0, 0.4418, 0.4127]),
    ("Head", [0.0, 0.5408, 0.5117]),
    ("HeadSite", [0.0, 0.5113, 0.6791]),
    ("LeftShoulder", [0.043, 0.4091, 0.3877]),
    ("LeftArm", [0.0889, 0.3642, 0.4354]),
    ("LeftForeArm", [0.1059, 0.2557, 0.3304]),
    ("LeftHand", [0.0718, 0.0835, 0.3596]),
    ("LeftHandSite", [0.0604, 0.0200, 0.3916]),
    ("LeftUpLeg", [0.0478, 0.3865, -0.0606]),
    ("LeftLeg", [0.0628, 0.2513, 0.0237]),
    ("LeftFoot", [0.0414, 0.1263, -0.1041]),
    ("LeftFootSite", [0.0350, 0.0191, -0.1152]),
    ("Tail", [0.0, 0.4559, -0.0684]),
    ("Tail1", [0.0, 0.3711, -0.1533]),
    ("Tail1Site", [0.0, 0.3011, -0.2508]),
];

/// The MANN skeleton in the standing bind posture used for `assets/dog.glb`.
///
/// Joint names and parents are [`motion::Skeleton::mann`]'s (the network's
/// order). Joint frames follow the right-handed MANN convention (the BVH
/// mirrored in X, bones along local +X except Foot→FootSite along −Y): the
/// hips frame has +X backwards, +Y up, +Z to the left; Spine is the hips
/// frame turned 180° about Z (as in the capture); every other joint takes
/// its parent's frame turned by the smallest rotation that aims its bone at
/// its child.
pub fn mann_standing_skeleton() -> SkeletonDesc {
    let mann = motion::Skeleton::mann();
    let (names, parents) = (mann.names, mann.parents);
    let position = |name: &str| -> Vec3 {
        let (mirror, key) = match name.strip_prefix("Right") {
            Some(rest) => (true, format!("Left{rest}")),
            None => (false, name.to_string()),
        };
        let p =
            MANN_STANDING_LEFT.iter().find(|(n, _)| *n == key).map(|(_, p)| Vec3::from_array(*p)).unwrap_or(Vec3::ZERO);
        if mirror { Vec3::new(-p.x, p.y, p.z) } else { p }
    };
    let positions: Vec<Vec3> = names.iter().map(|n| position(n)).collect();
    let mut rotations = vec![Quat::IDENTITY; names.len()];
    for j in 0..names.len() {
        let name = names[j].as_str();
        rotations[j] = match (name, parents[j]) {
            ("Hips", _) => Quat::from_mat3(&Mat3::from_cols(-Vec3::Z, Vec3::Y, Vec3::X)),
            ("Spine", Some(p)) => rotations[p] * Quat::from_rotation_z(std::f32::consts::PI),
            (_, Some(p)) => {
                let child = (0..names.len()).find(|&c| parents[c] == Some(j));
                match child {
                    // End sites carry their parent's rotation.
                    None => rotations[p],
                    Some(c) => {
                        let axis = if names[c].ends_with("FootSite") { -Vec3::Y } else { Vec3::X };
                        let from = rotations[p] * axis;
                        let to = (positions[c] - positions[j]).normalize();
                        (Quat::from_rotation_arc(from, to) * rotations[p]).normalize()
                    }
                }
            }
            (_, None) => Quat::IDENTITY,
        };
    }
    let bind_world = positions.iter().zip(&rotations).map(|(p, r)| Mat4::from_rotation_translation(*r, *p)).collect();
    SkeletonDesc { names, parents, bind_world }
}
