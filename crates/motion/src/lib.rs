//! `motion`: the offline data path from motion capture to MANN training rows,
//! and the facts about the MANN dog that every other crate shares.
//!
//! * [`Skeleton`], [`Clip`], forward kinematics ([`Kinematics`]) and the
//!   per-joint network pose ([`JointPose`]);
//! * BVH import and export ([`bvh`]);
//! * rig maps and position-based retargeting onto the 27-joint MANN dog
//!   ([`retarget`](mod@retarget));
//! * the dog's joints by name, its legs and paw sites in the one paw order
//!   ([`skeleton::mann`]), the two-bone leg IK and the `align` helper
//!   ([`rig`]), its gaits ([`Gait`]) and action weights ([`ActionWeights`]);
//! * root trajectory, paw contacts and automatic action labels ([`root`], [`contacts`], [`labels`]);
//! * the gait phase for phase-functioned networks ([`phase`]);
//! * paw slip and penetration measures ([`measure`]);
//! * left/right mirroring ([`Clip::mirrored`]);
//! * the paper's 480-d input / 363-d output features, schema `mann-2018` ([`features`]).
//!
//! World frame: metres, right-handed, +Y up; a dog facing +Z has its left at +X.
//!
//! ```
//! use glam::Vec3;
//! use motion::{Clip, LegIk, Skeleton};
//!
//! // Two seconds of the MANN dog's rest pose, written as BVH and read back.
//! let clip = Clip::rest(Skeleton::mann(), motion::MANN_FPS, 120);
//! let import = motion::BvhImport::mann_dog();
//! let text = motion::write_bvh(&clip, &motion::BvhExport::inverse_of(&import));
//! let back = motion::parse_bvh(&text, "rest.bvh", &import).unwrap();
//! assert_eq!(back.frames(), 120);
//!
//! // Its paw sites, found by name, and the (straight) left hind leg bent by IK.
//! let names: Vec<&str> = back.skeleton.names.iter().map(String::as_str).collect();
//! assert_eq!(motion::skeleton::mann::find_paw_sites(&names), motion::LEGS.map(|leg| Some(leg.site)));
//! let (leg, kin) = (motion::LEGS[2], back.kinematics());
//! let p = |j: usize| kin.position(0, j);
//! let goal = p(leg.site) + (p(leg.top) - p(leg.low)) * 0.1 + Vec3::new(0.0, 0.02, 0.0);
//! let solved = LegIk {
//!     top_ws: p(leg.top),
//!     paw_target_ws: goal,
//!     foot_ws: p(leg.site) - p(leg.low),
//!     upper_len_m: back.skeleton.bone_length(leg.mid),
//!     lower_len_m: back.skeleton.bone_length(leg.low),
//!     pole_ws: Vec3::Z,
//!     max_reach_m: 0.999 * (back.skeleton.bone_length(leg.mid) + back.skeleton.bone_length(leg.low)),
//! }
//! .solve();
//! assert!(solved.reached && solved.miss_m < 1e-4);
//! ```

pub mod bvh;
pub mod clip;
pub mod limits;
pub mod skeleton;

pub use bvh::{
    BvhError, BvhErrorKind, BvhExport, BvhImport, Handedness, MAX_BVH_BYTES, MAX_BVH_DEPTH, MAX_BVH_JOINTS,
    MAX_CLIP_SAMPLES, parse_bvh, read_bvh, write_bvh,
};
pub use clip::{Clip, JointPose, JointTransform, Kinematics, MANN_FPS};
pub use skeleton::{MANN_JOINTS, Skeleton};
pub mod retarget;
pub use retarget::{RigMap, RigMapError, retarget};
pub mod rig;
pub use rig::{LegIk, LegIkSolution};
pub use skeleton::mann::{LEGS, Leg, PAW_SITES};
pub mod gait;
pub use gait::Gait;
pub mod contacts;
pub mod labels;
pub mod measure;
pub mod root;
pub use contacts::{ContactThresholds, FootContacts, LIFTED_HEIGHT_M, PLANTED_HEIGHT_M};
pub use labels::{Action, ActionLabels, ActionShare, ActionTable, ActionWeights, LabelRules};
pub use measure::{PawPenetration, PawSlip};
pub use root::{RootFrame, RootTrajectory};
pub mod features;
pub use features::{ClipFeatures, INPUT_DIM, InputFeatures, OUTPUT_DIM, OutputFeatures};
pub mod load;
pub use load::{LabelledClip, LoadError, load_mann_clip};
pub mod stances;
pub use stances::{PawStances, StanceRules, measure_paw};
pub mod phase;
pub use phase::{GaitPhase, PhaseFile, PhaseRules};
