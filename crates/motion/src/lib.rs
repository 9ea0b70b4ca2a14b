//! `motion`: the offline data path from motion capture to MANN training rows.
//!
//! * [`Skeleton`], [`Clip`], forward kinematics ([`Kinematics`]) and the
//!   per-joint network pose ([`JointPose`]);
//! * BVH import and export ([`bvh`]);
//! * rig maps and position-based retargeting onto the 27-joint MANN dog ([`retarget`]);
//! * root trajectory, paw contacts and automatic action labels ([`root`], [`contacts`], [`labels`]);
//! * left/right mirroring ([`mirror`]);
//! * the paper's 480-d input / 363-d output features, schema `mann-2018` ([`features`]).
//!
//! World frame: metres, right-handed, +Y up; a dog facing +Z has its left at +X.

pub mod bvh;
pub mod clip;
pub mod skeleton;

pub use bvh::{BvhError, BvhErrorKind, BvhExport, BvhImport, Handedness, parse_bvh, read_bvh, write_bvh};
pub use clip::{Clip, JointPose, JointTransform, Kinematics, MANN_FPS};
pub use skeleton::{MANN_JOINTS, Skeleton};
pub mod retarget;
pub use retarget::{RigMap, RigMapError, retarget};
pub mod contacts;
pub mod labels;
pub mod root;
pub use contacts::{ContactThresholds, FootContacts, Paw};
pub use labels::{Action, ActionLabels, ActionShare, ActionTable, ActionWeights, LabelRules};
pub use root::{RootFrame, RootTrajectory};
pub mod features;
pub use features::{ClipFeatures, INPUT_DIM, InputFeatures, OUTPUT_DIM, OutputFeatures};
pub mod load;
pub use load::{LabelledClip, LoadError, load_mann_clip};
pub mod stances;
pub use stances::{PawStances, StanceRules, measure_paw};
