//! `mann rollout`: drives the character headless with a control script and
//! writes one CSV row per 60 Hz frame, on flat ground or a terrain, or
//! (`-o run.glb`) the character with one animation of the run as binary glTF.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::Args as ClapArgs;
use controller::{Character, CharacterOptions, Script};
use motion::MANN_FPS;

use crate::output::OutputFile;
use crate::terrain::TerrainArgs;

#[derive(ClapArgs, Debug)]
pub struct Args {
    /// Model file (.safetensors) or AI4Animation parameter folder [default: $MANN_MODEL, else the built-in dog model].
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Control script (JSON: duration_s and timed commands).
    #[arg(long)]
    pub script: PathBuf,
    /// Output: `.csv` (one row a frame) or `.glb` (the character's mesh and skin with one
    /// animation of the run, for Blender and glTF viewers).
    #[arg(short, long)]
    pub output: PathBuf,
    /// With a `.glb` output: the glTF character whose mesh and skin are written
    /// [default: $MANN_CHARACTER, else the built-in dog].
    #[arg(long)]
    pub character: Option<PathBuf>,
    /// With a `.glb` output: animation keys per second, 1 to 240 [default: 60].
    #[arg(long)]
    pub fps: Option<f32>,
    /// Switch off paw locking with leg IK.
    #[arg(long)]
    pub no_ik: bool,
    /// Show the network's bone lengths instead of the skeleton's.
    #[arg(long)]
    pub no_fixed_bones: bool,
    /// Also record the network's input row of every frame: raw little-endian float32, one row of
    /// the model's inputs a frame (480; a PFNN 481, the phase last), as `mann predict --input` reads.
    #[arg(long, value_name = "ROWS.f32")]
    pub inputs: Option<PathBuf>,
    #[command(flatten)]
    pub terrain: TerrainArgs,
}

/// What `-o` writes, from its extension.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Format {
    Csv,
    Glb,
}

fn format_of(path: &Path) -> anyhow::Result<Format> {
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("csv") => Ok(Format::Csv),
        Some("glb") => Ok(Format::Glb),
        _ => bail!(
            "{}: the output must end in .csv (one row a frame) or .glb (the character animated, binary glTF)",
            path.display()
        ),
    }
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let format = format_of(&a.output)?;
    if format == Format::Csv {
        for (used, flag) in [(a.character.is_some(), "--character"), (a.fps.is_some(), "--fps")] {
            if used {
                bail!("{flag} is for a .glb output; {} is a CSV", a.output.display());
            }
        }
    }
    let fps = a.fps.unwrap_or(MANN_FPS);
    if !dog_asset::animation::FPS_RANGE.contains(&fps) {
        bail!("--fps {fps}: expected 1 to 240 keys per second");
    }
    let script = Script::read(&a.script)?;
    let frames = frame_count(&script)?;
    if format == Format::Glb && frames == 0 {
        bail!(
            "{}: the script lasts {} s, less than one {MANN_FPS} Hz frame: no animation to export",
            a.script.display(),
            script.duration_s()
        );
    }
    let terrain = a.terrain.load()?;
    let output = OutputFile::create(&a.output)?;
    let model = crate::assets::model_source(a.model.as_deref());
    let options = CharacterOptions { ik: !a.no_ik, fixed_bone_lengths: !a.no_fixed_bones, ..Default::default() };
    let mut character = crate::assets::character(&model, options)?;
    // The network walks as on flat ground; the shown pose (the CSV's joints) stands on the terrain.
    character.set_terrain(terrain);
    let mut recorder = a.inputs.as_ref().map(|_| InputRecorder::new(&character));
    match format {
        Format::Csv => {
            rollout_to_csv(&mut character, &script, output.file(), recorder.as_mut())
                .with_context(|| format!("writing {}", a.output.display()))?;
        }
        Format::Glb => {
            let dog = crate::assets::dog(&crate::assets::character_source(a.character.as_deref()))?;
            let glb = rollout_to_glb(&mut character, &script, &dog, fps, recorder.as_mut())?;
            output.file().write_all(&glb).with_context(|| format!("writing {}", a.output.display()))?;
        }
    }
    if let (Some(path), Some(r)) = (&a.inputs, &recorder) {
        mann_core::io::write_atomically(path, &r.bytes)?;
        tracing::info!("{} input rows of {} values → {}", r.rows, character.input_len(), path.display());
    }
    output.commit()?;
    tracing::info!(
        "{frames} frames ({:.1} s) of {} on {} with {} → {}",
        frames as f32 / MANN_FPS,
        a.script.display(),
        a.terrain.describe(),
        model,
        a.output.display()
    );
    Ok(())
}

/// The CSV header: frame, time, root, speed, actions, gating, (a PFNN's
/// phase,) contacts, joints.
pub fn header(experts: usize, phase: bool, joints: &[&str]) -> String {
    let mut h = String::from("frame,time_s,root_x,root_z,root_yaw_deg,speed_mps");
    for a in motion::Action::ALL {
        h.push_str(&format!(",{}", a.name()));
    }
    for k in 0..experts {
        h.push_str(&format!(",gate_{k}"));
    }
    if phase {
        h.push_str(",phase");
    }
    for paw in motion::PAW_SITES {
        h.push_str(&format!(",contact_{paw}"));
    }
    for j in joints {
        h.push_str(&format!(",{j}_x,{j}_y,{j}_z"));
    }
    h
}

/// Appends the character's current state as one CSV row (no newline).
pub fn row(out: &mut String, frame: usize, c: &Character) {
    use std::fmt::Write as _;
    let p = c.root_position();
    let _ = write!(
        out,
        "{frame},{:.4},{:.5},{:.5},{:.3},{:.4}",
        frame as f32 / MANN_FPS,
        p.x,
        p.z,
        c.root_yaw_rad().to_degrees(),
        c.speed_mps()
    );
    for w in c.action_weights() {
        let _ = write!(out, ",{w:.4}");
    }
    for g in c.gating_weights() {
        let _ = write!(out, ",{g:.4}");
    }
    if let Some(phase) = c.phase() {
        let _ = write!(out, ",{phase:.4}");
    }
    for contact in c.contacts() {
        let _ = write!(out, ",{}", contact as u8);
    }
    for j in c.joint_positions() {
        let _ = write!(out, ",{:.5},{:.5},{:.5}", j.x, j.y, j.z);
    }
}

/// Records the network input row of every frame of a rollout: each frame
/// is the character's own step, split ([`Character::prepare`], the network,
/// [`Character::apply`]) so that the row it evaluates can be kept.
pub struct InputRecorder {
    net: std::sync::Arc<mann_core::Mann>,
    scratch: mann_core::Scratch,
    row: Vec<f32>,
    output: Vec<f32>,
    gating: Vec<f32>,
    /// The rows so far, little-endian float32.
    pub bytes: Vec<u8>,
    pub rows: usize,
}

impl InputRecorder {
    pub fn new(character: &Character) -> Self {
        let net = character.model().clone();
        Self {
            scratch: net.scratch(),
            row: vec![0.0; character.input_len()],
            output: vec![0.0; character.output_len()],
            gating: vec![0.0; character.experts()],
            net,
            bytes: vec![],
            rows: 0,
        }
    }

    /// One frame, as [`Character::step`], keeping its input row.
    fn step(&mut self, character: &mut Character, control: &controller::ControlSignal) {
        if character.prepare(control, &mut self.row).is_err() {
            let _ = character.apply(&[], &[]);
            return;
        }
        self.bytes.extend(self.row.iter().flat_map(|v| v.to_le_bytes()));
        self.rows += 1;
        match self.net.evaluate(&self.row, &mut self.output, &mut self.gating, &mut self.scratch) {
            Ok(()) => {
                let _ = character.apply(&self.output, &self.gating);
            }
            Err(e) => {
                let _ = character.skip_network(controller::StepRejected::Evaluate(e));
            }
        }
    }
}

/// The number of 60 Hz frames of `script` (scripts read from files are at
/// most an hour long; one built in code is held to the same limit).
fn frame_count(script: &Script) -> anyhow::Result<usize> {
    if script.duration_s().is_nan() || script.duration_s() > controller::MAX_SCRIPT_DURATION_S {
        bail!(
            "the script lasts {} s; rollouts are at most {} s",
            script.duration_s(),
            controller::MAX_SCRIPT_DURATION_S
        );
    }
    Ok((script.duration_s() * MANN_FPS).round() as usize)
}

/// Runs `script` from a reset, calling `each` after every frame's step.
/// Frame `f` is the state after the step that applied the command in force at `f / 60` s.
/// With a `recorder`, the network input row of every frame is kept in it.
fn rollout_frames(
    character: &mut Character,
    script: &Script,
    mut recorder: Option<&mut InputRecorder>,
    mut each: impl FnMut(usize, &Character) -> anyhow::Result<()>,
) -> anyhow::Result<usize> {
    let frames = frame_count(script)?;
    character.reset();
    for f in 0..frames {
        let signal = script.signal_at(f as f32 / MANN_FPS);
        match recorder.as_deref_mut() {
            Some(r) => r.step(character, &signal),
            None => {
                let _ = character.step(&signal);
            }
        }
        each(f, character)?;
    }
    Ok(frames)
}

/// Runs `script` from a reset and writes the CSV to `out`; returns the frame count.
/// Row `f` is the state after the step that applied the command in force at `f / 60` s.
/// With a `recorder`, the network input row of every frame is kept in it.
pub fn rollout_to_csv(
    character: &mut Character,
    script: &Script,
    out: impl Write,
    recorder: Option<&mut InputRecorder>,
) -> anyhow::Result<usize> {
    let mut w = std::io::BufWriter::new(out);
    writeln!(w, "{}", header(character.gating_weights().len(), character.phase().is_some(), character.joint_names()))?;
    let mut line = String::with_capacity(4096);
    let frames = rollout_frames(character, script, recorder, |f, c| {
        line.clear();
        row(&mut line, f, c);
        writeln!(w, "{line}")?;
        Ok(())
    })?;
    w.flush()?;
    Ok(frames)
}

/// Runs `script` from a reset and encodes the run as a `.glb` of `dog`
/// with one animation keyed at `fps`.
pub fn rollout_to_glb(
    character: &mut Character,
    script: &Script,
    dog: &renderer::Model,
    fps: f32,
    recorder: Option<&mut InputRecorder>,
) -> anyhow::Result<Vec<u8>> {
    character.reset();
    let standing = character.standing_world_matrices().to_vec();
    let mut take = dog_asset::Take::new(dog, character.joint_names(), &standing, MANN_FPS)
        .with_context(|| format!("binding the run to {}", dog.source.display()))?;
    rollout_frames(character, script, recorder, |_, c| Ok(take.push(c.joint_world_matrices())?))?;
    Ok(take.encode(fps)?)
}
