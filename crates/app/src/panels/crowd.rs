//! Crowd: how many dogs besides the user's, how they behave, where they
//! spawn, their levels of detail, and the list that selects the dog shown.

use controller::Behaviour;
use egui::{RichText, Ui};

use super::{Panel, PanelContext};
use crate::sim::{MAX_CROWD, Selection};

/// Crowd: how many dogs besides the user's, how they behave, where they
/// spawn, and which dog the views show. The numbers it shows are the
/// crowd's own (`Sim::crowd_settings`, `Sim::crowd_report`); it keeps only the list's labels.
#[derive(Debug, Default)]
pub struct CrowdPanel {
    /// "dog 1", "dog 2", …: grown with the crowd, so the list formats nothing per frame.
    pub(super) names: Vec<String>,
}

/// Rows of the dog list shown at once.
const CROWD_LIST_ROWS: usize = 6;

impl Panel for CrowdPanel {
    fn name(&self) -> &'static str {
        "crowd"
    }

    fn ui(&mut self, ui: &mut Ui, ctx: &mut PanelContext<'_>) {
        let Self { names } = self;
        let PanelContext { sim, requests, .. } = ctx;
        // The app resizes the crowd after the pass.
        let mut dogs = sim.crowd_len();
        ui.horizontal(|ui| {
            ui.label("dogs");
            let slider = egui::Slider::new(&mut dogs, 0..=MAX_CROWD).clamping(egui::SliderClamping::Always);
            if ui.add(slider).on_hover_text("dogs besides yours; they share your dog's network").changed() {
                requests.crowd_size = Some(dogs);
            }
        });
        ui.horizontal(|ui| {
            ui.label("behaviour");
            let current = sim.crowd_settings().behaviour;
            for (b, name, help) in [
                (Behaviour::Follow, "follow", "a loose pack following your dog"),
                (Behaviour::Wander, "wander", "each dog its own way"),
            ] {
                if ui.selectable_label(current == b, name).on_hover_text(help).clicked() && current != b {
                    sim.set_crowd_behaviour(b);
                }
            }
        });
        ui.horizontal(|ui| {
            ui.label("spawn radius");
            let mut radius_m = sim.crowd_settings().spawn_radius_m;
            let slider = egui::Slider::new(&mut radius_m, 1.0..=30.0).suffix(" m");
            if ui.add(slider).on_hover_text("new dogs appear this close to yours (respawn: all of them)").changed() {
                sim.set_crowd_spawn_radius_m(radius_m);
            }
            if ui.add_enabled(sim.crowd_len() > 0, egui::Button::new("respawn")).clicked() {
                requests.respawn_crowd = true;
            }
        });
        if sim.crowd_len() > 0 {
            let r = sim.crowd_report();
            let intervals = &sim.crowd_settings().lod.intervals;
            let rates: Vec<String> = intervals
                .iter()
                .zip(r.per_interval)
                .filter(|(_, n)| *n > 0)
                .map(|(i, n)| if *i == 1 { format!("{n} every frame") } else { format!("{n} every {i} frames") })
                .collect();
            let text = if r.budget_ms > 0.0 {
                format!(
                    "updates: {}; {} stepped; {:.1} of {:.1} ms budget",
                    rates.join(", "),
                    r.stepped,
                    r.budget_used_ms,
                    r.budget_ms
                )
            } else {
                format!("updates: all {} every frame (no budget)", r.dogs)
            };
            ui.label(RichText::new(text).small()).on_hover_text(
                "levels of detail: dogs far from the camera, and all of them when the network and apply time would \
                 pass the budget, step every 2nd, 4th or 8th frame and coast in between; the watched dog steps every frame",
            );
        }
        let selection = sim.selection();
        ui.horizontal(|ui| {
            let shown = match selection {
                Selection::User => "showing: your dog",
                Selection::Crowd(i) => names_upto(names, i + 1)[i].as_str(),
            };
            ui.label(RichText::new(shown).strong());
            let back = ui.add_enabled(selection != Selection::User, egui::Button::new("your dog"));
            if back.on_hover_text("show your dog again (Esc); the keys and pad steer it all along").clicked() {
                requests.select = Some(Selection::User);
            }
        });
        let n = sim.crowd_len();
        if n > 0 {
            let names = names_upto(names, n);
            let row_h = ui.text_style_height(&egui::TextStyle::Body) + ui.spacing().item_spacing.y;
            egui::ScrollArea::vertical()
                .id_salt("crowd list")
                .max_height(row_h * CROWD_LIST_ROWS as f32)
                .auto_shrink([false, true])
                .show_rows(ui, row_h, n + 1, |ui, rows| {
                    for row in rows {
                        let (s, name) = match row {
                            0 => (Selection::User, "your dog (keys, pad)"),
                            r => (Selection::Crowd(r - 1), names[r - 1].as_str()),
                        };
                        if ui.selectable_label(selection == s, name).clicked() {
                            requests.select = Some(s);
                        }
                    }
                });
            ui.label(RichText::new("or click a dog in the scene").small());
        }
    }
}

/// `names` holding at least `n` entries "dog 1" … "dog n" (grown, never rebuilt).
fn names_upto(names: &mut Vec<String>, n: usize) -> &[String] {
    while names.len() < n {
        names.push(format!("dog {}", names.len() + 1));
    }
    names
}
