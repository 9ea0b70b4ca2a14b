//! `mann rollout`: drives the character headless with a control script and
//! writes one CSV row per 60 Hz frame, on flat ground or a terrain.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::Args as ClapArgs;
use controller::{Character, CharacterOptions, FPS, Script};

use crate::terrain::TerrainArgs;

#[derive(ClapArgs, Debug)]
pub struct Args {
    /// Model file (.safetensors) or AI4Animation parameter folder [default: $MANN_MODEL, else the built-in dog model].
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Control script (JSON: duration_s and timed commands).
    #[arg(long)]
    pub script: PathBuf,
    /// Output CSV.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Switch off paw locking with leg IK.
    #[arg(long)]
    pub no_ik: bool,
    /// Show the network's bone lengths instead of the skeleton's.
    #[arg(long)]
    pub no_fixed_bones: bool,
    #[command(flatten)]
    pub terrain: TerrainArgs,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let script = Script::read(&a.script)?;
    let terrain = a.terrain.load()?;
    let model = crate::assets::model_source(a.model.as_deref());
    let options = CharacterOptions { ik: !a.no_ik, fixed_bone_lengths: !a.no_fixed_bones, ..Default::default() };
    let mut character = crate::assets::character(&model, options)?;
    // The network walks as on flat ground; the shown pose (the CSV's joints) stands on the terrain.
    character.set_terrain(terrain);
    let frames = rollout_to_csv(&mut character, &script, &a.output)?;
    tracing::info!(
        "{frames} frames ({:.1} s) of {} on {} with {} → {}",
        frames as f32 / FPS,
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
        frame as f32 / FPS,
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

/// Runs `script` from a reset and writes the CSV; returns the frame count.
/// Row `f` is the state after the step that applied the command in force at `f / 60` s.
pub fn rollout_to_csv(character: &mut Character, script: &Script, path: &Path) -> anyhow::Result<usize> {
    let file = std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    let mut w = std::io::BufWriter::new(file);
    writeln!(w, "{}", header(character.gating_weights().len(), character.phase().is_some(), character.joint_names()))?;
    character.reset();
    // Scripts read from files are at most an hour long; one built in code is held to the same limit.
    if script.duration_s().is_nan() || script.duration_s() > controller::MAX_SCRIPT_DURATION_S {
        bail!(
            "the script lasts {} s; rollouts are at most {} s",
            script.duration_s(),
            controller::MAX_SCRIPT_DURATION_S
        );
    }
    let frames = (script.duration_s() * FPS).round() as usize;
    let mut line = String::with_capacity(4096);
    for f in 0..frames {
        let _ = character.step(&script.signal_at(f as f32 / FPS));
        line.clear();
        row(&mut line, f, character);
        writeln!(w, "{line}")?;
    }
    w.flush().with_context(|| format!("cannot write {}", path.display()))?;
    Ok(frames)
}
