//! `mann dataset`: MANN training rows (schema `mann-2018`) from BVH clips.
//!
//! Writes `input.f32` and `output.f32` (little-endian float32, row-major,
//! 480 and 363 values a row), `phase.f32` (per row the gait phase of its
//! input frame and the increment to the next frame, for PFNN),
//! `manifest.json`, and with `--export-txt` the
//! original trainer's `Input.txt`/`Output.txt`. Everything is written to
//! `*.partial` files first and renamed at the end, so an interrupted run
//! never leaves a half-written dataset behind under the final names.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args as ClapArgs;
use indicatif::{ProgressBar, ProgressStyle};
use motion::features::{INPUT_DIM, OUTPUT_DIM, SCHEMA, encode_input, encode_output, input_names, output_names};
use motion::labels::ActionLabels;
use motion::phase::{GaitPhase, PhaseFile, PhaseRules};
use motion::{ActionTable, LabelledClip, MANN_FPS, RigMap, load_mann_clip};
use serde::Serialize;

#[derive(ClapArgs)]
pub struct Args {
    /// BVH clips (the MANN dog's rig unless `--rig` is given).
    #[arg(required = true)]
    pub clips: Vec<PathBuf>,
    /// Rig map (TOML or JSON) for clips on another rig, e.g. assets/rigs/labrador.toml.
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// Also add each clip's left/right mirror image.
    #[arg(long)]
    pub mirror: bool,
    /// Output folder.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Also write the original trainer's Input.txt / Output.txt.
    #[arg(long)]
    pub export_txt: bool,
    /// Label every clip with `motion`'s automatic labeller even where a
    /// `<clip>.labels.csv` (e.g. `mann synth`'s ground truth) lies beside it.
    #[arg(long)]
    pub auto_labels: bool,
    /// Derive every clip's gait phase from its paw contacts even where a
    /// `<clip>.phase.csv` (e.g. `mann synth`'s ground truth) lies beside it.
    #[arg(long)]
    pub contact_phase: bool,
}

/// `phase_source` of a dataset whose phases all come from `<clip>.phase.csv`.
const PHASE_FROM_FILE: &str = "generator: <clip>.phase.csv (left fore paw stride, 0 at its touchdown; held outside locomotion; mirrored clips: the right fore paw's)";
/// `phase_source` of a dataset whose phases all come from the contacts.
const PHASE_FROM_CONTACTS: &str = "contacts: left front paw touchdowns, linear between them; held at 0 outside strides; mirrored clips measured again";

#[derive(Serialize)]
struct ClipEntry {
    source: String,
    mirrored: bool,
    /// `file` (`<clip>.labels.csv`) or `auto` (detected from the kinematics).
    labels: &'static str,
    /// `file` (`<clip>.phase.csv`) or `contacts` (left fore paw touchdowns).
    phase: &'static str,
    frames: usize,
    /// Frame of the clip that the first row is taken at.
    first_frame: usize,
    row_start: usize,
    row_end: usize,
}

#[derive(Serialize)]
struct Manifest {
    schema: &'static str,
    fps: f32,
    input_dim: usize,
    output_dim: usize,
    rows: usize,
    input_file: &'static str,
    output_file: &'static str,
    /// Rows × 2 float32: phase in [0, 1) of the row's input frame, increment to the next frame.
    phase_file: &'static str,
    phase_source: String,
    dtype: &'static str,
    clips: Vec<ClipEntry>,
    /// Rows per action by the current frame's dominant action weight.
    labels: ActionTable,
    input_names: Vec<String>,
    output_names: Vec<String>,
    /// The skeleton's joints in the order of the rows' joint features: the
    /// PyTorch trainer writes them into its model from here, so it keeps no
    /// copy of the skeleton.
    joint_names: Vec<String>,
}

/// A file written under a temporary name and renamed into place by `finish`.
struct PendingFile {
    temp: PathBuf,
    target: PathBuf,
    writer: BufWriter<File>,
}

impl PendingFile {
    fn create(dir: &Path, name: &str) -> anyhow::Result<Self> {
        let target = dir.join(name);
        let temp = dir.join(format!("{name}.partial"));
        let file = File::create(&temp).with_context(|| format!("creating {}", temp.display()))?;
        Ok(PendingFile { temp, target, writer: BufWriter::new(file) })
    }

    fn finish(self) -> anyhow::Result<()> {
        let file = self.writer.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        std::fs::rename(&self.temp, &self.target).with_context(|| format!("renaming {}", self.temp.display()))?;
        Ok(())
    }
}

/// A clip's path as the manifest records it: relative to the dataset folder
/// (`../synth/take_000.bvh`), so a shipped manifest names no machine's
/// folders; the file name alone when no relative path exists (another drive).
fn relative_source(clip: &Path, dataset: &Path) -> String {
    use std::path::Component;
    let (Ok(clip_abs), Ok(base)) = (clip.canonicalize(), dataset.canonicalize()) else {
        return crate::train::file_name(clip);
    };
    let (a, b): (Vec<Component>, Vec<Component>) = (clip_abs.components().collect(), base.components().collect());
    let common = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
    if common == 0 {
        return crate::train::file_name(clip);
    }
    let mut rel = PathBuf::new();
    for _ in common..b.len() {
        rel.push("..");
    }
    for c in &a[common..] {
        rel.push(c.as_os_str());
    }
    rel.to_string_lossy().replace('\\', "/")
}

fn write_f32(w: &mut impl Write, row: &[f32]) -> std::io::Result<()> {
    for v in row {
        w.write_all(&v.to_le_bytes())?;
    }
    Ok(())
}

fn write_txt(w: &mut impl Write, row: &[f32]) -> std::io::Result<()> {
    for (i, v) in row.iter().enumerate() {
        if i > 0 {
            w.write_all(b" ")?;
        }
        write!(w, "{v}")?;
    }
    w.write_all(b"\n")
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let rig = args.rig.as_deref().map(RigMap::read).transpose()?;
    std::fs::create_dir_all(&args.output).with_context(|| format!("creating {}", args.output.display()))?;
    let mut input = PendingFile::create(&args.output, "input.f32")?;
    let mut output = PendingFile::create(&args.output, "output.f32")?;
    let mut phase_out = PendingFile::create(&args.output, "phase.f32")?;
    let phase_rules = PhaseRules::default();
    let mut txt = if args.export_txt {
        Some((PendingFile::create(&args.output, "Input.txt")?, PendingFile::create(&args.output, "Output.txt")?))
    } else {
        None
    };
    let variants = if args.mirror { 2 } else { 1 };
    let progress = ProgressBar::new((args.clips.len() * variants) as u64);
    progress.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} clips, {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut clips = Vec::new();
    let mut counts = [0usize; 6];
    let mut rows = 0;
    let mut x = vec![0.0f32; INPUT_DIM];
    let mut y = vec![0.0f32; OUTPUT_DIM];
    for path in &args.clips {
        let clip = load_mann_clip(path, rig.as_ref()).with_context(|| format!("loading {}", path.display()))?;
        let label_file = path.with_extension("labels.csv");
        let file_labels = if !args.auto_labels && label_file.is_file() {
            Some(ActionLabels::read_csv(&label_file, clip.fps, clip.frames())?)
        } else {
            None
        };
        let phase_path = path.with_extension("phase.csv");
        let file_phase = if !args.contact_phase && phase_path.is_file() {
            Some(PhaseFile::read_csv(&phase_path, clip.frames())?)
        } else {
            None
        };
        for mirrored in [false, true].into_iter().take(variants) {
            let variant = if mirrored { clip.mirrored() } else { clip.clone() };
            // Actions are symmetric: a mirrored clip keeps its labels.
            let labelled = match &file_labels {
                Some(labels) => LabelledClip::with_labels(variant, labels.clone()),
                None => LabelledClip::new(variant),
            };
            // The mirror's own left fore paw is the original's right fore paw.
            let phase = match &file_phase {
                Some(f) if mirrored => f.right_fore.clone(),
                Some(f) => f.left_fore.clone(),
                None => GaitPhase::from_clip(&labelled.kinematics, &phase_rules),
            };
            if let Err((f, m)) = phase.check() {
                anyhow::bail!(
                    "{}{}: gait phase at frame {f}: {m}",
                    path.display(),
                    if mirrored { " (mirrored)" } else { "" }
                );
            }
            let features = labelled.features();
            let frames = features.row_frames();
            let row_start = rows;
            // Each row's history and future lie inside this clip: no row crosses a boundary.
            for t in frames.clone() {
                encode_input(&features.input(t), &mut x)?;
                encode_output(&features.output(t), &mut y)?;
                write_f32(&mut input.writer, &x)?;
                write_f32(&mut output.writer, &y)?;
                write_f32(&mut phase_out.writer, &[phase.phase[t], phase.increment(t)])?;
                if let Some((ti, to)) = txt.as_mut() {
                    write_txt(&mut ti.writer, &x)?;
                    write_txt(&mut to.writer, &y)?;
                }
                counts[labelled.labels.dominant(t).index()] += 1;
                rows += 1;
            }
            tracing::debug!(clip = %path.display(), mirrored, rows = rows - row_start, "clip rows");
            clips.push(ClipEntry {
                source: relative_source(path, &args.output),
                mirrored,
                labels: if file_labels.is_some() { "file" } else { "auto" },
                phase: if file_phase.is_some() { "file" } else { "contacts" },
                frames: labelled.clip.frames(),
                first_frame: frames.start,
                row_start,
                row_end: rows,
            });
            progress.set_message(format!("{rows} rows"));
            progress.inc(1);
        }
    }
    progress.finish();
    let labels = ActionTable::from_counts(counts, MANN_FPS);
    let from_file = clips.iter().filter(|c| c.phase == "file").count();
    let phase_source = match from_file {
        n if n == clips.len() => PHASE_FROM_FILE.to_string(),
        0 => PHASE_FROM_CONTACTS.to_string(),
        n => format!(
            "mixed: {n} clips from <clip>.phase.csv, {} from contacts (see each clip's `phase`)",
            clips.len() - n
        ),
    };
    let manifest = Manifest {
        schema: SCHEMA,
        fps: MANN_FPS,
        input_dim: INPUT_DIM,
        output_dim: OUTPUT_DIM,
        rows,
        input_file: "input.f32",
        output_file: "output.f32",
        phase_file: "phase.f32",
        phase_source,
        dtype: "f32-le",
        clips,
        labels,
        input_names: input_names().iter().map(|n| n.to_string()).collect(),
        output_names: output_names().iter().map(|n| n.to_string()).collect(),
        joint_names: motion::MANN_JOINTS.iter().map(|n| n.to_string()).collect(),
    };
    let mut m = PendingFile::create(&args.output, "manifest.json")?;
    serde_json::to_writer_pretty(&mut m.writer, &manifest)?;
    input.finish()?;
    output.finish()?;
    phase_out.finish()?;
    if let Some((ti, to)) = txt {
        ti.finish()?;
        to.finish()?;
    }
    // The manifest last: a folder with a manifest is complete.
    m.finish()?;
    tracing::info!(rows, clips = manifest.clips.len(), dir = %args.output.display(), "wrote dataset");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read_f32(path: &Path) -> Vec<f32> {
        let bytes = std::fs::read(path).unwrap();
        bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
    }

    #[test]
    fn dataset_rows_match_the_features_and_respect_clip_boundaries() {
        let Some(data) = test_support::shared_data("dataset_rows_match_the_features_and_respect_clip_boundaries")
        else {
            return;
        };
        let dir = tempfile::tempdir().unwrap();
        let clips = ["D1_003_KAN01_001", "D1_004_KAN01_001"].map(|c| data.join(format!("mocap/mann-dog/{c}.bvh")));
        run(Args {
            clips: clips.to_vec(),
            rig: None,
            mirror: true,
            output: dir.path().into(),
            export_txt: true,
            auto_labels: false,
            contact_phase: false,
        })
        .unwrap();
        let manifest: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join("manifest.json")).unwrap()).unwrap();
        let rows = manifest["rows"].as_u64().unwrap() as usize;
        let x = read_f32(&dir.path().join("input.f32"));
        let y = read_f32(&dir.path().join("output.f32"));
        assert_eq!(x.len(), rows * INPUT_DIM);
        assert_eq!(y.len(), rows * OUTPUT_DIM);
        let entries = manifest["clips"].as_array().unwrap();
        assert_eq!(entries.len(), 4, "two clips and their mirrors");
        let mut next = 0;
        for e in entries {
            let (start, end, frames) =
                (e["row_start"].as_u64().unwrap(), e["row_end"].as_u64().unwrap(), e["frames"].as_u64().unwrap());
            assert_eq!(start, next);
            // 60 frames of history and 51 of future stay inside the clip.
            assert_eq!(end - start, frames - 60 - 51);
            next = end;
        }
        assert_eq!(next as usize, rows);
        let txt_lines = std::fs::read_to_string(dir.path().join("Input.txt")).unwrap().lines().count();
        assert_eq!(txt_lines, rows);
        // The first row is frame 60 of the first clip.
        let clip = LabelledClip::new(load_mann_clip(&clips[0], None).unwrap());
        let mut row = vec![0.0; INPUT_DIM];
        encode_input(&clip.features().input(60), &mut row).unwrap();
        assert_eq!(&x[..INPUT_DIM], &row[..]);
        // D1_003 sits throughout, so most rows are `sit`.
        assert!(manifest["labels"]["sit"]["share"].as_f64().unwrap() > 0.6);
        // Phase of every row: held (0 increment) through D1_003's sitting.
        let phase = read_f32(&dir.path().join("phase.f32"));
        assert_eq!(phase.len(), rows * 2);
        assert!(manifest["phase_source"].as_str().unwrap().starts_with("contacts"));
        assert!(phase.chunks(2).all(|p| (0.0..1.0).contains(&p[0]) && (0.0..0.5).contains(&p[1])));
        let sitting =
            entries[0]["row_start"].as_u64().unwrap() as usize..entries[0]["row_end"].as_u64().unwrap() as usize;
        assert!(sitting.clone().all(|r| phase[2 * r + 1] == 0.0), "D1_003 sits: the phase holds");
        let leftovers = std::fs::read_dir(dir.path())
            .unwrap()
            .filter(|e| e.as_ref().map(|e| e.file_name().to_string_lossy().ends_with(".partial")).unwrap_or(false));
        assert_eq!(leftovers.count(), 0);
    }

    fn synth_args(clips: &[PathBuf], output: PathBuf, contact_phase: bool) -> Args {
        Args {
            clips: clips.to_vec(),
            rig: None,
            mirror: true,
            output,
            export_txt: false,
            auto_labels: false,
            contact_phase,
        }
    }

    fn manifest(dir: &Path) -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap()
    }

    #[test]
    fn phase_comes_from_the_generator_or_the_contacts_and_leaves_the_rows_alone() {
        let dir = tempfile::tempdir().unwrap();
        let corpus = dir.path().join("corpus");
        let config = quadruped_synth::CorpusConfig {
            minutes: 0.5,
            seed: 4,
            clip_seconds: 15.0,
            threads: 1,
            ..Default::default()
        };
        quadruped_synth::write_corpus(&config, &corpus, &|_| {}).unwrap();
        let clips: Vec<PathBuf> = (0..2).map(|i| corpus.join(format!("synth_{i:04}.bvh"))).collect();
        let (gen_dir, contact_dir) = (dir.path().join("gen"), dir.path().join("contacts"));
        run(synth_args(&clips, gen_dir.clone(), false)).unwrap();
        run(synth_args(&clips, contact_dir.clone(), true)).unwrap();
        // The phase's source changes nothing in the rows.
        for f in ["input.f32", "output.f32"] {
            assert!(std::fs::read(gen_dir.join(f)).unwrap() == std::fs::read(contact_dir.join(f)).unwrap(), "{f}");
        }
        let (m, mc) = (manifest(&gen_dir), manifest(&contact_dir));
        assert_eq!(m["phase_file"], "phase.f32");
        assert!(m["phase_source"].as_str().unwrap().starts_with("generator"), "{}", m["phase_source"]);
        assert!(mc["phase_source"].as_str().unwrap().starts_with("contacts"), "{}", mc["phase_source"]);
        let rows = m["rows"].as_u64().unwrap() as usize;
        let (x, phase, contact_phase) = (
            read_f32(&gen_dir.join("input.f32")),
            read_f32(&gen_dir.join("phase.f32")),
            read_f32(&contact_dir.join("phase.f32")),
        );
        assert_eq!((phase.len(), contact_phase.len()), (rows * 2, rows * 2));
        assert!(contact_phase.chunks(2).all(|p| (0.0..1.0).contains(&p[0]) && (0.0..0.5).contains(&p[1])));
        assert!(contact_phase != phase, "contacts are not the ground truth's bytes");
        let entries = m["clips"].as_array().unwrap();
        assert_eq!(entries.len(), 4);
        for (e, ec) in entries.iter().zip(mc["clips"].as_array().unwrap()) {
            assert_eq!((e["phase"].as_str(), ec["phase"].as_str()), (Some("file"), Some("contacts")));
            let i = entries.iter().position(|x| x["source"] == e["source"]).unwrap() / 2;
            let frames = e["frames"].as_u64().unwrap() as usize;
            let file = PhaseFile::read_csv(&corpus.join(format!("synth_{i:04}.phase.csv")), frames).unwrap();
            // A mirrored clip takes the right fore paw's phase: its own left fore paw.
            let side = if e["mirrored"].as_bool().unwrap() { &file.right_fore } else { &file.left_fore };
            let (start, end) = (e["row_start"].as_u64().unwrap() as usize, e["row_end"].as_u64().unwrap() as usize);
            let first = e["first_frame"].as_u64().unwrap() as usize;
            for r in start..end {
                let t = first + r - start;
                assert_eq!((phase[2 * r], phase[2 * r + 1]), (side.phase[t], side.increment(t)), "row {r}");
            }
        }
        // The trainer reads it back as the dataset's phase.
        let (data, _) = mann_train::Dataset::load(&gen_dir).unwrap();
        assert_eq!(data.phase.as_deref(), Some(&phase[..]));
        // The rows are the features' encoding, as before the phase existed.
        let path = &clips[0];
        let clip = load_mann_clip(path, None).unwrap();
        let labels = ActionLabels::read_csv(&path.with_extension("labels.csv"), clip.fps, clip.frames()).unwrap();
        let labelled = LabelledClip::with_labels(clip, labels);
        let features = labelled.features();
        let mut row = vec![0.0; INPUT_DIM];
        for (r, t) in features.row_frames().enumerate() {
            encode_input(&features.input(t), &mut row).unwrap();
            assert!(x[r * INPUT_DIM..(r + 1) * INPUT_DIM] == row[..], "row {r}");
        }
        // A broken phase file is an error naming it and its line.
        let bad = corpus.join("synth_0001.phase.csv");
        let mut lines: Vec<String> = std::fs::read_to_string(&bad).unwrap().lines().map(String::from).collect();
        lines[6] = "5,1.500000,0.100000".into();
        std::fs::write(&bad, lines.join("\n")).unwrap();
        let err = format!("{:#}", run(synth_args(&clips, dir.path().join("bad"), false)).unwrap_err());
        assert!(err.contains("synth_0001.phase.csv:7") && err.contains("`1.500000` is not a phase"), "{err}");
    }

    #[test]
    fn clip_sources_are_relative_to_the_dataset() {
        let dir = tempfile::tempdir().unwrap();
        let clips = dir.path().join("clips");
        std::fs::create_dir_all(&clips).unwrap();
        std::fs::create_dir_all(dir.path().join("out")).unwrap();
        let clip = clips.join("a.bvh");
        std::fs::write(&clip, "").unwrap();
        assert_eq!(relative_source(&clip, &dir.path().join("out")), "../clips/a.bvh");
        assert_eq!(relative_source(&clip, &clips), "a.bvh");
    }

    #[test]
    fn a_bad_clip_leaves_no_dataset_behind() {
        let dir = tempfile::tempdir().unwrap();
        let bad = dir.path().join("bad.bvh");
        std::fs::write(&bad, "HIERARCHY\nROOT Hips\n{\nOFFSET 0 0\n").unwrap();
        let out = dir.path().join("out");
        let err = run(Args {
            clips: vec![bad],
            rig: None,
            mirror: false,
            output: out.clone(),
            export_txt: false,
            auto_labels: false,
            contact_phase: false,
        });
        assert!(format!("{:#}", err.unwrap_err()).contains("bad.bvh:4"));
        assert!(!out.join("manifest.json").exists() && !out.join("input.f32").exists());
    }
}
