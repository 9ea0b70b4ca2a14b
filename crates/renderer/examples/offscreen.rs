//! Renders a glTF character offscreen and times frames, in the scene that
//! `mann render` draws (three-quarter view, ground, shadow, MSAA):
//! `cargo run -p renderer --example offscreen -- [DOG.glb] [OUT.png] [FRAMES] [WIDTHxHEIGHT]`
//! (defaults: assets/dog.glb, no PNG, 200 frames, 1280x720).
//!
//! Two figures per run, each the median over FRAMES after 10 warm-up frames:
//! *render* (record, submit, wait for the GPU) is what a window frame costs;
//! *render + readback* adds copying the image to the CPU (a screenshot).

use std::time::Instant;

use glam::Mat4;
use renderer::{DebugLines, Model, Snapshot, View};

fn median_ms(mut samples: Vec<f64>) -> f64 {
    samples.sort_by(f64::total_cmp);
    samples[samples.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let input = args.get(1).map_or("assets/dog.glb", String::as_str);
    let output = args.get(2).filter(|s| s.as_str() != "-");
    let frames: usize = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(200).max(1);
    let (width, height) = match args.get(4) {
        Some(s) => {
            let (w, h) = s.split_once('x').ok_or("size is WIDTHxHEIGHT")?;
            (w.parse()?, h.parse()?)
        }
        None => (1280, 720),
    };
    let model = Model::load(input)?;
    let triangles = model.triangle_count();
    let mut snap = Snapshot::new(model, width, height)?;
    let world = snap.model.rest_world();
    let camera = snap.camera(View::ThreeQuarter);
    let lines = DebugLines::default();
    let image = snap.render(&world, &camera, &lines)?;
    if let Some(path) = output {
        image.save(path)?;
    }

    let mut palette = Vec::new();
    let mut render_only = Vec::with_capacity(frames);
    let mut with_readback = Vec::with_capacity(frames);
    for i in 0..frames + 10 {
        // Render only: the palette upload, the passes, and waiting for them.
        let t = Instant::now();
        snap.model.palette_from_world(&world, Mat4::IDENTITY, &mut palette);
        let draws = [renderer::ModelDraw { model: snap.model_id, palette: &palette }];
        let (lo, hi) = snap.bounds;
        let frame = renderer::FrameData {
            camera: camera.matrices(width as f32 / height as f32),
            lighting: snap.lighting,
            models: &draws,
            lines: &lines,
            shadow_focus: ((lo + hi) * 0.5, (hi - lo).length() * 0.5 + 0.3),
            ground: true,
        };
        let mut encoder = snap.gpu.device.create_command_encoder(&Default::default());
        snap.renderer.render(&mut encoder, &snap.target.view, &frame);
        snap.gpu.queue.submit([encoder.finish()]);
        snap.gpu.device.poll(wgpu::PollType::wait_indefinitely())?;
        let a = t.elapsed().as_secs_f64() * 1e3;
        let t = Instant::now();
        snap.render(&world, &camera, &lines)?;
        let b = t.elapsed().as_secs_f64() * 1e3;
        if i >= 10 {
            render_only.push(a);
            with_readback.push(b);
        }
    }
    println!(
        "{}: {width}x{height}, {triangles} triangles, {}x MSAA, {frames} frames: render {:.2} ms, render + readback {:.2} ms (medians)",
        snap.gpu.adapter_summary(),
        snap.renderer.sample_count(),
        median_ms(render_only),
        median_ms(with_readback)
    );
    Ok(())
}
