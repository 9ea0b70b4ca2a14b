//! Training rows in memory: inputs X (N × I) and outputs Y (N × O), with the
//! clip each row came from so that validation can hold out whole clips, and
//! optionally each row's gait phase (for phase-functioned networks).

use std::ops::Range;

use crate::{Rng, TrainError};

/// Rows `range` of the dataset came from clip `name`.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ClipRows {
    pub name: String,
    pub rows: Range<usize>,
}

#[derive(Debug, Clone)]
pub struct Dataset {
    pub inputs: usize,
    pub outputs: usize,
    pub x: Vec<f32>,
    pub y: Vec<f32>,
    pub clips: Vec<ClipRows>,
    /// Per row (N × 2): the gait phase of its input frame in [0, 1) and the
    /// increment to the next frame in cycles per frame, in [0, 0.5). `None`
    /// for datasets made without phase (enough for MANN).
    pub phase: Option<Vec<f32>>,
}

/// Which rows train and which validate.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Split {
    pub train: Vec<usize>,
    pub validation: Vec<usize>,
    pub validation_clips: Vec<String>,
}

impl Dataset {
    pub fn rows(&self) -> usize {
        self.x.len().checked_div(self.inputs).unwrap_or(0)
    }

    /// Row `row`'s (phase, increment), if the dataset has phase.
    pub fn row_phase(&self, row: usize) -> Option<(f32, f32)> {
        let p = self.phase.as_ref()?;
        Some((*p.get(2 * row)?, *p.get(2 * row + 1)?))
    }

    /// Sizes agree, clips tile the rows in order, every value is finite.
    pub fn validate(&self) -> Result<(), TrainError> {
        let bad = |m: String| Err(TrainError::Dataset(m));
        if self.inputs == 0 || self.outputs == 0 {
            return bad("inputs and outputs must be at least 1".into());
        }
        let n = self.rows();
        if self.x.len() != n * self.inputs || self.y.len() != n * self.outputs {
            return bad(format!(
                "{} input and {} output values are not the same number of rows of {} and {}",
                self.x.len(),
                self.y.len(),
                self.inputs,
                self.outputs
            ));
        }
        let mut next = 0;
        for c in &self.clips {
            if c.rows.start != next || c.rows.end < c.rows.start {
                return bad(format!("clip `{}` covers rows {:?}; expected it to start at {next}", c.name, c.rows));
            }
            next = c.rows.end;
        }
        if next != n {
            return bad(format!("the clips cover {next} rows but the dataset has {n}"));
        }
        let ok = |v: &f32| v.is_finite() && v.abs() <= MAX_ABS_ROW_VALUE;
        if let Some(i) = self.x.iter().position(|v| !ok(v)) {
            let (r, c, v) = (i / self.inputs, i % self.inputs, self.x[i]);
            return bad(format!("input row {r}, column {c} is {v:e}: not a finite number of magnitude ≤ 1e6"));
        }
        if let Some(i) = self.y.iter().position(|v| !ok(v)) {
            let (r, c, v) = (i / self.outputs, i % self.outputs, self.y[i]);
            return bad(format!("output row {r}, column {c} is {v:e}: not a finite number of magnitude ≤ 1e6"));
        }
        if let Some(p) = &self.phase {
            if p.len() != 2 * n {
                return bad(format!("{} phase values for {n} rows; expected 2 a row", p.len()));
            }
            check_phase(p).map_err(TrainError::Dataset)?;
        }
        Ok(())
    }

    /// Holds out whole clips (chosen by `seed`) until at least `fraction` of
    /// the rows validate; frames of one clip never land on both sides, since
    /// neighbouring frames are nearly identical and would flatter the
    /// validation loss. Mirrored copies count as clips of their own name, so
    /// callers that mirror should name both halves alike (see `clip_key`).
    pub fn split(&self, fraction: f64, seed: u64) -> Result<Split, TrainError> {
        let n = self.rows();
        if fraction <= 0.0 {
            return Ok(Split { train: (0..n).collect(), validation: vec![], validation_clips: vec![] });
        }
        // Group clips by key so a clip and its mirror stay together.
        let mut keys: Vec<String> = self.clips.iter().map(|c| clip_key(&c.name).to_string()).collect();
        keys.sort();
        keys.dedup();
        if keys.len() < 2 {
            return Err(TrainError::Dataset(format!(
                "validation holds out whole clips, but the dataset has {} clip(s); give more clips or --validation 0",
                keys.len()
            )));
        }
        let mut rng = Rng::new(seed);
        rng.shuffle(&mut keys);
        let mut held = Vec::new();
        let mut held_rows = 0usize;
        for k in &keys[..keys.len() - 1] {
            if held_rows as f64 >= fraction * n as f64 {
                break;
            }
            held_rows += self.clips.iter().filter(|c| clip_key(&c.name) == k).map(|c| c.rows.len()).sum::<usize>();
            held.push(k.clone());
        }
        let (mut train, mut validation) = (Vec::new(), Vec::new());
        for c in &self.clips {
            let side = if held.iter().any(|h| h == clip_key(&c.name)) { &mut validation } else { &mut train };
            side.extend(c.rows.clone());
        }
        held.sort();
        Ok(Split { train, validation, validation_clips: held })
    }
}

/// Every row's phase in [0, 1) and increment finite in [0, 0.5), or what is
/// wrong with the first row that is not.
fn check_phase(phase: &[f32]) -> Result<(), String> {
    for (r, p) in phase.chunks_exact(2).enumerate() {
        if !(p[0].is_finite() && (0.0..1.0).contains(&p[0])) {
            return Err(format!("row {r}: phase {} is outside [0, 1)", p[0]));
        }
        if !(p[1].is_finite() && (0.0..0.5).contains(&p[1])) {
            return Err(format!("row {r}: phase increment {} is not in [0, 0.5) cycles per frame", p[1]));
        }
    }
    Ok(())
}

/// The clip a row group belongs to for splitting: a mirrored copy named
/// `<clip>#mirror` (or `<clip>.mirror`) shares its original's key.
pub fn clip_key(name: &str) -> &str {
    name.strip_suffix("#mirror").or_else(|| name.strip_suffix(".mirror")).unwrap_or(name)
}

/// Per-dimension mean and standard deviation over the given rows.
pub fn statistics(values: &[f32], dims: usize, rows: &[usize]) -> (Vec<f32>, Vec<f32>) {
    let mut mean = vec![0.0f64; dims];
    let mut sq = vec![0.0f64; dims];
    for &r in rows {
        for (d, &v) in values[r * dims..(r + 1) * dims].iter().enumerate() {
            mean[d] += v as f64;
            sq[d] += (v as f64) * (v as f64);
        }
    }
    let n = rows.len().max(1) as f64;
    let mean: Vec<f32> = mean.iter().map(|m| (m / n) as f32).collect();
    let std = sq
        .iter()
        .zip(&mean)
        .map(|(s, &m)| {
            let var = (s / n - (m as f64) * (m as f64)).max(0.0);
            // Constant features: a std of 1 leaves them at zero after
            // centring instead of amplifying rounding noise.
            if var.sqrt() < 1e-4 { 1.0 } else { var.sqrt() as f32 }
        })
        .collect();
    (mean, std)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toy(clips: &[(&str, usize)]) -> Dataset {
        let n: usize = clips.iter().map(|c| c.1).sum();
        let mut start = 0;
        let clips = clips
            .iter()
            .map(|&(name, len)| {
                let c = ClipRows { name: name.into(), rows: start..start + len };
                start += len;
                c
            })
            .collect();
        Dataset {
            inputs: 2,
            outputs: 1,
            x: (0..2 * n).map(|v| v as f32).collect(),
            y: vec![0.5; n],
            clips,
            phase: None,
        }
    }

    #[test]
    fn split_holds_out_whole_clips_with_their_mirrors() {
        let d = toy(&[("a", 10), ("a#mirror", 10), ("b", 30), ("b#mirror", 30), ("c", 20), ("c#mirror", 20)]);
        d.validate().unwrap();
        let s = d.split(0.1, 3).unwrap();
        assert_eq!(s.train.len() + s.validation.len(), 120);
        assert!(!s.validation.is_empty());
        for name in ["a", "b", "c"] {
            let rows: Vec<usize> =
                d.clips.iter().filter(|c| clip_key(&c.name) == name).flat_map(|c| c.rows.clone()).collect();
            let in_val = rows.iter().filter(|r| s.validation.contains(r)).count();
            assert!(in_val == 0 || in_val == rows.len(), "clip {name} split across sides");
        }
        assert!(d.split(0.1, 3).unwrap() == s, "deterministic for a seed");
        assert!(toy(&[("only", 5)]).split(0.1, 1).is_err());
    }

    #[test]
    fn invalid_datasets_are_rejected() {
        let mut d = toy(&[("a", 3), ("b", 2)]);
        d.clips[1].rows = 4..5;
        assert!(d.validate().is_err());
        let mut d = toy(&[("a", 3)]);
        d.x[1] = f32::NAN;
        assert!(d.validate().unwrap_err().to_string().contains("row 0, column 1"));
        let mut d = toy(&[("a", 3)]);
        d.phase = Some(vec![0.0, 0.1, 0.1, 0.1, 0.2, 0.0]);
        d.validate().unwrap();
        assert_eq!(d.row_phase(1), Some((0.1, 0.1)));
        d.phase = Some(vec![0.0, 0.1]);
        assert!(d.validate().unwrap_err().to_string().contains("2 phase values for 3 rows"));
        for (bad, what) in [(1.0, "row 1: phase 1"), (-0.1, "row 1: phase -0.1"), (f32::NAN, "row 1: phase NaN")] {
            d.phase = Some(vec![0.0, 0.1, bad, 0.1, 0.2, 0.0]);
            let e = d.validate().unwrap_err().to_string();
            assert!(e.contains(what), "{e}");
        }
        for bad in [0.5, -0.01, f32::INFINITY] {
            d.phase = Some(vec![0.0, 0.1, 0.1, 0.1, 0.2, bad]);
            let e = d.validate().unwrap_err().to_string();
            assert!(e.contains("row 2: phase increment"), "{e}");
        }
    }

    #[test]
    fn statistics_treat_constants_as_unit_spread() {
        let v = [1.0, 5.0, 3.0, 5.0];
        let (m, s) = statistics(&v, 2, &[0, 1]);
        assert_eq!(m, vec![2.0, 5.0]);
        assert_eq!(s, vec![1.0, 1.0]);
        let (_, s) = statistics(&[0.0, 4.0], 1, &[0, 1]);
        assert_eq!(s, vec![2.0]);
    }
}

/// The parts of a `mann dataset` folder's `manifest.json` that training reads.
#[derive(Debug, Clone, serde::Deserialize)]
pub struct Manifest {
    pub schema: String,
    pub fps: f32,
    pub input_dim: usize,
    pub output_dim: usize,
    pub rows: usize,
    pub input_file: String,
    pub output_file: String,
    pub dtype: String,
    pub clips: Vec<ManifestClip>,
    /// Rows × 2 float32 of (phase, increment); absent in datasets without phase.
    #[serde(default)]
    pub phase_file: Option<String>,
    /// Where the phase comes from (free text, e.g. `generator: …`, `contacts: …`).
    #[serde(default)]
    pub phase_source: Option<String>,
}

#[derive(Debug, Clone, serde::Deserialize)]
pub struct ManifestClip {
    pub source: String,
    #[serde(default)]
    pub mirrored: bool,
    pub row_start: usize,
    pub row_end: usize,
}

/// Largest `manifest.json` read (bytes).
pub const MAX_MANIFEST_BYTES: u64 = 64 << 20;

/// Largest row file (`input.f32`, `output.f32`, `phase.f32`) read: 4 GiB, about 2 million
/// rows of the paper's 480 inputs. Training holds the rows twice (raw and
/// normalised), so this is also what bounds the trainer's memory.
pub const MAX_ROW_FILE_BYTES: u64 = 4 << 30;

/// The only row encoding: little-endian float32.
pub const DTYPE: &str = "f32-le";

/// Largest magnitude a training value may have: features are metres,
/// metres per second, radians and weights; beyond this a row is broken and
/// would only make the loss overflow (1e38 has been seen to).
pub const MAX_ABS_ROW_VALUE: f32 = 1e6;

impl Manifest {
    /// Field checks that need no file: rates, dtype, sizes, clip ranges.
    fn check(&self) -> Result<(), String> {
        if !(self.fps.is_finite() && self.fps > 0.0 && self.fps <= 10_000.0) {
            return Err(format!("`fps` is {}; expected frames per second in (0, 10000]", self.fps));
        }
        if self.dtype != DTYPE {
            return Err(format!("`dtype` is {:?}; only {DTYPE:?} rows are read", self.dtype));
        }
        if self.schema.is_empty() {
            return Err("`schema` is empty".into());
        }
        if self.input_dim == 0 || self.output_dim == 0 {
            return Err("`input_dim` and `output_dim` must be at least 1".into());
        }
        if let Some(c) = self.clips.iter().find(|c| c.row_start > c.row_end || c.row_end > self.rows) {
            return Err(format!(
                "clip `{}` covers rows {}..{}, outside the {} rows",
                c.source, c.row_start, c.row_end, self.rows
            ));
        }
        Ok(())
    }
}

/// `name` inside `dir`: a plain relative path that stays in the folder
/// (no `..`, not absolute) and, symbolic links resolved, still lies in it.
fn confined(dir: &std::path::Path, field: &str, name: &str) -> Result<std::path::PathBuf, String> {
    use std::path::Component;
    let rel = std::path::Path::new(name);
    if name.is_empty() || !rel.components().all(|c| matches!(c, Component::Normal(_) | Component::CurDir)) {
        return Err(format!("`{field}` is {name:?}; expected a file name inside the dataset folder"));
    }
    let path = dir.join(rel);
    let real = path.canonicalize().map_err(|e| format!("`{field}`: {}: {e}", path.display()))?;
    let root = dir.canonicalize().map_err(|e| format!("{}: {e}", dir.display()))?;
    if !real.starts_with(&root) {
        return Err(format!("`{field}` ({name}) leads outside the dataset folder, to {}", real.display()));
    }
    Ok(path)
}

impl Dataset {
    /// Reads a folder written by `mann dataset` (see `docs/formats.md`).
    pub fn load(dir: &std::path::Path) -> Result<(Self, Manifest), TrainError> {
        use std::io::Read;
        let err = |path: std::path::PathBuf, message: String| TrainError::File { path, message };
        let mpath = dir.join("manifest.json");
        let io = |path: &std::path::Path| {
            let path = path.to_path_buf();
            move |source| TrainError::Io { path, source }
        };
        let mut text = Vec::new();
        std::fs::File::open(&mpath)
            .map_err(io(&mpath))?
            .take(MAX_MANIFEST_BYTES + 1)
            .read_to_end(&mut text)
            .map_err(io(&mpath))?;
        if text.len() as u64 > MAX_MANIFEST_BYTES {
            return Err(err(mpath, format!("larger than {MAX_MANIFEST_BYTES} bytes")));
        }
        let manifest: Manifest =
            serde_json::from_slice(&text).map_err(|e| err(mpath.clone(), format!("not a dataset manifest: {e}")))?;
        manifest.check().map_err(|m| err(mpath.clone(), m))?;
        let read = |field: &str, name: &str, dims: usize| -> Result<Vec<f32>, TrainError> {
            let path = confined(dir, field, name).map_err(|m| err(mpath.clone(), m))?;
            // The size is checked before reading, and reading stops there:
            // a manifest cannot make training read more than it promises.
            let want = (manifest.rows as u64)
                .checked_mul(dims as u64)
                .and_then(|v| v.checked_mul(4))
                .filter(|&v| v <= MAX_ROW_FILE_BYTES)
                .ok_or_else(|| {
                    err(
                        mpath.clone(),
                        format!(
                            "{} rows of {dims} float32 values are more than the {MAX_ROW_FILE_BYTES} bytes a row file may have",
                            manifest.rows
                        ),
                    )
                })?;
            let meta = std::fs::metadata(&path).map_err(io(&path))?;
            if !meta.is_file() || meta.len() != want {
                let what = if meta.is_file() { format!("{} bytes", meta.len()) } else { "not a regular file".into() };
                return Err(err(
                    path,
                    format!(
                        "{what}, but the manifest promises {} rows of {dims} float32 values ({want} bytes)",
                        manifest.rows
                    ),
                ));
            }
            let mut bytes = Vec::with_capacity(want as usize);
            std::fs::File::open(&path).map_err(io(&path))?.take(want).read_to_end(&mut bytes).map_err(io(&path))?;
            if bytes.len() as u64 != want {
                return Err(err(path, format!("ended after {} of {want} bytes", bytes.len())));
            }
            Ok(bytes.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect())
        };
        let x = read("input_file", &manifest.input_file, manifest.input_dim)?;
        let y = read("output_file", &manifest.output_file, manifest.output_dim)?;
        let phase = match &manifest.phase_file {
            Some(name) => {
                let phase = read("phase_file", name, 2)?;
                // Named by its file: the in-memory check below would only say "dataset".
                check_phase(&phase).map_err(|m| err(dir.join(name), m))?;
                Some(phase)
            }
            None => None,
        };
        let clips = manifest
            .clips
            .iter()
            .map(|c| ClipRows {
                name: if c.mirrored { format!("{}#mirror", c.source) } else { c.source.clone() },
                rows: c.row_start..c.row_end,
            })
            .collect();
        let data = Dataset { inputs: manifest.input_dim, outputs: manifest.output_dim, x, y, clips, phase };
        data.validate().map_err(|e| err(mpath, e.to_string()))?;
        Ok((data, manifest))
    }
}
