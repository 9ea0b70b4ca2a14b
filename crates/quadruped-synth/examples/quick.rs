//! Generate a short take, print its quality report and render a strip.
use quadruped_synth::{Take, TakeConfig, measure, render};

fn main() {
    let secs: f32 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(60.0);
    let seed: u64 = std::env::args().nth(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let t0 = std::time::Instant::now();
    let take = Take::generate(seed, &TakeConfig { seconds: secs, ..Default::default() });
    let gen_s = t0.elapsed().as_secs_f32();
    let q = measure(&take);
    println!("generated {secs} s in {gen_s:.2} s");
    println!("{}", serde_json::to_string_pretty(&q).unwrap());
    diag(&take);
    let kin = take.clip.kinematics();
    let sk = &take.clip.skeleton;
    let frames: Vec<usize> = (0..12).map(|k| (k * take.frames() / 12).min(take.frames() - 1)).collect();
    render::skeleton_strip(&kin, &sk.names, &sk.parents, &frames, std::path::Path::new("/tmp/synth_quick.png"))
        .unwrap();
}

#[allow(dead_code)]
pub fn diag(take: &Take) {
    let kin = take.clip.kinematics();
    let paws = motion::skeleton::mann::PAWS;
    let mut by_label = std::collections::BTreeMap::<String, (f32, usize)>::new();
    for f in 1..take.frames() {
        for (i, &paw) in paws.iter().enumerate() {
            if take.contacts[f][i] && take.contacts[f - 1][i] {
                let d = kin.position(f, paw) - kin.position(f - 1, paw);
                let v = (d.x * d.x + d.z * d.z).sqrt() * motion::MANN_FPS;
                let key = format!("{:?}/{:?}/{}", take.dominant(f), take.gaits[f], if i < 2 { "fore" } else { "hind" });
                let e = by_label.entry(key).or_default();
                e.0 += v;
                e.1 += 1;
                if v > 0.5 && std::env::var("VERBOSE").is_ok() {
                    println!(
                        "f {f} paw {i} v {v:.3} {:?} {:?} speed {:.2}",
                        take.dominant(f),
                        take.gaits[f],
                        take.speed_mps[f]
                    );
                }
            }
        }
    }
    for (k, (s, n)) in by_label {
        println!("{k}: mean {:.2} cm/s over {n}", s / n as f32 * 100.0);
    }
}
