//! Automatic action labels for the paper's six actions, from kinematics
//! alone: root speed, hips and chest height, paw contacts and torso pitch.

use serde::{Deserialize, Serialize};

use crate::clip::Kinematics;
use crate::contacts::{ContactThresholds, FootContacts, paw_ground_level};
use crate::root::RootTrajectory;
use crate::skeleton::mann;

/// The paper's actions, in the order of the network's action inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Action {
    Idle,
    Move,
    Jump,
    Sit,
    /// Rearing up on the hind legs.
    Stand,
    Lie,
}

impl Action {
    pub const ALL: [Action; 6] = [Action::Idle, Action::Move, Action::Jump, Action::Sit, Action::Stand, Action::Lie];

    pub fn name(self) -> &'static str {
        match self {
            Action::Idle => "idle",
            Action::Move => "move",
            Action::Jump => "jump",
            Action::Sit => "sit",
            Action::Stand => "stand",
            Action::Lie => "lie",
        }
    }

    /// Position in [`Action::ALL`], in [`ActionWeights`] and in the network's action inputs.
    pub const fn index(self) -> usize {
        self as usize
    }
}

/// Header of a label file (`<clip>.labels.csv`): the frame, then one soft
/// weight per action in [`Action::ALL`] order.
pub const LABELS_CSV_HEADER: &str = "frame,idle,move,jump,sit,stand,lie";

/// Soft action weights of one frame, in [`Action::ALL`] order (sum 1 once
/// [normalised](ActionWeights::normalise)). Indexed by [`Action`], or by
/// position through the array it dereferences to.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ActionWeights(pub [f32; 6]);

impl ActionWeights {
    /// Weight 1 on `action`, 0 on the others.
    pub fn one_hot(action: Action) -> Self {
        let mut w = ActionWeights::default();
        w[action] = 1.0;
        w
    }

    /// The action with the largest weight; of equal weights the first in
    /// [`Action::ALL`] order.
    pub fn dominant(&self) -> Action {
        let mut best = 0;
        for i in 1..6 {
            if self.0[i] > self.0[best] {
                best = i;
            }
        }
        Action::ALL[best]
    }

    /// As [`dominant`](Self::dominant), but of equal weights the last in
    /// [`Action::ALL`] order wins. The generator's mode bookkeeping counts
    /// frames this way; its plan, hence its random stream and every corpus
    /// made so far, depends on it.
    pub fn dominant_last_of_ties(&self) -> Action {
        let best = (0..6).max_by(|&a, &b| self.0[a].total_cmp(&self.0[b])).unwrap_or(0);
        Action::ALL[best]
    }

    pub fn sum(&self) -> f32 {
        self.0.iter().sum()
    }

    /// Scales the weights to sum 1; weights that sum to (almost) nothing stay as they are.
    pub fn normalise(&mut self) {
        let sum = self.sum();
        if sum > 1e-6 {
            self.0.iter_mut().for_each(|v| *v /= sum);
        }
    }

    /// The weights scaled to sum 1 (see [`normalise`](Self::normalise)).
    pub fn normalised(mut self) -> Self {
        self.normalise();
        self
    }
}

impl From<[f32; 6]> for ActionWeights {
    fn from(w: [f32; 6]) -> Self {
        ActionWeights(w)
    }
}

impl From<ActionWeights> for [f32; 6] {
    fn from(w: ActionWeights) -> Self {
        w.0
    }
}

impl std::ops::Deref for ActionWeights {
    type Target = [f32; 6];
    fn deref(&self) -> &[f32; 6] {
        &self.0
    }
}

impl std::ops::DerefMut for ActionWeights {
    fn deref_mut(&mut self) -> &mut [f32; 6] {
        &mut self.0
    }
}

impl std::ops::Index<Action> for ActionWeights {
    type Output = f32;
    fn index(&self, action: Action) -> &f32 {
        &self.0[action.index()]
    }
}

impl std::ops::IndexMut<Action> for ActionWeights {
    fn index_mut(&mut self, action: Action) -> &mut f32 {
        &mut self.0[action.index()]
    }
}

impl std::ops::Index<usize> for ActionWeights {
    type Output = f32;
    fn index(&self, i: usize) -> &f32 {
        &self.0[i]
    }
}

impl std::ops::IndexMut<usize> for ActionWeights {
    fn index_mut(&mut self, i: usize) -> &mut f32 {
        &mut self.0[i]
    }
}

impl IntoIterator for ActionWeights {
    type Item = f32;
    type IntoIter = std::array::IntoIter<f32, 6>;
    fn into_iter(self) -> Self::IntoIter {
        self.0.into_iter()
    }
}

/// Thresholds of the labelling rules (metres, m/s, degrees, seconds), tuned
/// on the shared MANN and Labrador clips for the MANN dog's proportions
/// (hips about 0.46 m high when standing).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LabelRules {
    /// Root speed (averaged over `speed_window_s`) above which the dog moves.
    pub move_speed_mps: f32,
    pub speed_window_s: f32,
    /// Hips higher than this: a jump, whatever the paws do.
    pub jump_hips_m: f32,
    /// Hips higher than this with no paw on the ground: a jump.
    pub flight_hips_m: f32,
    /// Jump labels extend this long before and after (take-off, landing).
    pub jump_margin_s: f32,
    /// Rearing: torso pitch above this with both front paws above `rear_paw_m`.
    pub rear_pitch_deg: f32,
    pub rear_paw_m: f32,
    /// Sitting: hips below `sit_hips_m`, chest above `sit_chest_m`, torso pitched up.
    pub sit_hips_m: f32,
    pub sit_chest_m: f32,
    pub sit_pitch_deg: f32,
    /// Lying: chest below `lie_chest_m` and hips below `lie_hips_m`.
    pub lie_chest_m: f32,
    pub lie_hips_m: f32,
    /// Width of the window that softens label transitions (the original's ≈0.25 s).
    pub transition_s: f32,
}

impl Default for LabelRules {
    fn default() -> Self {
        LabelRules {
            move_speed_mps: 0.3,
            speed_window_s: 0.5,
            jump_hips_m: 0.58,
            flight_hips_m: 0.5,
            jump_margin_s: 0.15,
            rear_pitch_deg: 40.0,
            rear_paw_m: 0.15,
            sit_hips_m: 0.25,
            sit_chest_m: 0.15,
            sit_pitch_deg: 20.0,
            lie_chest_m: 0.15,
            lie_hips_m: 0.3,
            transition_s: 0.25,
        }
    }
}

/// A label file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum LabelFileError {
    #[error("{file}: {source}")]
    Io { file: String, source: std::io::Error },
    #[error("{file}:{line}: {message}")]
    Format { file: String, line: usize, message: String },
    #[error("{file}: {found} label rows for a clip of {frames} frames")]
    Length { file: String, found: usize, frames: usize },
}

/// Per-frame labels of a clip: the hard action and the softened weights.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionLabels {
    pub fps: f32,
    pub hard: Vec<Action>,
    pub weights: Vec<ActionWeights>,
}

/// Frames, seconds and share of one action in a clip (by dominant weight).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActionShare {
    pub frames: usize,
    pub seconds: f32,
    pub share: f32,
}

/// Per-action statistics in the paper's action order (serialises as
/// `{"idle": {...}, "move": {...}, …}`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActionTable {
    pub idle: ActionShare,
    #[serde(rename = "move")]
    pub locomotion: ActionShare,
    pub jump: ActionShare,
    pub sit: ActionShare,
    pub stand: ActionShare,
    pub lie: ActionShare,
}

impl ActionTable {
    /// Statistics from frame counts per action (in [`Action::ALL`] order).
    pub fn from_counts(counts: [usize; 6], fps: f32) -> Self {
        let total = counts.iter().sum::<usize>().max(1) as f32;
        let s = |a: Action| ActionShare {
            frames: counts[a.index()],
            seconds: counts[a.index()] as f32 / fps,
            share: counts[a.index()] as f32 / total,
        };
        use Action::*;
        ActionTable { idle: s(Idle), locomotion: s(Move), jump: s(Jump), sit: s(Sit), stand: s(Stand), lie: s(Lie) }
    }
}

impl ActionLabels {
    /// Frame counts per action by dominant weight, in [`Action::ALL`] order.
    pub fn counts(&self) -> [usize; 6] {
        let mut counts = [0usize; 6];
        for f in 0..self.len() {
            counts[self.dominant(f).index()] += 1;
        }
        counts
    }

    pub fn table(&self) -> ActionTable {
        ActionTable::from_counts(self.counts(), self.fps)
    }

    /// Label a MANN-skeleton clip.
    pub fn detect(kin: &Kinematics, root: &RootTrajectory, rules: &LabelRules) -> Self {
        let n = kin.frames();
        let fps = kin.fps;
        let contacts = FootContacts::detect(kin, &ContactThresholds::default());
        let ground = mann::PAWS.iter().map(|&p| paw_ground_level(kin, p)).fold(f32::INFINITY, f32::min);
        let ground = if ground.is_finite() { ground } else { 0.0 };
        let speed: Vec<f32> = (0..n).map(|f| root.speed_mps(f)).collect();
        let speed = box_average(&speed, (rules.speed_window_s * fps / 2.0).round() as usize);
        let mut hard = Vec::with_capacity(n);
        let mut jump = vec![false; n];
        for f in 0..n {
            let h = |j| kin.position(f, j).y - ground;
            let (hips, chest) = (h(mann::HIPS), h(mann::SPINE1));
            let spine = kin.position(f, mann::NECK) - kin.position(f, mann::HIPS);
            let pitch = (spine.y / spine.length().max(1e-6)).clamp(-1.0, 1.0).asin().to_degrees();
            let front_up = h(mann::LEFT_HAND_SITE) > rules.rear_paw_m && h(mann::RIGHT_HAND_SITE) > rules.rear_paw_m;
            jump[f] = hips > rules.jump_hips_m || (contacts.count(f) == 0 && hips > rules.flight_hips_m);
            let action = if pitch > rules.rear_pitch_deg && front_up && hips > rules.sit_hips_m {
                Action::Stand
            } else if hips < rules.sit_hips_m && chest > rules.sit_chest_m && pitch > rules.sit_pitch_deg {
                Action::Sit
            } else if chest < rules.lie_chest_m && hips < rules.lie_hips_m {
                Action::Lie
            } else if speed[f] > rules.move_speed_mps {
                Action::Move
            } else {
                Action::Idle
            };
            hard.push(action);
        }
        let margin = (rules.jump_margin_s * fps).round() as usize;
        let jump_near: Vec<bool> =
            (0..n).map(|f| jump[f.saturating_sub(margin)..(f + margin + 1).min(n)].contains(&true)).collect();
        for (a, j) in hard.iter_mut().zip(jump_near) {
            if j && *a != Action::Stand {
                *a = Action::Jump;
            }
        }
        let weights = soften(&hard, (rules.transition_s * fps / 2.0).round() as usize);
        ActionLabels { fps, hard, weights }
    }

    /// Labels from a `frame,idle,move,jump,sit,stand,lie` CSV (as `mann synth`
    /// writes them: soft weights per frame). `frames` is the clip's length; the
    /// file must cover it exactly.
    pub fn read_csv(path: &std::path::Path, fps: f32, frames: usize) -> Result<Self, LabelFileError> {
        let file = path.display().to_string();
        let bad = |line: usize, message: String| LabelFileError::Format { file: file.clone(), line, message };
        // A line of seven numbers is well under 256 bytes: a longer file cannot cover `frames`.
        let max = 4096 + 256 * frames as u64;
        let text = crate::limits::read_text(path, max)
            .map_err(|m| LabelFileError::Io { file: file.clone(), source: std::io::Error::other(m) })?;
        let mut lines = text.lines().enumerate();
        match lines.next() {
            Some((_, h)) if h.trim() == LABELS_CSV_HEADER => {}
            _ => return Err(bad(1, format!("header must be `{LABELS_CSV_HEADER}`"))),
        }
        let mut weights = Vec::with_capacity(frames);
        for (i, line) in lines {
            let line_no = i + 1;
            if line.trim().is_empty() {
                continue;
            }
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            if fields.len() != 7 {
                return Err(bad(line_no, format!("expected 7 fields, found {}", fields.len())));
            }
            if weights.len() == frames {
                return Err(bad(line_no, format!("more lines than the clip's {frames} frames")));
            }
            if fields[0].parse::<usize>().ok() != Some(weights.len()) {
                return Err(bad(line_no, format!("expected frame {}, found `{}`", weights.len(), fields[0])));
            }
            let mut w = ActionWeights::default();
            for (k, f) in fields[1..].iter().enumerate() {
                // Rounding in other writers can print -0.000001: allow it, as 0.
                w[k] = f
                    .parse::<f32>()
                    .ok()
                    .filter(|v| v.is_finite() && *v >= -1e-4)
                    .map(|v| v.max(0.0))
                    .ok_or_else(|| bad(line_no, format!("`{f}` is not a weight (a finite number ≥ 0)")))?;
            }
            let sum: f32 = w.iter().sum();
            if (sum - 1.0).abs() > 1e-3 {
                return Err(bad(line_no, format!("weights sum to {sum}, not 1")));
            }
            weights.push(w);
        }
        if weights.len() != frames {
            return Err(LabelFileError::Length { file, found: weights.len(), frames });
        }
        let mut labels = ActionLabels { fps, hard: Vec::with_capacity(frames), weights };
        labels.hard = (0..frames).map(|f| labels.dominant(f)).collect();
        Ok(labels)
    }

    pub fn len(&self) -> usize {
        self.hard.len()
    }

    pub fn is_empty(&self) -> bool {
        self.hard.is_empty()
    }

    /// The action with the largest weight at `frame` ([`ActionWeights::dominant`]).
    pub fn dominant(&self, frame: usize) -> Action {
        self.weights[frame].dominant()
    }

    /// Frames, seconds and share per action, by dominant weight.
    pub fn shares(&self) -> Vec<(Action, ActionShare)> {
        let counts = self.counts();
        let total = self.len().max(1) as f32;
        Action::ALL
            .iter()
            .map(|&a| {
                let frames = counts[a.index()];
                (a, ActionShare { frames, seconds: frames as f32 / self.fps, share: frames as f32 / total })
            })
            .collect()
    }

    pub fn share(&self, action: Action) -> f32 {
        self.shares().into_iter().find(|(a, _)| *a == action).map(|(_, s)| s.share).unwrap_or(0.0)
    }
}

fn box_average(v: &[f32], radius: usize) -> Vec<f32> {
    let n = v.len();
    (0..n)
        .map(|i| {
            let w = &v[i.saturating_sub(radius)..(i + radius + 1).min(n)];
            w.iter().sum::<f32>() / w.len() as f32
        })
        .collect()
}

/// One-hot labels averaged over a centred window: linear blends of about
/// `2·radius + 1` frames at every change of action.
fn soften(hard: &[Action], radius: usize) -> Vec<ActionWeights> {
    let n = hard.len();
    (0..n)
        .map(|i| {
            let w = &hard[i.saturating_sub(radius)..(i + radius + 1).min(n)];
            let mut out = ActionWeights::default();
            for &a in w {
                out[a] += 1.0 / w.len() as f32;
            }
            out
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn action_weights_dominant_and_normalise() {
        let mut w = ActionWeights([0.0, 2.0, 0.5, 2.0, 0.0, 0.5]);
        assert_eq!(w.dominant(), Action::Move);
        assert_eq!(w.dominant_last_of_ties(), Action::Sit);
        assert_eq!(w[Action::Jump], w[2]);
        w.normalise();
        assert!((w.sum() - 1.0).abs() < 1e-6);
        assert_eq!(w[Action::Move], 0.4);
        let zero = ActionWeights::default().normalised();
        assert_eq!(zero, ActionWeights::default());
        for a in Action::ALL {
            let one = ActionWeights::one_hot(a);
            assert_eq!((one.dominant(), one.dominant_last_of_ties(), one.sum()), (a, a, 1.0));
        }
    }

    #[test]
    fn the_label_file_header_names_the_actions_in_order() {
        let names: Vec<&str> = Action::ALL.iter().map(|a| a.name()).collect();
        assert_eq!(LABELS_CSV_HEADER, format!("frame,{}", names.join(",")));
    }
}
