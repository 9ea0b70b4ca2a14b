//! `quadruped-synth`: a procedural dog on the 27-joint MANN skeleton that
//! generates the project's built-in training corpus.
//!
//! [`Take::generate`] runs an internal director that plans a take the way a
//! handler directs a dog in a capture session (idle, move with changing
//! speed and curvature, sit, lie, rear up, jump) and simulates it at 60 Hz:
//! gaits from speed ([`Gait`], footfalls by [`GaitPattern`]), planted stance
//! paws and swing arcs, `motion`'s leg IK ([`motion::LegIk`]),
//! footfall-coupled body motion, head stabilisation and a lagging tail. The
//! output is an ordinary [`motion::Clip`] (local rotations over the MANN rest
//! offsets, so bone lengths are exact) with ground-truth labels, contacts
//! and gait phase ([`Take`]); [`write_corpus`] writes many takes as BVH,
//! label and phase files, and
//! [`measure`] checks a take's quality.
//!
//! ```
//! use quadruped_synth::{Take, TakeConfig, measure};
//!
//! let take = Take::generate(7, &TakeConfig { seconds: 3.0, ..Default::default() });
//! assert_eq!(take.frames(), 180);
//! // Deterministic for a seed.
//! assert_eq!(take.clip, Take::generate(7, &TakeConfig { seconds: 3.0, ..Default::default() }).clip);
//! // Bones keep the skeleton's lengths exactly; planted paws stay put.
//! let quality = measure(&take);
//! assert!(quality.bone_length_error_m < 1e-4 && quality.contact_paw_speed_cm_s < 1.0);
//! let bvh = motion::write_bvh(&take.clip, &motion::BvhExport::inverse_of(&motion::BvhImport::mann_dog()));
//! assert!(bvh.starts_with("HIERARCHY"));
//! ```

pub mod body;
pub mod corpus;
mod director;
pub mod gait;
pub mod posture;
pub mod quality;
pub mod render;
pub mod rng;
pub mod take;

pub use corpus::{CorpusConfig, CorpusReport, SynthError, write_corpus};
pub use gait::{Gait, GaitPattern, stride_frequency_hz};
pub use quality::{QualityReport, measure};
pub use take::{ModeMix, Take, TakeConfig};
