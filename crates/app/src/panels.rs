//! The egui panels. The app owns the state; each panel is a function that
//! shows part of it and returns what the user asked for.

use std::path::PathBuf;

use egui::{Color32, RichText, Ui};
use egui_plot::{Bar, BarChart, Legend, Line, Plot, PlotPoint, PlotPoints};
use motion::Action;

use crate::sim::{HISTORY_S, InputSource, Sim};
use controller::Gait;

/// What the View panel toggles.
#[derive(Clone, Copy, Debug)]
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

/// Text fields and the last message of the Files and Record panels.
pub struct FilesState {
    pub model_path: String,
    pub character_path: String,
    pub record_dir: String,
    /// (is an error, message)
    pub status: Option<(bool, String)>,
}

/// Measured timings shown in the Network panel.
#[derive(Clone, Copy, Debug, Default)]
pub struct Timings {
    pub frame_ms: f32,
    pub network_ms: f32,
    pub steps_per_s: f32,
}

/// What the user asked for this frame (done by the app after the UI pass).
#[derive(Debug, Default)]
pub struct Requests {
    pub load_model: Option<PathBuf>,
    pub load_character: Option<PathBuf>,
    pub save_recording: bool,
    pub single_step: bool,
    pub reset: bool,
}

/// Per-expert plot points, reused between frames.
#[derive(Default)]
pub struct PlotBuffers {
    lines: Vec<Vec<PlotPoint>>,
}

/// Colours of up to 8 experts (then repeated), distinct on the dark theme.
const EXPERT_COLORS: [Color32; 8] = [
    Color32::from_rgb(240, 90, 80),
    Color32::from_rgb(250, 170, 50),
    Color32::from_rgb(230, 230, 70),
    Color32::from_rgb(110, 210, 90),
    Color32::from_rgb(70, 200, 210),
    Color32::from_rgb(90, 140, 250),
    Color32::from_rgb(180, 110, 250),
    Color32::from_rgb(240, 110, 200),
];

pub fn expert_color(i: usize) -> Color32 {
    EXPERT_COLORS[i % EXPERT_COLORS.len()]
}

const GAITS: [(Gait, &str); 4] =
    [(Gait::Walk, "walk"), (Gait::Pace, "pace"), (Gait::Trot, "trot"), (Gait::Canter, "canter")];

/// Actions: a button per action lit by its current weight, gaits, speed, help.
pub fn actions(ui: &mut Ui, sim: &mut Sim) {
    let weights = sim.character.action_weights();
    ui.label("Action (click to hold, again to release)");
    ui.horizontal_wrapped(|ui| {
        for (i, a) in Action::ALL.iter().enumerate() {
            let w = weights[i].clamp(0.0, 1.0);
            let fill = lerp_color(Color32::from_gray(45), Color32::from_rgb(40, 130, 220), w);
            let held = sim.ui.action == Some(*a);
            let text = RichText::new(format!("{} {:>3.0}%", a.name(), w * 100.0)).monospace();
            let text = if w > 0.5 { text.color(Color32::WHITE) } else { text };
            let b = egui::Button::new(text).fill(fill).selected(held).min_size(egui::vec2(82.0, 0.0));
            if ui.add(b).on_hover_text("the network's current weight of this action").clicked() {
                sim.ui.action = if held { None } else { Some(*a) };
            }
        }
    });
    ui.horizontal(|ui| {
        ui.label("Gait");
        let current = sim.last_signal.gait;
        if ui.selectable_label(sim.ui.gait.is_none(), "keys").on_hover_text("gait from the keys / pad").clicked() {
            sim.ui.gait = None;
        }
        for (g, name) in GAITS {
            let text = if current == g { RichText::new(name).strong() } else { RichText::new(name) };
            if ui.selectable_label(sim.ui.gait == Some(g), text).clicked() {
                sim.ui.gait = if sim.ui.gait == Some(g) { None } else { Some(g) };
            }
        }
    });
    let source = match sim.source {
        InputSource::Keyboard => "keyboard",
        InputSource::Gamepad => "gamepad",
        InputSource::Script => "script",
    };
    ui.label(format!("Speed {:.2} m/s · {:?} · input: {source}", sim.character.speed_mps(), sim.last_signal.gait));
    egui::CollapsingHeader::new("Keys and pad").default_open(false).show(ui, |ui| {
        egui::Grid::new("help").num_columns(2).striped(true).show(ui, |ui| {
            for (k, what) in HELP {
                ui.label(RichText::new(*k).monospace());
                ui.label(*what);
                ui.end_row();
            }
        });
    });
}

const HELP: &[(&str, &str)] = &[
    ("W A S D", "move forward / left / back / right"),
    ("Q E", "turn left / right"),
    ("Shift", "canter"),
    ("Ctrl / Alt", "pace / walk"),
    ("Space", "jump"),
    ("V", "sit"),
    ("R", "stand (rear up)"),
    ("F", "lie down"),
    ("mouse drag, wheel", "orbit, zoom"),
    ("pad: left stick", "move"),
    ("pad: right stick", "camera"),
];

/// Experts: the K gating weights over the last seconds, one line each, and
/// the current frame's weights as bars.
pub fn experts(ui: &mut Ui, sim: &Sim, buffers: &mut PlotBuffers) {
    let history = &sim.history;
    let k = history.experts;
    buffers.lines.resize_with(k, Vec::new);
    let now = sim.time_s;
    for line in &mut buffers.lines {
        line.clear();
    }
    for i in 0..history.len() {
        let (t, w) = history.get(i);
        for (e, line) in buffers.lines.iter_mut().enumerate() {
            line.push(PlotPoint::new(t - now, w[e] as f64));
        }
    }
    let paused = sim.paused;
    let bars_width = 200.0_f32.min(ui.available_width() * 0.3);
    let height = ui.available_height().max(80.0);
    ui.horizontal(|ui| {
        let plot = Plot::new("gating")
            .legend(
                Legend::default()
                    .position(egui_plot::Corner::LeftTop)
                    .background_alpha(0.75)
                    .text_style(egui::TextStyle::Small),
            )
            .width(ui.available_width() - bars_width - 8.0)
            .height(height)
            .x_axis_label(if paused { "seconds (paused: drag, zoom, hover)" } else { "seconds" })
            .y_axis_label("gating weight")
            .include_y(0.0)
            .include_y(1.0)
            .allow_drag(paused)
            .allow_zoom(paused)
            .allow_scroll(paused)
            .allow_boxed_zoom(paused);
        // Running: a fixed 10 s window; paused: the user's view stays.
        let plot = if paused { plot } else { plot.default_x_bounds(-HISTORY_S, 0.0).reset() };
        plot.show(ui, |p| {
            for (e, pts) in buffers.lines.iter().enumerate() {
                p.line(Line::new(format!("expert {e}"), PlotPoints::Borrowed(pts)).color(expert_color(e)).width(1.5));
            }
        });
        let gating = sim.character.gating_weights();
        let bars: Vec<Bar> = gating
            .iter()
            .enumerate()
            .map(|(e, &w)| Bar::new(e as f64, w as f64).fill(expert_color(e)).name(format!("expert {e}")).width(0.8))
            .collect();
        Plot::new("gating now")
            .width(bars_width)
            .height(height)
            .x_axis_label("expert (now)")
            .include_y(0.0)
            .include_y(1.0)
            .allow_drag(false)
            .allow_zoom(false)
            .allow_scroll(false)
            .allow_boxed_zoom(false)
            .show(ui, |p| p.bar_chart(BarChart::new("now", bars)));
    });
}

/// Network: the model and the measured costs.
pub fn network(ui: &mut Ui, sim: &Sim, timings: &Timings, adapter: &str) {
    let m = &sim.model_info;
    egui::Grid::new("network").num_columns(2).show(ui, |ui| {
        let mut row = |k: &str, v: String| {
            ui.label(k);
            ui.label(v);
            ui.end_row();
        };
        row("model", m.name.clone());
        row("file", format!("{:.1} MB", m.file_bytes as f64 / 1e6));
        row("experts K", m.experts.to_string());
        row("hidden H", m.hidden.to_string());
        row("inputs / outputs", format!("{} / {}", m.inputs, m.outputs));
        row("expert weights", format!("{:.1} MB", m.expert_weight_bytes as f64 / 1e6));
        row("ms for NN", format!("{:.3} ms", timings.network_ms));
        row("frame time", format!("{:.1} ms ({:.0} fps)", timings.frame_ms, 1000.0 / timings.frame_ms.max(0.01)));
        row("sim steps", format!("{:.0} /s", timings.steps_per_s));
    });
    ui.add(egui::Label::new(RichText::new(format!("GPU: {adapter}")).small()).wrap());
}

/// View: what is drawn, the camera, the clock.
pub fn view(ui: &mut Ui, sim: &mut Sim, view: &mut ViewOptions, requests: &mut Requests) {
    ui.horizontal_wrapped(|ui| {
        ui.checkbox(&mut view.mesh, "mesh");
        ui.checkbox(&mut view.skeleton, "skeleton");
        ui.checkbox(&mut view.trajectory, "trajectory");
        ui.checkbox(&mut view.velocities, "velocities");
        ui.checkbox(&mut view.contacts, "contacts");
    });
    ui.horizontal_wrapped(|ui| {
        let ik = &mut sim.character.options_mut().ik;
        ui.checkbox(ik, "foot IK");
        ui.checkbox(&mut view.follow, "follow camera");
        ui.checkbox(&mut sim.slow_motion, "slow motion");
    });
    ui.horizontal(|ui| {
        let label = if sim.paused { "run" } else { "pause" };
        if ui.button(label).clicked() {
            sim.paused = !sim.paused;
        }
        if ui.add_enabled(sim.paused, egui::Button::new("step")).on_hover_text("one 60 Hz frame").clicked() {
            requests.single_step = true;
        }
        if ui.button("reset dog").clicked() {
            requests.reset = true;
        }
        ui.label(format!("t = {:.1} s", sim.time_s));
    });
}

/// Files: another model or character by path; Record: save the last seconds.
pub fn files(ui: &mut Ui, sim: &Sim, files: &mut FilesState, requests: &mut Requests) {
    ui.label("Model (.safetensors or AI4Animation folder)");
    ui.horizontal(|ui| {
        let edit = egui::TextEdit::singleline(&mut files.model_path).desired_width(ui.available_width() - 50.0);
        let r = ui.add(edit);
        if ui.button("open").clicked() || (r.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter))) {
            requests.load_model = Some(PathBuf::from(files.model_path.trim()));
        }
    });
    ui.label("Character (glTF / GLB)");
    ui.horizontal(|ui| {
        let edit = egui::TextEdit::singleline(&mut files.character_path).desired_width(ui.available_width() - 50.0);
        let r = ui.add(edit);
        if ui.button("open").clicked() || (r.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter))) {
            requests.load_character = Some(PathBuf::from(files.character_path.trim()));
        }
    });
    ui.separator();
    ui.label(format!("Record: the last {:.1} s, as BVH + control script, into", sim.recorder.frames() as f32 / 60.0));
    ui.horizontal(|ui| {
        let edit = egui::TextEdit::singleline(&mut files.record_dir).desired_width(ui.available_width() - 50.0);
        ui.add(edit);
        if ui.button("save").clicked() {
            requests.save_recording = true;
        }
    });
    if let Some((is_error, message)) = &files.status {
        let color = if *is_error { Color32::from_rgb(255, 110, 100) } else { Color32::from_rgb(120, 220, 120) };
        ui.add(egui::Label::new(RichText::new(message).color(color)).wrap());
    }
}

fn lerp_color(a: Color32, b: Color32, t: f32) -> Color32 {
    let l = |x: u8, y: u8| (x as f32 + (y as f32 - x as f32) * t).round() as u8;
    Color32::from_rgb(l(a.r(), b.r()), l(a.g(), b.g()), l(a.b(), b.b()))
}
