//! Renders a glTF character in its rest pose to a PNG and times frames:
//! `cargo run --release -p renderer --example offscreen -- DOG.glb OUT.png [FRAMES]`.

use std::time::Instant;

use glam::{Mat4, Vec3};
use renderer::{DebugLines, FrameData, Gpu, Lighting, Model, ModelDraw, OffscreenTarget, OrbitCamera, Renderer};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let input = args.get(1).ok_or("usage: offscreen DOG.glb OUT.png [FRAMES]")?;
    let output = args.get(2).ok_or("usage: offscreen DOG.glb OUT.png [FRAMES]")?;
    let frames: usize = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(0);
    let (width, height) = (1280, 720);
    let gpu = Gpu::headless()?;
    let model = Model::load(input)?;
    let mut renderer = Renderer::new(&gpu.device, &gpu.queue, &gpu.adapter, renderer::OFFSCREEN_FORMAT, width, height);
    let id = renderer.add_model(&model);
    let target = OffscreenTarget::new(&gpu.device, width, height);
    let (lo, hi) = model.rest_bounds();
    let mut camera = OrbitCamera::default();
    camera.frame_box(lo, hi);
    let mut palette = Vec::new();
    model.palette_from_world(&model.rest_world(), Mat4::IDENTITY, &mut palette);
    let lines = DebugLines::default();
    let draws = [ModelDraw { model: id, palette: &palette }];
    let frame = FrameData {
        camera: camera.matrices(width as f32 / height as f32),
        lighting: Lighting::default(),
        models: &draws,
        lines: &lines,
        shadow_focus: ((lo + hi) * 0.5, (hi - lo).length() * 0.6 + 0.2),
        ground: true,
    };
    let image = renderer::render_to_image(&gpu, &mut renderer, &target, &frame)?;
    image.save(output)?;
    if frames > 0 {
        let t = Instant::now();
        for _ in 0..frames {
            renderer::render_to_image(&gpu, &mut renderer, &target, &frame)?;
        }
        let ms = t.elapsed().as_secs_f64() * 1e3 / frames as f64;
        eprintln!("{}: {ms:.2} ms per frame ({width}x{height})", gpu.adapter_summary());
    }
    let _ = Vec3::ZERO;
    Ok(())
}
