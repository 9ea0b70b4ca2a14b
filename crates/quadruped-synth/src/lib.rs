//! `quadruped-synth`: a procedural dog on the 27-joint MANN skeleton that
//! generates the project's built-in training corpus.
//!
//! A [`Director`] plans a take the way a handler directs a dog in a capture
//! session (idle, move with changing speed and curvature, sit, lie, rear up,
//! jump) and simulates it at 60 Hz: gaits from speed ([`Gait`]), planted
//! stance paws and swing arcs, 3-segment leg IK, footfall-coupled body
//! motion, head stabilisation and a lagging tail. The output is an ordinary
//! [`motion::Clip`] (local rotations over the MANN rest offsets, so bone
//! lengths are exact) with ground-truth labels and contacts ([`Take`]).
//!
//! ```no_run
//! use quadruped_synth::{Take, TakeConfig};
//! let take = Take::generate(7, &TakeConfig { seconds: 30.0, ..Default::default() });
//! let bvh = motion::write_bvh(&take.clip, &motion::BvhExport::inverse_of(&motion::BvhImport::mann_dog()));
//! # let _ = bvh;
//! ```

pub mod body;
pub mod corpus;
pub mod director;
pub mod gait;
pub mod posture;
pub mod quality;
pub mod render;
pub mod rng;
pub mod take;

pub use corpus::{CorpusConfig, CorpusReport, SynthError, write_corpus};
pub use director::{Activity, Director};
pub use gait::{Gait, stride_frequency_hz};
pub use quality::{QualityReport, measure};
pub use take::{ModeMix, Take, TakeConfig};
