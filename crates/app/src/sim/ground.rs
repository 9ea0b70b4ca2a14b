//! The ground for the app: the `--terrain` choice (a built-in terrain or a
//! heightmap PNG), building it, and the ground height the dog's paws show.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Context as _;
use glam::Mat4;
use terrain::{BuiltIn, Terrain};

/// The ground the dog walks on: a built-in terrain or a heightmap file.
#[derive(Clone, Debug, PartialEq)]
pub enum TerrainChoice {
    BuiltIn(BuiltIn),
    /// A 16-bit grayscale PNG covering `extent_m` × `extent_m`, pixel 65535 at `height_m`.
    Png {
        path: PathBuf,
        extent_m: f32,
        height_m: f32,
    },
}

impl Default for TerrainChoice {
    fn default() -> Self {
        TerrainChoice::BuiltIn(BuiltIn::Flat)
    }
}

impl TerrainChoice {
    /// `--terrain NAME|PNG` with `--terrain-extent-m` and `--terrain-height-m`
    /// (needed by a PNG, meaningless for a built-in terrain).
    pub fn from_args(terrain: &str, extent_m: Option<f32>, height_m: Option<f32>) -> anyhow::Result<TerrainChoice> {
        if let Some(b) = BuiltIn::from_name(terrain) {
            if extent_m.is_some() || height_m.is_some() {
                anyhow::bail!(
                    "--terrain {terrain} is built in: --terrain-extent-m and --terrain-height-m apply to a PNG heightmap"
                );
            }
            return Ok(TerrainChoice::BuiltIn(b));
        }
        match (extent_m, height_m) {
            (Some(extent_m), Some(height_m)) => Ok(TerrainChoice::Png { path: terrain.into(), extent_m, height_m }),
            _ => anyhow::bail!(
                "--terrain {terrain}: not a built-in terrain (flat, hills, steps), so a 16-bit PNG heightmap, \
                 which needs --terrain-extent-m and --terrain-height-m"
            ),
        }
    }

    /// A short name: the built-in's, or the file name.
    pub fn label(&self) -> String {
        match self {
            TerrainChoice::BuiltIn(b) => b.name().to_string(),
            TerrainChoice::Png { path, .. } => {
                path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned())
            }
        }
    }
}

/// Builds or reads the chosen terrain; `None` is flat ground (the network's own).
pub fn load_terrain(choice: &TerrainChoice) -> anyhow::Result<Option<Arc<Terrain>>> {
    Ok(match choice {
        TerrainChoice::BuiltIn(BuiltIn::Flat) => None,
        TerrainChoice::BuiltIn(b) => Some(Arc::new(Terrain::built_in(*b))),
        TerrainChoice::Png { path, extent_m, height_m } => {
            Some(Arc::new(Terrain::load_png(path, *extent_m, *height_m).context("loading the heightmap")?))
        }
    })
}

/// Height of the ground under the dog as its paws show it: the mean height
/// of the paws in contact (`paws` into `positions`, in contact order) above
/// their height in the `standing` pose on flat ground; `previous` while no
/// paw is in contact (a jump). So the camera follows the dog over terrain,
/// whatever places the pose there.
pub fn ground_under_paws(
    positions: &[glam::Vec3],
    standing: &[Mat4],
    paws: &[Option<usize>; 4],
    contacts: [bool; 4],
    previous: f32,
) -> f32 {
    let (mut sum, mut n) = (0.0, 0);
    for (paw, contact) in paws.iter().zip(contacts) {
        if let Some(j) = *paw
            && contact
            && j < positions.len()
            && j < standing.len()
        {
            sum += positions[j].y - standing[j].w_axis.y;
            n += 1;
        }
    }
    if n == 0 { previous } else { sum / n as f32 }
}
