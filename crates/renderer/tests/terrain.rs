//! A height field drawn as the ground (lavapipe): it changes the picture
//! where it rises and nowhere else, `set_ground(None)` gives back the flat
//! grid exactly, a bad field changes nothing, and the dog's shadow falls on
//! raised terrain.

mod common;

use common::*;
use renderer::glam::{Mat4, Vec3};
use renderer::{DebugLines, HeightField, Model, OrbitCamera};

/// Looking down at the origin along −z from above +z: world x = 0 is the
/// image's middle column.
fn camera() -> OrbitCamera {
    OrbitCamera { target: Vec3::ZERO, yaw_rad: 0.0, pitch_rad: 0.8, distance_m: 7.0, ..OrbitCamera::default() }
}

fn share(mask: impl Iterator<Item = bool>) -> f32 {
    let (mut hit, mut all) = (0, 0);
    for m in mask {
        hit += m as usize;
        all += 1;
    }
    hit as f32 / all.max(1) as f32
}

#[test]
fn a_ramp_changes_the_ground_where_it_rises_and_none_restores_the_flat_grid() {
    let mut snap = snapshot(Model::load(project_dog_path()).expect("load"));
    snap.show_model = false;
    let rest = snap.model.rest_world();
    let (camera, lines) = (camera(), DebugLines::default());
    let flat = snap.render(&rest, &camera, &lines).expect("render");
    dump("terrain", "flat", &flat);

    // Over 8 m in 0.25 m steps: level up to x = 0.5, then rising 0.375 m per
    // m (20.6°) to 1.31 m at x = 4; the edge value holds beyond. The
    // samples' normals turn within 0.25 m of the kink, right of x = 0.
    let (w, d) = (33, 2);
    let heights: Vec<f32> = (0..w * d).map(|k| 0.375 * (-4.0 + (k % w) as f32 * 0.25 - 0.5).max(0.0)).collect();
    let ramp = HeightField { width: w, depth: d, extent_m: 8.0, heights_m: &heights };
    snap.set_ground(Some(ramp)).expect("a valid field");
    let with_ramp = snap.render(&rest, &camera, &lines).expect("render");
    dump("terrain", "ramp", &with_ramp);

    let changed: Vec<bool> = flat.pixels().zip(with_ramp.pixels()).map(|(a, b)| differs(a.0, b.0, 12)).collect();
    let column = |i: usize| i as u32 % W;
    let (mid, margin) = (W / 2, W / 20);
    let left = share(changed.iter().enumerate().filter(|(i, _)| column(*i) < mid - margin).map(|(_, c)| *c));
    let right = share(changed.iter().enumerate().filter(|(i, _)| column(*i) > mid + margin).map(|(_, c)| *c));
    assert!(right > 0.3, "the ramp (x > 0) changed only {:.1} % of the right half", right * 100.0);
    assert!(left < 0.01, "the level part (x < 0) changed {:.2} % of the left half", left * 100.0);

    // Where the ramp rises on screen (above the flat ground's horizon line
    // at the far end), the terrain is lit ground, not sky.
    let (x, y) = project(&camera, Vec3::new(3.0, 0.375 * 2.5, -3.0));
    let (flat_px, ramp_px) = (flat.get_pixel(x as u32, y as u32).0, with_ramp.get_pixel(x as u32, y as u32).0);
    assert!(differs(flat_px, ramp_px, 12), "({x:.0}, {y:.0}): {flat_px:?} vs {ramp_px:?}");

    // A bad field is an error and keeps the ramp.
    let bad = HeightField { width: w, depth: d, extent_m: 8.0, heights_m: &heights[..65] };
    let err = snap.set_ground(Some(bad)).unwrap_err().to_string();
    assert!(err.contains("65 heights for a 33 × 2"), "{err}");
    assert_eq!(snap.render(&rest, &camera, &lines).expect("render"), with_ramp);

    snap.set_ground(None).expect("flat");
    let again = snap.render(&rest, &camera, &lines).expect("render");
    assert!(again == flat, "set_ground(None) does not give back the flat ground");
}

#[test]
fn the_dog_casts_its_shadow_on_raised_sloping_terrain() {
    let mut snap = snapshot(Model::load(project_dog_path()).expect("load"));
    // A plane rising 0.1 m per m along x, 1 m high under the origin, where
    // the dog stands (lifted by 1 m, its shadow focus with it).
    let heights = [0.0, 2.0, 0.0, 2.0];
    snap.set_ground(Some(HeightField { width: 2, depth: 2, extent_m: 20.0, heights_m: &heights })).unwrap();
    let lift = Mat4::from_translation(Vec3::Y);
    let world: Vec<Mat4> = snap.model.rest_world().iter().map(|m| lift * *m).collect();
    snap.bounds = (snap.bounds.0 + Vec3::Y, snap.bounds.1 + Vec3::Y);
    let mut camera = snap.camera(renderer::View::ThreeQuarter);
    camera.distance_m *= 1.3;

    let (mask, _) = coverage(&mut snap, &world, &camera);
    let lines = DebugLines::default();
    let with_dog = snap.render(&world, &camera, &lines).expect("render");
    snap.show_model = false;
    let without = snap.render(&world, &camera, &lines).expect("render");
    dump("terrain", "shadow", &with_dog);
    dump("terrain", "shadow-empty", &without);

    // The empty terrain is lit ground, not sky: brighter than the shadow below.
    let shadowed: Vec<bool> = with_dog
        .pixels()
        .zip(without.pixels())
        .zip(&mask)
        .map(|((a, b), m)| !*m && luminance(b.0) - luminance(a.0) > 0.08)
        .collect();
    let n = shadowed.iter().filter(|s| **s).count();
    assert!(n > 400, "only {n} terrain pixels darkened by the dog's shadow");
    // The shadow lies under the dog: its box overlaps the dog's columns and
    // reaches below the dog's top.
    let (dx0, dy0, dx1, _) = bbox(&mask);
    let (sx0, _, sx1, sy1) = bbox(&shadowed);
    assert!(sx0 < dx1 && sx1 > dx0 && sy1 > dy0, "shadow ({sx0}–{sx1}, ..{sy1}) vs dog ({dx0}–{dx1}, {dy0}..)");
}
