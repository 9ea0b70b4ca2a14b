//! Experts: the gating weights over the last seconds and now (a PFNN's
//! phase and control-point coefficients in the same view).

use egui::{Color32, Ui};
use egui_plot::{Bar, BarChart, Legend, Line, Plot, PlotPoint, PlotPoints};

use super::{Panel, PanelContext};
use crate::sim::{HISTORY_S, Selection};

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

fn expert_color(i: usize) -> Color32 {
    EXPERT_COLORS[i % EXPERT_COLORS.len()]
}

/// Experts: the K gating weights over the last seconds, one line each, and
/// the current frame's weights as bars. For a PFNN, which has no gating
/// network, the same view shows its phase (a line, and a bar of its own)
/// and the 4 Catmull-Rom coefficients of the phase as the 4 "experts" (the
/// control points).
#[derive(Debug, Default)]
pub struct ExpertsPanel {
    /// Per-expert plot points, reused between frames.
    pub(super) lines: Vec<Vec<PlotPoint>>,
    /// A PFNN's phase over the same samples (empty for a MANN).
    pub(super) phase: Vec<PlotPoint>,
    /// Where the plot of the weights over time was last drawn (egui points;
    /// the page's status names it for the browser test).
    pub plot_rect: Option<egui::Rect>,
}

/// Colour of a PFNN's phase line and bar.
const PHASE_COLOR: Color32 = Color32::from_rgb(230, 230, 230);

/// Points per line of the Experts plot (the 10 s history has 600 samples).
const MAX_PLOT_POINTS: usize = 300;

impl Panel for ExpertsPanel {
    fn name(&self) -> &'static str {
        "experts"
    }

    fn ui(&mut self, ui: &mut Ui, ctx: &mut PanelContext<'_>) {
        let sim = &*ctx.sim;
        let Self { lines, phase, plot_rect } = self;
        let history = sim.history();
        let pfnn = history.pfnn;
        let what = if pfnn {
            format!(
                "Experts (PFNN): phase {:.2} and the coefficients of its {} control points",
                sim.watched().phase().unwrap_or(0.0),
                history.experts
            )
        } else {
            format!("Experts: gating weights of the {} experts", history.experts)
        };
        match sim.selection() {
            Selection::User => ui.strong(what),
            Selection::Crowd(i) => ui.strong(format!("{what}, dog {}", i + 1)),
        };
        let (name, unit) = if pfnn { ("control point", "coefficient, phase") } else { ("expert", "gating weight") };
        lines.resize_with(history.experts, Vec::new);
        let now = sim.time_s();
        for line in lines.iter_mut() {
            line.clear();
        }
        phase.clear();
        // At most MAX_PLOT_POINTS a line: a plot a few hundred pixels wide shows
        // no more, and each segment is triangles to rasterise (on the CPU with lavapipe).
        let stride = history.len().div_ceil(MAX_PLOT_POINTS).max(1);
        for i in (0..history.len()).step_by(stride) {
            let (t, w) = history.get(i);
            for (e, line) in lines.iter_mut().enumerate() {
                line.push(PlotPoint::new(t - now, w[e] as f64));
            }
            if let Some(p) = history.phase(i) {
                phase.push(PlotPoint::new(t - now, p as f64));
            }
        }
        let paused = sim.paused();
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
                .y_axis_label(unit)
                // Catmull-Rom coefficients dip below 0 (to −1/16).
                .include_y(if pfnn { -0.1 } else { 0.0 })
                .include_y(1.0)
                .allow_drag(paused)
                .allow_zoom(paused)
                .allow_scroll(paused)
                .allow_boxed_zoom(paused);
            // Running: a fixed 10 s window; paused: the user's view stays.
            let plot = if paused { plot } else { plot.default_x_bounds(-HISTORY_S, 0.0).reset() };
            let shown = plot.show(ui, |p| {
                for (e, pts) in lines.iter().enumerate() {
                    p.line(
                        Line::new(format!("{name} {e}"), PlotPoints::Borrowed(pts)).color(expert_color(e)).width(1.5),
                    );
                }
                if !phase.is_empty() {
                    p.line(Line::new("phase", PlotPoints::Borrowed(phase)).color(PHASE_COLOR).width(2.0));
                }
            });
            *plot_rect = Some(shown.response.rect);
            let gating = sim.watched().gating_weights();
            let mut bars: Vec<Bar> = gating
                .iter()
                .enumerate()
                .map(|(e, &w)| {
                    Bar::new(e as f64, w as f64).fill(expert_color(e)).name(format!("{name} {e}")).width(0.8)
                })
                .collect();
            if let Some(p) = sim.watched().phase() {
                bars.push(Bar::new(gating.len() as f64, p as f64).fill(PHASE_COLOR).name("phase").width(0.8));
            }
            Plot::new("gating now")
                .width(bars_width)
                .height(height)
                .x_axis_label(if pfnn { "control point, phase (now)" } else { "expert (now)" })
                .include_y(if pfnn { -0.1 } else { 0.0 })
                .include_y(1.0)
                .allow_drag(false)
                .allow_zoom(false)
                .allow_scroll(false)
                .allow_boxed_zoom(false)
                .show(ui, |p| p.bar_chart(BarChart::new("now", bars)));
        });
    }
}
