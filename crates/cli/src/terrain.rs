//! `mann terrain`: write a built-in terrain as a 16-bit PNG heightmap; and
//! the `--terrain` options that `mann rollout`, `mann eval` and `mann
//! render` share.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context as _, bail};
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

/// The ground a command's dog walks on.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct TerrainArgs {
    /// Ground to walk on: a built-in terrain (flat, hills, steps) or a
    /// 16-bit grayscale PNG heightmap (see docs/terrain.md) [default: flat ground].
    #[arg(long, value_name = "NAME|PNG")]
    pub terrain: Option<String>,
    /// Side of the square a heightmap PNG covers, metres (needed for a PNG).
    #[arg(long, value_name = "E", requires = "terrain")]
    pub terrain_extent_m: Option<f32>,
    /// Height of a heightmap PNG's pixel value 65535, metres (needed for a PNG).
    #[arg(long, value_name = "H", requires = "terrain")]
    pub terrain_height_m: Option<f32>,
}

impl TerrainArgs {
    /// The terrain asked for (`None`: flat ground, no terrain given). Bad
    /// input is an error naming the option or the file and the problem.
    pub fn load(&self) -> anyhow::Result<Option<Arc<Terrain>>> {
        let Some(name) = self.terrain.as_deref() else { return Ok(None) };
        if let Some(which) = BuiltIn::from_name(name) {
            if self.terrain_extent_m.is_some() || self.terrain_height_m.is_some() {
                bail!(
                    "--terrain {name} is a built-in terrain with its own size: \
                     --terrain-extent-m and --terrain-height-m are for heightmap PNGs"
                );
            }
            return Ok(Some(Arc::new(Terrain::built_in(which))));
        }
        let path = Path::new(name);
        if !path.exists() {
            bail!("--terrain {name}: neither a built-in terrain (flat, hills, steps) nor an existing file");
        }
        let (Some(extent_m), Some(height_m)) = (self.terrain_extent_m, self.terrain_height_m) else {
            bail!(
                "--terrain {name}: a heightmap PNG needs --terrain-extent-m (the side of the square it covers) \
                 and --terrain-height-m (the height of pixel value 65535), in metres; `mann terrain` prints them \
                 for the files it writes"
            );
        };
        let t = Terrain::load_png(path, extent_m, height_m)?;
        tracing::info!(
            "terrain {} ({} × {} samples over {} m, heights {:?} m)",
            path.display(),
            t.width(),
            t.depth(),
            extent_m,
            t.height_range_m()
        );
        Ok(Some(Arc::new(t)))
    }

    /// How a report names the terrain: `flat ground`, the built-in's name or the file.
    pub fn describe(&self) -> String {
        self.terrain.clone().unwrap_or_else(|| "flat ground".into())
    }
}

/// The renderer's plain-data view of `terrain` (the renderer knows no project crate).
pub fn height_field(terrain: &Terrain) -> renderer::HeightField<'_> {
    renderer::HeightField {
        width: terrain.width(),
        depth: terrain.depth(),
        extent_m: terrain.extent_m(),
        heights_m: terrain.heights_m(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(t: &str, e: Option<f32>, h: Option<f32>) -> TerrainArgs {
        TerrainArgs { terrain: Some(t.into()), terrain_extent_m: e, terrain_height_m: h }
    }

    #[test]
    fn built_ins_load_by_name_and_pngs_need_their_size() {
        assert!(TerrainArgs::default().load().unwrap().is_none());
        assert_eq!(args("hills", None, None).load().unwrap().unwrap().width(), 241);
        let e = args("steps", Some(10.0), None).load().unwrap_err().to_string();
        assert!(e.contains("built-in"), "{e}");
        let e = args("moon", None, None).load().unwrap_err().to_string();
        assert!(e.contains("moon") && e.contains("flat, hills, steps"), "{e}");
        let tmp = tempfile::tempdir().unwrap();
        let png = tmp.path().join("hills.png");
        let hills = Terrain::built_in(BuiltIn::Hills);
        hills.write_png(&png, hills.png_height_m()).unwrap();
        let p = png.to_str().unwrap();
        let e = args(p, Some(48.0), None).load().unwrap_err().to_string();
        assert!(e.contains("--terrain-height-m") && e.contains(p), "{e}");
        let e = args(p, Some(-1.0), Some(2.0)).load().unwrap_err().to_string();
        assert!(e.contains(p) && e.contains("extent"), "{e}");
        let t = args(p, Some(48.0), Some(hills.png_height_m())).load().unwrap().unwrap();
        assert!((t.height(3.0, -2.0) - hills.height(3.0, -2.0)).abs() < 1e-3);
    }
}
