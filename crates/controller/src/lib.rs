//! `controller`: input → control signal → trajectory and actions → network → pose.
//!
//! * [`Keyboard`], [`Gamepads`] and [`Script`] produce a [`ControlSignal`]
//!   (move in the dog's frame, turn, gait, requested action);
//! * [`Character`] runs the 60 Hz character loop around a
//!   [`mann_core::Mann`]: it eases the targets, blends the future
//!   trajectory and the action weights, encodes the `mann-2018` input,
//!   evaluates, updates root, trajectory and pose, and post-processes the
//!   pose (paw locking with leg IK, fixed bone lengths; tuned through
//!   [`CharacterOptions`] and [`PostSettings`]). A step allocates nothing.
//!   The network is a MANN or a PFNN, whose gait phase the character
//!   carries ([`Character::phase`]) and advances by the predicted increment.
//!
//! World frame as in `motion`: metres, right-handed, +Y up; the dog starts
//! at the origin facing +Z (its left at +X).
//!
//! # Example
//!
//! The built-in model trots forward for two seconds:
//!
//! ```
//! use controller::{Character, CharacterOptions, ControlSignal, Gait};
//! use glam::Vec2;
//!
//! let mut dog = Character::load(&controller::default_model_path(), CharacterOptions::default())?;
//! let trot = ControlSignal { move_dir: Vec2::Y, gait: Gait::Trot, ..ControlSignal::IDLE };
//! for _ in 0..120 {
//!     dog.step(&trot); // one 60 Hz frame
//! }
//! // Forward is +Z; the joints are world positions after post-processing.
//! assert!(dog.root_position().z > 1.0, "at {}", dog.root_position());
//! assert_eq!(dog.joint_positions().len(), dog.joint_names().len());
//! # Ok::<(), controller::ControllerError>(())
//! ```

use std::path::{Path, PathBuf};

mod bones;
mod character;
pub mod constants;
mod contact;
pub mod crowd;
mod gamepad;
mod ground;
mod input;
mod integrate;
mod intent;
pub mod lod;
mod network;
mod post;
mod script;
mod settings;
pub mod steering;
mod trajectory;

pub use character::{Character, StepReport};
pub use contact::{PawContact, PawLock};
pub use crowd::{BODY_HALF_WIDTH_M, Crowd, CrowdReport, CrowdSettings, body_gap_m};
pub use gamepad::{Gamepads, PadState, STICK_DEADZONE, TRIGGER_DEADZONE, apply_deadzone};
pub use input::{ControlSignal, Gait, Key, Keyboard};
pub use lod::{DEFAULT_BUDGET_MS, LodError, LodSettings};
pub use motion::{Action, ContactThresholds};
pub use network::{MAX_PHASE_STEP, StepRejected};
pub use script::{Command, MAX_SCRIPT_BYTES, MAX_SCRIPT_DURATION_S, Script, ScriptError};
pub use settings::{CharacterOptions, ContactRules, PostSettings};
pub use steering::Behaviour;
pub use terrain::Terrain;
pub use trajectory::{POINTS, ROOT_POINT, TrajectoryPoint, TrajectoryView};

/// The most dogs a crowd holds: 1 024 fit a 60 Hz frame on two cores with
/// the animation budget (docs/performance.md); a few thousand would not.
/// (Here rather than in `crowd`: the crowd and the steering's pack places
/// both size by it.)
pub const MAX_DOGS: usize = 1024;

#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    #[error(transparent)]
    Model(#[from] mann_core::ModelError),
    #[error("model does not fit the controller: {0}")]
    Schema(String),
    #[error(
        "no model at {path}: pass a model file or AI4Animation folder (the built-in one is assets/models/dog.safetensors)"
    )]
    MissingModel { path: PathBuf },
    #[error("a crowd of {dogs} dogs is more than the {max} a crowd holds")]
    TooManyDogs { dogs: usize, max: usize },
    #[error("cannot start the crowd's evaluation threads: {0}")]
    Threads(std::io::Error),
    #[error("crowd levels of detail: {0}")]
    Lod(#[from] lod::LodError),
}

/// Path of the built-in model relative to the workspace root.
pub const DEFAULT_MODEL: &str = "assets/models/dog.safetensors";

/// The built-in model: `assets/models/dog.safetensors` in this workspace
/// (found from the crate's build location), else relative to the current
/// directory. The file may be missing; [`Character::load`] says so.
pub fn default_model_path() -> PathBuf {
    let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(DEFAULT_MODEL);
    match workspace.canonicalize() {
        Ok(found) => found,
        Err(_) => PathBuf::from(DEFAULT_MODEL),
    }
}
