//! The egui panels, one file each. Each panel is a struct owning the state
//! only it shows or edits, behind one trait ([`Panel`]) with one `ui`
//! method; what a panel may read and change comes in a [`PanelContext`].
//! [`Panels`] lays them out around the scene. What the user asks for that
//! the app must do after the UI pass (load files, save, step, reset) comes
//! back as [`Requests`].

mod actions;
mod camera;
mod crowd;
mod experts;
mod files;
mod footfall;
mod network;
mod terrain;
#[cfg(test)]
mod tests;
mod view;
mod viewport;
mod weights;

use std::path::PathBuf;

use egui::Ui;

pub use actions::ActionsPanel;
pub use camera::CameraPanel;
pub use crowd::CrowdPanel;
pub use experts::ExpertsPanel;
pub use files::{FilesPanel, StatusKind, StatusLine};
pub use footfall::FootfallPanel;
pub use network::NetworkPanel;
pub use terrain::{HeightmapPanel, TerrainPanel};
pub use view::{ViewOptions, ViewPanel};
pub use viewport::Viewport;
pub use weights::WeightsView;

use crate::camera_rig::CameraRig;
use crate::sim::{Selection, Sim, TerrainChoice};

/// One panel: its own state, drawn (and edited) by [`Panel::ui`].
pub trait Panel {
    /// The view's name, as the exit summary and the tests list it.
    fn name(&self) -> &'static str;
    fn ui(&mut self, ui: &mut Ui, ctx: &mut PanelContext<'_>);
}

/// What a panel may read and change: the simulation (through its
/// methods), the camera, and the requests the app carries out after the pass.
pub struct PanelContext<'a> {
    pub sim: &'a mut Sim,
    pub camera: &'a mut CameraRig,
    pub requests: &'a mut Requests,
}

/// What the user asked for this frame (done by the app after the UI pass).
#[derive(Debug, Default, PartialEq)]
pub struct Requests {
    pub load_model: Option<PathBuf>,
    pub load_character: Option<PathBuf>,
    pub save_recording: bool,
    /// Save the recording as an animated glTF of the shown character.
    pub save_gltf: bool,
    pub single_step: bool,
    pub reset: bool,
    /// Switch the ground (View: flat / hills / steps; Files: a heightmap PNG).
    pub terrain: Option<TerrainChoice>,
    /// Crowd: grow or shrink to this many dogs.
    pub crowd_size: Option<usize>,
    /// Crowd: spawn the dogs anew around the user's dog.
    pub respawn_crowd: bool,
    /// Show another dog (the Crowd panel's list or *your dog*).
    pub select: Option<Selection>,
    /// A click in the scene (egui points): select the dog under it, if any.
    pub pick: Option<egui::Pos2>,
}

/// Every panel of the window.
pub struct Panels {
    pub actions: ActionsPanel,
    pub view: ViewPanel,
    pub camera: CameraPanel,
    pub network: NetworkPanel,
    pub files: FilesPanel,
    pub experts: ExpertsPanel,
    pub footfall: FootfallPanel,
    pub weights: WeightsView,
    pub viewport: Viewport,
    pub terrain: TerrainPanel,
    pub heightmap: HeightmapPanel,
    pub crowd: CrowdPanel,
}

impl Panels {
    /// Panels whose path fields start with the files given on the command line.
    pub fn new(model_path: String, character_path: String) -> Panels {
        Panels {
            actions: ActionsPanel::default(),
            view: ViewPanel::default(),
            camera: CameraPanel,
            network: NetworkPanel::default(),
            files: FilesPanel::new(model_path, character_path),
            experts: ExpertsPanel::default(),
            footfall: FootfallPanel::default(),
            weights: WeightsView::default(),
            viewport: Viewport::default(),
            terrain: TerrainPanel::default(),
            heightmap: HeightmapPanel::default(),
            crowd: CrowdPanel::default(),
        }
    }

    /// Shows `choice` as the current terrain (a heightmap also fills the Files fields).
    pub fn set_terrain(&mut self, choice: TerrainChoice) {
        self.heightmap.show(&choice);
        self.terrain.current = choice;
    }

    /// The views on screen, by name (for the exit summary and the tests).
    pub fn shown_views(&self) -> Vec<&'static str> {
        let mut views = vec![
            self.actions.name(),
            self.crowd.name(),
            self.view.name(),
            self.camera.name(),
            self.network.name(),
            self.experts.name(),
            self.footfall.name(),
        ];
        if cfg!(not(target_family = "wasm")) {
            views.insert(5, self.files.name());
        }
        if self.weights.open {
            views.push(self.weights.name());
        }
        views
    }

    /// The controls on the left, the Experts plot and the footfalls at the
    /// bottom, the network weights (if shown) at the top right, the scene
    /// viewport in what is left.
    pub fn ui(&mut self, ui: &mut Ui, sim: &mut Sim, camera: &mut CameraRig) -> Requests {
        let Self {
            actions,
            view,
            camera: camera_panel,
            network,
            files,
            experts,
            footfall,
            weights,
            viewport,
            terrain,
            heightmap,
            crowd,
        } = self;
        let mut requests = Requests::default();
        let mut ctx = PanelContext { sim, camera, requests: &mut requests };
        let ctx = &mut ctx;
        egui::Panel::left("controls").resizable(true).default_size(300.0).max_size(420.0).show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                ui.heading("MANN dog");
                egui::CollapsingHeader::new("Actions").default_open(true).show(ui, |ui| actions.ui(ui, ctx));
                egui::CollapsingHeader::new("Crowd").default_open(true).show(ui, |ui| crowd.ui(ui, ctx));
                egui::CollapsingHeader::new("View").default_open(true).show(ui, |ui| {
                    view.ui(ui, ctx);
                    terrain.ui(ui, ctx);
                });
                egui::CollapsingHeader::new("Camera").default_open(true).show(ui, |ui| camera_panel.ui(ui, ctx));
                egui::CollapsingHeader::new("Network").default_open(true).show(ui, |ui| {
                    network.ui(ui, ctx);
                    ui.checkbox(&mut weights.open, "network weights view").on_hover_text(
                        "the first expert layer's blended weights as an image, updated 10 times a second",
                    );
                });
                // A page cannot open or save local paths (docs/web.md): files
                // come by drag and drop, and what became of them shows here.
                if cfg!(not(target_family = "wasm")) {
                    egui::CollapsingHeader::new("Files and record").default_open(false).show(ui, |ui| {
                        heightmap.ui(ui, ctx);
                        files.ui(ui, ctx);
                    });
                } else {
                    egui::CollapsingHeader::new("Files").default_open(true).show(ui, |ui| files.web_ui(ui, ctx));
                }
            });
        });
        egui::Panel::bottom("experts").resizable(true).default_size(210.0).show(ui, |ui| {
            let footfall_w = 300.0_f32.min(ui.available_width() * 0.3);
            // Measured outside the row: inside it the height is one line's.
            let height = ui.available_height();
            ui.horizontal(|ui| {
                let experts_size = egui::vec2(ui.available_width() - footfall_w - 8.0, height);
                ui.allocate_ui_with_layout(experts_size, egui::Layout::top_down(egui::Align::Min), |ui| {
                    experts.ui(ui, ctx)
                });
                footfall.size = egui::vec2(footfall_w, height);
                footfall.ui(ui, ctx);
            });
        });
        weights.ui(ui, ctx);
        egui::CentralPanel::default().frame(egui::Frame::NONE).show(ui, |ui| viewport.ui(ui, ctx));
        requests
    }
}
