//! The Footfall view: a gait diagram of the last [`FOOTFALL_S`] seconds,
//! one row per paw, filled where the paw is planted (the controller's
//! contacts), with a thin strip under each row where the displayed paw
//! touches the ground. Drawn straight from `Sim::footfalls` with egui's
//! painter: one rectangle per stance, nothing kept between frames.

use egui::{Color32, Rect, Ui, pos2, vec2};

use super::{Panel, PanelContext};
use crate::sim::{FOOTFALL_S, STEP_S, Sim};

/// Row labels, in the controller's contact order (`Character::contacts`).
pub const PAW_NAMES: [&str; 4] =
    [motion::LEGS[0].short_name, motion::LEGS[1].short_name, motion::LEGS[2].short_name, motion::LEGS[3].short_name];
/// Stance fill of the fore and hind paws.
pub const FORE_COLOR: Color32 = Color32::from_rgb(240, 150, 50);
pub const HIND_COLOR: Color32 = Color32::from_rgb(60, 170, 250);
/// The measured strip: the displayed paw on the ground.
const MEASURED_COLOR: Color32 = Color32::from_rgb(215, 215, 215);
const LABEL_W: f32 = 46.0;
/// Second ticks from now back ([`FOOTFALL_S`] of them), as fixed strings so a frame formats nothing.
const TICKS: [&str; 6] = ["now", "−1 s", "−2 s", "−3 s", "−4 s", "−5 s"];
const TITLE: &str = "Footfalls, last 5 s";
const _: () = assert!(TICKS.len() == FOOTFALL_S as usize + 1);

/// The gait diagram; it keeps only the size the layout gives it (the ring is the simulation's).
#[derive(Debug, Default)]
pub struct FootfallPanel {
    /// Width and height the layout leaves it (egui points), set before each `ui`.
    pub size: egui::Vec2,
}

impl Panel for FootfallPanel {
    fn name(&self) -> &'static str {
        "footfall"
    }

    fn ui(&mut self, ui: &mut Ui, ctx: &mut PanelContext<'_>) {
        let (sim, size) = (&*ctx.sim, self.size);
        ui.vertical(|ui| {
            ui.set_width(size.x);
            ui.strong(TITLE)
                .on_hover_text("filled: the controller's paw contact; thin strip: the drawn paw on the ground");
            let (rect, _) = ui.allocate_exact_size(vec2(size.x, (size.y - 24.0).max(60.0)), egui::Sense::hover());
            draw(ui, rect, sim);
        });
    }
}

fn draw(ui: &Ui, rect: Rect, sim: &Sim) {
    let painter = ui.painter_at(rect);
    let visuals = ui.visuals();
    let text = visuals.text_color();
    let plot = Rect::from_min_max(pos2(rect.min.x + LABEL_W, rect.min.y), pos2(rect.max.x, rect.max.y - 14.0));
    painter.rect_filled(plot, 2.0, visuals.extreme_bg_color);
    let now = sim.time_s();
    let x_of = |t: f64| plot.max.x - ((now - t) / FOOTFALL_S) as f32 * plot.width();
    // Second ticks, the newest on the right.
    for s in 0..=FOOTFALL_S as i32 {
        let x = x_of(now - s as f64);
        painter.line_segment([pos2(x, plot.min.y), pos2(x, plot.max.y)], (1.0, visuals.faint_bg_color));
        let align = if s == 0 { egui::Align2::RIGHT_TOP } else { egui::Align2::CENTER_TOP };
        let label = TICKS[s as usize];
        painter.text(pos2(x, plot.max.y + 1.0), align, label, egui::FontId::proportional(10.0), text);
    }
    let row_h = plot.height() / 4.0;
    let f = sim.footfalls();
    for (p, name) in PAW_NAMES.iter().enumerate() {
        let top = plot.min.y + row_h * p as f32;
        painter.text(
            pos2(rect.min.x, top + row_h * 0.5),
            egui::Align2::LEFT_CENTER,
            *name,
            egui::FontId::proportional(11.0),
            text,
        );
        let fill = if p < 2 { FORE_COLOR } else { HIND_COLOR };
        let stance = (top + row_h * 0.12, top + row_h * 0.72);
        let measured = (top + row_h * 0.78, top + row_h * 0.9);
        for (bit, (y0, y1), color) in [(p, stance, fill), (4 + p, measured, MEASURED_COLOR)] {
            // Each run of planted samples is one rectangle; a sample covers the step before it.
            let mut run: Option<f64> = None;
            for i in 0..=f.len() {
                let sample = (i < f.len()).then(|| f.get(i));
                let planted = sample.is_some_and(|(_, m)| m & (1 << bit) != 0);
                match (run, planted) {
                    (None, true) => run = sample.map(|(t, _)| t - STEP_S),
                    (Some(start), false) => {
                        let end = if i > 0 { f.get(i - 1).0 } else { start };
                        let r = Rect::from_min_max(pos2(x_of(start).max(plot.min.x), y0), pos2(x_of(end), y1));
                        painter.rect_filled(r, 0.0, color);
                        run = None;
                    }
                    _ => {}
                }
            }
        }
    }
}
