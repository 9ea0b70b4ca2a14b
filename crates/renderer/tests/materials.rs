//! glTF materials as their authors made them: alpha MASK (in the shadow
//! too), BLEND, doubleSided, normal and roughness maps, each on a small quad built
//! here as a GLB and checked on pixels read back offscreen.

mod common;

use std::io::Cursor;

use renderer::glam::{Vec3, Vec4};
use renderer::image::{ImageFormat, Rgba, RgbaImage};
use renderer::{AlphaMode, DebugLines, Model, OrbitCamera};

/// A 1 m quad: upright in z = 0 facing +z (y 0..1), or flat at y = 0.5
/// facing up; u runs along +x, counter-clockwise seen from its front.
struct Quad {
    flat: bool,
    alpha_mode: &'static str,
    double_sided: bool,
    base_color: [f32; 4],
    texture: Option<RgbaImage>,
    /// Normal map and its scale.
    normal_map: Option<(RgbaImage, f32)>,
    /// A TANGENT attribute (the same for all four vertices).
    tangent: Option<[f32; 4]>,
    /// A metallic-roughness map and the roughness factor.
    roughness_map: Option<(RgbaImage, f32)>,
}

impl Default for Quad {
    fn default() -> Self {
        Quad {
            flat: false,
            alpha_mode: "OPAQUE",
            double_sided: false,
            base_color: [0.8, 0.3, 0.2, 1.0],
            texture: None,
            normal_map: None,
            tangent: None,
            roughness_map: None,
        }
    }
}

fn f32_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn png(image: &RgbaImage) -> Vec<u8> {
    let mut bytes = Cursor::new(Vec::new());
    image.write_to(&mut bytes, ImageFormat::Png).expect("encode PNG");
    bytes.into_inner()
}

/// An image of `width`×1 texels, each `texel(i)`.
fn strip(width: u32, texel: impl Fn(u32) -> [u8; 4]) -> RgbaImage {
    RgbaImage::from_fn(width, 1, |x, _| Rgba(texel(x)))
}

impl Quad {
    fn glb(&self) -> Vec<u8> {
        let (positions, normal): ([[f32; 3]; 4], [f32; 3]) = if self.flat {
            ([[-0.5, 0.5, 0.5], [0.5, 0.5, 0.5], [0.5, 0.5, -0.5], [-0.5, 0.5, -0.5]], [0.0, 1.0, 0.0])
        } else {
            ([[-0.5, 0.0, 0.0], [0.5, 0.0, 0.0], [0.5, 1.0, 0.0], [-0.5, 1.0, 0.0]], [0.0, 0.0, 1.0])
        };
        let uvs = [[0.0f32, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]];
        let mut views = vec![
            f32_bytes(positions.as_flattened()),
            f32_bytes([normal; 4].as_flattened()),
            f32_bytes(uvs.as_flattened()),
            [0u16, 1, 2, 0, 2, 3].iter().flat_map(|i| i.to_le_bytes()).collect(),
        ];
        let (lo, hi) = if self.flat { ("[-0.5,0.5,-0.5]", "[0.5,0.5,0.5]") } else { ("[-0.5,0,0]", "[0.5,1,0]") };
        let mut accessors = vec![
            format!(r#"{{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":{lo},"max":{hi}}}"#),
            r#"{"bufferView":1,"componentType":5126,"count":4,"type":"VEC3"}"#.to_string(),
            r#"{"bufferView":2,"componentType":5126,"count":4,"type":"VEC2"}"#.to_string(),
            r#"{"bufferView":3,"componentType":5123,"count":6,"type":"SCALAR"}"#.to_string(),
        ];
        let mut attributes = r#""POSITION":0,"NORMAL":1,"TEXCOORD_0":2"#.to_string();
        if let Some(t) = self.tangent {
            views.push(f32_bytes([t; 4].as_flattened()));
            accessors
                .push(format!(r#"{{"bufferView":{},"componentType":5126,"count":4,"type":"VEC4"}}"#, views.len() - 1));
            attributes += &format!(r#","TANGENT":{}"#, accessors.len() - 1);
        }
        let mut images = Vec::new();
        let mut image = |img: &RgbaImage, views: &mut Vec<Vec<u8>>| {
            views.push(png(img));
            images.push(format!(r#"{{"bufferView":{},"mimeType":"image/png"}}"#, views.len() - 1));
            images.len() - 1
        };
        let [r, g, b, a] = self.base_color;
        let mut pbr = format!(r#""baseColorFactor":[{r},{g},{b},{a}]"#);
        if let Some(t) = &self.texture {
            pbr += &format!(r#","baseColorTexture":{{"index":{}}}"#, image(t, &mut views));
        }
        if let Some((map, factor)) = &self.roughness_map {
            pbr += &format!(
                r#","metallicFactor":0,"roughnessFactor":{factor},"metallicRoughnessTexture":{{"index":{}}}"#,
                image(map, &mut views)
            );
        }
        let mut material = format!(
            r#""pbrMetallicRoughness":{{{pbr}}},"alphaMode":"{}","doubleSided":{}"#,
            self.alpha_mode, self.double_sided
        );
        if let Some((map, scale)) = &self.normal_map {
            material += &format!(r#","normalTexture":{{"index":{},"scale":{scale}}}"#, image(map, &mut views));
        }
        let textures: Vec<String> = (0..images.len()).map(|i| format!(r#"{{"source":{i}}}"#)).collect();
        let (bin, buffers) = common::pack_views(&views);
        let json = format!(
            r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
            "meshes":[{{"primitives":[{{"attributes":{{{attributes}}},"indices":3,"material":0}}]}}],
            "materials":[{{{material}}}],"textures":[{}],"images":[{}],
            "accessors":[{}],{buffers}}}"#,
            textures.join(","),
            images.join(","),
            accessors.join(",")
        );
        common::glb(&json, &bin)
    }

    fn model(&self) -> Model {
        Model::from_slice(&self.glb(), "quad.glb").expect("a valid quad")
    }
}

/// The quad's frame and the same frame without it.
fn render(model: Model, camera: &OrbitCamera, ground: bool) -> (RgbaImage, RgbaImage) {
    let mut snap = common::snapshot(model);
    snap.ground = ground;
    let rest = snap.model.rest_world();
    let lines = DebugLines::default();
    let with = snap.render(&rest, camera, &lines).expect("render");
    snap.show_model = false;
    let without = snap.render(&rest, camera, &lines).expect("render");
    (with, without)
}

/// Looking at the upright quad's front (or, with `behind`, its back) from 2 m.
fn facing(behind: bool) -> OrbitCamera {
    OrbitCamera {
        target: Vec3::new(0.0, 0.5, 0.0),
        yaw_rad: if behind { std::f32::consts::PI } else { 0.0 },
        pitch_rad: 0.0,
        distance_m: 2.0,
        ..OrbitCamera::default()
    }
}

fn pixel(image: &RgbaImage, camera: &OrbitCamera, world: Vec3) -> [u8; 4] {
    let (x, y) = common::project(camera, world);
    image.get_pixel(x as u32, y as u32).0
}

/// Linear RGB of an sRGB pixel.
fn linear(p: [u8; 4]) -> Vec3 {
    let f = |c: u8| {
        let c = c as f32 / 255.0;
        if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
    };
    Vec3::new(f(p[0]), f(p[1]), f(p[2]))
}

/// 8 × 1 texels: the left half (u < 0.5) fully transparent, the right half
/// opaque, all red.
fn half_transparent() -> RgbaImage {
    strip(8, |x| [230, 40, 30, if x < 4 { 0 } else { 255 }])
}

#[test]
fn a_masked_quad_shows_the_background_through_its_cut_out_half() {
    let camera = facing(false);
    let (cut, transparent) = (Vec3::new(-0.25, 0.5, 0.0), Vec3::new(0.25, 0.5, 0.0));
    let masked = Quad { alpha_mode: "MASK", texture: Some(half_transparent()), ..Quad::default() };
    let model = masked.model();
    assert_eq!(model.materials[0].alpha_mode, AlphaMode::Mask { cutoff: 0.5 });
    let (with, without) = render(model, &camera, false);
    common::dump("masked", "front", &with);
    assert_eq!(pixel(&with, &camera, cut), pixel(&without, &camera, cut), "the cut-out half is drawn");
    assert!(
        common::differs(pixel(&with, &camera, transparent), pixel(&without, &camera, transparent), 40),
        "the opaque half is missing"
    );
    // The same texture on an opaque material covers both halves.
    let opaque = Quad { texture: Some(half_transparent()), ..Quad::default() };
    let (with, without) = render(opaque.model(), &camera, false);
    assert!(
        common::differs(pixel(&with, &camera, cut), pixel(&without, &camera, cut), 40),
        "an opaque material is cut"
    );
}

#[test]
fn the_cut_out_half_of_a_masked_quad_casts_no_shadow() {
    // From above, onto a flat quad 0.5 m over the ground. The sun (towards
    // +x, +y, +z) throws the shadow of the left (u < 0.5) half onto the ground
    // around (-0.72, 0, -0.2), outside the quad's own footprint.
    let camera =
        OrbitCamera { target: Vec3::ZERO, yaw_rad: 0.0, pitch_rad: 1.45, distance_m: 3.0, ..OrbitCamera::default() };
    let ground_point = Vec3::new(-0.72, 0.0, -0.2);
    let quad = |alpha_mode| Quad {
        flat: true,
        alpha_mode,
        double_sided: true,
        texture: Some(strip(8, |x| [200, 200, 200, if x < 4 { 0 } else { 255 }])),
        ..Quad::default()
    };
    let (with, without) = render(quad("OPAQUE").model(), &camera, true);
    common::dump("masked", "shadow-opaque", &with);
    let (lit, shaded) = (
        common::luminance(pixel(&without, &camera, ground_point)),
        common::luminance(pixel(&with, &camera, ground_point)),
    );
    assert!(shaded < lit - 0.05, "the opaque quad casts no shadow there: {shaded:.3} vs {lit:.3} without it");
    let (with, without) = render(quad("MASK").model(), &camera, true);
    common::dump("masked", "shadow-masked", &with);
    let (lit, masked) = (
        common::luminance(pixel(&without, &camera, ground_point)),
        common::luminance(pixel(&with, &camera, ground_point)),
    );
    assert!((masked - lit).abs() < 0.02, "the cut-out half casts a shadow: {masked:.3} vs {lit:.3} without the quad");
}

#[test]
fn a_blended_quad_mixes_its_colour_with_the_background() {
    let camera = facing(false);
    let centre = Vec3::new(0.0, 0.5, 0.0);
    let red = [0.9, 0.1, 0.1, 0.5];
    let blended = Quad { alpha_mode: "BLEND", base_color: red, ..Quad::default() };
    let (with, without) = render(blended.model(), &camera, false);
    common::dump("blended", "front", &with);
    let (opaque, _) = render(Quad { base_color: red, ..Quad::default() }.model(), &camera, false);
    let (p, b, o) = (
        linear(pixel(&with, &camera, centre)),
        linear(pixel(&without, &camera, centre)),
        linear(pixel(&opaque, &camera, centre)),
    );
    // Blending happens on linear values: half the quad, half the background.
    let expected = (b + o) * 0.5;
    assert!((p - expected).abs().max_element() < 0.03, "blended {p:?}, expected {expected:?} between {b:?} and {o:?}");
    assert!((o - b).abs().max_element() > 0.2, "the opaque quad is not distinct from the background");
}

#[test]
fn only_double_sided_quads_are_seen_from_behind() {
    let centre = Vec3::new(0.0, 0.5, 0.0);
    for double_sided in [false, true] {
        let quad = Quad { double_sided, ..Quad::default() };
        let (front, front_bg) = render(quad.model(), &facing(false), false);
        assert!(common::differs(pixel(&front, &facing(false), centre), pixel(&front_bg, &facing(false), centre), 40));
        let (back, back_bg) = render(quad.model(), &facing(true), false);
        let seen = common::differs(pixel(&back, &facing(true), centre), pixel(&back_bg, &facing(true), centre), 12);
        assert_eq!(seen, double_sided, "double_sided {double_sided}: seen from behind {seen}");
    }
}

#[test]
fn a_normal_map_changes_the_shading() {
    let camera = facing(false);
    let centre = Vec3::new(0.0, 0.5, 0.0);
    let shade = |quad: Quad| {
        let (with, _) = render(quad.model(), &camera, false);
        common::luminance(pixel(&with, &camera, centre))
    };
    // Tangent-space (1, 0, 0): the normal turns along the tangent.
    let along_tangent = strip(1, |_| [255, 128, 128, 255]);
    let flat = shade(Quad::default());
    // No TANGENT: MikkTSpace gives +x (where u grows), which faces the sun more than +z.
    let model = Quad { normal_map: Some((along_tangent.clone(), 1.0)), ..Quad::default() }.model();
    let t = Vec4::from_array(model.primitives[0].vertices[0].tangent);
    assert!((t - Vec4::new(1.0, 0.0, 0.0, 1.0)).abs().max_element() < 1e-4, "MikkTSpace tangent {t}");
    let mapped = shade(Quad { normal_map: Some((along_tangent.clone(), 1.0)), ..Quad::default() });
    assert!(mapped > flat + 0.02, "normal-mapped {mapped:.3}, flat {flat:.3}");
    // A TANGENT attribute along +y turns the normal up, towards the high sun: brighter still.
    let up = shade(Quad {
        normal_map: Some((along_tangent.clone(), 1.0)),
        tangent: Some([0.0, 1.0, 0.0, 1.0]),
        ..Quad::default()
    });
    assert!(up > mapped + 0.02, "tangent +y {up:.3}, +x {mapped:.3}");
    // normalTexture.scale 0 flattens the map's x and y: the plain normal again.
    let unscaled = shade(Quad { normal_map: Some((along_tangent, 0.0)), ..Quad::default() });
    assert!((unscaled - flat).abs() < 0.01, "scale 0 {unscaled:.3}, flat {flat:.3}");
}

#[test]
fn a_roughness_map_sets_the_highlight() {
    // Over the flat quad, the camera where the sun's mirror image lies: the
    // centre shows the highlight's peak.
    let to_light = Vec3::new(0.45, 0.8, 0.35).normalize();
    let camera = OrbitCamera {
        target: Vec3::new(0.0, 0.5, 0.0),
        yaw_rad: (-to_light.x).atan2(-to_light.z),
        pitch_rad: to_light.y.asin(),
        distance_m: 2.0,
        ..OrbitCamera::default()
    };
    let centre = Vec3::new(0.0, 0.5, 0.0);
    let base_color = [0.2, 0.1, 0.05, 1.0];
    let shade = |roughness_map: Option<(RgbaImage, f32)>| {
        let (with, _) =
            render(Quad { flat: true, base_color, roughness_map, ..Quad::default() }.model(), &camera, false);
        common::luminance(pixel(&with, &camera, centre))
    };
    let map = |roughness: u8| strip(1, |_| [0, roughness, 0, 255]);
    let glossy = shade(Some((map(255), 0.2)));
    let rough = shade(Some((map(255), 1.0)));
    let rough_by_map = shade(Some((map(51), 1.0)));
    let fixed = shade(None);
    assert!(glossy > rough + 0.3, "roughness 0.2: {glossy:.3}, 1: {rough:.3}");
    // The map's G channel scales the factor: 0.2 either way.
    assert!((rough_by_map - glossy).abs() < 0.02, "map 0.2: {rough_by_map:.3}, factor 0.2: {glossy:.3}");
    // A material without a map keeps the renderer's one fixed highlight,
    // brighter at its peak than fully rough fur.
    assert!(fixed > rough + 0.01 && fixed < glossy, "no map {fixed:.3}, rough {rough:.3}, glossy {glossy:.3}");
}

/// Blended upright quads: the near one (red, z = 0.5) first in the file,
/// the far one (blue, z = -0.5) second; only those asked for have their mesh.
fn blended_quads(near: bool, far: bool) -> Model {
    let positions = [[-0.5f32, 0.0, 0.0], [0.5, 0.0, 0.0], [0.5, 1.0, 0.0], [-0.5, 1.0, 0.0]];
    let views = vec![
        f32_bytes(positions.as_flattened()),
        f32_bytes([[0.0f32, 0.0, 1.0]; 4].as_flattened()),
        [0u16, 1, 2, 0, 2, 3].iter().flat_map(|i| i.to_le_bytes()).collect(),
    ];
    let (bin, buffers) = common::pack_views(&views);
    let material = |[r, g, b]: [f32; 3]| {
        format!(r#"{{"pbrMetallicRoughness":{{"baseColorFactor":[{r},{g},{b},0.5]}},"alphaMode":"BLEND"}}"#)
    };
    let mesh = |m: usize| {
        format!(r#"{{"primitives":[{{"attributes":{{"POSITION":0,"NORMAL":1}},"indices":2,"material":{m}}}]}}"#)
    };
    let node = |on: bool, m: usize, z: f32| {
        if on { format!(r#"{{"mesh":{m},"translation":[0,0,{z}]}}"#) } else { "{}".to_string() }
    };
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0,1]}}],
        "nodes":[{},{}],
        "meshes":[{},{}],"materials":[{},{}],
        "accessors":[
          {{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[-0.5,0,0],"max":[0.5,1,0]}},
          {{"bufferView":1,"componentType":5126,"count":4,"type":"VEC3"}},
          {{"bufferView":2,"componentType":5123,"count":6,"type":"SCALAR"}}],{buffers}}}"#,
        node(near, 0, 0.5),
        node(far, 1, -0.5),
        mesh(0),
        mesh(1),
        material([0.9, 0.05, 0.05]),
        material([0.05, 0.05, 0.9])
    );
    Model::from_slice(&common::glb(&json, &bin), "blended.glb").expect("valid")
}

#[test]
fn blended_surfaces_are_drawn_back_to_front_without_writing_depth() {
    let camera = OrbitCamera { distance_m: 3.0, ..facing(false) };
    let centre = Vec3::new(0.0, 0.5, 0.5);
    // Without shadows the two quads do not darken each other, so the blends add up.
    let shade = |near, far| {
        // (The background: both quads loaded, neither drawn.)
        let mut snap = common::snapshot(if near || far { blended_quads(near, far) } else { blended_quads(true, true) });
        snap.ground = false;
        snap.renderer.set_settings(renderer::RenderSettings { shadow_map_size: 0, ..Default::default() });
        snap.show_model = near || far;
        let image = snap.render(&snap.model.rest_world(), &camera, &DebugLines::default()).expect("render");
        common::dump("blended", &format!("{near}-{far}"), &image);
        linear(pixel(&image, &camera, centre))
    };
    let (both, near, far, background) =
        (shade(true, true), shade(true, false), shade(false, true), shade(false, false));
    // Far over the background, then near over that; drawn in file order the
    // blue quad would end on top, and with depth written it would not show.
    let expected = near + (far - background) * 0.5;
    let wrong_order = far + (near - background) * 0.5;
    assert!((both - expected).abs().max_element() < 0.03, "{both:?}, expected {expected:?}");
    assert!((expected - wrong_order).abs().max_element() > 0.1 && (expected - near).abs().max_element() > 0.1);
}

#[test]
fn blended_instances_are_drawn_back_to_front_whatever_their_order() {
    let camera = OrbitCamera { distance_m: 3.0, ..facing(false) };
    let centre = Vec3::new(0.0, 0.5, 0.5);
    let mut snap = common::snapshot(blended_quads(true, true));
    snap.ground = false;
    snap.renderer.set_settings(renderer::RenderSettings { shadow_map_size: 0, ..Default::default() });
    // Close fog gives the far pair other colours than the near one, so the
    // order of the blends shows (equal colours blend the same either way).
    snap.lighting.fog_m = 4.0;
    let rest = snap.model.rest_world();
    let placed = |z: f32| {
        let mut palette = Vec::new();
        snap.model.palette_from_world(
            &rest,
            renderer::glam::Mat4::from_translation(Vec3::new(0.0, 0.0, z)),
            &mut palette,
        );
        palette
    };
    let (near, far) = (placed(0.0), placed(-2.0));
    let focus = (Vec3::ZERO, 2.0);
    let near_first: Vec<_> = near.iter().chain(&far).copied().collect();
    let far_first: Vec<_> = far.iter().chain(&near).copied().collect();
    let a = snap.render_instances(&near_first, &camera, focus, 0.0).expect("render");
    assert_eq!(snap.renderer.stats().drawn, 2);
    let b = snap.render_instances(&far_first, &camera, focus, 0.0).expect("render");
    common::dump("blended", "instances", &a);
    let differ = a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count();
    assert!(differ == 0, "the instances' order changed the blend in {differ} px");
    // The far pair shows through the near one (no depth written).
    let alone = snap.render_instances(&near, &camera, focus, 0.0).expect("render");
    let (both, near_only) = (linear(pixel(&a, &camera, centre)), linear(pixel(&alone, &camera, centre)));
    assert!((both - near_only).abs().max_element() > 0.02, "{both:?} vs the near pair alone {near_only:?}");
    let far_alone = snap.render_instances(&far, &camera, focus, 0.0).expect("render");
    let far_only = linear(pixel(&far_alone, &camera, Vec3::new(0.0, 0.5, -1.5)));
    let near_only = linear(pixel(&alone, &camera, Vec3::new(0.0, 0.5, 0.5)));
    assert!((far_only - near_only).abs().max_element() > 0.05, "fog did not tell the pairs apart");
}
