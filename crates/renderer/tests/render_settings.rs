//! The cheap render settings still show the dog shaded, on a readable
//! ground, with its shadow; settings switch on a live renderer; a visible
//! rectangle leaves the rest of the target to the outside colour.

mod common;

use renderer::glam::Vec3;
use renderer::{DebugLines, Model, RenderSettings, View};

#[test]
fn cheap_settings_keep_the_dog_shaded_and_its_shadow() {
    let model = Model::load(common::project_dog_path()).expect("load assets/dog.glb");
    let mut snap = common::snapshot(model);
    let camera = snap.camera(View::Side);
    let rest = snap.model.rest_world();
    let (high_mask, _) = common::coverage(&mut snap, &rest, &camera);
    let high_covered = high_mask.iter().filter(|m| **m).count() as f32;
    // The ground without any shadow, to find the shadow by.
    snap.renderer.set_settings(RenderSettings { shadow_map_size: 0, ..RenderSettings::LOW });
    let unshadowed = snap.render(&rest, &camera, &DebugLines::default()).expect("render");
    let scaled = RenderSettings { render_scale: 0.5, ..RenderSettings::LOW };
    for settings in [RenderSettings::LOW, scaled] {
        snap.renderer.set_settings(settings);
        assert_eq!(snap.renderer.settings(), settings);
        let (mask, image) = common::coverage(&mut snap, &rest, &camera);
        let covered = mask.iter().filter(|m| **m).count() as f32;
        assert!(
            (covered / high_covered - 1.0).abs() < 0.1,
            "{settings:?}: the dog covers {covered} px, {high_covered} with HIGH"
        );
        let (lo, hi) = common::luminance_spread(&image, &mask);
        assert!(hi - lo > 0.08, "{settings:?}: flat shading, luminance p10 {lo:.3} p90 {hi:.3}");
        let full = snap.render(&rest, &camera, &DebugLines::default()).expect("render");
        common::dump("dog", &format!("settings-{}", settings.render_scale), &full);
        let shadowed = full
            .pixels()
            .zip(unshadowed.pixels())
            .zip(&mask)
            .filter(|((p, q), m)| !**m && common::luminance(p.0) < common::luminance(q.0) - 0.1)
            .count();
        assert!(shadowed > 200, "{settings:?}: only {shadowed} ground pixels in the shadow");
        // The ground's grid lines: the ground is not one flat colour.
        let ground: Vec<f32> =
            full.pixels().zip(&mask).filter(|(_, m)| !**m).map(|(p, _)| common::luminance(p.0)).collect();
        let mean = ground.iter().sum::<f32>() / ground.len() as f32;
        assert!(ground.iter().any(|l| (l - mean).abs() > 0.05), "{settings:?}: a flat ground");
    }
}

#[test]
fn outside_the_visible_rectangle_is_the_outside_colour() {
    let model = Model::load(common::project_dog_path()).expect("load assets/dog.glb");
    let mut snap = common::snapshot(model);
    let camera = snap.camera(View::ThreeQuarter);
    let rest = snap.model.rest_world();
    let (w, h) = (common::W, common::H);
    // Linear 0.2 is sRGB 124.
    snap.renderer.set_visible_rect(Some([w / 4, 0, w, h * 3 / 4]), Vec3::splat(0.2));
    for settings in
        [RenderSettings::HIGH, RenderSettings::LOW, RenderSettings { render_scale: 0.5, ..RenderSettings::LOW }]
    {
        snap.renderer.set_settings(settings);
        let image = snap.render(&rest, &camera, &DebugLines::default()).expect("render");
        common::dump("dog", &format!("visible-{}", settings.msaa_samples), &image);
        for (x, y, p) in image.enumerate_pixels() {
            // (A multisample resolve may blend the pixel on the edge.)
            let outside = x + 1 < w / 4 || y > h * 3 / 4;
            if outside {
                assert!(!common::differs(p.0, [124, 124, 124, 255], 2), "{settings:?}: ({x}, {y}) is {:?}", p.0);
            }
        }
        let inside = image
            .enumerate_pixels()
            .filter(|(x, y, p)| *x >= w / 4 && *y < h * 3 / 4 && common::differs(p.0, [124, 124, 124, 255], 8))
            .count();
        assert!(
            inside as u32 > (w * 3 / 4) * (h * 3 / 4) * 9 / 10,
            "{settings:?}: the scene is missing inside ({inside} px)"
        );
    }
}
