//! Takes: what the director generates, and how to ask for one.

use motion::{Action, ActionWeights, Clip, GaitPhase, MANN_FPS, PhaseFile, Skeleton};
use serde::Serialize;

use crate::director::Director;
use crate::gait::Gait;

/// Target share of each action in a take, in [`Action::ALL`] order
/// (idle, move, jump, sit, stand, lie).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ModeMix {
    pub idle: f32,
    pub r#move: f32,
    pub jump: f32,
    pub sit: f32,
    pub stand: f32,
    pub lie: f32,
}

impl Default for ModeMix {
    /// Like the paper's dataset, with the rare modes (jump, stand) oversampled.
    fn default() -> Self {
        ModeMix { idle: 0.28, r#move: 0.45, jump: 0.04, sit: 0.11, stand: 0.04, lie: 0.08 }
    }
}

impl ModeMix {
    /// Normalised shares in [`Action::ALL`] order.
    pub fn shares(&self) -> [f32; 6] {
        let s = [self.idle, self.r#move, self.jump, self.sit, self.stand, self.lie].map(|x| x.max(0.0));
        let total: f32 = s.iter().sum();
        if total <= 0.0 { [1.0 / 6.0; 6] } else { s.map(|x| x / total) }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TakeConfig {
    pub seconds: f32,
    pub mix: ModeMix,
}

impl Default for TakeConfig {
    fn default() -> Self {
        TakeConfig { seconds: 120.0, mix: ModeMix::default() }
    }
}

/// A generated take with its ground truth.
#[derive(Debug, Clone)]
pub struct Take {
    /// 60 Hz on [`motion::Skeleton::mann`]: root translation and local rotations.
    pub clip: Clip,
    /// Ground-truth soft action weights per frame (sum 1).
    pub labels: Vec<ActionWeights>,
    /// Ground-truth paw contacts per frame, in [`motion::LEGS`] order.
    pub contacts: Vec<[bool; 4]>,
    /// The gait per frame while moving.
    pub gaits: Vec<Option<Gait>>,
    /// Commanded root speed per frame.
    pub speed_mps: Vec<f32>,
    /// Ground-truth gait phase per frame, in [0, 1), of the left and the
    /// right fore paw's stride: 0 at that paw's touchdown, advancing while
    /// the dog moves in a gait, held otherwise (standing, sitting, lying,
    /// rearing, in the air). The right fore paw's is the mirrored clip's.
    pub phase: Vec<[f32; 2]>,
}

impl Take {
    /// Generate a take of `config.seconds` (at least one frame): deterministic for a seed.
    pub fn generate(seed: u64, config: &TakeConfig) -> Take {
        let mut director = Director::new(seed, config.mix.shares());
        let frames = (config.seconds * MANN_FPS).round().max(1.0) as usize;
        let mut take = Take {
            clip: Clip::rest(Skeleton::mann(), MANN_FPS, frames),
            labels: Vec::with_capacity(frames),
            contacts: Vec::with_capacity(frames),
            gaits: Vec::with_capacity(frames),
            speed_mps: Vec::with_capacity(frames),
            phase: Vec::with_capacity(frames),
        };
        let joints = take.clip.joints();
        for f in 0..frames {
            let frame = director.step();
            take.clip.translations[f * joints] = frame.hips;
            take.clip.rotations[f * joints..(f + 1) * joints].copy_from_slice(&frame.local);
            take.labels.push(frame.labels);
            take.contacts.push(frame.contacts);
            take.gaits.push(frame.gait);
            take.speed_mps.push(frame.speed);
            take.phase.push(frame.phase);
        }
        take
    }

    /// The ground-truth phase as a phase file (`<clip>.phase.csv`).
    pub fn phase_file(&self) -> PhaseFile {
        let side = |k: usize| GaitPhase { phase: self.phase.iter().map(|p| p[k]).collect() };
        PhaseFile { left_fore: side(0), right_fore: side(1) }
    }

    pub fn frames(&self) -> usize {
        self.labels.len()
    }

    /// The dominant ground-truth action of a frame ([`ActionWeights::dominant`]).
    pub fn dominant(&self, frame: usize) -> Action {
        self.labels[frame].dominant()
    }

    /// Share of frames per action (by dominant ground-truth weight), in [`Action::ALL`] order.
    pub fn mode_mix(&self) -> [f32; 6] {
        let mut counts = [0usize; 6];
        for f in 0..self.frames() {
            counts[self.dominant(f).index()] += 1;
        }
        let n = self.frames().max(1) as f32;
        counts.map(|c| c as f32 / n)
    }
}
