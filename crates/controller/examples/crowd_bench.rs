//! A crowd frame against the bare batch evaluation, alternated frame by
//! frame in one run so that a busy machine slows both alike:
//! `cargo run --release -p controller --no-default-features --example crowd_bench -- [MODEL] [DOGS] [THREADS] [FRAMES]`.
//! Prints medians and p90s of the whole crowd frame (steering, prepare,
//! network, apply), its network part, and one `CrowdEvaluator::evaluate`
//! of the same batch size on its own evaluator (what `mann bench --batch N
//! --threads T` times).

use std::sync::Arc;
use std::time::Instant;

use controller::{CharacterOptions, Crowd, CrowdSettings};
use glam::Vec3;
use mann_core::{CrowdEvaluator, Mann, Precision};

fn stats(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v[(v.len() - 1) * 9 / 10])
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let model_path = args.get(1).map(Into::into).unwrap_or_else(controller::default_model_path);
    let dogs: usize = args.get(2).map_or(Ok(128), |s| s.parse())?;
    let threads: usize = args.get(3).map_or(Ok(2), |s| s.parse())?;
    let frames: usize = args.get(4).map_or(Ok(1200), |s| s.parse())?;
    let model = Arc::new(Mann::new(&mann_core::io::load_model(&model_path)?, Precision::F32)?);
    let settings = CrowdSettings { threads, ..CrowdSettings::default() };
    let mut crowd = Crowd::new(model.clone(), CharacterOptions::default(), settings)?;
    crowd.resize(dogs, Vec3::ZERO)?;
    let c = model.config().clone();
    let mut bench = CrowdEvaluator::new(&model, dogs, threads)?;
    // The bench's rows: the crowd's first frame inputs are as good as any.
    let x = vec![0.1f32; dogs * c.inputs];
    let (mut y, mut g) = (vec![0.0; dogs * c.outputs], vec![0.0; dogs * c.experts]);
    for _ in 0..60 {
        crowd.step(None);
        bench.evaluate(&model, &x, &mut y, &mut g)?;
    }
    let (mut frame, mut network, mut batch) = (Vec::new(), Vec::new(), Vec::new());
    let (mut steer, mut prep, mut apply) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..frames {
        let r = crowd.step(None);
        frame.push(r.total_ms as f64);
        network.push(r.network_ms as f64);
        steer.push(r.steering_ms as f64);
        prep.push(r.prepare_ms as f64);
        apply.push(r.apply_ms as f64);
        let t = Instant::now();
        bench.evaluate(&model, &x, &mut y, &mut g)?;
        batch.push(t.elapsed().as_secs_f64() * 1000.0);
    }
    let (f, f90) = stats(frame);
    let (n, n90) = stats(network);
    let (b, b90) = stats(batch);
    println!(
        "{dogs} dogs, {threads} threads, {frames} frames ({} × {}, kernel {:?}): crowd frame {f:.3} ms (p90 {f90:.3}), \
         its network {n:.3} ms (p90 {n90:.3}); bare batch {b:.3} ms (p90 {b90:.3}); frame / batch {:.3}",
        c.experts,
        c.hidden,
        model.kernel(),
        f / b
    );
    println!(
        "  medians: steering {:.3} ms, prepare {:.3} ms, apply (with post-processing and separation) {:.3} ms",
        stats(steer).0,
        stats(prep).0,
        stats(apply).0
    );
    Ok(())
}
