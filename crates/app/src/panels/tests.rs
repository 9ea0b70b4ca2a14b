//! The panels driven through egui passes without a window.

use std::path::Path;

use egui::{Event, PointerButton, Pos2, RawInput, Rect, vec2};

use super::files::StatusKind;
use super::*;
use crate::camera_rig::CameraPreset;
use crate::sim::load_model;

fn sim() -> Option<Sim> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/models/dog.safetensors");
    if !path.exists() {
        assert!(std::env::var_os("CI").is_none(), "CI must have {}", path.display());
        eprintln!("skipped: no built-in model at {}", path.display());
        return None;
    }
    let sim = Sim::new(load_model(&path).expect("the built-in model loads"), None).unwrap();
    Some(sim)
}

/// One UI pass of a 1280×720 window with `events`.
fn pass(
    ctx: &egui::Context,
    panels: &mut Panels,
    sim: &mut Sim,
    camera: &mut CameraRig,
    events: Vec<Event>,
) -> Requests {
    let input = RawInput {
        screen_rect: Some(Rect::from_min_size(Pos2::ZERO, vec2(1280.0, 720.0))),
        events,
        ..RawInput::default()
    };
    let mut requests = Requests::default();
    let mut output = ctx.run_ui(input, |ui| requests = panels.ui(ui, sim, camera));
    // Nothing is drawn: the font texture is dropped on purpose.
    output.textures_delta.clear();
    requests
}

#[test]
fn a_heightmap_shown_as_current_fills_the_files_fields() {
    let mut panels = Panels::new("model".into(), "character".into());
    panels.set_terrain(TerrainChoice::BuiltIn(::terrain::BuiltIn::Steps));
    let h = &panels.heightmap;
    assert_eq!((h.png_path.as_str(), h.extent_m, h.height_m), ("", 40.0, 2.0));
    let png = TerrainChoice::Png { path: "maps/alps.png".into(), extent_m: 120.0, height_m: 9.5 };
    panels.set_terrain(png.clone());
    let h = &panels.heightmap;
    assert_eq!((h.png_path.as_str(), h.extent_m, h.height_m), ("maps/alps.png", 120.0, 9.5));
    assert_eq!(panels.terrain.current, png);
}

#[test]
fn status_lines_say_ok_in_green_and_errors_in_red() {
    let ok = StatusLine::ok("saved");
    let err = StatusLine::error("no such folder");
    assert_eq!((ok.kind, err.kind), (StatusKind::Ok, StatusKind::Error));
    assert!(ok.color().g() > ok.color().r());
    assert!(err.color().r() > err.color().g());
}

/// A tiny untrained PFNN of the dog's schema (phase increment about
/// 0.03 cycles a frame), loaded from a file as `--model` and the Files panel do.
fn pfnn_model() -> crate::sim::LoadedModel {
    use mann_core::{MannConfig, MannParameters, Precision};
    let mut p = MannParameters::random(MannConfig::paper_pfnn(16), 5);
    let last = p.y_mean.len() - 1;
    (p.y_mean[last], p.y_std[last]) = (0.03, 0.003);
    let path = std::env::temp_dir().join(format!("mann-demo-pfnn-{}.safetensors", std::process::id()));
    mann_core::io::save_safetensors(&p, &path, Precision::F32).unwrap();
    let model = load_model(&path).expect("a PFNN model loads");
    std::fs::remove_file(&path).ok();
    model
}

#[test]
fn a_pfnn_shows_its_phase_and_control_points_where_a_mann_shows_its_experts() {
    let mut sim = Sim::new(pfnn_model(), None).unwrap();
    assert!(sim.history().pfnn && sim.history().experts == 4);
    assert_eq!(sim.model_info().kind, mann_core::ModelKind::Pfnn);
    for _ in 0..30 {
        sim.step();
    }
    let newest = sim.history().phase(sim.history().len() - 1);
    assert_eq!(newest, sim.character().phase(), "the history keeps the dog's phase");
    let ctx = egui::Context::default();
    let mut panels = Panels::new("model".into(), "character".into());
    let mut camera = CameraRig::new(renderer::OrbitCamera::default());
    pass(&ctx, &mut panels, &mut sim, &mut camera, Vec::new());
    assert_eq!(panels.experts.lines.len(), 4, "the 4 control points");
    assert!(panels.experts.lines.iter().all(|line| line.len() == 30));
    let phase: Vec<f64> = panels.experts.phase.iter().map(|p| p.y).collect();
    assert_eq!(phase.len(), 30);
    assert!(phase.iter().all(|p| (0.0..1.0).contains(p)), "{phase:?}");
    assert!(phase.windows(2).any(|w| w[0] != w[1]), "the phase moves: {phase:?}");

    // Back to a MANN (the Files panel's load): no phase line any more.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/models/dog.safetensors");
    if !path.exists() {
        eprintln!("skipped the switch to a MANN: no built-in model at {}", path.display());
        return;
    }
    sim.replace_model(load_model(&path).unwrap()).unwrap();
    assert!(!sim.history().pfnn && sim.character().phase().is_none());
    for _ in 0..5 {
        sim.step();
    }
    pass(&ctx, &mut panels, &mut sim, &mut camera, Vec::new());
    assert!(panels.experts.phase.is_empty());
    // And a PFNN again, loaded over a MANN.
    sim.replace_model(pfnn_model()).unwrap();
    sim.step();
    pass(&ctx, &mut panels, &mut sim, &mut camera, Vec::new());
    assert_eq!(panels.experts.phase.len(), 1);
}

#[test]
fn panels_plot_every_expert_leave_the_viewport_and_drag_orbits_the_camera() {
    let Some(mut sim) = sim() else { return };
    for _ in 0..30 {
        sim.step();
    }
    let ctx = egui::Context::default();
    let mut panels = Panels::new("model".into(), "character".into());
    let mut camera = CameraRig::new(renderer::OrbitCamera::default());
    camera.select(CameraPreset::Side);
    let requests = pass(&ctx, &mut panels, &mut sim, &mut camera, Vec::new());
    assert_eq!(requests, Requests::default(), "nothing was clicked");
    assert_eq!(panels.experts.lines.len(), sim.history().experts);
    assert!(panels.experts.lines.iter().all(|line| line.len() == sim.history().len() && line.len() == 30));
    let viewport = panels.viewport.rect;
    assert!(viewport.min.x > 200.0 && viewport.max.x == 1280.0, "left panel: {viewport:?}");
    assert!(viewport.min.y == 0.0 && viewport.max.y < 600.0, "bottom panel: {viewport:?}");

    let yaw = camera.camera.yaw_rad;
    let from = viewport.center();
    let to = from + vec2(60.0, 0.0);
    let press = |pressed, pos| Event::PointerButton {
        pos,
        button: PointerButton::Primary,
        pressed,
        modifiers: egui::Modifiers::NONE,
    };
    pass(&ctx, &mut panels, &mut sim, &mut camera, vec![Event::PointerMoved(from), press(true, from)]);
    pass(&ctx, &mut panels, &mut sim, &mut camera, vec![Event::PointerMoved(to)]);
    let released = pass(&ctx, &mut panels, &mut sim, &mut camera, vec![press(false, to)]);
    assert!(camera.camera.yaw_rad < yaw - 0.2, "dragging right orbits left: yaw {yaw} → {}", camera.camera.yaw_rad);
    assert_eq!(camera.preset(), CameraPreset::Free, "a drag in a preset is a free orbit");
    assert_eq!(released.pick, None, "a drag picks no dog");
    // A click without moving asks the app to pick the dog under it.
    let at = from + vec2(-30.0, 20.0);
    pass(&ctx, &mut panels, &mut sim, &mut camera, vec![Event::PointerMoved(at), press(true, at)]);
    let clicked = pass(&ctx, &mut panels, &mut sim, &mut camera, vec![press(false, at)]);
    assert_eq!(clicked.pick, Some(at));
}

#[test]
fn the_crowd_panel_sizes_the_crowd_and_lists_its_dogs_to_select() {
    let Some(mut sim) = sim() else { return };
    sim.set_crowd_size(3).unwrap();
    let ctx = egui::Context::default();
    let mut panels = Panels::new("model".into(), "character".into());
    let mut camera = CameraRig::new(renderer::OrbitCamera::default());
    assert_eq!(pass(&ctx, &mut panels, &mut sim, &mut camera, Vec::new()), Requests::default());
    assert_eq!(panels.crowd.names, ["dog 1", "dog 2", "dog 3"], "one label per dog, made once");
    // Click the list's third row (dog 2): find it by its label in the laid-out shapes.
    let row = find_text(&ctx, &mut panels, &mut sim, &mut camera, "dog 2").expect("dog 2 is listed");
    let press = |pressed| Event::PointerButton {
        pos: row,
        button: PointerButton::Primary,
        pressed,
        modifiers: egui::Modifiers::NONE,
    };
    pass(&ctx, &mut panels, &mut sim, &mut camera, vec![Event::PointerMoved(row), press(true)]);
    let requests = pass(&ctx, &mut panels, &mut sim, &mut camera, vec![press(false)]);
    assert_eq!(requests.select, Some(Selection::Crowd(1)));
    sim.select(Selection::Crowd(1));
    let back = find_text(&ctx, &mut panels, &mut sim, &mut camera, "your dog").expect("a way back");
    assert!(find_text(&ctx, &mut panels, &mut sim, &mut camera, "dog 2").is_some());
    let press = |pressed| Event::PointerButton {
        pos: back,
        button: PointerButton::Primary,
        pressed,
        modifiers: egui::Modifiers::NONE,
    };
    pass(&ctx, &mut panels, &mut sim, &mut camera, vec![Event::PointerMoved(back), press(true)]);
    let requests = pass(&ctx, &mut panels, &mut sim, &mut camera, vec![press(false)]);
    assert_eq!(requests.select, Some(Selection::User), "the button goes back to the user's dog");
}

/// The centre of the first text shape that reads exactly `text`, after a pass.
fn find_text(
    ctx: &egui::Context,
    panels: &mut Panels,
    sim: &mut Sim,
    camera: &mut CameraRig,
    text: &str,
) -> Option<Pos2> {
    let input =
        RawInput { screen_rect: Some(Rect::from_min_size(Pos2::ZERO, vec2(1280.0, 720.0))), ..RawInput::default() };
    let mut output = ctx.run_ui(input, |ui| {
        panels.ui(ui, sim, camera);
    });
    output.textures_delta.clear();
    output.shapes.iter().find_map(|clipped| match &clipped.shape {
        egui::Shape::Text(t) if t.galley.text() == text => Some(t.visual_bounding_rect().center()),
        _ => None,
    })
}

#[test]
fn between_panel_redraws_little_is_left_to_draw_over_the_viewport() {
    let Some(mut sim) = sim() else { return };
    for _ in 0..120 {
        sim.step();
    }
    let ctx = egui::Context::default();
    let mut panels = Panels::new("model".into(), "character".into());
    let mut camera = CameraRig::new(renderer::OrbitCamera::default());
    pass(&ctx, &mut panels, &mut sim, &mut camera, Vec::new());
    let input =
        RawInput { screen_rect: Some(Rect::from_min_size(Pos2::ZERO, vec2(1280.0, 720.0))), ..RawInput::default() };
    let output = ctx.run_ui(input, |ui| {
        panels.ui(ui, &mut sim, &mut camera);
    });
    let viewport = panels.viewport.rect;
    let jobs = ctx.tessellate(output.shapes, 1.0);
    let vertices = |over: bool| -> usize {
        jobs.iter()
            .filter(|j| crate::gfx::over_viewport(j.clip_rect, viewport) == over)
            .map(|j| match &j.primitive {
                egui::epaint::Primitive::Mesh(m) => m.vertices.len(),
                egui::epaint::Primitive::Callback(_) => 0,
            })
            .sum()
    };
    let (beside, over) = (vertices(false), vertices(true));
    // The panels (text, plot lines, footfall bars) are what the cache
    // saves; over the viewport there is only its hint line.
    assert!(beside > 5000, "panel vertices: {beside}");
    assert!(over > 0 && over * 10 < beside, "over the viewport {over}, beside it {beside}");
}

#[test]
fn the_weights_view_blends_the_loaded_model_and_the_panels_list_their_views() {
    let Some(mut sim) = sim() else { return };
    for _ in 0..10 {
        sim.step();
    }
    let ctx = egui::Context::default();
    let mut panels = Panels::new("model".into(), "character".into());
    let mut camera = CameraRig::new(renderer::OrbitCamera::default());
    pass(&ctx, &mut panels, &mut sim, &mut camera, Vec::new());
    assert_eq!(panels.weights.image_size(), [1, 1], "closed: nothing is built");
    assert!(!panels.shown_views().contains(&"weights"));
    panels.weights.open = true;
    pass(&ctx, &mut panels, &mut sim, &mut camera, Vec::new());
    let c = sim.model_info().clone();
    assert_eq!(panels.weights.image_size(), [c.inputs / 2, c.hidden / 2], "inputs across, hidden units down");
    assert_eq!(
        panels.shown_views(),
        ["actions", "crowd", "view", "camera", "network", "files", "experts", "footfall", "weights"]
    );
}
