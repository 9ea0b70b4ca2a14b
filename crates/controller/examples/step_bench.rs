//! Times `Character::step` (whole frame: control, encode, network, decode,
//! post-processing) and the network evaluation inside it; then the
//! post-processing alone on flat ground and on the built-in hills, two dogs
//! stepped alternately so that both see the same machine load.
//!
//! `cargo run --release -p controller --example step_bench -- [MODEL] [FRAMES]`
//! (MODEL defaults to the built-in `assets/models/dog.safetensors`).

use std::path::PathBuf;
use std::time::Instant;

use std::sync::Arc;

use controller::{Character, CharacterOptions, ControlSignal, Gait, Terrain};
use glam::Vec2;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let model = args.next().map(PathBuf::from).unwrap_or_else(controller::default_model_path);
    let frames: usize = args.next().map(|s| s.parse()).transpose()?.unwrap_or(6000);
    let mut c = Character::load(&model, CharacterOptions::default())?;
    let k = c.gating_weights().len();
    let hidden = c.model().config().hidden;
    let signals = [
        ControlSignal { move_dir: Vec2::Y, turn: 0.0, gait: Gait::Trot, action: None },
        ControlSignal { move_dir: Vec2::new(0.5, 1.0), turn: 0.6, gait: Gait::Canter, action: None },
        ControlSignal::IDLE,
    ];
    for ik in [true, false] {
        c.reset();
        c.options_mut().ik = ik;
        let (mut step_ms, mut net_ms) = (Vec::with_capacity(frames), Vec::with_capacity(frames));
        for f in 0..frames {
            let s = &signals[(f / 300) % signals.len()];
            let t = Instant::now();
            let _ = c.step(s);
            step_ms.push(t.elapsed().as_secs_f64() * 1e3);
            net_ms.push(c.last_network_ms() as f64);
        }
        step_ms.sort_by(f64::total_cmp);
        net_ms.sort_by(f64::total_cmp);
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let pct = |v: &[f64], p: f64| v[((v.len() - 1) as f64 * p) as usize];
        println!(
            "{{\"model\": \"{}\", \"experts\": {k}, \"hidden\": {hidden}, \"ik\": {ik}, \"frames\": {frames}, \
             \"step_ms_mean\": {:.4}, \"step_ms_p50\": {:.4}, \"step_ms_p99\": {:.4}, \"network_ms_mean\": {:.4}}}",
            model.display(),
            mean(&step_ms),
            pct(&step_ms, 0.5),
            pct(&step_ms, 0.99),
            mean(&net_ms)
        );
    }
    // Post-processing on flat ground against on the hills, alternately.
    let mut hills = Character::load(&model, CharacterOptions::default())?;
    hills.set_terrain(Some(Arc::new(Terrain::built_in(terrain::BuiltIn::Hills))));
    c.options_mut().ik = true;
    c.reset();
    hills.reset();
    let (mut flat_ms, mut hills_ms) = (Vec::with_capacity(frames), Vec::with_capacity(frames));
    for f in 0..frames {
        let s = &signals[(f / 300) % signals.len()];
        let _ = c.step(s);
        flat_ms.push(c.last_postprocess_ms() as f64);
        let _ = hills.step(s);
        hills_ms.push(hills.last_postprocess_ms() as f64);
    }
    flat_ms.sort_by(f64::total_cmp);
    hills_ms.sort_by(f64::total_cmp);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let pct = |v: &[f64], p: f64| v[((v.len() - 1) as f64 * p) as usize];
    println!(
        "{{\"post_ms_flat_mean\": {:.4}, \"post_ms_flat_p99\": {:.4}, \"post_ms_hills_mean\": {:.4}, \"post_ms_hills_p50\": {:.4}, \"post_ms_hills_p99\": {:.4}}}",
        mean(&flat_ms),
        pct(&flat_ms, 0.99),
        mean(&hills_ms),
        pct(&hills_ms, 0.5),
        pct(&hills_ms, 0.99)
    );
    Ok(())
}
