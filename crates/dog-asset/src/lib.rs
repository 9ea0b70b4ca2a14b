//! `dog-asset`: offline authoring of the project's own dog, a skinned
//! glTF 2.0 model (`assets/dog.glb`, written by `mann make-dog`) generated
//! from a plain skeleton description (names, parents, bind-pose joint
//! transforms). The runtime renderer only loads the file; nothing here runs
//! per frame.
//!
//! * [`skeleton`]: [`SkeletonDesc`] and the MANN dog's standing bind posture
//!   ([`mann_standing_skeleton`], joints and parents from
//!   [`motion::Skeleton::mann`]);
//! * `sculpt`: the body as a signed-distance field of smoothly blended
//!   shapes (chest, belly, rump, neck, skull, muzzle, nose, ears, tapering
//!   legs, paws, tail) placed on the skeleton's joints;
//! * [`mesh`]: polygonisation with surface nets, vertices projected onto the
//!   surface with SDF-gradient normals (so the mesh is smooth); colours from
//!   the shape regions (coat, lighter belly/muzzle/socks, dark nose and
//!   pads), skin weights from distances to the bones of the nearby shapes
//!   (≤ 4);
//! * [`glb`]: the binary glTF writer (one node per joint, one skin);
//! * [`animation`]: a recorded run as an animated `.glb` of a loaded
//!   character ([`Take`]; `mann rollout -o run.glb`, the app's *Save glTF*).
//!
//! Everything is deterministic: the same skeleton gives the same bytes.
//!
//! ```
//! let skeleton = dog_asset::mann_standing_skeleton();
//! assert_eq!(skeleton.names.len(), motion::MANN_JOINTS.len());
//! // A skeleton without the joints the sculpt needs is an error naming one.
//! let mut headless = skeleton.clone();
//! headless.names[4] = "Skull".into();
//! let err = dog_asset::make_dog_glb(&headless).unwrap_err();
//! assert!(err.to_string().contains("'Head'"), "{err}");
//! ```
//!
//! Building the whole dog takes a few seconds:
//!
//! ```no_run
//! let glb = dog_asset::make_dog_glb(&dog_asset::mann_standing_skeleton())?;
//! std::fs::write("dog.glb", glb)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod animation;
mod atlas;
pub mod coat;
pub mod glb;
pub mod mesh;
mod sculpt;
pub mod skeleton;

pub use animation::{AnimationError, Take};
pub use coat::{COAT_SIZE, CoatMaps};
pub use glb::{encode_glb, make_dog_glb};
pub use mesh::{CELL_M, DogMesh, build_mesh};
pub use skeleton::{SkeletonDesc, mann_standing_skeleton};

/// Why a dog could not be built or encoded.
#[derive(Debug, thiserror::Error)]
pub enum DogError {
    #[error("the skeleton has no joint '{joint}' (the dog is sculpted on MANN joint names)")]
    MissingJoint { joint: String },
    #[error(
        "the skeleton has {names} names, {parents} parents and {bind_world} bind transforms (one each per joint, at least one)"
    )]
    SkeletonShape { names: usize, parents: usize, bind_world: usize },
    #[error("joint '{joint}' has parent {parent}, which does not come before it")]
    ParentOrder { joint: String, parent: usize },
    #[error("joint '{joint}': the bind transform is not finite and invertible")]
    BindTransform { joint: String },
    #[error("joint name {name:?} is empty or holds a quote, backslash or control character")]
    JointName { name: String },
    #[error("the dog spans a grid of {cells} cells of {CELL_M} m (at most {MAX_CELLS}): the skeleton is far too large")]
    TooLarge { cells: usize },
    #[error("the mesh has {vertices} positions but {count} {attribute}")]
    AttributeCount { attribute: &'static str, count: usize, vertices: usize },
    #[error(
        "the mesh has {indices} indices (a positive multiple of 3 is needed) or one beyond its {vertices} vertices"
    )]
    Indices { indices: usize, vertices: usize },
    #[error("the coat: {problem}")]
    Coat { problem: String },
    #[error("a vertex is weighted to joint {joint}, but the skeleton has {joints}")]
    JointIndex { joint: u16, joints: usize },
}

/// Upper bound on the polygonisation grid (the MANN dog needs about 0.4 M).
pub const MAX_CELLS: usize = 64 << 20;
