//! What `mann eval` is asked ([`Args`]) and what both of its evaluations,
//! on flat ground (`eval`) and on a terrain (`terrain_eval`), start from:
//! the models and control scripts the arguments name, a script's commands
//! as frame ranges, and the reports' number format.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::Args as ClapArgs;
use controller::{ControlSignal, Script};
use motion::MANN_FPS;
use serde_json::Value;

use crate::terrain::TerrainArgs;

#[derive(ClapArgs, Debug)]
pub struct Args {
    /// Models to evaluate (files or AI4Animation folders; repeatable) [default: $MANN_MODEL, else the built-in dog model].
    #[arg(long)]
    pub model: Vec<PathBuf>,
    /// Folder of evaluation scripts [default: the built-in copies of assets/scripts/eval].
    #[arg(long)]
    pub scripts: Option<PathBuf>,
    /// Real key poses [default: $MANN_SHARED_DATA/poses/reference-poses.json].
    #[arg(long)]
    pub reference_poses: Option<PathBuf>,
    /// Length of the random-input stability run, seconds.
    #[arg(long, default_value_t = 600.0)]
    pub long_run_s: f32,
    /// Minutes of the generator's corpus (the takes `mann synth --seed S` writes first) whose stances are measured beside the network's.
    #[arg(long, default_value_t = 10.0)]
    pub corpus_minutes: f32,
    /// Seed of that corpus (the built-in model's is 1).
    #[arg(long, default_value_t = 1)]
    pub corpus_seed: u64,
    /// Also write the results as JSON.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Measure on this ground instead (paws against the surface, hips
    /// height and slip against flat ground, pitch on ramps): runs the
    /// terrain scripts on it and on flat ground.
    #[command(flatten)]
    pub terrain: TerrainArgs,
    /// Folder of the terrain scripts [default: the built-in copies of assets/scripts/eval/terrain].
    #[arg(long, requires = "terrain")]
    pub terrain_scripts: Option<PathBuf>,
    /// Weight of the predicted joint positions in the network's pose state
    /// (0: integrate the predicted velocities only, 1: take the predicted
    /// positions; the controller's default 0.5 is the original's).
    #[arg(long, default_value_t = controller::constants::POSE_BLEND, conflicts_with = "terrain")]
    pub pose_blend: f32,
}

impl Args {
    /// The models to evaluate: those given, else `$MANN_MODEL` or the built-in one.
    pub fn model_sources(&self) -> Vec<mann_builtin::Source> {
        if self.model.is_empty() {
            vec![crate::assets::model_source(None)]
        } else {
            self.model.iter().map(|m| crate::assets::model_source(Some(m))).collect()
        }
    }
}

/// The `*.json` control scripts of `dir`, by file stem in name order;
/// without `dir`, the copies built into the binary (`mann_builtin`), so an
/// installed `mann eval` runs from any folder. Also says where they came from.
pub(crate) fn read_scripts(
    dir: Option<&Path>,
    built_in: &mann_builtin::EmbeddedScripts,
) -> anyhow::Result<(Vec<(String, Script)>, String)> {
    let Some(dir) = dir else {
        let mut scripts = Vec::new();
        for (name, text) in built_in.scripts {
            let script = Script::from_json_str(text)
                .with_context(|| format!("the built-in script {}/{name}.json", built_in.folder))?;
            scripts.push((name.to_string(), script));
        }
        return Ok((scripts, built_in.to_string()));
    };
    let entries = std::fs::read_dir(dir).with_context(|| format!("cannot read the script folder {}", dir.display()))?;
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    paths.sort();
    let mut scripts = Vec::new();
    for p in paths {
        let name = p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        scripts.push((name, Script::read(&p)?));
    }
    if scripts.is_empty() {
        bail!("{}: no *.json scripts", dir.display());
    }
    Ok((scripts, dir.display().to_string()))
}

/// Segments of a rollout: one per script command, as frame ranges.
pub(crate) fn segments(script: &Script, frames: usize) -> Vec<(usize, usize, ControlSignal)> {
    let cmds = script.commands();
    cmds.iter()
        .enumerate()
        .map(|(i, c)| {
            let start = (c.at_s * MANN_FPS).round() as usize;
            let end = cmds.get(i + 1).map(|n| (n.at_s * MANN_FPS).round() as usize).unwrap_or(frames);
            (start.min(frames), end.min(frames), c.signal)
        })
        .filter(|(s, e, _)| e > s)
        .collect()
}

/// A report figure with `digits` decimals, or a dash when there is none.
pub(crate) fn fmt(v: &Value, digits: usize) -> String {
    match v.as_f64() {
        Some(x) if x.is_finite() => format!("{x:.digits$}"),
        _ => "—".into(),
    }
}
