//! Renders a glTF character offscreen and times frames, in the scene that
//! `mann render` draws (three-quarter view, ground, shadow):
//! `cargo run -p renderer --example offscreen -- [DOG.glb] [OUT.png] [FRAMES] [WIDTHxHEIGHT] [--ab] [--crowd N]`
//! (defaults: assets/dog.glb, no PNG, 200 frames, 1280x720).
//!
//! Two figures per run, each the median over FRAMES after 10 warm-up frames:
//! *render* (record, submit, wait for the GPU) is what a window frame costs;
//! *render + readback* adds copying the image to the CPU (a screenshot).
//!
//! `--ab` instead compares render settings on one machine in one run: the
//! full settings, each cheap setting alone, and the cheap preset, taking
//! turns in rounds of 5 frames (so a machine shared with other work slows
//! them all alike); it prints each one's median render time and its ratio to
//! the full settings.
//!
//! `--crowd N` draws N dogs (a loose grid, each turned and posed its own
//! way, instanced: one draw per primitive) with the cheap preset the app
//! uses on a software rasteriser, and compares it with one dog in the same
//! run, taking turns in rounds of 5 frames; OUT.png is the crowd.

use std::time::Instant;

use glam::{Mat4, Vec3};
use renderer::{DebugLines, GroundStyle, Model, OrbitCamera, RenderSettings, ShadowFilter, SkyStyle, Snapshot, View};

fn median_ms(mut samples: Vec<f64>) -> f64 {
    samples.sort_by(f64::total_cmp);
    samples[samples.len() / 2]
}

/// The variants `--ab` compares.
fn variants() -> Vec<(&'static str, RenderSettings)> {
    let high = RenderSettings::HIGH;
    vec![
        ("high (4x MSAA, 2048² 3x3 PCF, gradient sky, fine grid, scale 1)", high),
        ("msaa 1", RenderSettings { msaa_samples: 1, ..high }),
        ("shadow 1024", RenderSettings { shadow_map_size: 1024, ..high }),
        ("shadow single tap", RenderSettings { shadow_filter: ShadowFilter::Single, ..high }),
        ("no shadow", RenderSettings { shadow_map_size: 0, ..high }),
        ("flat sky", RenderSettings { sky: SkyStyle::Flat, ..high }),
        ("coarse grid", RenderSettings { ground: GroundStyle::CoarseGrid, ..high }),
        ("render scale 0.75", RenderSettings { render_scale: 0.75, ..high }),
        ("render scale 0.5", RenderSettings { render_scale: 0.5, ..high }),
        ("low preset (1x, 512² single tap, flat sky, fine grid, scale 1)", RenderSettings::LOW),
        ("low preset, scale 0.75", RenderSettings { render_scale: 0.75, ..RenderSettings::LOW }),
        ("low preset, no shadow", RenderSettings { shadow_map_size: 0, ..RenderSettings::LOW }),
        ("low preset, shadow 1024", RenderSettings { shadow_map_size: 1024, ..RenderSettings::LOW }),
        ("low preset, scale 0.5", RenderSettings { render_scale: 0.5, ..RenderSettings::LOW }),
    ]
}

/// CPU time of all this process's threads so far (ns; Linux), which a
/// software rasteriser's worker threads are part of: on a machine shared
/// with other work it measures the frame's cost better than the wall clock.
fn cpu_ns() -> Option<u64> {
    let mut total = 0;
    for task in std::fs::read_dir("/proc/self/task").ok()? {
        let stat = std::fs::read_to_string(task.ok()?.path().join("schedstat")).ok()?;
        total += stat.split_whitespace().next()?.parse::<u64>().ok()?;
    }
    Some(total)
}

/// Records, submits and waits for one frame (no readback).
fn render_once(snap: &mut Snapshot, world: &[Mat4], camera: &renderer::OrbitCamera, palette: &mut Vec<Mat4>) {
    let ground = std::env::var_os("AB_NO_GROUND").is_none();
    let lines = DebugLines::default();
    let (width, height) = snap.renderer.size();
    snap.model.palette_from_world(world, Mat4::IDENTITY, palette);
    let draws = [renderer::ModelDraw::single(snap.model_id, palette)];
    let (lo, hi) = snap.bounds;
    let frame = renderer::FrameData {
        camera: camera.matrices(width as f32 / height as f32),
        lighting: snap.lighting,
        models: &draws,
        lines: &lines,
        shadow_focus: ((lo + hi) * 0.5, (hi - lo).length() * 0.5 + 0.3),
        shadow_reach_m: 0.0,
        ground,
    };
    let mut encoder = snap.gpu.device.create_command_encoder(&Default::default());
    snap.renderer.render(&mut encoder, &snap.target.view, &frame);
    snap.gpu.queue.submit([encoder.finish()]);
    snap.gpu.device.poll(wgpu::PollType::wait_indefinitely()).expect("GPU wait");
}

/// `n` dogs on a loose grid 1.6 m apart, each turned and with its legs,
/// neck and tail posed its own way: their palettes back to back, and a
/// camera that sees them all.
fn crowd(snap: &Snapshot, n: usize) -> (Vec<Mat4>, OrbitCamera) {
    let model = &snap.model;
    let side = (n as f32).sqrt().ceil() as usize;
    let rest = model.rest_locals();
    let joint = |name: &str| model.node_index(name);
    let legs = ["LeftUpLeg", "RightUpLeg", "LeftArm", "RightArm"].map(joint);
    let (neck, tail) = (joint("Neck"), joint("Tail"));
    let mut palettes = Vec::with_capacity(n * model.palette.len());
    let mut one = Vec::new();
    for k in 0..n {
        // A cheap deterministic jitter per dog.
        let h = |salt: u32| {
            ((k as u32).wrapping_mul(2654435761).wrapping_add(salt.wrapping_mul(40503)) % 1000) as f32 / 1000.0
        };
        let (i, j) = ((k % side) as f32, (k / side) as f32);
        let centre = (side as f32 - 1.0) * 0.5;
        let at = Vec3::new((i - centre) * 1.6 + (h(1) - 0.5) * 0.6, 0.0, (j - centre) * 1.6 + (h(2) - 0.5) * 0.6);
        let mut locals = rest.clone();
        let phase = h(3) * std::f32::consts::TAU;
        for (l, leg) in legs.iter().enumerate() {
            if let Some(i) = leg {
                let swing = 0.45 * (phase + l as f32 * std::f32::consts::FRAC_PI_2).sin();
                locals[*i] *= Mat4::from_rotation_z(swing);
            }
        }
        if let Some(i) = neck {
            locals[i] *= Mat4::from_rotation_z((h(4) - 0.5) * 0.8) * Mat4::from_rotation_y((h(5) - 0.5) * 0.8);
        }
        if let Some(i) = tail {
            locals[i] *= Mat4::from_rotation_y((h(6) - 0.5) * 1.2);
        }
        let place = Mat4::from_translation(at) * Mat4::from_rotation_y(h(7) * std::f32::consts::TAU);
        model.palette_from_world(&model.world_from_locals(&locals), place, &mut one);
        palettes.extend_from_slice(&one);
    }
    let extent = side as f32 * 1.6;
    // The sun from the right: each dog's shadow beside it, not behind it.
    let camera = OrbitCamera {
        target: Vec3::new(0.0, 0.0, 0.4),
        yaw_rad: -0.55,
        pitch_rad: 0.5,
        distance_m: extent * 1.05 + 2.0,
        ..OrbitCamera::default()
    };
    (palettes, camera)
}

/// Records, submits and waits for one frame of instances.
fn render_instances(snap: &mut Snapshot, palettes: &[Mat4], camera: &OrbitCamera, reach_m: f32) {
    let lines = DebugLines::default();
    let (width, height) = snap.renderer.size();
    let draws = [renderer::ModelDraw { model: snap.model_id, palettes, bounds: &[] }];
    let frame = renderer::FrameData {
        camera: camera.matrices(width as f32 / height as f32),
        lighting: snap.lighting,
        models: &draws,
        lines: &lines,
        shadow_focus: (Vec3::new(0.0, 0.3, 0.0), 1.2),
        shadow_reach_m: reach_m,
        ground: true,
    };
    let mut encoder = snap.gpu.device.create_command_encoder(&Default::default());
    snap.renderer.render(&mut encoder, &snap.target.view, &frame);
    snap.gpu.queue.submit([encoder.finish()]);
    snap.gpu.device.poll(wgpu::PollType::wait_indefinitely()).expect("GPU wait");
}

/// `--crowd N`: one dog and N dogs in turns, the cheap preset.
fn crowd_bench(
    mut snap: Snapshot,
    n: usize,
    frames: usize,
    output: Option<&String>,
) -> Result<(), Box<dyn std::error::Error>> {
    snap.renderer.set_settings(RenderSettings::LOW);
    let (palettes, camera) = crowd(&snap, n);
    let len = snap.renderer.palette_len(snap.model_id);
    // The shadow map reaches over the whole crowd.
    let reach = (n as f32).sqrt().ceil() * 1.6;
    if let Some(path) = output {
        let image = snap.render_instances(&palettes, &camera, (Vec3::new(0.0, 0.3, 0.0), 1.2), reach)?;
        image.save(path)?;
    }
    let (width, height) = snap.renderer.size();
    let variants: [(&str, &[Mat4]); 2] = [("1 dog", &palettes[..len]), ("crowd", &palettes[..])];
    let mut samples: Vec<Vec<f64>> = vec![Vec::new(); 2];
    let mut cpu: Vec<Vec<f64>> = vec![Vec::new(); 2];
    let mut stats = [renderer::FrameStats::default(); 2];
    let rounds = frames.div_ceil(5);
    for round in 0..rounds + 1 {
        for (k, (_, p)) in variants.iter().enumerate() {
            for _ in 0..5 {
                let (t, c) = (Instant::now(), cpu_ns());
                render_instances(&mut snap, p, &camera, reach);
                if round > 0 {
                    samples[k].push(t.elapsed().as_secs_f64() * 1e3);
                    if let (Some(a), Some(b)) = (c, cpu_ns()) {
                        cpu[k].push((b - a) as f64 * 1e-6);
                    }
                }
            }
            stats[k] = snap.renderer.stats();
        }
    }
    println!("{}: {width}x{height}, low preset, {} frames each, medians", snap.gpu.adapter_summary(), rounds * 5);
    println!("    wall         cpu (all threads)");
    let base = median_ms(samples[0].clone());
    let cpu_base = if cpu[0].is_empty() { f64::NAN } else { median_ms(cpu[0].clone()) };
    for (((name, _), s), (c, st)) in variants.iter().zip(samples).zip(cpu.into_iter().zip(stats)) {
        let m = median_ms(s);
        let c = if c.is_empty() { f64::NAN } else { median_ms(c) };
        println!(
            "{m:8.2} ms {:5.2}x {c:8.2} ms {:5.2}x  {name}: {} dogs, {} drawn, {} cast shadows ({:.1} m), {} mesh draws",
            m / base,
            c / cpu_base,
            st.instances,
            st.drawn,
            st.shadow_casters,
            st.shadow_radius_m,
            st.mesh_draw_calls
        );
    }
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut all: Vec<String> = std::env::args().collect();
    let crowd_n = match all.iter().position(|a| a == "--crowd") {
        Some(i) => {
            let n: usize = all.get(i + 1).ok_or("--crowd needs a number of dogs")?.parse()?;
            all.drain(i..i + 2);
            Some(n.clamp(1, renderer::MAX_INSTANCES))
        }
        None => None,
    };
    let ab = all.iter().any(|a| a == "--ab");
    let args: Vec<&String> = all.iter().filter(|a| *a != "--ab").collect();
    let input = args.get(1).map_or("assets/dog.glb", |s| s.as_str());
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
    if let Some(n) = crowd_n {
        return crowd_bench(snap, n, frames, output.copied());
    }
    let world = snap.model.rest_world();
    let camera = snap.camera(View::ThreeQuarter);
    let lines = DebugLines::default();
    let mut palette = Vec::new();

    if ab {
        let mut variants = variants();
        // AB_ONLY=k keeps the k-th variant alone (for a profiler).
        if let Some(k) = std::env::var("AB_ONLY").ok().and_then(|k| k.parse::<usize>().ok()) {
            variants = vec![variants[k.min(variants.len() - 1)]];
        }
        let mut samples: Vec<Vec<f64>> = vec![Vec::new(); variants.len()];
        let mut cpu: Vec<Vec<f64>> = vec![Vec::new(); variants.len()];
        let rounds = frames.div_ceil(5);
        for round in 0..rounds + 1 {
            for (k, (_, settings)) in variants.iter().enumerate() {
                snap.renderer.set_settings(*settings);
                // The first frame after a change pays for shader compilation.
                render_once(&mut snap, &world, &camera, &mut palette);
                for _ in 0..5 {
                    let (t, c) = (Instant::now(), cpu_ns());
                    render_once(&mut snap, &world, &camera, &mut palette);
                    if round > 0 {
                        samples[k].push(t.elapsed().as_secs_f64() * 1e3);
                        if let (Some(a), Some(b)) = (c, cpu_ns()) {
                            cpu[k].push((b - a) as f64 * 1e-6);
                        }
                    }
                }
            }
        }
        println!("{}: {width}x{height}, {triangles} triangles, {} frames each", snap.gpu.adapter_summary(), rounds * 5);
        println!("    wall         cpu (all threads)");
        let base = median_ms(samples[0].clone());
        let cpu_base = if cpu[0].is_empty() { f64::NAN } else { median_ms(cpu[0].clone()) };
        for (((name, _), s), c) in variants.iter().zip(samples).zip(cpu) {
            let m = median_ms(s);
            let c = if c.is_empty() { f64::NAN } else { median_ms(c) };
            println!("{m:8.2} ms {:5.2}x {c:8.2} ms {:5.2}x  {name}", m / base, c / cpu_base);
        }
        return Ok(());
    }

    let image = snap.render(&world, &camera, &lines)?;
    if let Some(path) = output {
        image.save(path)?;
    }
    let mut render_only = Vec::with_capacity(frames);
    let mut with_readback = Vec::with_capacity(frames);
    for i in 0..frames + 10 {
        // Render only: the palette upload, the passes, and waiting for them.
        let t = Instant::now();
        render_once(&mut snap, &world, &camera, &mut palette);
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
