//! Camera: one button per preset, lit while shown; the keys 1–4 and C say the same.

use egui::{RichText, Ui};

use super::{Panel, PanelContext};
use crate::camera_rig::CameraPreset;

/// Camera: one button per preset (lit while shown); the keys say the same.
/// The rig is the app's, so the panel keeps no state.
#[derive(Debug, Default)]
pub struct CameraPanel;

impl Panel for CameraPanel {
    fn name(&self) -> &'static str {
        "camera"
    }

    fn ui(&mut self, ui: &mut Ui, ctx: &mut PanelContext<'_>) {
        camera_ui(ui, ctx.camera);
    }
}

fn camera_ui(ui: &mut Ui, rig: &mut crate::camera_rig::CameraRig) {
    ui.horizontal_wrapped(|ui| {
        for p in CameraPreset::ALL {
            if ui.selectable_label(rig.preset() == p, p.label()).on_hover_text(preset_help(p)).clicked() {
                rig.select(p);
            }
        }
    });
    ui.label(RichText::new("keys 1–4 or C (next); dragging in the scene is a free orbit").small());
}

fn preset_help(p: CameraPreset) -> &'static str {
    match p {
        CameraPreset::Follow => "behind the dog, turning with it",
        CameraPreset::Side => "from the dog's left, level: the gait in profile",
        CameraPreset::Top => "from above, the dog heading up the screen",
        CameraPreset::Free => "your own orbit: drag, wheel, right stick (follows the dog with *follow camera*)",
    }
}
