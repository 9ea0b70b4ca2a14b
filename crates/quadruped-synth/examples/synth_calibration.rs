//! Calibrate the procedural dog against real data (the numbers and plots of
//! `docs/synthetic-data.md`):
//!
//! * key poses (idle, sit, lie, stand and the gaits) against
//!   `poses/reference-poses.json`: mean joint distance in root space and
//!   joint heights, with side-view overlays;
//! * stride frequency and duty factor against speed, against the Labrador
//!   `walkrun` clips retargeted onto the MANN dog by `motion`.
//!
//! `MANN_SHARED_DATA=../shared/data cargo run --release -p quadruped-synth --example synth_calibration -- docs/img`
//!
//! The synthetic side is the first 20 clips of `mann synth --seed 1`
//! (40 minutes). The table measures both sides' strides with `motion`'s
//! contact detector (height-first thresholds, below) and also gives the
//! generator's ground-truth strides; the plots show the Labrador (red,
//! detected), the generator's ground truth (blue) and its model curve (grey).
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use glam::Vec3;
use motion::{Action, ContactThresholds, FootContacts, RigMap, load_mann_clip};
use quadruped_synth::corpus::clip_seed;
use quadruped_synth::quality::{StrideSample, root_space_pose_sum, strides};
use quadruped_synth::{Gait, GaitPattern, Take, TakeConfig, render, stride_frequency_hz};

type Error = Box<dyn std::error::Error>;
/// Which frames of a take show a pose.
type Selector = Box<dyn Fn(&Take, usize) -> bool>;

const WALKRUN: [&str; 3] = ["dog_quad_walkrun_001.bvh", "dog_quad_walkrun_005.bvh", "dog_quad_walkrun_006.bvh"];

fn main() -> Result<(), Error> {
    let out = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "docs/img".into()));
    let Some(shared) = std::env::var_os("MANN_SHARED_DATA").map(PathBuf::from) else {
        return Err("set MANN_SHARED_DATA to the shared data folder (../shared/data)".into());
    };
    let takes: Vec<Take> = (0..20).map(|i| Take::generate(clip_seed(1, i), &TakeConfig::default())).collect();
    poses(&shared, &takes, &out)?;
    gaits(&shared, &takes, &out)?;
    Ok(())
}

fn read_reference(shared: &Path) -> Result<BTreeMap<String, Vec<Vec3>>, Error> {
    let path = shared.join("poses/reference-poses.json");
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path)?)?;
    let poses = json["poses"].as_object().ok_or("reference-poses.json: no \"poses\" object")?;
    let mut out = BTreeMap::new();
    for (name, joints) in poses {
        let mut pose = Vec::with_capacity(27);
        for j in motion::MANN_JOINTS {
            let v = joints[j].as_array().ok_or_else(|| format!("{}: {name} has no joint {j}", path.display()))?;
            let c = |i: usize| v.get(i).and_then(|x| x.as_f64()).unwrap_or(0.0) as f32;
            pose.push(Vec3::new(c(0), c(1), c(2)));
        }
        out.insert(name.clone(), pose);
    }
    Ok(out)
}

fn mean_pose(takes: &[Take], select: &dyn Fn(&Take, usize) -> bool) -> Option<Vec<Vec3>> {
    let mut sum = vec![Vec3::ZERO; 27];
    let mut count = 0;
    for t in takes {
        let (s, n) = root_space_pose_sum(t, |f| select(t, f));
        for (a, b) in sum.iter_mut().zip(s) {
            *a += b;
        }
        count += n;
    }
    (count > 0).then(|| sum.into_iter().map(|s| s / count as f32).collect())
}

/// The pose averaged with its mirror image (left and right joints swapped, x negated).
fn symmetrised(pose: &[Vec3], sk: &motion::Skeleton) -> Vec<Vec3> {
    (0..pose.len())
        .map(|j| {
            let name = &sk.names[j];
            let twin = if let Some(rest) = name.strip_prefix("Left") {
                sk.index_of(&format!("Right{rest}"))
            } else if let Some(rest) = name.strip_prefix("Right") {
                sk.index_of(&format!("Left{rest}"))
            } else {
                Some(j)
            };
            let m = pose[twin.unwrap_or(j)];
            (pose[j] + Vec3::new(-m.x, m.y, m.z)) * 0.5
        })
        .collect()
}

fn poses(shared: &Path, takes: &[Take], out: &Path) -> Result<(), Error> {
    let reference = read_reference(shared)?;
    let sk = motion::Skeleton::mann();
    let pure = |a: Action| move |t: &Take, f: usize| t.labels[f][a.index()] >= 0.999;
    let gait = |g: Gait| move |t: &Take, f: usize| t.gaits[f] == Some(g) && t.labels[f][Action::Move.index()] >= 0.999;
    let selectors: Vec<(&str, Selector)> = vec![
        ("idle", Box::new(pure(Action::Idle))),
        ("sit", Box::new(pure(Action::Sit))),
        ("lie", Box::new(pure(Action::Lie))),
        ("stand", Box::new(pure(Action::Stand))),
        ("walk", Box::new(gait(Gait::Walk))),
        ("pace", Box::new(gait(Gait::Pace))),
        ("trot", Box::new(gait(Gait::Trot))),
        ("canter", Box::new(gait(Gait::Canter))),
        ("jump", Box::new(pure(Action::Jump))),
    ];
    let shown = ["Hips", "Spine1", "Neck", "Head", "HeadSite", "Tail1Site"];
    println!("## Key poses (root space, metres)\n");
    println!(
        "| pose | mean joint distance | to the symmetrised pose | {} |",
        shown.map(|s| format!("{s} height real / synth")).join(" | ")
    );
    println!("|---|---:|---:|{}", "---:|".repeat(shown.len()));
    let mut pairs = Vec::new();
    let mut worst = Vec::new();
    for (name, select) in &selectors {
        let (Some(real), Some(synth)) = (reference.get(*name), mean_pose(takes, select.as_ref())) else { continue };
        let d: Vec<f32> = real.iter().zip(&synth).map(|(a, b)| (*a - *b).length()).collect();
        let mean = d.iter().sum::<f32>() / d.len() as f32;
        // The generator has no side preference (and the corpus is mirrored for
        // training); the captured dog does (it sits on one hip, tail to one
        // side). Against the left/right-averaged reference too.
        let sym = symmetrised(real, &sk);
        let mean_sym = sym.iter().zip(&synth).map(|(a, b)| (*a - *b).length()).sum::<f32>() / 27.0;
        let heights: Vec<String> = shown
            .iter()
            .map(|j| {
                let i = sk.index_of(j).unwrap_or(0);
                format!("{:.2} / {:.2}", real[i].y, synth[i].y)
            })
            .collect();
        println!("| {name} | {:.3} | {:.3} | {} |", mean, mean_sym, heights.join(" | "));
        let mut order: Vec<usize> = (0..27).collect();
        order.sort_by(|&a, &b| d[b].total_cmp(&d[a]));
        worst.push(format!(
            "{name}: {}",
            order[..4].iter().map(|&j| format!("{} {:.3}", sk.names[j], d[j])).collect::<Vec<_>>().join(", ")
        ));
        if std::env::var_os("CALIBRATE_VERBOSE").is_some() {
            for j in 0..27 {
                eprintln!(
                    "{name} {:<14} real {:6.3?} synth {:6.3?}",
                    sk.names[j],
                    real[j].to_array(),
                    synth[j].to_array()
                );
            }
        }
        pairs.push((name.to_string(), real.clone(), synth));
    }
    println!("\nLargest joint distances (m):\n");
    for w in worst {
        println!("- {w}");
    }
    let view = |names: &[&str]| -> Vec<(&str, &[Vec3], &[Vec3])> {
        names
            .iter()
            .filter_map(|n| pairs.iter().find(|p| p.0 == *n))
            .map(|p| (p.0.as_str(), p.1.as_slice(), p.2.as_slice()))
            .collect()
    };
    render::pose_overlay(
        &view(&["idle", "sit", "lie", "stand"]),
        &sk.names,
        &sk.parents,
        &out.join("synth-calib-poses.png"),
    )?;
    render::pose_overlay(
        &view(&["walk", "pace", "trot", "canter", "jump"]),
        &sk.names,
        &sk.parents,
        &out.join("synth-calib-gait-poses.png"),
    )?;
    Ok(())
}

/// Contacts by height first: the default detector's 0.3 m/s paw-speed gate
/// loses the retargeted Labrador's hind paws at a run (they skid a little
/// through the retarget's IK), which halves its duty factors above 1.5 m/s.
const STRIDE_CONTACTS: ContactThresholds = ContactThresholds::HEIGHT_FIRST;

fn samples(kin: &motion::Kinematics) -> Vec<StrideSample> {
    let contacts = FootContacts::detect(kin, &STRIDE_CONTACTS);
    strides(kin, &contacts.frames).into_iter().map(|s| s.2).filter(|s| s.speed_mps > 0.3).collect()
}

fn gaits(shared: &Path, takes: &[Take], out: &Path) -> Result<(), Error> {
    let rig = RigMap::read(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/rigs/labrador.toml"))?;
    let mut real = Vec::new();
    for clip in WALKRUN {
        let c = load_mann_clip(&shared.join("mocap/labrador").join(clip), Some(&rig))?;
        let kin = c.kinematics();
        if std::env::var_os("CALIBRATE_VERBOSE").is_some() {
            let contacts = FootContacts::detect(&kin, &STRIDE_CONTACTS);
            let n = contacts.frames.len().max(1);
            for p in 0..4 {
                let on = contacts.frames.iter().filter(|c| c[p]).count();
                let td = (1..n).filter(|&f| contacts.frames[f][p] && !contacts.frames[f - 1][p]).count();
                let paw = motion::skeleton::mann::PAWS[p];
                let mut h: Vec<f32> = (0..kin.frames()).map(|f| kin.position(f, paw).y).collect();
                h.sort_by(f32::total_cmp);
                eprintln!(
                    "{clip} paw {p}: contact {:.2}, {td} touchdowns, height p5 {:.3} p50 {:.3} p95 {:.3}",
                    on as f32 / n as f32,
                    h[h.len() / 20],
                    h[h.len() / 2],
                    h[h.len() * 19 / 20]
                );
            }
            for (a, b, s) in strides(&kin, &contacts.frames) {
                eprintln!(
                    "{clip} stride {a}-{b}: {:.2} m/s {:.2} Hz duty {:.2}",
                    s.speed_mps, s.stride_hz, s.duty_factor
                );
            }
        }
        real.extend(samples(&kin));
    }
    let synth: Vec<StrideSample> = takes.iter().flat_map(|t| samples(&t.clip.kinematics())).collect();
    // The generator's own ground-truth contacts, for its duty factor as designed.
    let truth: Vec<StrideSample> =
        takes.iter().flat_map(|t| strides(&t.clip.kinematics(), &t.contacts)).map(|s| s.2).collect();
    let bins = [0.3, 0.6, 0.9, 1.2, 1.6, 2.0, 2.5, 3.0, 3.5, 4.5];
    println!("\n## Strides against speed (left hind strides, speed of the hips over the stride)\n");
    println!(
        "| speed (m/s) | Labrador strides | Hz | duty | synthetic strides | Hz | duty | ground truth: strides | Hz | duty |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for w in bins.windows(2) {
        let pick = |v: &[StrideSample]| -> Vec<StrideSample> {
            v.iter().copied().filter(|s| s.speed_mps >= w[0] && s.speed_mps < w[1]).collect()
        };
        let (r, s, t) = (pick(&real), pick(&synth), pick(&truth));
        let med = |v: &[StrideSample], f: fn(&StrideSample) -> f32| -> String {
            if v.is_empty() {
                return "–".into();
            }
            let mut x: Vec<f32> = v.iter().map(f).collect();
            x.sort_by(f32::total_cmp);
            format!("{:.2}", x[x.len() / 2])
        };
        println!(
            "| {:.1}–{:.1} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            w[0],
            w[1],
            r.len(),
            med(&r, |s| s.stride_hz),
            med(&r, |s| s.duty_factor),
            s.len(),
            med(&s, |s| s.stride_hz),
            med(&s, |s| s.duty_factor),
            t.len(),
            med(&t, |s| s.stride_hz),
            med(&t, |s| s.duty_factor)
        );
    }
    let pts =
        |v: &[StrideSample], f: fn(&StrideSample) -> f32| v.iter().map(|s| (s.speed_mps, f(s))).collect::<Vec<_>>();
    let model: Vec<(f32, f32)> = (0..450)
        .map(|i| {
            let v = i as f32 * 0.01;
            let g = Gait::for_speed(v, Gait::for_speed(v, Gait::Walk));
            (v, stride_frequency_hz(v, g.duty_factor(v)))
        })
        .collect();
    let model_duty: Vec<(f32, f32)> = (0..450)
        .map(|i| {
            let v = i as f32 * 0.01;
            (v, Gait::for_speed(v, Gait::for_speed(v, Gait::Walk)).duty_factor(v))
        })
        .collect();
    // Title, y axis, its top, the model's curve, what is measured, file name.
    type Plot<'a> = (&'a str, &'a str, f32, &'a [(f32, f32)], fn(&StrideSample) -> f32, &'a str);
    let plots: [Plot<'_>; 2] = [
        ("Stride frequency", "stride frequency (Hz)", 4.0, &model, |s| s.stride_hz, "stride-frequency"),
        (
            "Duty factor",
            "duty factor (share of the stride in contact)",
            1.0,
            &model_duty,
            |s| s.duty_factor,
            "duty-factor",
        ),
    ];
    for (title, y, top, model, measure, file) in plots {
        let axes = render::Axes {
            title: &format!("{title} against speed"),
            x: "speed of the hips (m/s)",
            y,
            x_range: (0.0, 4.5),
            y_range: (0.0, top),
        };
        let series = [model, &pts(&truth, measure), &pts(&real, measure)];
        stride_plot(&axes, series, &out.join(format!("synth-calib-{file}.png")))?;
    }
    println!("\n{} Labrador strides, {} synthetic strides; plots in {}", real.len(), synth.len(), out.display());
    Ok(())
}

/// The generator's model curve (grey), its ground-truth strides (blue) and
/// the Labrador's (red).
fn stride_plot(axes: &render::Axes<'_>, [model, truth, real]: [&[(f32, f32)]; 3], path: &Path) -> Result<(), Error> {
    use render::{Mark, Series};
    let series = [
        Series { label: "generator's model", points: model, colour: [120, 120, 120], mark: Mark::Line },
        Series { label: "generator (ground-truth contacts)", points: truth, colour: [40, 90, 200], mark: Mark::Dots },
        Series { label: "Labrador (retargeted mocap)", points: real, colour: [210, 60, 40], mark: Mark::Dots },
    ];
    Ok(render::scatter(axes, &series, path)?)
}
