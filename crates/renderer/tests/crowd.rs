//! Many copies of the project dog in one draw per primitive: each dog is
//! drawn where its palette puts it, dogs outside the view are culled (and
//! change nothing), every dog inside the shadow region casts a shadow, and
//! instances beyond the capacity are dropped without a panic.

mod common;

use renderer::glam::{Mat4, Vec3};
use renderer::image::RgbaImage;
use renderer::{MAX_INSTANCES, Model, OrbitCamera, Snapshot};

/// A 3 × 3 grid of dogs 2 m apart on the ground around the origin, each
/// turned its own way.
fn grid() -> Vec<Mat4> {
    (0..9)
        .map(|k| {
            let (x, z) = ((k % 3) as f32 - 1.0, (k / 3) as f32 - 1.0);
            Mat4::from_translation(Vec3::new(x * 2.0, 0.0, z * 2.0)) * Mat4::from_rotation_y(k as f32 * 0.7)
        })
        .collect()
}

fn palettes(snap: &Snapshot, placements: &[Mat4]) -> Vec<Mat4> {
    let rest = snap.model.rest_world();
    let mut all = Vec::new();
    let mut one = Vec::new();
    for p in placements {
        snap.model.palette_from_world(&rest, *p, &mut one);
        all.extend_from_slice(&one);
    }
    all
}

/// Looking down at the grid from above, the sun on the right (from
/// behind the camera each dog would hide its own shadow).
fn overview() -> OrbitCamera {
    OrbitCamera {
        target: Vec3::new(0.0, 0.2, 0.0),
        yaw_rad: -0.7,
        pitch_rad: 0.85,
        distance_m: 8.5,
        ..Default::default()
    }
}

fn mask(a: &RgbaImage, b: &RgbaImage) -> Vec<bool> {
    a.pixels().zip(b.pixels()).map(|(p, q)| common::differs(p.0, q.0, 12)).collect()
}

fn snapshot() -> Snapshot {
    common::snapshot(Model::load(common::project_dog_path()).expect("load assets/dog.glb"))
}

/// The grid seen from the overview with no ground, and the frame without
/// dogs that masks are taken against.
struct Scene {
    camera: OrbitCamera,
    all: Vec<Mat4>,
    focus: (Vec3, f32),
    empty: RgbaImage,
}

/// Leaves `snap` drawing the model and no ground.
fn grid_without_ground(snap: &mut Snapshot) -> Scene {
    let camera = overview();
    let all = palettes(snap, &grid());
    let focus = (Vec3::ZERO, 1.0);
    snap.ground = false;
    snap.show_model = false;
    let empty = snap.render_instances(&[], &camera, focus, 0.0).expect("render");
    snap.show_model = true;
    Scene { camera, all, focus, empty }
}

/// (pixels where the silhouettes of `a` and `reference` differ, pixels
/// `reference` covers), each against the dogless `empty`.
fn silhouette_difference(a: &RgbaImage, reference: &RgbaImage, empty: &RgbaImage) -> (usize, usize) {
    let (a, b) = (mask(a, empty), mask(reference, empty));
    let covered = b.iter().filter(|m| **m).count();
    let differ = a.iter().zip(&b).filter(|(x, y)| x != y).count();
    (differ, covered)
}

#[test]
fn every_dog_of_a_crowd_is_drawn_where_its_palette_puts_it() {
    let mut snap = snapshot();
    let placements = grid();
    let Scene { camera, all, focus, empty } = grid_without_ground(&mut snap);
    let crowd = snap.render_instances(&all, &camera, focus, 0.0).expect("render");
    let stats = snap.renderer.stats();
    assert_eq!((stats.instances, stats.drawn, stats.clamped), (9, 9, 0), "{stats:?}");
    // One draw call per primitive and pass for the whole crowd.
    let primitives = snap.model.primitives.len() as u32;
    assert_eq!(stats.mesh_draw_calls, 2 * primitives, "{stats:?}");
    common::dump("crowd", "grid", &crowd);
    let crowd_mask = mask(&crowd, &empty);

    // Each dog alone, through the same palettes: the crowd is their union.
    let len = snap.renderer.palette_len(snap.model_id);
    let mut union = vec![false; crowd_mask.len()];
    for (k, p) in placements.iter().enumerate() {
        let alone = snap.render_instances(&all[k * len..(k + 1) * len], &camera, focus, 0.0).expect("render");
        let m = mask(&alone, &empty);
        let covered = m.iter().filter(|c| **c).count();
        assert!(covered > 150, "dog {k} covers only {covered} px");
        // Around the point its placement puts on the screen.
        let (cx, cy) = common::project(&camera, p.transform_point3(Vec3::new(0.0, 0.3, 0.0)));
        let (x0, y0, x1, y1) = common::bbox(&m);
        assert!(
            (x0 as f32 - 8.0..x1 as f32 + 8.0).contains(&cx) && (y0 as f32 - 8.0..y1 as f32 + 8.0).contains(&cy),
            "dog {k} drawn in ({x0}, {y0})–({x1}, {y1}), expected around ({cx:.0}, {cy:.0})"
        );
        assert!(x0 > 0 && y0 > 0 && x1 < common::W - 1 && y1 < common::H - 1, "dog {k} is cut by the frame");
        for (u, c) in union.iter_mut().zip(&m) {
            *u |= *c;
        }
    }
    let total = union.iter().filter(|u| **u).count();
    let agree = union.iter().zip(&crowd_mask).filter(|(u, c)| u == c).count();
    let disagree = crowd_mask.len() - agree;
    // Only where one dog's edge meets another's may the two differ.
    assert!(disagree * 100 < total * 2, "crowd vs union of single dogs: {disagree} of {total} px differ");
}

/// At z ≈ 2.4, looking along −z at the grid's rows z = −2 and 0.
fn towards_the_back_rows() -> OrbitCamera {
    OrbitCamera {
        target: Vec3::new(0.0, 0.3, -2.0),
        yaw_rad: 0.0,
        pitch_rad: 0.25,
        distance_m: 4.5,
        ..Default::default()
    }
}

#[test]
fn dogs_behind_the_camera_are_culled_and_change_nothing() {
    let mut snap = snapshot();
    // The dogs placed at z = 6 to 8 are behind the camera.
    let camera = towards_the_back_rows();
    let front: Vec<Mat4> = grid().into_iter().take(6).collect();
    let behind: Vec<Mat4> =
        (0..3).map(|k| Mat4::from_translation(Vec3::new(k as f32 * 2.0 - 2.0, 0.0, 6.0 + k as f32))).collect();
    let focus = (Vec3::new(0.0, 0.3, -2.0), 1.0);
    let only_front = snap.render_instances(&palettes(&snap, &front), &camera, focus, 0.0).expect("render");
    assert_eq!(snap.renderer.stats().drawn, 6);
    let mixed: Vec<Mat4> = behind[..2].iter().chain(&front).chain(&behind[2..]).copied().collect();
    let with_behind = snap.render_instances(&palettes(&snap, &mixed), &camera, focus, 0.0).expect("render");
    let stats = snap.renderer.stats();
    assert_eq!((stats.instances, stats.drawn), (9, 6), "{stats:?}");
    // Outside the shadow region too: they cast nothing.
    assert!(stats.shadow_casters < 9, "{stats:?}");
    let differ = with_behind.pixels().zip(only_front.pixels()).filter(|(p, q)| p != q).count();
    assert!(differ == 0, "culled dogs changed {differ} px of the picture");
}

#[test]
fn every_dog_in_the_shadow_region_casts_a_shadow() {
    let mut snap = snapshot();
    let camera = overview();
    let placements = grid();
    let all = palettes(&snap, &placements);
    let focus = (Vec3::new(0.0, 0.3, 0.0), 1.0);
    snap.show_model = false;
    let bare = snap.render_instances(&[], &camera, focus, 0.0).expect("render");
    snap.show_model = true;
    snap.ground = false;
    let no_ground = snap.render_instances(&all, &camera, focus, 0.0).expect("render");
    snap.show_model = false;
    let sky = snap.render_instances(&[], &camera, focus, 0.0).expect("render");
    snap.show_model = true;
    snap.ground = true;
    let dogs = mask(&no_ground, &sky);
    // Shadowed ground: darker than the bare ground where no dog is.
    let shadowed = |image: &RgbaImage| -> Vec<bool> {
        image
            .pixels()
            .zip(bare.pixels())
            .zip(&dogs)
            .map(|((p, q), d)| !*d && common::luminance(p.0) < common::luminance(q.0) - 0.08)
            .collect()
    };
    let near_dog = |shadow: &[bool], p: &Mat4| {
        let (cx, cy) = common::project(&camera, p.transform_point3(Vec3::ZERO));
        shadow
            .iter()
            .enumerate()
            .filter(|(i, s)| {
                let (x, y) = ((*i as u32 % common::W) as f32, (*i as u32 / common::W) as f32);
                **s && (x - cx).abs() < 30.0 && (y - cy).abs() < 30.0
            })
            .count()
    };
    // A reach that takes in the whole grid: every dog has its shadow.
    let wide = snap.render_instances(&all, &camera, focus, 6.0).expect("render");
    common::dump("crowd", "shadows", &wide);
    let stats = snap.renderer.stats();
    assert_eq!(stats.shadow_casters, 9, "{stats:?}");
    assert!(stats.shadow_radius_m > 2.8 && stats.shadow_radius_m <= 6.0, "{stats:?}");
    let shadow = shadowed(&wide);
    for (k, p) in placements.iter().enumerate() {
        let n = near_dog(&shadow, p);
        assert!(n > 40, "dog {k} casts {n} shadow pixels with the wide region");
    }
    // Without reach only the focus is covered: the corner dogs cast none.
    let narrow = snap.render_instances(&all, &camera, focus, 0.0).expect("render");
    assert_eq!(snap.renderer.stats().shadow_radius_m, 1.0);
    let shadow = shadowed(&narrow);
    assert!(near_dog(&shadow, &placements[4]) > 40, "the centre dog lost its shadow");
    for k in [0, 2, 6, 8] {
        let n = near_dog(&shadow, &placements[k]);
        assert!(n < 5, "corner dog {k} casts {n} shadow pixels outside the shadow region");
    }
    // The focus keeps its own map: around the centre dog the wide region
    // changes no pixel (its shadow is as sharp as with the focus alone).
    let (cx, cy) = common::project(&camera, Vec3::ZERO);
    let mut compared = 0;
    for (x, y, p) in wide.enumerate_pixels() {
        if (x as f32 - cx).abs() < 20.0 && (y as f32 - cy).abs() < 20.0 {
            assert_eq!(p, narrow.get_pixel(x, y), "({x}, {y}) near the focus changed with the wide region");
            compared += 1;
        }
    }
    assert!(compared > 1000);
}

#[test]
fn instances_beyond_the_capacity_are_dropped_without_a_panic() {
    let mut snap = snapshot();
    // All behind the camera, so the test stays fast: only the counts matter.
    let placements: Vec<Mat4> = (0..MAX_INSTANCES + 10)
        .map(|k| Mat4::from_translation(Vec3::new((k % 32) as f32, 0.0, 20.0 + (k / 32) as f32)))
        .collect();
    let all = palettes(&snap, &placements);
    let camera = OrbitCamera { target: Vec3::new(0.0, 0.3, 0.0), yaw_rad: 0.0, ..Default::default() };
    snap.render_instances(&all, &camera, (Vec3::ZERO, 1.0), 0.0).expect("render");
    let stats = snap.renderer.stats();
    assert_eq!((stats.instances, stats.clamped, stats.drawn), (MAX_INSTANCES as u32, 10, 0), "{stats:?}");
    // A partial palette at the end is no instance; a non-finite one draws nothing.
    let len = snap.renderer.palette_len(snap.model_id);
    let mut broken = all[..2 * len + 3].to_vec();
    broken[len] = Mat4::NAN;
    let camera = OrbitCamera { target: Vec3::new(0.0, 0.3, 20.0), ..camera };
    snap.render_instances(&broken, &camera, (Vec3::ZERO, 1.0), 0.0).expect("render");
    let stats = snap.renderer.stats();
    assert_eq!((stats.instances, stats.drawn), (2, 1), "{stats:?}");
}

#[test]
fn distant_dogs_take_the_reduced_level_of_detail_and_look_the_same() {
    let mut snap = snapshot();
    let (full, reduced) = snap.renderer.triangle_counts(snap.model_id);
    assert!(reduced * 10 <= full * 6 && reduced * 10 >= full, "{full} triangles, {reduced} at reduced detail");
    let Scene { camera, all, focus, empty } = grid_without_ground(&mut snap);
    // Far enough (about 20 px in radius) to be small: reduced detail.
    snap.renderer.set_lod_radius_px(renderer::DEFAULT_LOD_RADIUS_PX);
    let lod = snap.render_instances(&all, &camera, focus, 0.0).expect("render");
    assert_eq!(snap.renderer.stats().lod, 9, "{:?}", snap.renderer.stats());
    snap.renderer.set_lod_radius_px(0.0);
    let detailed = snap.render_instances(&all, &camera, focus, 0.0).expect("render");
    assert_eq!(snap.renderer.stats().lod, 0);
    common::dump("crowd", "lod", &lod);
    common::dump("crowd", "detailed", &detailed);
    let (differ, covered) = silhouette_difference(&lod, &detailed, &empty);
    assert!(differ * 100 < covered * 12, "the reduced dogs' silhouettes differ in {differ} of {covered} px");
    // Close up, the same dog is drawn in full.
    snap.renderer.set_lod_radius_px(renderer::DEFAULT_LOD_RADIUS_PX);
    let near = OrbitCamera { distance_m: 2.0, ..camera };
    let len = snap.renderer.palette_len(snap.model_id);
    snap.render_instances(&all[4 * len..5 * len], &near, focus, 0.0).expect("render");
    assert_eq!((snap.renderer.stats().drawn, snap.renderer.stats().lod), (1, 0));
}

#[test]
fn a_triangle_budget_gives_the_nearest_dogs_detail_and_the_rest_the_coarse_level() {
    let mut snap = snapshot();
    let [full, reduced, coarse] = snap.renderer.level_triangles(snap.model_id);
    assert!(coarse * 10 <= reduced * 6 && coarse > 0, "{full} / {reduced} / {coarse} triangles per level");
    let Scene { camera, all, focus, empty } = grid_without_ground(&mut snap);
    snap.renderer.set_lod_radius_px(0.0);
    let detailed = snap.render_instances(&all, &camera, focus, 0.0).expect("render");
    let unlimited = snap.renderer.stats();
    assert_eq!((unlimited.lod, unlimited.coarse, unlimited.triangles), (0, 0, 9 * full), "{unlimited:?}");
    // Room for one dog in full and one reduced: the nearest takes the
    // first, the next the second, the other seven the coarse level.
    snap.renderer.set_triangle_budget(Some(full + reduced));
    let budgeted = snap.render_instances(&all, &camera, focus, 0.0).expect("render");
    let stats = snap.renderer.stats();
    assert_eq!((stats.drawn, stats.lod, stats.coarse), (9, 8, 7), "{stats:?}");
    assert_eq!(stats.triangles, full + reduced + 7 * coarse, "{stats:?}");
    // A budget smaller than the crowd's coarse level draws every dog anyway.
    snap.renderer.set_triangle_budget(Some(1));
    snap.render_instances(&all, &camera, focus, 0.0).expect("render");
    let stats = snap.renderer.stats();
    assert_eq!((stats.drawn, stats.coarse, stats.triangles), (9, 9, 9 * coarse), "{stats:?}");
    common::dump("crowd", "budget", &budgeted);
    let (differ, covered) = silhouette_difference(&budgeted, &detailed, &empty);
    assert!(differ * 100 < covered * 15, "the coarse dogs' silhouettes differ in {differ} of {covered} px");
    snap.renderer.set_triangle_budget(None);
}

/// The crowd of the culling test drawn as two draws (the user's dog, then
/// the rest, as the app draws them), with `palette` storage: the second
/// draw's palettes start mid-row and, with 30 dogs behind the camera first,
/// fill whole rows of the palette texture before the visible ones.
fn two_draws(palette: renderer::PaletteStorage) -> (RgbaImage, renderer::FrameStats, renderer::PaletteStorage) {
    let mut snap = snapshot();
    let format = renderer::OFFSCREEN_FORMAT;
    let settings = snap.renderer.settings();
    snap.renderer =
        renderer::Renderer::with_palette_storage(&snap.gpu, format, common::W, common::H, settings, palette);
    snap.model_id = snap.renderer.add_model(&snap.model);
    let camera = towards_the_back_rows();
    let front: Vec<Mat4> = grid().into_iter().take(6).collect();
    let behind: Vec<Mat4> = (0..30)
        .map(|k| Mat4::from_translation(Vec3::new((k % 6) as f32 * 2.0 - 5.0, 0.0, 6.0 + (k / 6) as f32)))
        .collect();
    let first = palettes(&snap, &front[..1]);
    let rest: Vec<Mat4> = behind.iter().chain(&front[1..]).copied().collect();
    let rest = palettes(&snap, &rest);
    let draws = [
        renderer::ModelDraw { model: snap.model_id, palettes: &first, bounds: &[] },
        renderer::ModelDraw { model: snap.model_id, palettes: &rest, bounds: &[] },
    ];
    let lines = renderer::DebugLines::default();
    let frame = renderer::FrameData {
        camera: camera.matrices(common::W as f32 / common::H as f32),
        lighting: snap.lighting,
        models: &draws,
        lines: &lines,
        shadow_focus: (Vec3::new(0.0, 0.3, -2.0), 1.0),
        shadow_reach_m: 0.0,
        ground: true,
    };
    let image = renderer::render_to_image(&snap.gpu, &mut snap.renderer, &snap.target, &frame).expect("render");
    (image, snap.renderer.stats(), snap.renderer.palette_storage())
}

#[test]
fn the_palette_texture_of_webgl2_draws_the_crowd_as_the_storage_buffer_does() {
    let (buffer, stats, storage) = two_draws(renderer::PaletteStorage::Buffer);
    assert_eq!(storage, renderer::PaletteStorage::Buffer);
    assert_eq!((stats.instances, stats.drawn), (36, 6), "{stats:?}");
    let (texture, stats, storage) = two_draws(renderer::PaletteStorage::Texture);
    assert_eq!(storage, renderer::PaletteStorage::Texture);
    assert_eq!((stats.instances, stats.drawn), (36, 6), "{stats:?}");
    common::dump("crowd", "palette-texture", &texture);
    // The same matrices reach the shader: the same picture, bit for bit.
    let differ = texture.pixels().zip(buffer.pixels()).filter(|(p, q)| p != q).count();
    assert_eq!(differ, 0, "the palette texture changed {differ} px of the crowd");
    // And it is a crowd: the six dogs cover the middle of the frame.
    let empty = {
        let mut snap = snapshot();
        snap.show_model = false;
        snap.render_instances(&[], &towards_the_back_rows(), (Vec3::new(0.0, 0.3, -2.0), 1.0), 0.0).expect("render")
    };
    let covered = mask(&texture, &empty).iter().filter(|m| **m).count();
    assert!(covered > 2_000, "the crowd covers only {covered} px");
}
