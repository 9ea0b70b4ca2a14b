//! What the app tells about itself: the run's summary (`--exit-after-s`,
//! `window.mannSummary()`), the page's status (`window.mannStatus()`) and
//! the network bench (`window.mannBench()`).

use super::{App, Instant};
use crate::sim;

impl App {
    /// What a sceptic needs to judge a run (`--exit-after-s`): frames,
    /// real-time factor, where the time went, the crowd's levels of detail.
    pub fn summary(&self) -> serde_json::Value {
        let app = self;
        let s = &app.stats;
        let frames = s.frames.max(1) as f64;
        let fps = frames / s.frame_s_sum.max(1e-9);
        // The phase sums leave out the first frame (start-up).
        let timed = s.frames.saturating_sub(1).max(1) as f64;
        serde_json::json!({
            "simulated_s": app.sim.time_s(),
            "wall_s": s.wall_s,
            "frames": s.frames,
            "fps": fps,
            "mean_frame_ms": s.frame_s_sum * 1e3 / frames,
            "sim_steps": s.steps,
            "sim_steps_per_s": s.steps as f64 / s.wall_s.max(1e-9),
            "real_time_factor": app.sim.real_time_factor(),
            "dropped_s": app.sim.dropped_s(),
            "network_ms_per_step": s.network_ms_sum / s.steps.max(1) as f64,
            "kernel": mann_core::Kernel::detect().name(),
            "dogs": app.sim.crowd_len(),
            // The crowd's animation budget in the last frame: levels of detail.
            "crowd_budget_ms": app.sim.crowd_report().budget_ms,
            "crowd_threads": app.sim.crowd_settings().threads,
            "crowd_budget_used_ms": app.sim.crowd_report().budget_used_ms,
            "crowd_stepped": app.sim.crowd_report().stepped,
            "crowd_dogs_per_interval": app.sim.crowd_report().per_interval,
            "crowd_behaviour": behaviour_name(app.sim.crowd_settings().behaviour),
            "crowd_ms_per_step": s.crowd_ms_sum / s.steps.max(1) as f64,
            "crowd_network_ms_per_step": s.crowd_network_ms_sum / s.steps.max(1) as f64,
            // "dog N" as the Crowd panel and --select name them; null: the user's dog.
            "selected": match app.sim.selection() {
                sim::Selection::User => serde_json::Value::Null,
                sim::Selection::Crowd(i) => (i + 1).into(),
            },
            "mean_sim_ms": s.sim_s_sum * 1e3 / timed,
            "mean_present_ms": s.present_s_sum * 1e3 / timed,
            "mean_ui_ms": s.ui_s_sum * 1e3 / timed,
            "mean_draw_ms": s.draw_s_sum * 1e3 / timed,
            "adapter": app.panels.network.adapter,
            "views": app.panels.shown_views(),
            "camera": app.camera.preset().name(),
            "camera_pitch_rad": app.camera.camera.pitch_rad,
            "terrain": app.panels.terrain.current.label(),
            "render_settings": format!("{:?}", app.panels.view.render),
            // The last frame's dogs by level of detail and their triangles.
            // What the web page's `window.mannStatus()` says (the browser test reads it).
            "status": app.status(),
            "last_frame": app.gfx.as_ref().map(|g| {
                let f = g.frame_stats();
                serde_json::json!({"drawn": f.drawn, "reduced": f.lod - f.coarse, "coarse": f.coarse, "triangles": f.triangles, "shadow_casters": f.shadow_casters})
            }),
        })
    }

    /// Microseconds per step of the user's dog's network alone, the median
    /// of ten rounds of `steps / 10` steps on this thread (the page's `window.mannBench(steps)`,
    /// beside `mann bench --threads 1` natively). Zero inputs: the work of a
    /// step does not depend on its values.
    // The page's hook (`window.mannBench`); natively `mann bench` times this, and the tests call it.
    #[cfg_attr(not(target_family = "wasm"), allow(dead_code))]
    pub fn bench_network(&self, steps: u32) -> f64 {
        let model = self.sim.character().model();
        let c = model.config();
        let (input, mut output, mut gating) =
            (vec![0.0; model.row_inputs()], vec![0.0; c.outputs], vec![0.0; c.experts]);
        let mut scratch = model.scratch();
        let mut step = || model.evaluate(&input, &mut output, &mut gating, &mut scratch).is_ok();
        for _ in 0..(steps / 10).max(5) {
            step();
        }
        // The median of ten rounds: a page shares its cores with the
        // browser's GPU process, whose bursts would skew a single mean.
        let round = (steps / 10).max(1);
        let mut rounds: Vec<f64> = (0..10)
            .map(|_| {
                let started = Instant::now();
                let ok = (0..round).filter(|_| step()).count();
                started.elapsed().as_secs_f64() * 1e6 / ok.max(1) as f64
            })
            .collect();
        rounds.sort_by(f64::total_cmp);
        (rounds[4] + rounds[5]) / 2.0
    }

    /// The page's status for scripts and the browser test (`window.mannStatus()`):
    /// the user's dog, the clock and the frame, and where the action
    /// buttons are (CSS pixels), so a test can click them.
    pub fn status(&self) -> serde_json::Value {
        let dog = self.sim.character();
        let root = dog.root_position();
        let s = &self.stats;
        let buttons: serde_json::Map<String, serde_json::Value> = motion::Action::ALL
            .iter()
            .zip(&self.panels.actions.buttons)
            .filter(|(_, r)| r.is_positive())
            .map(|(a, r)| (a.name().to_string(), serde_json::json!([r.center().x, r.center().y])))
            .chain(
                ["download_bvh", "download_gltf"].into_iter().zip(self.panels.files.download_buttons).filter_map(
                    |(name, r)| r.map(|r| (name.to_string(), serde_json::json!([r.center().x, r.center().y]))),
                ),
            )
            .collect();
        serde_json::json!({
            "ready": self.gfx.is_some(),
            "frames": s.frames,
            "fps": s.frames.saturating_sub(1) as f64 / s.frame_s_sum.max(1e-9),
            "simulated_s": self.sim.time_s(),
            "wall_s": s.wall_s,
            "real_time_factor": self.sim.real_time_factor(),
            "dropped_s": self.sim.dropped_s(),
            "sim_steps": s.steps,
            "network_us_per_step": s.network_ms_sum * 1e3 / s.steps.max(1) as f64,
            "kernel": mann_core::Kernel::detect().name(),
            "adapter": self.panels.network.adapter,
            "root": [root.x, root.y, root.z],
            "speed_mps": dog.speed_mps(),
            "actions": motion::Action::ALL
                .iter()
                .zip(dog.action_weights().0)
                .map(|(a, w)| (a.name().to_string(), serde_json::json!(w)))
                .collect::<serde_json::Map<_, _>>(),
            "experts": dog.gating_weights(),
            "dogs": self.sim.crowd_len(),
            "buttons": buttons,
            // What came of the last file dropped (or opened): [ok, text].
            "files": self.panels.files.status.as_ref().map(|s| serde_json::json!([s.kind == crate::panels::StatusKind::Ok, s.text])),
            "experts_plot": rect_json(self.panels.experts.plot_rect.unwrap_or(egui::Rect::NOTHING)),
            "viewport": rect_json(self.panels.viewport.rect),
        })
    }
}

/// [min x, min y, max x, max y] (CSS pixels on the page), or null before it is drawn.
fn rect_json(r: egui::Rect) -> serde_json::Value {
    if r.is_positive() { serde_json::json!([r.min.x, r.min.y, r.max.x, r.max.y]) } else { serde_json::Value::Null }
}

fn behaviour_name(b: controller::Behaviour) -> &'static str {
    match b {
        controller::Behaviour::Follow => "follow",
        controller::Behaviour::Wander => "wander",
    }
}
