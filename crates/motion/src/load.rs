//! One-call loading of a clip onto the MANN skeleton, with its root and labels.

use std::path::Path;

use thiserror::Error;

use crate::bvh::{BvhError, BvhImport, read_bvh};
use crate::clip::{Clip, Kinematics};
use crate::labels::{ActionLabels, LabelRules};
use crate::retarget::{RigMap, RigMapError, retarget};
use crate::root::RootTrajectory;

#[derive(Debug, Error)]
pub enum LoadError {
    #[error(transparent)]
    Bvh(#[from] BvhError),
    #[error(transparent)]
    Rig(#[from] RigMapError),
    #[error("{file}: the clip is not on the 27-joint MANN skeleton (pass a rig map)")]
    NotMann { file: String },
}

/// A clip on the MANN skeleton at 60 Hz with everything derived from it.
#[derive(Debug, Clone)]
pub struct LabelledClip {
    pub clip: Clip,
    pub kinematics: Kinematics,
    pub root: RootTrajectory,
    pub labels: ActionLabels,
}

impl LabelledClip {
    pub fn new(clip: Clip) -> Self {
        let kinematics = clip.kinematics();
        let root = RootTrajectory::from_kinematics(&kinematics);
        let labels = ActionLabels::detect(&kinematics, &root, &LabelRules::default());
        LabelledClip { clip, kinematics, root, labels }
    }

    /// A clip with labels from elsewhere (e.g. a generator's ground truth).
    pub fn with_labels(clip: Clip, labels: ActionLabels) -> Self {
        let kinematics = clip.kinematics();
        let root = RootTrajectory::from_kinematics(&kinematics);
        LabelledClip { clip, kinematics, root, labels }
    }

    pub fn features(&self) -> crate::features::ClipFeatures<'_> {
        crate::features::ClipFeatures { kinematics: &self.kinematics, root: &self.root, labels: &self.labels }
    }
}

/// Read a BVH file onto the MANN skeleton: a MANN dog capture as is, any
/// other rig through `rig`.
pub fn load_mann_clip(path: &Path, rig: Option<&RigMap>) -> Result<Clip, LoadError> {
    match rig {
        Some(map) => Ok(retarget(&read_bvh(path, &map.bvh_import())?, map)?),
        None => {
            let clip = read_bvh(path, &BvhImport::mann_dog())?;
            if clip.skeleton.names != crate::skeleton::Skeleton::mann().names {
                return Err(LoadError::NotMann { file: path.display().to_string() });
            }
            Ok(clip)
        }
    }
}
