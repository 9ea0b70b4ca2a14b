//! Files and record: another model or character by path, saving the last
//! seconds, and the status line that says how it went.

use std::path::PathBuf;

use egui::{Color32, RichText, Ui};

use super::{Panel, PanelContext};

/// Whether a status message reports success or a failure.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StatusKind {
    Ok,
    Error,
}

/// The last message of the Files and Record panel.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StatusLine {
    pub kind: StatusKind,
    pub text: String,
}

impl StatusLine {
    pub fn ok(text: impl Into<String>) -> StatusLine {
        StatusLine { kind: StatusKind::Ok, text: text.into() }
    }

    pub fn error(text: impl Into<String>) -> StatusLine {
        StatusLine { kind: StatusKind::Error, text: text.into() }
    }

    /// Green for done, red for an error.
    pub fn color(&self) -> Color32 {
        match self.kind {
            StatusKind::Ok => Color32::from_rgb(120, 220, 120),
            StatusKind::Error => Color32::from_rgb(255, 110, 100),
        }
    }
}

/// Files: another model or character by path; Record: save the last seconds.
#[derive(Debug)]
pub struct FilesPanel {
    pub model_path: String,
    pub character_path: String,
    pub record_dir: String,
    pub status: Option<StatusLine>,
    /// The page's download buttons (BVH, glTF) as last drawn, for the
    /// page's status (egui points; the browser test clicks them).
    pub download_buttons: [Option<egui::Rect>; 2],
}

impl FilesPanel {
    pub fn new(model_path: String, character_path: String) -> FilesPanel {
        FilesPanel {
            model_path,
            character_path,
            record_dir: "recordings".into(),
            status: None,
            download_buttons: [None; 2],
        }
    }
}

impl FilesPanel {
    /// The page's Files view: drop a file, download the recording, read how it went.
    pub fn web_ui(&mut self, ui: &mut Ui, ctx: &mut PanelContext<'_>) {
        ui.label(RichText::new("drop a .safetensors model or a .glb character on the page").weak());
        ui.label(format!("model: {}", self.model_path));
        ui.label(format!("character: {}", self.character_path));
        ui.horizontal(|ui| {
            ui.label(format!("the last {:.1} s:", ctx.sim.recorder().frames() as f32 / motion::MANN_FPS));
            let bvh = ui.button("Download BVH");
            let gltf = ui.button("Download glTF");
            self.download_buttons = [Some(bvh.rect), Some(gltf.rect)];
            ctx.requests.save_recording |= bvh.clicked();
            ctx.requests.save_gltf |= gltf.clicked();
        });
        if let Some(status) = &self.status {
            ui.add(egui::Label::new(RichText::new(&status.text).color(status.color())).wrap());
        }
    }
}

impl Panel for FilesPanel {
    fn name(&self) -> &'static str {
        "files"
    }

    fn ui(&mut self, ui: &mut Ui, ctx: &mut PanelContext<'_>) {
        let Self { model_path, character_path, record_dir, status, .. } = self;
        let PanelContext { sim, requests, .. } = ctx;
        ui.label("Model (.safetensors or AI4Animation folder)");
        if path_field(ui, model_path) {
            requests.load_model = Some(PathBuf::from(model_path.trim()));
        }
        ui.label("Character (glTF / GLB)");
        if path_field(ui, character_path) {
            requests.load_character = Some(PathBuf::from(character_path.trim()));
        }
        ui.separator();
        ui.label(format!(
            "Record: the last {:.1} s, as BVH + control script or as glTF (the character animated), into",
            sim.recorder().frames() as f32 / motion::MANN_FPS
        ));
        ui.horizontal(|ui| {
            let edit = egui::TextEdit::singleline(record_dir).desired_width(ui.available_width() - 150.0);
            ui.add(edit);
            if ui.button("Save BVH").clicked() {
                requests.save_recording = true;
            }
            if ui.button("Save glTF").clicked() {
                requests.save_gltf = true;
            }
        });
        if let Some(status) = status {
            ui.add(egui::Label::new(RichText::new(&status.text).color(status.color())).wrap());
        }
    }
}

/// A path text field with an *open* button; true when the user opens it
/// (the button, or Enter in the field).
pub(super) fn path_field(ui: &mut Ui, path: &mut String) -> bool {
    ui.horizontal(|ui| {
        let edit = egui::TextEdit::singleline(path).desired_width(ui.available_width() - 50.0);
        let field = ui.add(edit);
        ui.button("open").clicked() || (field.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter)))
    })
    .inner
}
