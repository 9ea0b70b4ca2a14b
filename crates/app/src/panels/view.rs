//! View: what is drawn (mesh, skeleton, lines), the clock (pause, step,
//! slow motion) and the render settings.

use egui::{RichText, Ui};
use renderer::{GroundStyle, RenderSettings, ShadowFilter, SkyStyle};

use super::{Panel, PanelContext};

/// What the View panel toggles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ViewOptions {
    pub mesh: bool,
    pub skeleton: bool,
    pub trajectory: bool,
    pub velocities: bool,
    pub contacts: bool,
    pub follow: bool,
}

impl Default for ViewOptions {
    fn default() -> Self {
        ViewOptions { mesh: true, skeleton: false, trajectory: true, velocities: false, contacts: true, follow: true }
    }
}

/// View: what is drawn, the camera, the clock, the render settings.
#[derive(Debug, Default)]
pub struct ViewPanel {
    pub options: ViewOptions,
    /// The render settings the user wants; the app applies them after the
    /// UI pass (the renderer rebuilds only when they change).
    pub render: RenderSettings,
    /// Why these settings (e.g. "software renderer (llvmpipe): cheap settings").
    pub render_note: String,
    /// The most MSAA samples the window's format allows.
    pub max_samples: u32,
    /// Panel redraws per second (0: every frame); between them the last
    /// ones are copied into the frame (see `gfx::PanelCache`).
    pub panel_hz: f32,
}

impl Panel for ViewPanel {
    fn name(&self) -> &'static str {
        "view"
    }

    fn ui(&mut self, ui: &mut Ui, ctx: &mut PanelContext<'_>) {
        let Self { options, render, render_note, max_samples, panel_hz } = self;
        let PanelContext { sim, requests, .. } = ctx;
        ui.horizontal_wrapped(|ui| {
            ui.checkbox(&mut options.mesh, "mesh");
            ui.checkbox(&mut options.skeleton, "skeleton");
            ui.checkbox(&mut options.trajectory, "trajectory");
            ui.checkbox(&mut options.velocities, "velocities");
            ui.checkbox(&mut options.contacts, "contacts");
        });
        ui.horizontal_wrapped(|ui| {
            let mut ik = sim.foot_ik();
            if ui.checkbox(&mut ik, "foot IK").changed() {
                sim.set_foot_ik(ik);
            }
            ui.checkbox(&mut options.follow, "follow camera");
            let mut slow_motion = sim.slow_motion();
            if ui.checkbox(&mut slow_motion, "slow motion").changed() {
                sim.set_slow_motion(slow_motion);
            }
        });
        ui.horizontal(|ui| {
            let label = if sim.paused() { "run" } else { "pause" };
            if ui.button(label).clicked() {
                sim.set_paused(!sim.paused());
            }
            if ui.add_enabled(sim.paused(), egui::Button::new("step")).on_hover_text("one 60 Hz frame").clicked() {
                requests.single_step = true;
            }
            if ui.button("reset dog").clicked() {
                requests.reset = true;
            }
            ui.label(format!("t = {:.1} s", sim.time_s()));
        });
        if !render_note.is_empty() {
            ui.label(RichText::new(render_note.as_str()).weak());
        }
        egui::CollapsingHeader::new("Rendering").id_salt("view rendering").default_open(false).show(ui, |ui| {
            render_settings_ui(ui, render, *max_samples);
            ui.add(egui::Slider::new(panel_hz, 0.0..=60.0).step_by(1.0).text("panel redraws/s")).on_hover_text(
                "0: every frame. Fewer: the panels are copied between redraws, which a software renderer \
                 draws much faster (the scene keeps its own rate)",
            );
        });
    }
}

/// The render settings, each changed live.
fn render_settings_ui(ui: &mut Ui, render: &mut RenderSettings, max_samples: u32) {
    ui.horizontal(|ui| {
        ui.label("preset");
        if ui.button("low").on_hover_text("for software rasterisers").clicked() {
            *render = RenderSettings::LOW;
        }
        if ui.button("high").clicked() {
            *render = RenderSettings::HIGH;
        }
    });
    ui.horizontal(|ui| {
        ui.label("MSAA");
        ui.radio_value(&mut render.msaa_samples, 1, "1×");
        ui.add_enabled_ui(max_samples >= 4, |ui| ui.radio_value(&mut render.msaa_samples, 4, "4×"));
    });
    ui.horizontal(|ui| {
        ui.label("shadow");
        let text = |s: u32| if s == 0 { "off".to_string() } else { format!("{s}²") };
        egui::ComboBox::from_id_salt("shadow map size").selected_text(text(render.shadow_map_size)).show_ui(ui, |ui| {
            for size in [0, 512, 1024, 2048, 4096] {
                ui.selectable_value(&mut render.shadow_map_size, size, text(size));
            }
        });
        let mut soft = render.shadow_filter == ShadowFilter::Pcf3x3;
        if ui.checkbox(&mut soft, "soft").on_hover_text("3×3 filter taps instead of one").changed() {
            render.shadow_filter = if soft { ShadowFilter::Pcf3x3 } else { ShadowFilter::Single };
        }
    });
    ui.horizontal(|ui| {
        let mut gradient = render.sky == SkyStyle::Gradient;
        if ui.checkbox(&mut gradient, "sky gradient").changed() {
            render.sky = if gradient { SkyStyle::Gradient } else { SkyStyle::Flat };
        }
        let mut fine = render.ground == GroundStyle::FineGrid;
        if ui.checkbox(&mut fine, "fine grid").on_hover_text("25 cm lines as well as 1 m").changed() {
            render.ground = if fine { GroundStyle::FineGrid } else { GroundStyle::CoarseGrid };
        }
    });
    ui.add(
        egui::Slider::new(&mut render.render_scale, renderer::settings::MIN_RENDER_SCALE..=1.0)
            .step_by(0.05)
            .fixed_decimals(2)
            .text("scene scale"),
    )
    .on_hover_text("draw the scene at this fraction of the window and scale it up; the panels stay sharp");
}
