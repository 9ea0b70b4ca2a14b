//! Actions: a button per action lit by the watched dog's weight of it, the
//! gaits, the speed and input source, and the keys' help.

use egui::{Color32, RichText, Ui};
use motion::Action;

use super::{Panel, PanelContext};
use crate::sim::{InputSource, Selection};
use controller::Gait;

/// Actions: a button per action lit by its current weight, gaits, speed,
/// help. The holds it sets are inputs of the simulation (`Sim::ui_requests`, read
/// every step like the keyboard); the panel keeps only where its action
/// buttons were drawn (the page's status names them for the browser test).
pub struct ActionsPanel {
    /// Each action's button as last drawn (egui points; nothing before the first frame).
    pub buttons: [egui::Rect; Action::ALL.len()],
}

impl Default for ActionsPanel {
    fn default() -> ActionsPanel {
        ActionsPanel { buttons: [egui::Rect::NOTHING; Action::ALL.len()] }
    }
}

impl Panel for ActionsPanel {
    fn name(&self) -> &'static str {
        "actions"
    }

    fn ui(&mut self, ui: &mut Ui, ctx: &mut PanelContext<'_>) {
        let sim = &mut *ctx.sim;
        // The buttons steer the user's dog; they are lit by the watched dog's weights.
        let weights = sim.watched().action_weights();
        ui.label("Action (click to hold, again to release)");
        if let Selection::Crowd(i) = sim.selection() {
            ui.label(RichText::new(format!("lit by dog {}'s weights; the buttons steer your dog", i + 1)).weak());
        }
        ui.horizontal_wrapped(|ui| {
            for (i, a) in Action::ALL.iter().enumerate() {
                let w = weights[i].clamp(0.0, 1.0);
                let fill = lerp_color(Color32::from_gray(45), Color32::from_rgb(40, 130, 220), w);
                let held = sim.ui_requests().action == Some(*a);
                let text = RichText::new(format!("{} {:>3.0}%", a.name(), w * 100.0)).monospace();
                let text = if w > 0.5 { text.color(Color32::WHITE) } else { text };
                let b = egui::Button::new(text).fill(fill).selected(held).min_size(egui::vec2(82.0, 0.0));
                let button = ui.add(b);
                self.buttons[i] = button.rect;
                if button.on_hover_text("the network's current weight of this action").clicked() {
                    let mut holds = sim.ui_requests();
                    holds.action = if held { None } else { Some(*a) };
                    sim.set_ui_requests(holds);
                }
            }
        });
        ui.horizontal(|ui| {
            ui.label("Gait");
            let current = sim.last_signal().gait;
            let mut holds = sim.ui_requests();
            if ui.selectable_label(holds.gait.is_none(), "keys").on_hover_text("gait from the keys / pad").clicked() {
                holds.gait = None;
            }
            for g in Gait::ALL {
                let text = if current == g { RichText::new(g.name()).strong() } else { RichText::new(g.name()) };
                if ui.selectable_label(holds.gait == Some(g), text).clicked() {
                    holds.gait = if holds.gait == Some(g) { None } else { Some(g) };
                }
            }
            sim.set_ui_requests(holds);
        });
        let source = match sim.source() {
            InputSource::Keyboard => "keyboard",
            InputSource::Gamepad => "gamepad",
            InputSource::Script => "script",
        };
        ui.label(format!(
            "Speed {:.2} m/s · {} · input: {source}",
            sim.watched().speed_mps(),
            sim.last_signal().gait.name()
        ));
        let mut toggles = sim.toggle_actions();
        let hint = "Space, V, R, F: press once to start the action, again to stop; \
                    off: they act while held, as in the original demo";
        if ui.checkbox(&mut toggles, "action keys toggle").on_hover_text(hint).changed() {
            sim.set_toggle_actions(toggles);
        }
        egui::CollapsingHeader::new("Keys and pad").default_open(false).show(ui, |ui| {
            egui::Grid::new("help").num_columns(2).striped(true).show(ui, |ui| {
                let mut row = |k: &str, what: &str| {
                    ui.label(RichText::new(k).monospace());
                    ui.label(what);
                    ui.end_row();
                };
                for (k, what) in HELP {
                    row(k, what);
                }
                for (k, held, toggled) in ACTION_HELP {
                    row(k, if toggles { toggled } else { held });
                }
                for (k, what) in CAMERA_HELP {
                    row(k, what);
                }
            });
        });
    }
}

const HELP: &[(&str, &str)] = &[
    ("W A S D", "move forward / left / back / right"),
    ("Q E", "turn left / right"),
    ("Shift", "canter"),
    ("Ctrl / Alt", "pace / walk"),
    ("pad: left stick", "move"),
];

/// The action keys: held by default, toggles with *action keys toggle*.
const ACTION_HELP: &[(&str, &str, &str)] = &[
    ("Space", "jump, while held", "jump: press to start, again to stop"),
    ("V", "sit, while held", "sit: press to start, again to stand up"),
    ("R", "stand (rear up), while held", "stand (rear up): press to start, again to stop"),
    ("F", "lie down, while held", "lie down: press to start, again to get up"),
];

const CAMERA_HELP: &[(&str, &str)] = &[
    ("1 2 3 4", "camera: follow / side / top / free orbit"),
    ("C", "next camera preset"),
    ("mouse drag, wheel", "orbit (free), zoom"),
    ("pad: right stick", "orbit (free)"),
];

fn lerp_color(a: Color32, b: Color32, t: f32) -> Color32 {
    let l = |x: u8, y: u8| (x as f32 + (y as f32 - x as f32) * t).round() as u8;
    Color32::from_rgb(l(a.r(), b.r()), l(a.g(), b.g()), l(a.b(), b.b()))
}
