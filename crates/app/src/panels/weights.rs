//! The Network weights view, as in the original demo: the first expert
//! layer's weights blended with the current gating weights,
//! `Σ_k g_k · W_k` (hidden units × inputs, 512 × 480 for the paper's
//! network), drawn as an image in a diverging colour map around 0 — or
//! their change since the last update.
//!
//! Cheap enough for a software renderer: the experts are averaged over
//! 2 × 2 blocks once per model (averaging is linear, so blending the
//! averaged experts equals averaging the blended weights), the blend runs
//! at 10 Hz into buffers made once, and the texture is 240 × 256 texels.

use std::fmt::Write as _;
use std::sync::Arc;

use egui::{Color32, ColorImage, RichText, TextureHandle, TextureOptions, Ui};
use mann_core::ExpertParams;

use super::{Panel, PanelContext};

/// Side of the blocks the weights are averaged over.
pub const POOL: usize = 2;
/// Seconds between updates of the image.
pub const UPDATE_S: f64 = 0.1;
/// The colour map saturates at this many root-mean-squares of the shown values.
const SATURATE_RMS: f32 = 2.5;

/// The view's state: the averaged experts, the blend buffers, the image
/// and its texture, all sized when a model is (re)loaded.
pub struct WeightsView {
    /// Whether the window is shown (and the blend computed at all).
    pub open: bool,
    /// Show the change since the last update instead of the weights.
    pub show_change: bool,
    /// The model the buffers were built for ([`Sim::model_serial`](crate::sim::Sim::model_serial)).
    serial: Option<u64>,
    /// The first expert layer averaged over [`POOL`]² blocks.
    pooled: ExpertParams,
    blended: Vec<f32>,
    previous: Vec<f32>,
    /// Shared with egui's texture upload; refilled in place once egui has
    /// uploaded it (so no update allocates).
    image: Arc<ColorImage>,
    texture: Option<TextureHandle>,
    last_update_s: f64,
    last_step: u64,
    /// The value the colour map saturates at.
    scale: f32,
    /// The caption (per model) and the legend (per update), kept so that a
    /// frame formats nothing.
    caption: String,
    legend: String,
    lut: [Color32; 256],
}

impl Default for WeightsView {
    fn default() -> Self {
        WeightsView {
            open: false,
            show_change: false,
            serial: None,
            pooled: ExpertParams { experts: 0, inputs: 0, outputs: 0, weight: Vec::new(), bias: Vec::new() },
            blended: Vec::new(),
            previous: Vec::new(),
            image: Arc::new(ColorImage::filled([1, 1], Color32::BLACK)),
            texture: None,
            last_update_s: f64::NEG_INFINITY,
            last_step: u64::MAX,
            scale: 0.0,
            caption: String::new(),
            legend: String::new(),
            lut: diverging_lut(),
        }
    }
}

impl WeightsView {
    /// Texture size: inputs across, hidden units down.
    pub fn image_size(&self) -> [usize; 2] {
        self.image.size
    }

    /// Averages the experts of `layer` over [`POOL`]² blocks and sizes every buffer.
    fn rebuild(&mut self, layer: &ExpertParams) {
        let (rows, cols) = (layer.outputs / POOL, layer.inputs / POOL);
        let mut weight = vec![0.0; layer.experts * rows * cols];
        for k in 0..layer.experts {
            let Some(w) = layer.expert_weight(k) else { continue };
            let out = &mut weight[k * rows * cols..(k + 1) * rows * cols];
            for r in 0..rows * POOL {
                for c in 0..cols * POOL {
                    out[(r / POOL) * cols + c / POOL] += w[r * layer.inputs + c];
                }
            }
            let n = (POOL * POOL) as f32;
            out.iter_mut().for_each(|v| *v /= n);
        }
        self.pooled = ExpertParams { experts: layer.experts, inputs: cols, outputs: rows, weight, bias: Vec::new() };
        self.blended = vec![0.0; rows * cols];
        self.previous = vec![0.0; rows * cols];
        self.image = Arc::new(ColorImage::filled([cols.max(1), rows.max(1)], Color32::BLACK));
        self.texture = None;
        self.caption =
            format!("first expert layer, blended: {} inputs across, {} units down", cols * POOL, rows * POOL);
        self.last_update_s = f64::NEG_INFINITY;
        self.last_step = u64::MAX;
    }

    /// Blends the averaged experts with `gating` and repaints the image.
    fn update(&mut self, gating: &[f32]) {
        std::mem::swap(&mut self.blended, &mut self.previous);
        if self.pooled.blend_weights_into(gating, &mut self.blended).is_err() {
            // A model whose gating does not fit its experts cannot be loaded; keep the old image.
            std::mem::swap(&mut self.blended, &mut self.previous);
            return;
        }
        let change = self.show_change;
        let value = |i: usize| if change { self.blended[i] - self.previous[i] } else { self.blended[i] };
        let n = self.blended.len().max(1);
        let rms = ((0..self.blended.len()).map(|i| value(i) * value(i)).sum::<f32>() / n as f32).sqrt();
        let scale = (rms * SATURATE_RMS).max(1e-9);
        let image = Arc::make_mut(&mut self.image);
        for (i, px) in image.pixels.iter_mut().enumerate() {
            let t = (value(i) / scale).clamp(-1.0, 1.0);
            *px = self.lut[((t + 1.0) * 127.5).round() as usize];
        }
        self.scale = scale;
        self.legend.clear();
        // Writing into the kept string reuses its capacity.
        let kind = if change { "change" } else { "weights" };
        let _ = write!(self.legend, "{kind} ±{scale:.3}");
        if let Some(t) = &mut self.texture {
            t.set(self.image.clone(), TextureOptions::NEAREST);
        }
    }
}

impl Panel for WeightsView {
    fn name(&self) -> &'static str {
        "weights"
    }

    /// Draws the window (top right of the scene) if open; updates the image
    /// at [`UPDATE_S`] intervals of wall time while the dog moves.
    fn ui(&mut self, ui: &mut Ui, ctx: &mut PanelContext<'_>) {
        let sim = &*ctx.sim;
        if !self.open {
            return;
        }
        if self.serial != Some(sim.model_serial()) {
            self.rebuild(sim.first_layer());
            self.serial = Some(sim.model_serial());
        }
        let now = ui.input(|i| i.time);
        if now - self.last_update_s >= UPDATE_S && sim.steps() != self.last_step {
            self.update(sim.watched().gating_weights());
            self.last_update_s = now;
            self.last_step = sim.steps();
        }
        let image = &self.image;
        let texture = self
            .texture
            .get_or_insert_with(|| ui.ctx().load_texture("network-weights", image.clone(), TextureOptions::NEAREST))
            .id();
        let mut open = self.open;
        let [w, h] = self.image_size();
        let Self { show_change, caption, legend, .. } = self;
        let display = egui::vec2(w as f32, h as f32) * (220.0 / w.max(1) as f32);
        egui::Window::new("Network weights")
            .open(&mut open)
            .default_width(display.x)
            .anchor(egui::Align2::RIGHT_TOP, [-8.0, 8.0])
            .resizable(false)
            .collapsible(true)
            .show(ui.ctx(), |ui| {
                let (rect, _) = ui.allocate_exact_size(display, egui::Sense::hover());
                ui.painter().image(
                    texture,
                    rect,
                    egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0)),
                    Color32::WHITE,
                );
                ui.set_max_width(display.x);
                ui.add(egui::Label::new(RichText::new(caption.as_str()).small()).wrap());
                ui.horizontal(|ui| {
                    ui.label(RichText::new(legend.as_str()).small().color(Color32::from_rgb(120, 160, 255)));
                    ui.checkbox(show_change, "change").on_hover_text("the change since the last update (0.1 s)");
                });
            });
        self.open = open;
    }
}

/// A blue–white–red colour map over [−1, 1] (Moreland's "cool to warm"
/// end points), 256 entries.
fn diverging_lut() -> [Color32; 256] {
    let (blue, mid, red) = ([59.0, 76.0, 192.0], [221.0, 221.0, 221.0], [180.0, 4.0, 38.0]);
    std::array::from_fn(|i| {
        let t = i as f32 / 255.0 * 2.0 - 1.0;
        let (end, a): ([f32; 3], f32) = if t < 0.0 { (blue, -t) } else { (red, t) };
        let c = |j: usize| (mid[j] + (end[j] - mid[j]) * a).round() as u8;
        Color32::from_rgb(c(0), c(1), c(2))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layer() -> ExpertParams {
        // 2 experts of 4 units × 6 inputs: expert 0 all +1, expert 1 all −1
        // but for one block of +3 (units 0–1, inputs 2–3).
        let mut weight = vec![1.0; 24];
        weight.extend((0..24).map(|i| if i / 6 < 2 && (2..4).contains(&(i % 6)) { 3.0 } else { -1.0 }));
        ExpertParams { experts: 2, inputs: 6, outputs: 4, weight, bias: vec![0.0; 8] }
    }

    #[test]
    fn the_image_shows_the_blended_experts_averaged_in_blocks() {
        let mut view = WeightsView::default();
        view.rebuild(&layer());
        assert_eq!(view.image_size(), [3, 2], "6 inputs across, 4 units down, halved");
        view.update(&[1.0, 0.0]);
        assert!(view.blended.iter().all(|&v| v == 1.0), "{:?}", view.blended);
        view.update(&[0.25, 0.75]);
        // Block (0, 1): 0.25·1 + 0.75·3 = 2.5; elsewhere 0.25 − 0.75 = −0.5.
        assert_eq!(view.blended, vec![-0.5, 2.5, -0.5, -0.5, -0.5, -0.5]);
        let px = &view.image.pixels;
        let (hot, cold) = (px[1], px[0]);
        assert!(hot.r() > 150 && hot.b() < 80, "positive is red: {hot:?}");
        assert!(cold.b() > cold.r(), "negative is blue: {cold:?}");
        assert!(px.iter().enumerate().all(|(i, &p)| i == 1 || p == cold));
        // The change view: the step from all +1 to the new blend.
        view.show_change = true;
        view.update(&[1.0, 0.0]);
        assert_eq!(view.previous[1], 2.5);
        let px = &view.image.pixels;
        assert!(px[1].b() > px[1].r() && px[0].r() > px[0].b(), "+2.5 → 1 is a fall (blue), −0.5 → 1 a rise (red)");
    }

    #[test]
    fn zero_is_neutral_and_the_map_is_symmetric() {
        let lut = diverging_lut();
        let mid = lut[128];
        assert!(mid.r().abs_diff(mid.g()) < 4 && mid.g().abs_diff(mid.b()) < 4, "0 is grey: {mid:?}");
        assert_eq!(lut[255], Color32::from_rgb(180, 4, 38));
        assert_eq!(lut[0], Color32::from_rgb(59, 76, 192));
    }

    #[test]
    fn updates_reuse_their_buffers() {
        let mut view = WeightsView::default();
        view.rebuild(&layer());
        let (a, b, img) = (view.blended.as_ptr(), view.previous.as_ptr(), view.image.pixels.as_ptr());
        for g in [[1.0, 0.0], [0.0, 1.0], [0.5, 0.5]] {
            view.update(&g);
        }
        let ptrs = [view.blended.as_ptr(), view.previous.as_ptr()];
        assert!(ptrs.contains(&a) && ptrs.contains(&b), "the two blend buffers are swapped, not remade");
        assert_eq!(view.image.pixels.as_ptr(), img, "the image is refilled in place");
    }
}
