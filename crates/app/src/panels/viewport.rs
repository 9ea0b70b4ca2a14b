//! The scene's part of the window: clicks pick a dog, dragging orbits the
//! camera, the wheel zooms.

use egui::Ui;

use super::{Panel, PanelContext};

/// The scene's part of the window: dragging orbits the camera, the wheel
/// zooms. The scene is drawn under the panels, centred in this area.
#[derive(Debug)]
pub struct Viewport {
    /// The area the panels leave for the scene (egui points).
    pub rect: egui::Rect,
}

impl Default for Viewport {
    fn default() -> Self {
        Viewport { rect: egui::Rect::NOTHING }
    }
}

impl Panel for Viewport {
    fn name(&self) -> &'static str {
        "viewport"
    }

    fn ui(&mut self, ui: &mut Ui, ctx: &mut PanelContext<'_>) {
        let PanelContext { camera, requests, .. } = ctx;
        let rect = ui.max_rect();
        self.rect = rect;
        let response = ui.interact(rect, ui.scope_id().with("viewport"), egui::Sense::click_and_drag());
        if response.clicked() {
            requests.pick = response.interact_pointer_pos();
        }
        if response.dragged() {
            let d = response.drag_delta();
            camera.orbit(-d.x * 0.008, d.y * 0.008);
        }
        if response.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                camera.zoom((-scroll * 0.003).exp());
            }
        }
        ui.painter().text(
            rect.right_bottom() + egui::vec2(-8.0, -6.0),
            egui::Align2::RIGHT_BOTTOM,
            "click: select a dog · drag: orbit · wheel: zoom · 1–4, C: camera · W A S D Q E: steer",
            egui::FontId::proportional(13.0),
            egui::Color32::from_black_alpha(170),
        );
    }
}
