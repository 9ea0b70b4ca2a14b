//! Gait phase: a cyclic locomotion phase per frame, in [0, 1), for
//! phase-functioned networks (PFNN).
//!
//! The phase is the left fore paw's stride: 0 at its touchdown, rising
//! linearly to the next touchdown, where it wraps from 1 to 0. Outside
//! locomotion it **holds** (its increment is 0). It comes either from a
//! generator's ground truth (a `<clip>.phase.csv` beside the clip, see
//! [`PhaseFile`]) or from the paw contacts ([`GaitPhase::from_clip`]).
//!
//! A mirrored clip swaps left and right, so its phase is its own left fore
//! paw's: the original's right fore paw. A phase file carries both front
//! paws' phases for that reason; from contacts, the mirrored clip is simply
//! measured again.

use crate::clip::Kinematics;
use crate::contacts::{ContactThresholds, FootContacts};
use crate::labels::LabelFileError;
use crate::skeleton::mann;

/// Header of a phase file (`<clip>.phase.csv`): the frame, then the phase of
/// the left fore paw's stride and of the right fore paw's (each 0 at that
/// paw's touchdown).
pub const PHASE_CSV_HEADER: &str = "frame,left_fore,right_fore";

/// Largest phase increment per frame a phase may have: half a cycle, beyond
/// which the direction of travel round the cycle is ambiguous.
pub const MAX_PHASE_INCREMENT: f32 = 0.5;

/// `b − a` round the cycle, in [0, 1).
pub fn phase_delta(a: f32, b: f32) -> f32 {
    let d = (b - a).rem_euclid(1.0);
    // rem_euclid of a tiny negative difference can round to exactly 1.
    if d >= 1.0 { 0.0 } else { d }
}

/// A value wrapped into [0, 1).
pub fn wrap_phase(p: f32) -> f32 {
    phase_delta(0.0, p)
}

/// How the phase is derived from contacts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseRules {
    /// The contact detector. Height first, with a lenient speed gate: a
    /// retargeted paw skids a little at a run and would otherwise lose
    /// contact (the thresholds of the stride calibration in
    /// `docs/synthetic-data.md`).
    pub contacts: ContactThresholds,
    /// Contact runs separated by fewer swing frames than this are one stance
    /// (a flicker is not a step).
    pub min_swing_frames: usize,
    /// Touchdown-to-touchdown intervals outside this range (seconds) are
    /// not strides.
    pub min_stride_s: f32,
    pub max_stride_s: f32,
    /// A stride must carry the hips at least this fast (m/s, straight line
    /// over the stride): stepping on the spot is not locomotion.
    pub min_speed_mps: f32,
}

impl Default for PhaseRules {
    fn default() -> Self {
        PhaseRules {
            contacts: ContactThresholds::HEIGHT_FIRST,
            min_swing_frames: 3,
            min_stride_s: 0.2,
            max_stride_s: 1.5,
            min_speed_mps: 0.2,
        }
    }
}

/// The gait phase of every frame of a clip, in [0, 1).
#[derive(Debug, Clone, PartialEq)]
pub struct GaitPhase {
    pub phase: Vec<f32>,
}

impl GaitPhase {
    pub fn len(&self) -> usize {
        self.phase.len()
    }

    pub fn is_empty(&self) -> bool {
        self.phase.is_empty()
    }

    /// The phase advance from `frame` to the next frame, cycles per frame,
    /// in [0, 1) (0 at the last frame).
    pub fn increment(&self, frame: usize) -> f32 {
        match (self.phase.get(frame), self.phase.get(frame + 1)) {
            (Some(&a), Some(&b)) => phase_delta(a, b),
            _ => 0.0,
        }
    }

    /// The first frame whose phase is outside [0, 1), or whose increment to
    /// the next frame is [`MAX_PHASE_INCREMENT`] or more, with what is wrong.
    pub fn check(&self) -> Result<(), (usize, String)> {
        if let Some(f) = self.phase.iter().position(|p| !(p.is_finite() && (0.0..1.0).contains(p))) {
            return Err((f, format!("phase {} is outside [0, 1)", self.phase[f])));
        }
        for f in 0..self.phase.len() {
            let d = self.increment(f);
            if d >= MAX_PHASE_INCREMENT {
                return Err((
                    f,
                    format!("phase jumps by {d} cycles to the next frame (at most {MAX_PHASE_INCREMENT})"),
                ));
            }
        }
        Ok(())
    }

    /// The left fore paw's phase of a MANN-skeleton clip, from its contacts
    /// (see [`GaitPhase::from_touchdowns`]).
    pub fn from_clip(kin: &Kinematics, rules: &PhaseRules) -> Self {
        let contacts = FootContacts::detect(kin, &rules.contacts);
        let left_fore: Vec<bool> = contacts.frames.iter().map(|c| c[0]).collect();
        let hips: Vec<[f32; 2]> = (0..kin.frames())
            .map(|f| {
                let p = kin.position(f, mann::HIPS);
                [p.x, p.z]
            })
            .collect();
        Self::from_touchdowns(&left_fore, &hips, kin.fps, rules)
    }

    /// The phase of one paw from its contact per frame and the hips'
    /// horizontal position (x, z) per frame: 0 at each touchdown, linear up
    /// to the next one when the interval is a stride (its length within
    /// `min_stride_s..=max_stride_s`, the hips moving at `min_speed_mps` or
    /// more). Outside strides the phase holds; since every stride ends at a
    /// touchdown, the held value is 0.
    pub fn from_touchdowns(contact: &[bool], hips_xz: &[[f32; 2]], fps: f32, rules: &PhaseRules) -> Self {
        let n = contact.len().min(hips_xz.len());
        let touchdowns = touchdowns(&contact[..n], rules.min_swing_frames);
        let mut phase = vec![0.0f32; n];
        for w in touchdowns.windows(2) {
            let (a, b) = (w[0], w[1]);
            let secs = (b - a) as f32 / fps;
            let (p, q) = (hips_xz[a], hips_xz[b]);
            let speed = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt() / secs;
            // A NaN speed (broken clip) is no stride either.
            let stride = (rules.min_stride_s..=rules.max_stride_s).contains(&secs) && speed >= rules.min_speed_mps;
            if !stride {
                continue;
            }
            for (k, v) in phase[a..b].iter_mut().enumerate() {
                *v = k as f32 / (b - a) as f32;
            }
        }
        GaitPhase { phase }
    }
}

/// Frames at which a paw touches down: the first frame of each contact run,
/// runs separated by fewer than `min_swing_frames` frames of swing counting
/// as one. A contact at the clip's first frame is no touchdown (its start
/// is not seen).
pub fn touchdowns(contact: &[bool], min_swing_frames: usize) -> Vec<usize> {
    let mut out = Vec::new();
    let mut swing = 0usize;
    let mut seen_swing = false;
    for (f, &c) in contact.iter().enumerate() {
        if c {
            if seen_swing && swing >= min_swing_frames.max(1) {
                out.push(f);
            }
            swing = 0;
        } else {
            swing += 1;
            seen_swing = true;
        }
    }
    out
}

/// A phase file: both front paws' phase per frame (the second is the
/// mirrored clip's phase).
#[derive(Debug, Clone, PartialEq)]
pub struct PhaseFile {
    pub left_fore: GaitPhase,
    pub right_fore: GaitPhase,
}

impl PhaseFile {
    /// The file's text: [`PHASE_CSV_HEADER`], one row per frame, six
    /// decimals (a value that would print as 1.000000 is written as 0).
    pub fn to_csv(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::with_capacity(self.left_fore.len() * 24 + 32);
        s.push_str(PHASE_CSV_HEADER);
        s.push('\n');
        let fix = |p: f32| {
            let r = (p as f64 * 1e6).round() / 1e6;
            if (0.0..1.0).contains(&r) { r } else { 0.0 }
        };
        for (f, (&l, &r)) in self.left_fore.phase.iter().zip(&self.right_fore.phase).enumerate() {
            let _ = writeln!(s, "{f},{:.6},{:.6}", fix(l), fix(r));
        }
        s
    }

    /// Reads a `frame,left_fore,right_fore` CSV that covers a clip of
    /// `frames` frames exactly; every phase in [0, 1), no jump of half a
    /// cycle or more between frames. Errors name the file and the line.
    pub fn read_csv(path: &std::path::Path, frames: usize) -> Result<Self, LabelFileError> {
        let file = path.display().to_string();
        let bad = |line: usize, message: String| LabelFileError::Format { file: file.clone(), line, message };
        // A line of three numbers is well under 64 bytes: a longer file cannot cover `frames`.
        let max = 4096 + 64 * frames as u64;
        let text = crate::limits::read_text(path, max)
            .map_err(|m| LabelFileError::Io { file: file.clone(), source: std::io::Error::other(m) })?;
        let mut lines = text.lines().enumerate();
        match lines.next() {
            Some((_, h)) if h.trim() == PHASE_CSV_HEADER => {}
            _ => return Err(bad(1, format!("header must be `{PHASE_CSV_HEADER}`"))),
        }
        let (mut left, mut right) = (Vec::with_capacity(frames), Vec::with_capacity(frames));
        let mut line_of = Vec::with_capacity(frames);
        for (i, line) in lines {
            let line_no = i + 1;
            if line.trim().is_empty() {
                continue;
            }
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            if fields.len() != 3 {
                return Err(bad(line_no, format!("expected 3 fields, found {}", fields.len())));
            }
            if left.len() == frames {
                return Err(bad(line_no, format!("more lines than the clip's {frames} frames")));
            }
            if fields[0].parse::<usize>().ok() != Some(left.len()) {
                return Err(bad(line_no, format!("expected frame {}, found `{}`", left.len(), fields[0])));
            }
            let value = |f: &str| {
                f.parse::<f32>()
                    .ok()
                    .filter(|v| v.is_finite() && (0.0..1.0).contains(v))
                    .ok_or_else(|| bad(line_no, format!("`{f}` is not a phase (a number in [0, 1))")))
            };
            left.push(value(fields[1])?);
            right.push(value(fields[2])?);
            line_of.push(line_no);
        }
        if left.len() != frames {
            return Err(LabelFileError::Length { file, found: left.len(), frames });
        }
        let out = PhaseFile { left_fore: GaitPhase { phase: left }, right_fore: GaitPhase { phase: right } };
        for (name, p) in [("left_fore", &out.left_fore), ("right_fore", &out.right_fore)] {
            if let Err((f, m)) = p.check() {
                return Err(bad(line_of[f], format!("{name}: {m}")));
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::MANN_FPS;

    #[test]
    fn deltas_wrap_forward() {
        assert!((phase_delta(0.9, 0.1) - 0.2).abs() < 1e-6);
        assert!((phase_delta(0.1, 0.3) - 0.2).abs() < 1e-6);
        assert_eq!(phase_delta(0.5, 0.5), 0.0);
        assert_eq!(wrap_phase(-1e-9), 0.0);
        assert!((wrap_phase(1.25) - 0.25).abs() < 1e-6);
    }

    #[test]
    fn touchdowns_ignore_flicker_and_the_first_frame() {
        let c = |s: &str| s.chars().map(|c| c == '#').collect::<Vec<_>>();
        // Contact at frame 0 is not seen to start; a one-frame gap is a flicker.
        assert_eq!(touchdowns(&c("###....###.##....##"), 3), vec![7, 17]);
        assert_eq!(touchdowns(&c("....#"), 3), vec![4]);
        assert_eq!(touchdowns(&c(".#.#"), 1), vec![1, 3]);
    }

    /// A paw stepping every `period` frames while the hips move at `speed`.
    fn stepping(frames: usize, period: usize, speed: f32) -> (Vec<bool>, Vec<[f32; 2]>) {
        let contact = (0..frames).map(|f| f % period < period / 2).collect();
        let hips = (0..frames).map(|f| [0.0, speed * f as f32 / MANN_FPS]).collect();
        (contact, hips)
    }

    #[test]
    fn phase_rises_linearly_between_touchdowns_and_holds_outside_strides() {
        let rules = PhaseRules::default();
        let (contact, hips) = stepping(200, 30, 1.0);
        let p = GaitPhase::from_touchdowns(&contact, &hips, MANN_FPS, &rules);
        p.check().unwrap();
        // Touchdowns at 30, 60, …, 180: phase 0 there, k/30 between.
        assert_eq!(p.phase[30], 0.0);
        assert!((p.phase[45] - 0.5).abs() < 1e-6);
        assert!((p.phase[59] - 29.0 / 30.0).abs() < 1e-6);
        assert_eq!(p.phase[60], 0.0);
        assert!((p.increment(59) - 1.0 / 30.0).abs() < 1e-6, "wraps forward by one frame's share");
        // Before the first and after the last touchdown: held at 0.
        assert!(p.phase[..30].iter().chain(&p.phase[180..]).all(|&v| v == 0.0));
        // Stepping on the spot is no locomotion: the phase holds.
        let (contact, hips) = stepping(200, 30, 0.05);
        let still = GaitPhase::from_touchdowns(&contact, &hips, MANN_FPS, &rules);
        assert!(still.phase.iter().all(|&v| v == 0.0));
        // Nor are touchdowns 2 s apart.
        let (contact, hips) = stepping(400, 120, 1.0);
        assert!(GaitPhase::from_touchdowns(&contact, &hips, MANN_FPS, &rules).phase.iter().all(|&v| v == 0.0));
    }

    #[test]
    fn check_finds_bad_phases() {
        assert!(GaitPhase { phase: vec![0.0, 0.2, 0.4] }.check().is_ok());
        assert_eq!(GaitPhase { phase: vec![0.0, 1.0] }.check().unwrap_err().0, 1);
        assert_eq!(GaitPhase { phase: vec![0.0, f32::NAN] }.check().unwrap_err().0, 1);
        assert_eq!(GaitPhase { phase: vec![0.1, -0.1] }.check().unwrap_err().0, 1);
        // 0.1 → 0.7 is 0.6 of a cycle forward: too far for one frame.
        assert_eq!(GaitPhase { phase: vec![0.0, 0.1, 0.7] }.check().unwrap_err().0, 1);
    }

    #[test]
    fn phase_file_round_trip_and_errors() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.phase.csv");
        let file = PhaseFile {
            left_fore: GaitPhase { phase: vec![0.6, 0.8, 0.9999999, 0.1] },
            right_fore: GaitPhase { phase: vec![0.5, 0.75, 0.9, 0.1] },
        };
        let text = file.to_csv();
        assert!(text.starts_with("frame,left_fore,right_fore\n0,0.600000,0.500000\n"), "{text}");
        assert!(text.contains("\n2,0.000000,0.900000\n"), "never prints 1.000000: {text}");
        std::fs::write(&path, &text).unwrap();
        let back = PhaseFile::read_csv(&path, 4).unwrap();
        assert_eq!(back.left_fore.phase, vec![0.6, 0.8, 0.0, 0.1]);
        assert_eq!(back.right_fore.phase, vec![0.5, 0.75, 0.9, 0.1]);
        let err = |text: &str, frames: usize| {
            std::fs::write(&path, text).unwrap();
            PhaseFile::read_csv(&path, frames).unwrap_err().to_string()
        };
        let e = err("frame,left_fore,right_fore\n0,0.1,0.2\n1,1.0,0.3\n", 2);
        assert!(e.contains("c.phase.csv:3") && e.contains("`1.0` is not a phase"), "{e}");
        let e = err("frame,left_fore,right_fore\n0,0.1,0.2\n1,0.2,0.9\n", 2);
        assert!(e.contains("c.phase.csv:2") && e.contains("right_fore"), "{e}");
        assert!(err("frame,phase\n0,0.1\n", 1).contains("header"));
        assert!(err("frame,left_fore,right_fore\n0,0.1,0.2\n", 2).contains("1 label rows for a clip of 2"));
        assert!(err("frame,left_fore,right_fore\n0,0.1,0.2\n1,0.1,0.2\n", 1).contains("more lines"));
    }
}
