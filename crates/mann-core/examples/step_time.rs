//! Times one network step (one character, one thread) of a model on every
//! kernel this build runs, f32 and f16 weights: for comparing the `wasm32`
//! kernels, run under Node.js, with the native ones on the same machine.
//!
//! ```text
//! cargo run --release -p mann-core --example step_time [MODEL] [STEPS]
//! ```
//!
//! `MODEL` defaults to the built-in dog (8 experts × 512 hidden units); on
//! `wasm32-wasip1` the runner must let the program see the model's folder
//! (`.ci/wasm-tests` shows the Node.js runner; `MANN_WASI_ROOT` names it).

use std::path::PathBuf;
use std::time::Instant;

use mann_core::{Kernel, Mann, Precision};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args.next().map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/models/dog.safetensors"),
        PathBuf::from,
    );
    let steps: usize = args.next().map_or(Ok(200), |s| s.parse())?;
    let params = mann_core::io::load_model(&path)?;
    let arch = if cfg!(target_arch = "wasm32") { "wasm32" } else { std::env::consts::ARCH };
    println!(
        "{} ({} experts × {}), {arch}, {steps} steps",
        path.display(),
        params.config.experts,
        params.config.hidden
    );
    for precision in [Precision::F32, Precision::F16] {
        let mut net = Mann::new(&params, precision)?;
        let c = net.config().clone();
        let input: Vec<f32> = (0..net.row_inputs()).map(|i| ((i as f32) * 0.618).fract() - 0.5).collect();
        let (mut output, mut gating, mut scratch) = (vec![0.0; c.outputs], vec![0.0; c.experts], net.scratch());
        for kernel in Kernel::ALL.into_iter().filter(|k| k.is_available()) {
            net.set_kernel(kernel)?;
            let mut times = Vec::with_capacity(steps);
            for step in 0..steps + 20 {
                let t = Instant::now();
                net.evaluate(&input, &mut output, &mut gating, &mut scratch)?;
                if step >= 20 {
                    times.push(t.elapsed().as_secs_f64() * 1e6);
                }
            }
            times.sort_by(f64::total_cmp);
            let (median, best) = (times[times.len() / 2], times[0]);
            println!("{kernel:>8} {precision}: median {median:7.0} µs, best {best:7.0} µs per step");
        }
    }
    Ok(())
}
