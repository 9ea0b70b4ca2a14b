//! The simulation's tests: fixed steps, budgets, model loads, the crowd and the rings.

use glam::Mat4;
use terrain::BuiltIn;

use super::step::MAX_STEPS_PER_FRAME;
use super::*;

fn built_in() -> Option<LoadedModel> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/models/dog.safetensors");
    if !path.exists() {
        assert!(std::env::var_os("CI").is_none(), "CI must have {}", path.display());
        eprintln!("skipped: no built-in model at {}", path.display());
        return None;
    }
    Some(load_model(&path).expect("the built-in model loads"))
}

#[test]
fn steps_are_fixed_60_hz_whatever_the_frame_rate() {
    let Some(model) = built_in() else { return };
    let mut sim = Sim::new(model, None).unwrap();
    // Step counts, not the machine's speed (see the budget test).
    sim.step_budget_s = f64::INFINITY;
    // 100 ms of wall time is 6 steps; the 4 ms left carry over.
    assert_eq!(sim.advance(0.104), 6);
    assert_eq!(sim.advance(0.0134), 1);
    assert_eq!(sim.steps, 7);
    assert!((sim.time_s - 7.0 * STEP_S).abs() < 1e-9);
    // A frame owing a quarter second (4 fps) catches up completely.
    assert_eq!(MAX_STEPS_PER_FRAME, 15);
    let before = sim.time_s;
    assert_eq!(sim.advance(0.25), 15);
    assert!((sim.time_s - before - 0.25).abs() < 1e-9);
    assert_eq!(sim.dropped_s, 0.0);
    // A longer stall runs 15 steps and drops the rest, visibly.
    assert_eq!(sim.advance(1.0), MAX_STEPS_PER_FRAME);
    assert!(sim.dropped_s > 0.74 && sim.dropped_s < 0.77, "{}", sim.dropped_s);
    assert_eq!(sim.advance(0.001), 0);
    sim.paused = true;
    assert_eq!(sim.advance(0.5), 0);
    sim.paused = false;
    sim.slow_motion = true;
    assert_eq!(sim.advance(0.2), 3, "a quarter of 0.2 s is 3 steps");
    assert_eq!(sim.history.len(), sim.steps as usize);
    assert_eq!(sim.footfalls.len(), sim.steps as usize);
    assert_eq!(sim.recorder.frames(), sim.steps as usize);
    sim.reset();
    assert_eq!((sim.time_s, sim.history.len(), sim.recorder.frames()), (0.0, 0, 0));
    assert_eq!(sim.footfalls.len(), 0);
}

#[test]
fn a_frame_stops_stepping_when_its_wall_time_budget_is_spent() {
    let Some(model) = built_in() else { return };
    let mut sim = Sim::new(model, None).unwrap();
    sim.step_budget_s = 0.0;
    // The first step always runs; then the (empty) budget is spent.
    assert_eq!(sim.advance(0.25), 1);
    assert!((sim.dropped_s - (0.25 - STEP_S)).abs() < 1e-9, "{}", sim.dropped_s);
    assert!(sim.real_time_factor() < 0.1, "the loss is visible");
}

#[test]
fn a_bad_model_is_an_error_naming_the_file_and_the_dog_keeps_running() {
    let Some(model) = built_in() else { return };
    let mut sim = Sim::new(model, None).unwrap();
    sim.advance(0.5);
    let before = (sim.time_s, sim.character.root_position(), sim.model_info.name.clone());
    let bad = std::env::temp_dir().join(format!("mann-demo-bad-{}.safetensors", std::process::id()));
    std::fs::write(&bad, b"not a model").unwrap();
    for path in [bad.clone(), PathBuf::from("/no/such/model.safetensors")] {
        let err = load_model(&path).and_then(|m| sim.replace_model(m)).unwrap_err();
        assert!(format!("{err:#}").contains(&path.display().to_string()), "{err:#}");
    }
    std::fs::remove_file(&bad).ok();
    assert_eq!((sim.time_s, sim.character.root_position(), sim.model_info.name.clone()), before);
    assert_eq!(sim.advance(STEP_S * 1.5), 1, "still steps after the failed loads");
}

#[test]
fn a_selected_crowd_dog_feeds_the_views_while_the_keys_steer_the_users_dog() {
    let Some(model) = built_in() else { return };
    let mut sim = Sim::new(model, None).unwrap();
    sim.set_crowd_size(3).unwrap();
    assert_eq!(sim.crowd.len(), 3);
    for _ in 0..20 {
        sim.step();
    }
    assert!(sim.select(Selection::Crowd(1)));
    assert!(std::ptr::eq(sim.watched(), &sim.crowd.dogs()[1]));
    assert_eq!((sim.history.len(), sim.footfalls.len()), (0, 0), "the plots start over for the new dog");
    let start = sim.character.root_position();
    sim.keyboard.set(controller::Key::W, true);
    for _ in 0..60 {
        sim.step();
    }
    assert!(sim.character.root_position().distance(start) > 0.3, "W still moves the user's dog");
    assert_eq!(sim.history.len(), 60);
    let (_, newest) = sim.history.get(59);
    assert_eq!(newest, sim.crowd.dogs()[1].gating_weights(), "the plot shows dog 1's experts");
    assert_ne!(newest, sim.character.gating_weights(), "not the user's dog's blend");
    // Shrinking the crowd under the selected dog hands the views back.
    sim.set_crowd_size(1).unwrap();
    assert_eq!(sim.selection(), Selection::User);
    assert!(!sim.select(Selection::Crowd(4)), "no dog 4: the user's dog stays shown");
    assert!(sim.set_crowd_size(MAX_CROWD + 1).is_err());
    assert_eq!(sim.crowd.len(), 1, "a refused size keeps the crowd");
}

#[test]
fn a_loaded_model_and_terrain_apply_to_every_dog() {
    let Some(model) = built_in() else { return };
    let mut sim = Sim::new(model, None).unwrap();
    sim.set_crowd_size(4).unwrap();
    let hills = load_terrain(&TerrainChoice::BuiltIn(BuiltIn::Hills)).unwrap();
    sim.set_terrain(hills.clone());
    assert!(Arc::ptr_eq(sim.crowd.terrain().unwrap(), hills.as_ref().unwrap()));
    let old = sim.character.model().clone();
    assert!(Arc::ptr_eq(sim.crowd.model(), &old), "one network for all dogs");
    let bad = PathBuf::from("/no/such/model.safetensors");
    assert!(load_model(&bad).and_then(|m| sim.replace_model(m)).is_err());
    assert!(Arc::ptr_eq(sim.crowd.model(), &old) && Arc::ptr_eq(sim.character.model(), &old), "kept for all");
    sim.replace_model(built_in().unwrap()).unwrap();
    let new = sim.character.model().clone();
    assert!(!Arc::ptr_eq(&new, &old));
    assert!(Arc::ptr_eq(sim.crowd.model(), &new));
    assert!(sim.crowd.dogs().iter().all(|d| Arc::ptr_eq(d.model(), &new)), "every dog runs the new network");
    assert_eq!(sim.crowd.len(), 4);
    for _ in 0..5 {
        sim.step();
    }
    assert_eq!(sim.crowd_report.rejected, 0);
}

#[test]
fn terrain_choices_come_from_names_or_pngs_with_their_sizes() {
    assert_eq!(TerrainChoice::from_args("hills", None, None).unwrap(), TerrainChoice::BuiltIn(BuiltIn::Hills));
    let png = TerrainChoice::from_args("a/b.png", Some(40.0), Some(2.0)).unwrap();
    assert_eq!(png, TerrainChoice::Png { path: "a/b.png".into(), extent_m: 40.0, height_m: 2.0 });
    assert_eq!(png.label(), "b.png");
    let err = TerrainChoice::from_args("b.png", Some(40.0), None).unwrap_err().to_string();
    assert!(err.contains("--terrain-height-m"), "{err}");
    assert!(TerrainChoice::from_args("steps", Some(1.0), None).is_err());
    assert!(load_terrain(&TerrainChoice::default()).unwrap().is_none(), "flat is the plain ground");
    let steps = load_terrain(&TerrainChoice::BuiltIn(BuiltIn::Steps)).unwrap().unwrap();
    assert!(steps.height_range_m().1 > 0.5);
}

#[test]
fn bad_heightmaps_are_errors_naming_the_file() {
    let dir = std::env::temp_dir().join(format!("mann-demo-terrain-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let not_png = dir.join("not.png");
    std::fs::write(&not_png, b"not a png").unwrap();
    let rgb = dir.join("rgb.png");
    image::RgbImage::new(4, 4).save(&rgb).unwrap();
    for (path, extent_m, height_m, what) in [
        (not_png.clone(), 10.0, 1.0, "not a readable PNG"),
        (rgb.clone(), 10.0, 1.0, "16-bit grayscale"),
        (dir.join("missing.png"), 10.0, 1.0, "missing.png"),
        (rgb.clone(), -1.0, 1.0, "extent"),
        (rgb.clone(), 10.0, 0.0, "height"),
    ] {
        let err = load_terrain(&TerrainChoice::Png { path: path.clone(), extent_m, height_m }).unwrap_err();
        let text = format!("{err:#}");
        assert!(text.contains(&path.display().to_string()) && text.contains(what), "{text}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_terrain_stays_when_another_model_is_loaded() {
    let Some(model) = built_in() else { return };
    let mut sim = Sim::new(model, None).unwrap();
    let hills = load_terrain(&TerrainChoice::BuiltIn(BuiltIn::Hills)).unwrap();
    sim.set_terrain(hills.clone());
    sim.replace_model(built_in().unwrap()).unwrap();
    assert!(Arc::ptr_eq(sim.terrain().unwrap(), hills.as_ref().unwrap()));
}

#[test]
fn the_ground_under_the_paws_is_their_height_above_standing() {
    let standing: Vec<Mat4> = (0..4).map(|k| Mat4::from_translation(glam::Vec3::new(k as f32, 0.03, 0.0))).collect();
    let paws = [Some(0), Some(1), Some(2), Some(3)];
    let at = |ys: [f32; 4]| -> Vec<glam::Vec3> { ys.iter().map(|y| glam::Vec3::new(0.0, *y, 0.0)).collect() };
    let flat = at([0.03; 4]);
    assert_eq!(ground_under_paws(&flat, &standing, &paws, [true; 4], 9.0), 0.0);
    // On a slope: the front paws 0.2 m higher than the hind paws, a hind paw in the air.
    let slope = at([1.23, 1.23, 1.03, 1.5]);
    let g = ground_under_paws(&slope, &standing, &paws, [true, true, true, false], 0.0);
    assert!((g - (1.2 + 1.2 + 1.0) / 3.0).abs() < 1e-5, "{g}");
    assert_eq!(ground_under_paws(&slope, &standing, &paws, [false; 4], 0.7), 0.7, "in the air: as before");
    assert_eq!(ground_under_paws(&slope, &standing, &[None; 4], [true; 4], 0.7), 0.7);
}

#[test]
fn the_ui_holds_actions_and_gaits_over_the_keys() {
    let Some(model) = built_in() else { return };
    let mut sim = Sim::new(model, None).unwrap();
    sim.ui.action = Some(Action::Sit);
    sim.ui.gait = Some(Gait::Canter);
    sim.step();
    assert_eq!(sim.last_signal.action, Some(Action::Sit));
    assert_eq!(sim.last_signal.gait, Gait::Canter);
    sim.ui = UiRequests { action: Some(Action::Move), gait: None };
    sim.step();
    assert_eq!(sim.last_signal.move_dir, glam::Vec2::Y, "move walks forward like W");
    sim.keyboard.set(controller::Key::W, true);
    sim.ui.action = Some(Action::Idle);
    sim.step();
    assert_eq!(sim.last_signal.move_dir, glam::Vec2::ZERO, "idle stops like S");
}

#[test]
fn footfalls_keep_the_last_seconds_of_every_paws_contacts() {
    let Some(model) = built_in() else { return };
    let mut sim = Sim::new(model, None).unwrap();
    assert_eq!(sim.paws.iter().flatten().count(), 4, "the MANN skeleton has four paw sites");
    sim.keyboard.set(controller::Key::W, true);
    sim.keyboard.set(controller::Key::LeftCtrl, true);
    for _ in 0..(7.0 / STEP_S) as usize {
        sim.step();
    }
    let f = &sim.footfalls;
    assert_eq!(f.len(), (FOOTFALL_S / STEP_S).round() as usize, "the ring is full and wraps");
    assert!((f.get(f.len() - 1).0 - sim.time_s).abs() < 1e-9, "the newest sample is now");
    assert!((f.get(0).0 - (sim.time_s - FOOTFALL_S + STEP_S)).abs() < 1e-6, "the oldest is 5 s ago");
    assert!((1..f.len()).all(|i| f.get(i).0 > f.get(i - 1).0), "oldest first");
    // Trotting: every paw both plants and swings within 5 s, by either measure.
    for bit in 0..8 {
        let planted = (0..f.len()).filter(|&i| f.get(i).1 & (1 << bit) != 0).count();
        assert!(planted > 10 && planted < f.len() - 10, "bit {bit}: planted in {planted} of {} steps", f.len());
    }
}
