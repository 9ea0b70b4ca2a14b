//! `mann make-dog`: generate the project's skinned dog model (glTF 2.0).

use std::path::PathBuf;

use anyhow::Context;
use clap::Args as ClapArgs;

use crate::output::OutputFile;

#[derive(ClapArgs)]
pub struct Args {
    /// Where to write the `.glb`.
    #[arg(short, long, default_value = "assets/dog.glb")]
    pub output: PathBuf,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    // Opened first, so a path that cannot be written fails before the
    // build; written whole or not at all, so the previous dog survives an
    // error or an interruption.
    let output = OutputFile::create(&args.output)?;
    let skeleton = dog_asset::mann_standing_skeleton();
    let glb = dog_asset::make_dog_glb(&skeleton).context("building the dog")?;
    let model = renderer::Model::from_slice(&glb, &args.output).context("re-reading the generated dog")?;
    std::io::Write::write_all(&mut output.file(), &glb)
        .with_context(|| format!("writing {}", args.output.display()))?;
    output.commit()?;
    tracing::info!(
        path = %args.output.display(),
        bytes = glb.len(),
        triangles = model.triangle_count(),
        vertices = model.primitives[0].vertices.len(),
        joints = skeleton.names.len(),
        "wrote dog"
    );
    Ok(())
}
