//! The ground: the View section's switch between the built-in terrains,
//! and the Files section's *open heightmap* with its extent and height.

use std::path::PathBuf;

use egui::Ui;

use super::files::path_field;
use super::{Panel, PanelContext};
use crate::sim::TerrainChoice;

/// The View section's switch between the built-in terrains (a loaded
/// heightmap shown beside them, lit).
#[derive(Debug, Default)]
pub struct TerrainPanel {
    /// What the dog stands on now (the app sets it once a switch succeeded).
    pub current: TerrainChoice,
}

impl Panel for TerrainPanel {
    fn name(&self) -> &'static str {
        "terrain"
    }

    fn ui(&mut self, ui: &mut Ui, ctx: &mut PanelContext<'_>) {
        ui.horizontal_wrapped(|ui| {
            ui.label("Terrain");
            for b in terrain::BuiltIn::ALL {
                let choice = TerrainChoice::BuiltIn(b);
                if ui.selectable_label(self.current == choice, b.name()).clicked() && self.current != choice {
                    ctx.requests.terrain = Some(choice);
                }
            }
            if let TerrainChoice::Png { .. } = &self.current {
                let _ = ui.selectable_label(true, self.current.label());
            }
        });
    }
}

/// The Files section's *open heightmap*: a PNG path, the side it covers and
/// the height of white.
#[derive(Debug)]
pub struct HeightmapPanel {
    pub png_path: String,
    pub extent_m: f32,
    pub height_m: f32,
}

impl Default for HeightmapPanel {
    fn default() -> Self {
        HeightmapPanel { png_path: String::new(), extent_m: 40.0, height_m: 2.0 }
    }
}

impl HeightmapPanel {
    /// A heightmap that became the current terrain fills the fields.
    pub fn show(&mut self, choice: &TerrainChoice) {
        if let TerrainChoice::Png { path, extent_m, height_m } = choice {
            (self.png_path, self.extent_m, self.height_m) = (path.display().to_string(), *extent_m, *height_m);
        }
    }
}

impl Panel for HeightmapPanel {
    fn name(&self) -> &'static str {
        "heightmap"
    }

    fn ui(&mut self, ui: &mut Ui, ctx: &mut PanelContext<'_>) {
        let Self { png_path, extent_m, height_m } = self;
        ui.label("Heightmap (16-bit grayscale PNG)");
        ui.horizontal(|ui| {
            ui.label("side");
            ui.add(egui::DragValue::new(extent_m).range(0.1..=100_000.0).speed(0.5).suffix(" m"));
            ui.label("height of white");
            ui.add(egui::DragValue::new(height_m).range(0.001..=10_000.0).speed(0.05).suffix(" m"));
        });
        if path_field(ui, png_path) {
            let path = PathBuf::from(png_path.trim());
            ctx.requests.terrain = Some(TerrainChoice::Png { path, extent_m: *extent_m, height_m: *height_m });
        }
        ui.separator();
    }
}
