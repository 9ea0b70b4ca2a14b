//! `mann labels`: automatic action labels of one clip, like the paper's dataset table.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args as ClapArgs;
use motion::{ActionTable, LabelledClip, MANN_FPS, RigMap, load_mann_clip};
use serde::Serialize;

#[derive(ClapArgs)]
pub struct Args {
    /// A BVH clip (the MANN dog's rig unless `--rig` is given).
    pub clip: PathBuf,
    /// Rig map (TOML or JSON) for clips on another rig, e.g. assets/rigs/labrador.toml.
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct Report {
    fps: u32,
    frames: usize,
    actions: ActionTable,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let rig = args.rig.as_deref().map(RigMap::read).transpose()?;
    let clip = load_mann_clip(&args.clip, rig.as_ref()).with_context(|| format!("loading {}", args.clip.display()))?;
    let labelled = LabelledClip::new(clip);
    let shares = labelled.labels.shares();
    if args.json {
        let report = Report { fps: MANN_FPS as u32, frames: labelled.labels.len(), actions: labelled.labels.table() };
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!("{} ({} frames at {} fps)", args.clip.display(), labelled.labels.len(), MANN_FPS);
        println!("{:<8} {:>9} {:>8} {:>7}", "action", "seconds", "frames", "share");
        for (a, s) in &shares {
            println!("{:<8} {:>9.2} {:>8} {:>6.1}%", a.name(), s.seconds, s.frames, s.share * 100.0);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_report_has_the_documented_shape() {
        let labels = motion::ActionLabels {
            fps: 60.0,
            hard: vec![motion::Action::Sit; 90],
            weights: vec![motion::ActionWeights::one_hot(motion::Action::Sit); 90],
        };
        let report = Report { fps: 60, frames: labels.len(), actions: labels.table() };
        let v: serde_json::Value = serde_json::to_value(&report).unwrap();
        assert_eq!(v["fps"], 60);
        assert_eq!(v["frames"], 90);
        let keys: Vec<&String> = v["actions"].as_object().unwrap().keys().collect();
        assert_eq!(keys.len(), 6);
        assert_eq!(v["actions"]["sit"]["frames"], 90);
        assert_eq!(v["actions"]["sit"]["seconds"], 1.5);
        assert_eq!(v["actions"]["move"]["share"], 0.0);
    }
}
