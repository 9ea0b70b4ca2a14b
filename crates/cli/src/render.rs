//! `mann render`: draw a character offscreen (bind pose) and write a PNG;
//! `--bench N` also times N frames.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, anyhow};
use clap::Args as ClapArgs;
use renderer::{DebugLines, Model, Snapshot, View};

#[derive(ClapArgs)]
pub struct Args {
    /// The glTF character to draw.
    #[arg(long, default_value = "assets/dog.glb")]
    pub character: PathBuf,
    /// Image size, WIDTHxHEIGHT.
    #[arg(long, default_value = "1280x720", value_parser = parse_size)]
    pub size: (u32, u32),
    /// Camera: front, side, top or three-quarter.
    #[arg(long, default_value = "three-quarter")]
    pub view: View,
    /// Draw the skeleton on top.
    #[arg(long)]
    pub skeleton: bool,
    /// Also render this many frames and report the mean frame time.
    #[arg(long)]
    pub bench: Option<usize>,
    /// Output PNG.
    #[arg(short, long)]
    pub output: PathBuf,
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.split_once('x').ok_or_else(|| format!("size '{s}' is not WIDTHxHEIGHT"))?;
    let w: u32 = w.parse().map_err(|_| format!("width '{w}' is not a number"))?;
    let h: u32 = h.parse().map_err(|_| format!("height '{h}' is not a number"))?;
    if w == 0 || h == 0 || w > 8192 || h > 8192 {
        return Err(format!("size {w}x{h} must be between 1x1 and 8192x8192"));
    }
    Ok((w, h))
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let model = Model::load(&args.character)?;
    let (width, height) = args.size;
    let mut snap = Snapshot::new(model, width, height)?;
    let world = snap.model.rest_world();
    let camera = snap.camera(args.view);
    let mut lines = DebugLines::default();
    if args.skeleton {
        let positions: Vec<_> = world.iter().map(|m| m.w_axis.truncate()).collect();
        let parents: Vec<_> = snap.model.nodes.iter().map(|n| n.parent).collect();
        lines.skeleton(&positions, &parents, renderer::lines::colors::SKELETON);
    }
    let image = snap.render(&world, &camera, &lines)?;
    image.save(&args.output).with_context(|| format!("writing {}", args.output.display()))?;
    tracing::info!(path = %args.output.display(), width, height, adapter = %snap.gpu.adapter_summary(), "rendered");
    if let Some(frames) = args.bench {
        if frames == 0 {
            return Err(anyhow!("--bench needs at least one frame"));
        }
        // Each frame is recorded, submitted and read back, as a screenshot would be.
        let start = Instant::now();
        for _ in 0..frames {
            snap.render(&world, &camera, &lines)?;
        }
        let ms = start.elapsed().as_secs_f64() * 1e3 / frames as f64;
        println!("{ms:.2} ms per frame ({width}x{height}, {frames} frames, {})", snap.gpu.adapter_summary());
    }
    Ok(())
}
