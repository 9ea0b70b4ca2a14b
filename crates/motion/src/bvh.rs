//! BVH import and export.
//!
//! Import accepts any rotation channel order per joint, translation channels
//! on any joint, `End Site`s (named `<parent>Site`), any frame rate
//! (resampled, rotations slerped) and a unit scale. Left-handed files (the
//! MANN dog captures: the dog's left at −X when facing +Z) are mirrored in X
//! into the project's right-handed world, so `Left*` joints stay on the
//! dog's left.

use std::fmt::Write as _;
use std::path::Path;

use glam::{EulerRot, Quat, Vec3};
use thiserror::Error;

use crate::clip::{Clip, MANN_FPS};
use crate::skeleton::Skeleton;

/// Handedness of the coordinate frame a BVH file was captured in (+Y up).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Handedness {
    LeftHanded,
    RightHanded,
}

/// How to read a BVH file into the project's world (metres, right-handed, +Y up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BvhImport {
    /// File units → metres (0.01 for centimetres).
    pub unit_scale: f32,
    pub handedness: Handedness,
    /// Resample to this rate; `None` keeps the file's rate.
    pub target_fps: Option<f32>,
}

impl BvhImport {
    /// The MANN dog captures: centimetres, left-handed, resampled to 60 Hz.
    pub fn mann_dog() -> Self {
        BvhImport { unit_scale: 0.01, handedness: Handedness::LeftHanded, target_fps: Some(MANN_FPS) }
    }
}

impl Default for BvhImport {
    /// Centimetres, right-handed, resampled to 60 Hz.
    fn default() -> Self {
        BvhImport { unit_scale: 0.01, handedness: Handedness::RightHanded, target_fps: Some(MANN_FPS) }
    }
}

/// A BVH file that could not be read, with the line (1-based; 0 when no
/// line applies) where reading stopped.
#[derive(Debug, Error)]
#[error("{file}:{line}: {kind}")]
pub struct BvhError {
    pub file: String,
    pub line: usize,
    pub kind: BvhErrorKind,
}

#[derive(Debug, Error, Clone, PartialEq)]
pub enum BvhErrorKind {
    #[error("cannot read the file: {0}")]
    Io(String),
    #[error("bad hierarchy: {0}")]
    Hierarchy(String),
    #[error("bad channels: {0}")]
    Channels(String),
    #[error("bad motion header: {0}")]
    MotionHeader(String),
    #[error("motion line has {found} values, the hierarchy declares {expected} channels")]
    ChannelCount { expected: usize, found: usize },
    #[error("{0:?} is not a finite number")]
    NotFinite(String),
    #[error("the header declares {expected} frames, the file has {found}")]
    MissingFrames { expected: usize, found: usize },
    #[error("too large: {0}")]
    TooLarge(String),
}

/// Most joints (End Sites included) a BVH hierarchy may declare. It also
/// bounds the nesting depth the recursive hierarchy parser can reach; real
/// rigs have tens of joints (the MANN dog 27, the Labrador 76).
pub const MAX_BVH_JOINTS: usize = 1024;

/// Deepest joint nesting (the root is depth 0): the hierarchy parser
/// recurses once per level, so this bounds its stack.
pub const MAX_BVH_DEPTH: usize = 256;

/// Most joint samples (frames × joints, after resampling) a clip may hold:
/// about 1.4 hours of the 27-joint MANN dog at 60 Hz, 235 MB of poses.
pub const MAX_CLIP_SAMPLES: usize = 1 << 23;

/// Largest BVH file read (bytes).
pub const MAX_BVH_BYTES: u64 = 256 << 20;

/// Hierarchy tokens per joint at most (`JOINT n { OFFSET x y z CHANNELS 6 … }`
/// is 16, an End Site 7): more means the text is not a hierarchy.
const MAX_TOKENS_PER_JOINT: usize = 24;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Channel {
    Pos(usize),
    Rot(usize),
}

const AXES: [Vec3; 3] = [Vec3::X, Vec3::Y, Vec3::Z];

struct Tokens<'a> {
    file: &'a str,
    /// (line, token) pairs of the hierarchy part.
    items: Vec<(usize, &'a str)>,
    pos: usize,
    last_line: usize,
}

impl<'a> Tokens<'a> {
    fn err(&self, line: usize, kind: BvhErrorKind) -> BvhError {
        BvhError { file: self.file.to_string(), line, kind }
    }

    fn next(&mut self, what: &str) -> Result<(usize, &'a str), BvhError> {
        match self.items.get(self.pos) {
            Some(&t) => {
                self.pos += 1;
                Ok(t)
            }
            None => Err(self.err(self.last_line, BvhErrorKind::Hierarchy(format!("file ends, expected {what}")))),
        }
    }

    fn expect(&mut self, word: &str) -> Result<usize, BvhError> {
        let (line, t) = self.next(word)?;
        if t != word {
            return Err(self.err(line, BvhErrorKind::Hierarchy(format!("expected `{word}`, found `{t}`"))));
        }
        Ok(line)
    }

    fn number(&mut self, what: &str) -> Result<f32, BvhError> {
        let (line, t) = self.next(what)?;
        parse_number(t).map_err(|k| self.err(line, k))
    }
}

fn parse_number(t: &str) -> Result<f32, BvhErrorKind> {
    match t.parse::<f32>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(BvhErrorKind::NotFinite(t.to_string())),
        Err(_) => Err(BvhErrorKind::NotFinite(t.to_string())),
    }
}

struct Parsed {
    names: Vec<String>,
    parents: Vec<Option<usize>>,
    offsets: Vec<Vec3>,
    channels: Vec<Vec<Channel>>,
}

/// Read a BVH file from disk.
pub fn read_bvh(path: &Path, options: &BvhImport) -> Result<Clip, BvhError> {
    let file = path.display().to_string();
    let err = |kind| BvhError { file: file.clone(), line: 0, kind };
    let text = crate::limits::read_text(path, MAX_BVH_BYTES).map_err(|m| err(BvhErrorKind::Io(m)))?;
    parse_bvh(&text, &file, options)
}

/// Parse BVH text; `file` names the source in errors.
pub fn parse_bvh(text: &str, file: &str, options: &BvhImport) -> Result<Clip, BvhError> {
    let fail = |line: usize, kind: BvhErrorKind| BvhError { file: file.to_string(), line, kind };
    // Lines are walked, never collected: a file of empty lines must not cost
    // a pointer per line.
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
    let mut items = Vec::new();
    let mut motion_line = None;
    let mut last_line = 0;
    for (n, l) in lines.by_ref() {
        last_line = n;
        if l.trim() == "MOTION" {
            motion_line = Some(n);
            break;
        }
        for t in l.split_whitespace() {
            if items.len() >= MAX_BVH_JOINTS * MAX_TOKENS_PER_JOINT {
                return Err(fail(
                    n,
                    BvhErrorKind::TooLarge(format!("the hierarchy is longer than {MAX_BVH_JOINTS} joints can be")),
                ));
            }
            items.push((n, t));
        }
    }
    let hierarchy_end = motion_line.map_or(last_line, |m| m - 1);
    let mut tok = Tokens { file, items, pos: 0, last_line: hierarchy_end.max(1) };
    tok.expect("HIERARCHY")?;
    let mut parsed = Parsed { names: Vec::new(), parents: Vec::new(), offsets: Vec::new(), channels: Vec::new() };
    let line = tok.expect("ROOT")?;
    parse_joint(&mut tok, &mut parsed, None, line, 0)?;
    if let Some(&(line, t)) = tok.items.get(tok.pos) {
        return Err(tok.err(line, BvhErrorKind::Hierarchy(format!("unexpected `{t}` after the root joint"))));
    }
    let Some(motion_line) = motion_line else {
        return Err(fail(last_line, BvhErrorKind::MotionHeader("no MOTION section".into())));
    };
    let header_err = |line: usize, msg: &str| fail(line, BvhErrorKind::MotionHeader(msg.to_string()));
    let frames_line = lines.next().map(|(_, l)| l.trim()).unwrap_or("");
    let frames: usize = frames_line
        .strip_prefix("Frames:")
        .and_then(|v| v.trim().parse().ok())
        .ok_or_else(|| header_err(motion_line + 1, "expected `Frames: N`"))?;
    let time_line = lines.next().map(|(_, l)| l.trim()).unwrap_or("");
    let frame_time: f32 = time_line
        .strip_prefix("Frame Time:")
        .and_then(|v| v.trim().parse().ok())
        // 1 Hz to 10 kHz: beyond that a file is broken, and resampling it to
        // 60 Hz would ask for absurd amounts of memory.
        .filter(|t: &f32| (1e-4..=1.0).contains(t))
        .ok_or_else(|| header_err(motion_line + 2, "expected `Frame Time: T` with 0.0001 s <= T <= 1 s"))?;

    let n = parsed.names.len();
    let total: usize = parsed.channels.iter().map(|c| c.len()).sum();
    let mirror = options.handedness == Handedness::LeftHanded;
    let s = options.unit_scale;
    let offsets: Vec<Vec3> = parsed.offsets.iter().map(|o| to_world(*o * s, mirror)).collect();
    // The declared count is not trusted for allocation: each frame needs a
    // line of at least one character per channel.
    let max_frames = MAX_CLIP_SAMPLES / n.max(1);
    let capacity = frames.min(text.len() / (2 * total.max(1)) + 1).min(max_frames).saturating_mul(n);
    let mut translations = Vec::with_capacity(capacity);
    let mut rotations = Vec::with_capacity(capacity);
    let mut values = Vec::with_capacity(total);
    let mut found = 0;
    let mut last_line = motion_line + 2;
    for (line, l) in lines {
        last_line = line;
        if l.trim().is_empty() {
            continue;
        }
        if found == frames {
            return Err(fail(
                line,
                BvhErrorKind::MotionHeader(format!("more motion lines than the {frames} frames declared")),
            ));
        }
        if found == max_frames {
            return Err(fail(
                line,
                BvhErrorKind::TooLarge(format!(
                    "more than {max_frames} frames of {n} joints ({MAX_CLIP_SAMPLES} joint samples at most)"
                )),
            ));
        }
        values.clear();
        for t in l.split_whitespace() {
            if values.len() > total {
                break;
            }
            values.push(parse_number(t).map_err(|k| fail(line, k))?);
        }
        if values.len() != total {
            let found = if values.len() > total { l.split_whitespace().count() } else { values.len() };
            return Err(fail(line, BvhErrorKind::ChannelCount { expected: total, found }));
        }
        let mut k = 0;
        for j in 0..n {
            let mut t = parsed.offsets[j];
            let mut q = Quat::IDENTITY;
            for c in &parsed.channels[j] {
                match *c {
                    Channel::Pos(a) => t[a] = values[k],
                    Channel::Rot(a) => q *= Quat::from_axis_angle(AXES[a], values[k].to_radians()),
                }
                k += 1;
            }
            translations.push(to_world(t * s, mirror));
            rotations.push(mirror_rotation(q.normalize(), mirror));
        }
        found += 1;
    }
    if found != frames {
        return Err(fail(last_line, BvhErrorKind::MissingFrames { expected: frames, found }));
    }
    let skeleton = Skeleton { names: parsed.names, parents: parsed.parents, offsets };
    let mut fps = 1.0 / frame_time;
    if let Some(target) = options.target_fps
        && (fps - target).abs() < 1e-2
    {
        // "Frame Time: 0.0166667" is 60 Hz written with 7 digits.
        fps = target;
    }
    if let Some(target) = options.target_fps {
        // What resampling would make (see `Clip::resampled`), checked before it allocates.
        let out = (frames.saturating_sub(1) as f64 * target as f64 / fps as f64).floor() + 1.0;
        if out * n as f64 > MAX_CLIP_SAMPLES as f64 {
            return Err(fail(
                0,
                BvhErrorKind::TooLarge(format!(
                    "{frames} frames at {fps} Hz are {out} frames at {target} Hz, more than \
                     {MAX_CLIP_SAMPLES} joint samples for {n} joints"
                )),
            ));
        }
    }
    let clip = Clip { skeleton, fps, translations, rotations };
    tracing::debug!(file, frames, fps, joints = n, "read BVH");
    Ok(match options.target_fps {
        Some(target) => clip.resampled(target),
        None => clip,
    })
}

fn parse_joint(
    tok: &mut Tokens,
    p: &mut Parsed,
    parent: Option<usize>,
    line: usize,
    depth: usize,
) -> Result<(), BvhError> {
    if depth > MAX_BVH_DEPTH {
        return Err(tok.err(line, BvhErrorKind::TooLarge(format!("joints nested deeper than {MAX_BVH_DEPTH} levels"))));
    }
    let (_, name) = tok.next("a joint name")?;
    if name == "{" {
        return Err(tok.err(line, BvhErrorKind::Hierarchy("joint without a name".into())));
    }
    if p.names.iter().any(|n| n == name) {
        return Err(tok.err(line, BvhErrorKind::Hierarchy(format!("joint `{name}` appears twice"))));
    }
    let index = p.names.len();
    if index >= MAX_BVH_JOINTS {
        return Err(tok.err(line, BvhErrorKind::TooLarge(format!("more than {MAX_BVH_JOINTS} joints"))));
    }
    p.names.push(name.to_string());
    p.parents.push(parent);
    tok.expect("{")?;
    tok.expect("OFFSET")?;
    let offset = Vec3::new(tok.number("an OFFSET x")?, tok.number("an OFFSET y")?, tok.number("an OFFSET z")?);
    p.offsets.push(offset);
    let (cline, count) = tok.next("CHANNELS")?;
    if count != "CHANNELS" {
        return Err(
            tok.err(cline, BvhErrorKind::Channels(format!("expected `CHANNELS` for `{name}`, found `{count}`")))
        );
    }
    let (nline, n) = tok.next("a channel count")?;
    let n: usize =
        n.parse().ok().filter(|n| *n <= 6).ok_or_else(|| {
            tok.err(nline, BvhErrorKind::Channels(format!("`{n}` is not a channel count from 0 to 6")))
        })?;
    let mut channels = Vec::with_capacity(n);
    for _ in 0..n {
        let (l, c) = tok.next("a channel name")?;
        let ch = match c {
            "Xposition" => Channel::Pos(0),
            "Yposition" => Channel::Pos(1),
            "Zposition" => Channel::Pos(2),
            "Xrotation" => Channel::Rot(0),
            "Yrotation" => Channel::Rot(1),
            "Zrotation" => Channel::Rot(2),
            _ => {
                return Err(tok.err(
                    l,
                    BvhErrorKind::Channels(format!("`{name}` declares {n} channels but `{c}` is not a channel name")),
                ));
            }
        };
        if channels.contains(&ch) {
            return Err(tok.err(l, BvhErrorKind::Channels(format!("`{name}` repeats channel `{c}`"))));
        }
        channels.push(ch);
    }
    p.channels.push(channels);
    loop {
        let (l, t) = tok.next("`}`")?;
        match t {
            "}" => return Ok(()),
            "JOINT" => parse_joint(tok, p, Some(index), l, depth + 1)?,
            "End" => {
                tok.expect("Site")?;
                tok.expect("{")?;
                tok.expect("OFFSET")?;
                let o = Vec3::new(tok.number("an OFFSET x")?, tok.number("an OFFSET y")?, tok.number("an OFFSET z")?);
                tok.expect("}")?;
                let site = format!("{name}Site");
                if p.names.len() >= MAX_BVH_JOINTS {
                    return Err(tok.err(l, BvhErrorKind::TooLarge(format!("more than {MAX_BVH_JOINTS} joints"))));
                }
                if p.names.contains(&site) {
                    return Err(tok.err(l, BvhErrorKind::Hierarchy(format!("`{name}` has two End Sites"))));
                }
                p.names.push(site);
                p.parents.push(Some(index));
                p.offsets.push(o);
                p.channels.push(Vec::new());
            }
            _ => {
                return Err(tok.err(
                    l,
                    BvhErrorKind::Hierarchy(format!("expected `JOINT`, `End Site` or `}}` in `{name}`, found `{t}`")),
                ));
            }
        }
    }
}

fn to_world(v: Vec3, mirror: bool) -> Vec3 {
    if mirror { Vec3::new(-v.x, v.y, v.z) } else { v }
}

/// Reflecting X conjugates a rotation: M·R·M keeps the X angle and negates Y and Z.
fn mirror_rotation(q: Quat, mirror: bool) -> Quat {
    if mirror { Quat::from_xyzw(q.x, -q.y, -q.z, q.w) } else { q }
}

/// How to write a clip as BVH.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BvhExport {
    /// Metres → file units (100 for centimetres).
    pub unit_scale: f32,
    pub handedness: Handedness,
}

impl BvhExport {
    /// The inverse of an import with `options`.
    pub fn inverse_of(options: &BvhImport) -> Self {
        BvhExport { unit_scale: 1.0 / options.unit_scale, handedness: options.handedness }
    }
}

/// Write a clip as BVH text. Joints named `<parent>Site` without children,
/// rotation or animated translation become `End Site`s; joints whose
/// translation varies get position channels; rotations are written as
/// `Zrotation Yrotation Xrotation`.
pub fn write_bvh(clip: &Clip, options: &BvhExport) -> String {
    let sk = &clip.skeleton;
    let n = sk.len();
    let frames = clip.frames();
    let mirror = options.handedness == Handedness::LeftHanded;
    let animated: Vec<bool> = (0..n)
        .map(|j| {
            sk.parents[j].is_none()
                || (0..frames).any(|f| (clip.translations[f * n + j] - sk.offsets[j]).abs().max_element() > 1e-7)
        })
        .collect();
    let end_site: Vec<bool> = (0..n)
        .map(|j| {
            let Some(p) = sk.parents[j] else { return false };
            sk.names[j] == format!("{}Site", sk.names[p])
                && sk.children(j).next().is_none()
                && !animated[j]
                && (0..frames).all(|f| clip.rotations[f * n + j].angle_between(Quat::IDENTITY) < 1e-6)
        })
        .collect();
    let mut out = String::from("HIERARCHY\n");
    write_joint(&mut out, clip, 0, 0, &animated, &end_site, options, mirror);
    let _ = writeln!(out, "MOTION\nFrames: {frames}\nFrame Time: {:.8}", 1.0 / clip.fps);
    // Motion values follow the depth-first order the hierarchy was written in.
    let mut order = Vec::with_capacity(n);
    let mut stack = vec![0];
    while let Some(j) = stack.pop() {
        order.push(j);
        let mut kids: Vec<usize> = sk.children(j).collect();
        kids.reverse();
        stack.extend(kids);
    }
    let mut line = String::new();
    for f in 0..frames {
        line.clear();
        for &j in &order {
            if end_site[j] {
                continue;
            }
            if animated[j] {
                let t = to_world(clip.translations[f * n + j], mirror) * options.unit_scale;
                let _ = write!(line, "{:.6} {:.6} {:.6} ", t.x, t.y, t.z);
            }
            let q = mirror_rotation(clip.rotations[f * n + j], mirror);
            let (z, y, x) = q.to_euler(EulerRot::ZYX);
            let _ = write!(line, "{:.6} {:.6} {:.6} ", z.to_degrees(), y.to_degrees(), x.to_degrees());
        }
        out.push_str(line.trim_end());
        out.push('\n');
    }
    out
}

#[allow(clippy::too_many_arguments)]
fn write_joint(
    out: &mut String,
    clip: &Clip,
    j: usize,
    depth: usize,
    animated: &[bool],
    end_site: &[bool],
    options: &BvhExport,
    mirror: bool,
) {
    let sk = &clip.skeleton;
    let pad = "\t".repeat(depth);
    let o = to_world(sk.offsets[j], mirror) * options.unit_scale;
    if end_site[j] {
        let _ = writeln!(out, "{pad}End Site\n{pad}{{\n{pad}\tOFFSET {:.6} {:.6} {:.6}\n{pad}}}", o.x, o.y, o.z);
        return;
    }
    let kind = if depth == 0 { "ROOT" } else { "JOINT" };
    let _ = writeln!(out, "{pad}{kind} {}\n{pad}{{\n{pad}\tOFFSET {:.6} {:.6} {:.6}", sk.names[j], o.x, o.y, o.z);
    if animated[j] {
        let _ = writeln!(out, "{pad}\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation");
    } else {
        let _ = writeln!(out, "{pad}\tCHANNELS 3 Zrotation Yrotation Xrotation");
    }
    for c in sk.children(j) {
        write_joint(out, clip, c, depth + 1, animated, end_site, options, mirror);
    }
    let _ = writeln!(out, "{pad}}}");
}
