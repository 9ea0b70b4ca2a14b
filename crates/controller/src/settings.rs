//! The character's tunable settings: [`CharacterOptions`] (the
//! post-processing's switches and the pose blend), the post-processing's
//! [`PostSettings`] (paw locking, the display's ground) and the contact
//! detector's [`ContactRules`] in them. A leaf: the contact detector, the
//! post-processing and the character all read them.

use motion::ContactThresholds;

use crate::constants::POSE_BLEND;

/// Post-processing switches and settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CharacterOptions {
    /// Lock paws in contact with leg IK.
    pub ik: bool,
    /// Show bones with the skeleton's lengths (directions from the network).
    pub fixed_bone_lengths: bool,
    pub post: PostSettings,
    /// Weight of the predicted position in the network's own pose state:
    /// each joint becomes lerp(old + velocity·dt, predicted, `pose_blend`)
    /// (0: velocities integrated only, 1: predicted positions only;
    /// default [`POSE_BLEND`](crate::constants::POSE_BLEND), the original's 0.5).
    pub pose_blend: f32,
}

impl Default for CharacterOptions {
    fn default() -> Self {
        CharacterOptions { ik: true, fixed_bone_lengths: true, post: PostSettings::default(), pose_blend: POSE_BLEND }
    }
}

/// Thresholds of the contact detector, on the network's paw (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactRules {
    /// A paw touches down within this height of its stance level, metres.
    pub touchdown_m: f32,
    /// … and below this horizontal speed (m/s) plus `touchdown_speed_per_body` × the body's speed.
    pub touchdown_speed_mps: f32,
    pub touchdown_speed_per_body: f32,
    /// A paw lifts off more than this above its stance level, metres.
    pub liftoff_m: f32,
    /// After a lift-off the paw re-arms above this height over its stance level, metres …
    pub rearm_m: f32,
    /// … once it has been off the ground this long, seconds;
    pub min_swing_s: f32,
    /// or in any case after this long off the ground, seconds.
    pub rearm_timeout_s: f32,
}

impl Default for ContactRules {
    fn default() -> Self {
        // Measured on the built-in model's gaits (docs/controller.md): its stance
        // wobbles by up to 3 mm, its swing clears 4–9 cm, and it arrives at up to
        // half the body's speed over its last 5 mm.
        ContactRules {
            touchdown_m: 0.006,
            touchdown_speed_mps: 0.3,
            touchdown_speed_per_body: 0.6,
            liftoff_m: 0.01,
            rearm_m: 0.02,
            min_swing_s: 0.1,
            rearm_timeout_s: 0.25,
        }
    }
}

/// Post-processing settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PostSettings {
    /// The training labels' contact thresholds: the network's contact flag,
    /// a hint to the detector (a paw it flags may touch down).
    pub thresholds: ContactThresholds,
    /// The contact detector on the network's paw height and speed.
    pub detector: ContactRules,
    /// Height of a paw site standing on the ground (m); set from the
    /// settled idle pose on reset.
    pub ground_m: f32,
    /// A released paw is handed back to the network's over this long, so it does not pop.
    pub release_s: f32,
    /// The anchor follows the predicted paw when they drift further apart
    /// than this (keeps the leg from over-stretching when the network slides).
    pub max_drift_m: f32,
    /// A paw's displayed height eases to a new stance level over about this long.
    pub level_ease_s: f32,
    /// A held paw the leg misses by more than this (the anchor out of reach) is let go, metres.
    pub max_reach_miss_m: f32,
    /// With IK on, no paw site goes below this height (the floor).
    pub floor_m: f32,
}

impl Default for PostSettings {
    fn default() -> Self {
        PostSettings {
            // The training labels' contact thresholds (motion::ContactThresholds).
            thresholds: ContactThresholds::default(),
            detector: ContactRules::default(),
            ground_m: 0.0,
            release_s: 0.15,
            max_drift_m: 0.15,
            level_ease_s: 0.1,
            max_reach_miss_m: 0.02,
            floor_m: 0.0,
        }
    }
}
