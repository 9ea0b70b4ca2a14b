//! Render `docs/img/synth-*.png`: one stride of each gait and each action
//! (side view, skeleton lines) from a generated take.
//! `cargo run --release -p quadruped-synth --example strips -- OUT_DIR`
use std::path::PathBuf;

use motion::Action;
use quadruped_synth::{Gait, GaitPattern, Take, TakeConfig, render};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "docs/img".into()));
    let take = Take::generate(3, &TakeConfig { seconds: 600.0, ..Default::default() });
    let kin = take.clip.kinematics();
    let sk = &take.clip.skeleton;
    let n = take.frames();
    for g in Gait::ALL {
        // The middle of the longest run of this gait: 8 frames over one stride.
        let mut best = (0, 0);
        let mut start = None;
        for f in 0..=n {
            let on = f < n && take.gaits[f] == Some(g);
            match (on, start) {
                (true, None) => start = Some(f),
                (false, Some(s)) => {
                    if f - s > best.1 - best.0 {
                        best = (s, f);
                    }
                    start = None;
                }
                _ => {}
            }
        }
        if best.1 - best.0 < 60 {
            continue;
        }
        let mid = (best.0 + best.1) / 2;
        let speed = take.speed_mps[mid].max(0.1);
        let stride = (motion::MANN_FPS / quadruped_synth::stride_frequency_hz(speed, g.duty_factor(speed))) as usize;
        let frames: Vec<usize> = (0..8).map(|k| mid + k * stride / 8).collect();
        render::skeleton_strip(&kin, &sk.names, &sk.parents, &frames, &out.join(format!("synth-{}.png", g.name())))?;
    }
    for a in [Action::Idle, Action::Sit, Action::Lie, Action::Stand, Action::Jump] {
        // From 1 s before the first frame of the action to its end (at most 4 s), 8 frames.
        let Some(first) = (0..n).find(|&f| take.dominant(f) == a && (a != Action::Idle || f > 600)) else { continue };
        let s = first.saturating_sub(if a == Action::Jump { 10 } else { 60 });
        let mut e = first;
        while e + 1 < n && take.dominant(e + 1) == a && e - s < 240 {
            e += 1;
        }
        let e = if a == Action::Jump { (e + 20).min(n - 1) } else { e };
        let frames: Vec<usize> = (0..8).map(|k| s + k * (e - s) / 7).collect();
        render::skeleton_strip(&kin, &sk.names, &sk.parents, &frames, &out.join(format!("synth-{}.png", a.name())))?;
    }
    Ok(())
}
