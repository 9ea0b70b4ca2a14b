//! Network: the model, the kernel and the measured costs.

use egui::{RichText, Ui};

use super::{Panel, PanelContext};

/// Measured timings shown in the Network panel.
#[derive(Clone, Copy, Debug, Default)]
pub struct Timings {
    pub frame_ms: f32,
    pub network_ms: f32,
    /// The crowd's whole step (steering, prepare, network, apply) and its network part.
    pub crowd_ms: f32,
    pub crowd_network_ms: f32,
    pub steps_per_s: f32,
    /// Smoothed simulated seconds owed per frame, and dropped per frame by
    /// the catch-up limit: their ratio is the recent real-time factor.
    pub owed_s: f32,
    pub dropped_s: f32,
}

impl Timings {
    /// Share of the owed time that was simulated (1 = real time).
    pub fn real_time_factor(&self) -> f32 {
        if self.owed_s > 0.0 { 1.0 - self.dropped_s / self.owed_s } else { 1.0 }
    }
}

/// Network: the model and the measured costs.
#[derive(Debug, Default)]
pub struct NetworkPanel {
    /// Smoothed by the app as it measures them.
    pub timings: Timings,
    /// The GPU adapter's name, backend and driver.
    pub adapter: String,
}

impl Panel for NetworkPanel {
    fn name(&self) -> &'static str {
        "network"
    }

    fn ui(&mut self, ui: &mut Ui, ctx: &mut PanelContext<'_>) {
        let sim = &*ctx.sim;
        let Self { timings, adapter } = self;
        let m = sim.model_info();
        egui::Grid::new("network").num_columns(2).show(ui, |ui| {
            let mut row = |k: &str, v: String| {
                ui.label(k);
                ui.label(v);
                ui.end_row();
            };
            row("model", m.name.clone());
            row("file", format!("{:.1} MB", m.file_bytes as f64 / 1e6));
            row("network", m.kind.describe().to_string());
            row(
                if m.kind == mann_core::ModelKind::Pfnn { "control points" } else { "experts K" },
                m.experts.to_string(),
            );
            row("hidden H", m.hidden.to_string());
            row("inputs / outputs", format!("{} / {}", m.inputs, m.outputs));
            row("expert weights", format!("{:.1} MB", m.expert_weight_bytes as f64 / 1e6));
            let kernel = mann_core::Kernel::detect();
            // MANN_KERNEL=avx2|portable forces a slower one (docs/performance.md).
            row("kernel", format!("{kernel} ({})", kernel.instructions()));
            row("ms for NN", format!("{:.3} ms", timings.network_ms));
            if sim.crowd_len() > 0 {
                row(
                    "crowd step",
                    format!(
                        "{:.2} ms for {} dogs (NN {:.2} ms)",
                        timings.crowd_ms,
                        sim.crowd_len(),
                        timings.crowd_network_ms
                    ),
                );
            }
            row("frame time", format!("{:.1} ms ({:.0} fps)", timings.frame_ms, 1000.0 / timings.frame_ms.max(0.01)));
            row("sim steps", format!("{:.0} /s", timings.steps_per_s));
            row("real time", format!("{:.0} %", 100.0 * timings.real_time_factor()));
        });
        ui.add(egui::Label::new(RichText::new(format!("GPU: {adapter}")).small()).wrap());
    }
}
