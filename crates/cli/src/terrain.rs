//! `mann terrain`: write a built-in terrain as a 16-bit PNG heightmap.

use std::path::PathBuf;

use anyhow::Context as _;
use terrain::{BuiltIn, Terrain};

#[derive(clap::Args)]
pub struct Args {
    /// Built-in terrain to write: flat, hills or steps.
    #[arg(long, default_value = "hills")]
    pub name: String,
    /// Output PNG (16-bit grayscale).
    #[arg(short, long)]
    pub output: PathBuf,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let which = BuiltIn::from_name(&a.name)
        .with_context(|| format!("--name {}: expected one of flat, hills, steps", a.name))?;
    let t = Terrain::built_in(which);
    let height_m = t.png_height_m();
    t.write_png(&a.output, height_m)?;
    println!(
        "wrote {} ({} × {} pixels): load it with --terrain {} --terrain-extent-m {} --terrain-height-m {}",
        a.output.display(),
        t.width(),
        t.depth(),
        a.output.display(),
        t.extent_m(),
        height_m
    );
    Ok(())
}
