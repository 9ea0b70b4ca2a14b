//! Rig maps and position-based retargeting onto the 27-joint MANN dog.
//!
//! Each MANN joint is driven by one source joint. Per frame, every MANN
//! joint's world rotation is chosen so that its bone points where the source
//! bone points (aim) and its lateral axis follows the body's left (twist);
//! forward kinematics with the MANN rest offsets then keeps the target bone
//! lengths exactly. The result is an ordinary [`Clip`] on [`Skeleton::mann`],
//! so forward/up axes and everything downstream come out as for a MANN capture.

use std::collections::BTreeMap;
use std::path::Path;

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::bvh::{BvhImport, Handedness};
use crate::clip::{Clip, MANN_FPS};
use crate::rig::{LegIk, REST_LATERALS, align};
use crate::skeleton::mann::{LEGS, Leg};
use crate::skeleton::{MANN_JOINTS, Skeleton, mann};

/// Which source joint drives each MANN joint, and how to read the source.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigMap {
    pub name: String,
    /// Handedness of the source files.
    pub handedness: Handedness,
    /// Source file units → metres (0.01 for centimetres).
    pub unit_scale: f32,
    /// Source metres → MANN metres: scales the root motion so that a larger
    /// dog's strides fit the MANN dog's legs (about the ratio of hip heights).
    pub scale: f32,
    /// Shift every frame vertically so that the lowest paw over the clip
    /// (5th percentile) sits at this height; `None` keeps the source height.
    #[serde(default)]
    pub ground_height: Option<f32>,
    /// What the pelvis aims at: `spine` (Hips → Spine1, for rigs whose hip
    /// joints sit level with the pelvis) or `thighs` (the midpoint of the hip
    /// joints, exact for rigs shaped like the MANN dog).
    #[serde(default)]
    pub pelvis_aim: PelvisAim,
    /// Solve each leg with two-bone IK so that the paws land where the
    /// source's paws are (keeps foot contacts when leg proportions differ).
    #[serde(default)]
    pub leg_ik: bool,
    /// Source joints that drive nothing (helpers), `*` wildcards allowed.
    #[serde(default)]
    pub ignore: Vec<String>,
    /// MANN joint name → source joint name, for all 27 MANN joints.
    pub joints: BTreeMap<String, String>,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PelvisAim {
    #[default]
    Spine,
    Thighs,
}

#[derive(Debug, Error)]
pub enum RigMapError {
    #[error("{file}: cannot read the rig map: {message}")]
    Read { file: String, message: String },
    #[error("{file}: invalid rig map: {message}")]
    Invalid { file: String, message: String },
    #[error("rig map `{map}`: source joint `{source_joint}` (for `{joint}`) is not in the clip's skeleton")]
    MissingSourceJoint { map: String, joint: String, source_joint: String },
}

impl RigMap {
    /// Read a rig map from a `.toml` or `.json` file.
    pub fn read(path: &Path) -> Result<RigMap, RigMapError> {
        let file = path.display().to_string();
        let text = crate::limits::read_text(path, crate::limits::MAX_RIG_MAP_BYTES)
            .map_err(|message| RigMapError::Read { file: file.clone(), message })?;
        let map: RigMap = if path.extension().is_some_and(|e| e == "json") {
            serde_json::from_str(&text)
                .map_err(|e| RigMapError::Invalid { file: file.clone(), message: e.to_string() })?
        } else {
            toml::from_str(&text).map_err(|e| RigMapError::Invalid { file: file.clone(), message: e.to_string() })?
        };
        map.validate().map_err(|message| RigMapError::Invalid { file, message })?;
        Ok(map)
    }

    /// Every MANN joint mapped, no unknown MANN joint, no mapped joint ignored, scales positive.
    pub fn validate(&self) -> Result<(), String> {
        for j in MANN_JOINTS {
            if !self.joints.contains_key(j) {
                return Err(format!("MANN joint `{j}` has no source joint"));
            }
        }
        for (j, s) in &self.joints {
            if !MANN_JOINTS.contains(&j.as_str()) {
                return Err(format!("`{j}` is not a MANN joint"));
            }
            if self.is_ignored(s) {
                return Err(format!("`{s}` drives `{j}` but matches an ignore pattern"));
            }
        }
        // Ranges far beyond any real rig, so that a typo or a NaN is an error
        // here rather than NaN features in every row of a dataset.
        let ranges = [("unit_scale", self.unit_scale, 1e-6, 1e3), ("scale", self.scale, 1e-3, 1e3)];
        for (field, v, lo, hi) in ranges {
            if !(lo..=hi).contains(&v) {
                return Err(format!("`{field}` = {v}: expected a number from {lo} to {hi}"));
            }
        }
        if let Some(g) = self.ground_height
            && !(-10.0..=10.0).contains(&g)
        {
            return Err(format!("`ground_height` = {g}: expected metres from -10 to 10"));
        }
        Ok(())
    }

    pub fn is_ignored(&self, source_joint: &str) -> bool {
        self.ignore.iter().any(|p| wildcard_match(p, source_joint))
    }

    /// How to import the source BVH files of this rig.
    pub fn bvh_import(&self) -> BvhImport {
        BvhImport { unit_scale: self.unit_scale, handedness: self.handedness, target_fps: Some(MANN_FPS) }
    }

    /// The identity map for clips already on the MANN skeleton.
    pub fn identity() -> RigMap {
        RigMap {
            name: "mann".into(),
            handedness: Handedness::LeftHanded,
            unit_scale: 0.01,
            scale: 1.0,
            ground_height: None,
            pelvis_aim: PelvisAim::Thighs,
            leg_ik: false,
            ignore: Vec::new(),
            joints: MANN_JOINTS.iter().map(|j| (j.to_string(), j.to_string())).collect(),
        }
    }
}

/// `*` matches any run of characters.
fn wildcard_match(pattern: &str, s: &str) -> bool {
    let parts: Vec<&str> = pattern.split('*').collect();
    if parts.len() == 1 {
        return pattern == s;
    }
    let mut rest = s;
    for (i, part) in parts.iter().enumerate() {
        if i == 0 {
            match rest.strip_prefix(part) {
                Some(r) => rest = r,
                None => return false,
            }
        } else if i == parts.len() - 1 {
            return rest.ends_with(part);
        } else {
            match rest.find(part) {
                Some(k) => rest = &rest[k + part.len()..],
                None => return false,
            }
        }
    }
    true
}

/// The joint each MANN joint aims its bone at, `None` for sites (which keep
/// their parent's rotation). Hips aims between the thighs so that both hip
/// joints land where the source's do.
const AIM: [Option<Aim>; 27] = {
    use Aim::*;
    [
        Some(HipsMid),
        Some(Joint(2)),
        Some(Joint(3)),
        Some(Joint(4)),
        Some(Joint(5)),
        None,
        Some(Joint(7)),
        Some(Joint(8)),
        Some(Joint(9)),
        Some(Joint(10)),
        None,
        Some(Joint(12)),
        Some(Joint(13)),
        Some(Joint(14)),
        Some(Joint(15)),
        None,
        Some(Joint(17)),
        Some(Joint(18)),
        Some(Joint(19)),
        None,
        Some(Joint(21)),
        Some(Joint(22)),
        Some(Joint(23)),
        None,
        Some(Joint(25)),
        Some(Joint(26)),
        None,
    ]
};

#[derive(Debug, Clone, Copy)]
enum Aim {
    Joint(usize),
    HipsMid,
}

/// Which body lateral sets each joint's twist: the thighs' for the pelvis,
/// hind legs and tail, the shoulders' for the chest, front legs and head.
fn uses_front_lateral(j: usize) -> bool {
    (1..=15).contains(&j)
}

/// Measure the rest laterals that retargeting uses (`rest_laterals.in`) on
/// a clip of the MANN skeleton: per joint, the body's left (thighs or
/// shoulders) seen from the joint, perpendicular to its bone, averaged over
/// frames. Returns unnormalised sums so that clips
/// can be pooled.
pub fn calibrate_rest_laterals(clip: &Clip, pelvis_aim: PelvisAim) -> [Vec3; 27] {
    let rest = Skeleton::mann().rest_positions();
    let kin = clip.kinematics();
    let mut sum = [Vec3::ZERO; 27];
    for f in 0..clip.frames() {
        let p = |j: usize| kin.position(f, j);
        let hind = p(mann::LEFT_UP_LEG) - p(mann::RIGHT_UP_LEG);
        let front = p(mann::LEFT_SHOULDER) - p(mann::RIGHT_SHOULDER);
        for (j, acc) in sum.iter_mut().enumerate() {
            let Some(a) = aim_rest(j, pelvis_aim, &rest) else { continue };
            let a = a.normalize_or_zero();
            let lateral = if uses_front_lateral(j) { front } else { hind };
            let v = kin.rotation(f, j).inverse() * lateral;
            *acc += (v - a * v.dot(a)).normalize_or_zero();
        }
    }
    sum
}

fn aim_of(j: usize, pelvis_aim: PelvisAim) -> Option<Aim> {
    match (j, pelvis_aim) {
        (mann::HIPS, PelvisAim::Spine) => Some(Aim::Joint(mann::SPINE1)),
        _ => AIM[j],
    }
}

/// Direction Hips → Spine1 in the Hips frame, averaged over the four
/// `mocap/mann-dog/D1_*.bvh` clips (`examples/calibrate.rs`): the MANN
/// spine joint is twisted, so this is not the rest offset's +X.
const PELVIS_SPINE_AIM: Vec3 = Vec3::new(-0.8342, -0.5513, 0.0149);

fn aim_rest(j: usize, pelvis_aim: PelvisAim, rest: &[Vec3]) -> Option<Vec3> {
    if j == mann::HIPS && pelvis_aim == PelvisAim::Spine {
        return Some(PELVIS_SPINE_AIM);
    }
    Some(match aim_of(j, pelvis_aim)? {
        Aim::Joint(c) => rest[c] - rest[j],
        Aim::HipsMid => (rest[mann::LEFT_UP_LEG] + rest[mann::RIGHT_UP_LEG]) * 0.5 - rest[j],
    })
}

/// Two-bone IK for one leg so that its paw lands on the (scaled) source paw:
/// the lowest bone keeps the source's direction, the two upper bones bend
/// towards where the source's middle joint (knee, elbow) points. Returns the
/// bone direction of the chain's three joints.
fn leg_ik(target: &Skeleton, leg: &Leg, top: Vec3, s: &[Vec3; 27]) -> [(usize, Vec3); 3] {
    let [j0, j1, j2, j3] = leg.chain();
    let (l1, l2, l3) = (target.bone_length(j1), target.bone_length(j2), target.bone_length(j3));
    let foot_dir = (s[j3] - s[j2]).try_normalize().unwrap_or(Vec3::NEG_Y);
    let solved = LegIk {
        top_ws: top,
        paw_target_ws: s[j3],
        foot_ws: foot_dir * l3,
        upper_len_m: l1,
        lower_len_m: l2,
        pole_ws: s[j1] - s[j0],
        max_reach_m: l1 + l2 - 1e-4,
    }
    .solve();
    [(j0, solved.mid_ws - top), (j1, solved.low_ws - solved.mid_ws), (j2, foot_dir)]
}

/// Retarget a clip onto the MANN dog with `map`. The clip keeps its frame
/// rate (import resamples to 60 Hz).
pub fn retarget(source: &Clip, map: &RigMap) -> Result<Clip, RigMapError> {
    let mut src_index = [0usize; 27];
    for (j, name) in MANN_JOINTS.iter().enumerate() {
        let s = map.joints.get(*name).map(String::as_str).unwrap_or(name);
        src_index[j] = source.skeleton.index_of(s).ok_or_else(|| RigMapError::MissingSourceJoint {
            map: map.name.clone(),
            joint: name.to_string(),
            source_joint: s.to_string(),
        })?;
    }
    let target = Skeleton::mann();
    let rest = target.rest_positions();
    let kin = source.kinematics();
    let frames = source.frames();
    let mut out = Clip::rest(target.clone(), source.fps, frames);
    let mut world = [Quat::IDENTITY; 27];
    let mut pos = [Vec3::ZERO; 27];
    for f in 0..frames {
        let s: [Vec3; 27] = std::array::from_fn(|j| kin.position(f, src_index[j]) * map.scale);
        let hind = s[mann::LEFT_UP_LEG] - s[mann::RIGHT_UP_LEG];
        let front = s[mann::LEFT_SHOULDER] - s[mann::RIGHT_SHOULDER];
        // Bone directions set by leg IK this frame, replacing the source's.
        let mut ik_dir: [Option<Vec3>; 27] = [None; 27];
        for j in 0..27 {
            let (parent_rot, parent_pos) =
                target.parents[j].map(|p| (world[p], pos[p])).unwrap_or((Quat::IDENTITY, Vec3::ZERO));
            pos[j] = if j == mann::HIPS { s[j] } else { parent_pos + parent_rot * target.offsets[j] };
            if map.leg_ik
                && let Some(leg) = LEGS.iter().find(|l| l.top == j)
            {
                for (k, d) in leg_ik(&target, leg, pos[j], &s) {
                    ik_dir[k] = Some(d);
                }
            }
            world[j] = match (aim_of(j, map.pelvis_aim), aim_rest(j, map.pelvis_aim, &rest)) {
                (Some(aim), Some(a)) => {
                    let d = match aim {
                        Aim::Joint(c) => ik_dir[j].unwrap_or(s[c] - s[j]),
                        Aim::HipsMid => (s[mann::LEFT_UP_LEG] + s[mann::RIGHT_UP_LEG]) * 0.5 - s[j],
                    };
                    let lateral = if uses_front_lateral(j) { front } else { hind };
                    align(a, Vec3::from_array(REST_LATERALS[j]), d, lateral).unwrap_or(parent_rot)
                }
                _ => parent_rot,
            };
            let local = target.parents[j].map(|p| world[p].inverse() * world[j]).unwrap_or(world[j]);
            out.rotations[f * 27 + j] = local.normalize();
        }
        out.translations[f * 27] = s[mann::HIPS];
    }
    if let Some(ground) = map.ground_height {
        let k = out.kinematics();
        let mut lowest: Vec<f32> =
            (0..frames).map(|f| mann::PAWS.iter().map(|&p| k.position(f, p).y).fold(f32::INFINITY, f32::min)).collect();
        if !lowest.is_empty() {
            lowest.sort_by(|a, b| a.total_cmp(b));
            let shift = ground - lowest[lowest.len() / 20];
            for f in 0..frames {
                out.translations[f * 27].y += shift;
            }
        }
    }
    Ok(out)
}
