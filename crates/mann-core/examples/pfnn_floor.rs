//! One character per step, PFNN against MANN-4 of the same hidden width (and
//! MANN-8, the paper's, for reference), each with the weight-streaming floor
//! of its own size, alternated step by step in one run so that a busy
//! machine slows all of them alike:
//! `cargo run --release -p mann-core --example pfnn_floor -- [hidden] [steps]`
//! (`mann bench --model-kind pfnn` gives the PFNN figure alone).
use std::time::Instant;

use mann_core::bench::stream_sum;
use mann_core::{Mann, MannConfig, MannParameters, Precision};

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let (hidden, steps) = (*args.first().unwrap_or(&512), *args.get(1).unwrap_or(&3000));
    let nets: Vec<Mann> =
        [MannConfig::paper_pfnn(hidden), MannConfig::paper_io(4, hidden), MannConfig::paper_io(8, hidden)]
            .into_iter()
            .map(|c| Mann::new(&MannParameters::random(c, 7), Precision::F32).unwrap())
            .collect();
    let mut scratch: Vec<_> = nets.iter().map(Mann::scratch).collect();
    let rows: Vec<Vec<f32>> =
        nets.iter().map(|n| (0..n.row_inputs()).map(|i| ((i as f32 * 0.618).fract() - 0.5) * 0.5).collect()).collect();
    let mut out: Vec<(Vec<f32>, Vec<f32>)> =
        nets.iter().map(|n| (vec![0.0; n.config().outputs], vec![0.0; n.config().experts])).collect();
    let bufs: Vec<Vec<f32>> =
        nets.iter().map(|n| (0..n.expert_weight_bytes() / 4).map(|i| i as f32 * 1e-9).collect()).collect();
    let mut times = vec![vec![]; 2 * nets.len()];
    for step in 0..steps + steps / 10 {
        for (k, net) in nets.iter().enumerate() {
            let (y, g) = &mut out[k];
            let t = Instant::now();
            net.evaluate(&rows[k], y, g, &mut scratch[k]).unwrap();
            let eval = t.elapsed().as_secs_f64() * 1e6;
            let t = Instant::now();
            std::hint::black_box(stream_sum(std::hint::black_box(&bufs[k])));
            let floor = t.elapsed().as_secs_f64() * 1e6;
            if step >= steps / 10 {
                times[2 * k].push(eval);
                times[2 * k + 1].push(floor);
            }
        }
    }
    let m: Vec<f64> = times.iter_mut().map(|t| median(t)).collect();
    println!(
        "{{\"hidden\":{hidden},\"steps\":{steps},\"pfnn_us\":{:.1},\"pfnn_floor_us\":{:.1},\"pfnn_ratio_to_floor\":{:.3},\
         \"mann4_us\":{:.1},\"mann4_floor_us\":{:.1},\"mann4_ratio_to_floor\":{:.3},\"pfnn_over_mann4\":{:.3},\
         \"mann8_us\":{:.1},\"mann8_ratio_to_floor\":{:.3},\"pfnn_weight_bytes\":{}}}",
        m[0],
        m[1],
        m[0] / m[1],
        m[2],
        m[3],
        m[2] / m[3],
        m[0] / m[2],
        m[4],
        m[4] / m[5],
        nets[0].expert_weight_bytes()
    );
}
