//! `mann crowd`: a crowd of dogs headless at 60 Hz, one batch evaluation
//! per frame. Reports frame times (the whole frame: steering, prepare,
//! network, apply) and soak checks (finite, separation, world bound,
//! stuck dogs); optionally one CSV row per dog per frame.

use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, bail};
use clap::Args as ClapArgs;
use controller::steering::{DogState, Steering};
use controller::{Behaviour, Character, CharacterOptions, Crowd, CrowdSettings, MAX_DOGS};
use glam::Vec3;
use indicatif::{ProgressBar, ProgressStyle};
use motion::MANN_FPS;

use crate::output::OutputFile;
use crate::terrain::TerrainArgs;

/// The longest run (s), as for scripts.
const MAX_SECONDS: f32 = controller::MAX_SCRIPT_DURATION_S;
/// Never use more than this share of the memory the system has available.
const MEMORY_SHARE: f64 = 0.5;

#[derive(ClapArgs, Debug)]
pub struct Args {
    /// Model file (.safetensors) or AI4Animation parameter folder [default: $MANN_MODEL, else the built-in dog model].
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Number of dogs (1 to 1024).
    #[arg(long)]
    pub dogs: usize,
    /// Simulated seconds (60 frames each).
    #[arg(long)]
    pub seconds: f32,
    /// Seeds the dogs' steering and spawn places.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Threads of the network evaluation.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// follow: a loose pack around a leader dog that wanders (it is not part
    /// of the crowd and not timed); wander: every dog on its own.
    #[arg(long, default_value = "follow", value_parser = ["follow", "wander"])]
    pub behaviour: String,
    /// New dogs appear within this distance of the origin (m).
    #[arg(long, default_value_t = 6.0)]
    pub spawn_radius_m: f32,
    /// The world: the square |x|, |z| ≤ this (m), and within the terrain.
    #[arg(long, default_value_t = 60.0)]
    pub world_half_extent_m: f32,
    /// Update-rate levels of detail: `on` (dogs far from the leader, or all
    /// of them when the budget is short, step every 2nd, 4th or 8th frame and
    /// coast in between) or `off` (every dog every frame).
    #[arg(long, default_value = "on", value_parser = ["on", "off"])]
    pub lod: String,
    /// Network + apply time a frame may take with levels of detail (ms).
    #[arg(long, default_value_t = controller::lod::DEFAULT_BUDGET_MS)]
    pub budget_ms: f32,
    /// Update intervals in frames (comma-separated, the first 1).
    #[arg(long, value_delimiter = ',', default_values_t = controller::lod::DEFAULT_INTERVALS)]
    pub intervals: Vec<u32>,
    /// Also measure the motion of the dogs at each update interval (foot
    /// slide per stance, clearance, duty, joint jerk), each dog under the
    /// interval it had most often, after the first 2 s (at most 256 dogs).
    #[arg(long)]
    pub quality: bool,
    /// Print one JSON object with the timings and soak checks.
    #[arg(long)]
    pub json: bool,
    /// CSV: one row per dog per frame (frame, dog, root, yaw, speed, actions, gating).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    #[command(flatten)]
    pub terrain: TerrainArgs,
}

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Available memory in bytes (Linux `MemAvailable`), if known.
fn available_memory() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

fn percentile(sorted: &[f32], p: f64) -> f32 {
    if sorted.is_empty() {
        return 0.0;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// Four decimals are plenty for a report (and read better than f32 noise).
fn r4(v: f32) -> f64 {
    (v as f64 * 1e4).round() / 1e4
}

fn sorted(mut v: Vec<f32>) -> Vec<f32> {
    v.sort_by(f32::total_cmp);
    v
}

/// The CSV header.
pub fn header(experts: usize) -> String {
    let mut h = String::from("frame,dog,root_x,root_z,root_yaw_deg,speed_mps");
    for a in motion::Action::ALL {
        h.push_str(&format!(",{}", a.name()));
    }
    for k in 0..experts {
        h.push_str(&format!(",gate_{k}"));
    }
    h
}

fn row(out: &mut String, frame: u64, dog: usize, c: &Character) {
    use std::fmt::Write as _;
    let p = c.root_position();
    let _ =
        write!(out, "{frame},{dog},{:.4},{:.4},{:.2},{:.3}", p.x, p.z, c.root_yaw_rad().to_degrees(), c.speed_mps());
    for w in c.action_weights() {
        let _ = write!(out, ",{w:.4}");
    }
    for g in c.gating_weights() {
        let _ = write!(out, ",{g:.4}");
    }
    out.push('\n');
}

pub fn run(a: Args) -> anyhow::Result<()> {
    // Bad counts and durations before anything is loaded.
    if a.dogs == 0 {
        bail!("--dogs 0: a crowd needs at least one dog");
    }
    if a.dogs > MAX_DOGS {
        bail!("--dogs {}: a crowd holds at most {MAX_DOGS} dogs", a.dogs);
    }
    if !(a.seconds.is_finite() && a.seconds > 0.0 && a.seconds <= MAX_SECONDS) {
        bail!("--seconds {}: expected more than 0 and at most {MAX_SECONDS}", a.seconds);
    }
    if a.threads == 0 || a.threads > 256 {
        bail!("--threads {}: expected 1 to 256", a.threads);
    }
    if !(a.spawn_radius_m.is_finite() && a.spawn_radius_m >= 0.0) {
        bail!("--spawn-radius-m {}: expected a distance of 0 or more", a.spawn_radius_m);
    }
    if !(a.world_half_extent_m.is_finite() && a.world_half_extent_m >= 2.0) {
        bail!("--world-half-extent-m {}: expected at least 2 m", a.world_half_extent_m);
    }
    let lod = if a.lod == "off" {
        controller::LodSettings::off()
    } else {
        let d = controller::LodSettings::default().distances_m;
        // One distance per interval after the first: 12, 24, 48, 96 m, doubling on.
        let distances_m =
            (1..a.intervals.len()).map(|i| d.get(i - 1).copied().unwrap_or(12.0 * (1 << (i - 1)) as f32)).collect();
        controller::LodSettings {
            budget_ms: Some(a.budget_ms),
            intervals: a.intervals.clone(),
            distances_m,
            fixed_costs_ms: None,
        }
    };
    lod.validate().map_err(|e| anyhow::anyhow!("--budget-ms/--intervals: {e}"))?;
    if a.quality && a.dogs > 256 {
        bail!("--quality records every dog's joints: at most 256 dogs (--dogs {})", a.dogs);
    }
    let terrain = a.terrain.load()?;
    let source = crate::assets::model_source(a.model.as_deref());
    let model = Arc::new(crate::assets::network(&source)?);
    let need = Crowd::bytes_needed(&model, a.dogs);
    let limit = available_memory().map_or(4 << 30, |m| (m as f64 * MEMORY_SHARE) as u64);
    if need > limit {
        bail!(
            "{} dogs of {source} need about {} MiB, more than the {} MiB allowed (half the available memory)",
            a.dogs,
            need >> 20,
            limit >> 20
        );
    }
    let behaviour = if a.behaviour == "wander" { Behaviour::Wander } else { Behaviour::Follow };
    let settings = CrowdSettings {
        behaviour,
        spawn_radius_m: a.spawn_radius_m,
        seed: a.seed,
        threads: a.threads,
        world_half_extent_m: a.world_half_extent_m,
        lod: lod.clone(),
    };
    let options = CharacterOptions::default();
    let mut crowd =
        Crowd::new(model.clone(), options, settings).map_err(|e| crate::assets::controller_error(&source, e))?;
    crowd.set_terrain(terrain.clone());
    crowd.resize(a.dogs, Vec3::ZERO)?;
    let spawn: Vec<Vec3> = crowd.dogs().iter().map(Character::root_position).collect();
    // The leader the pack follows: an ordinary character wandering by the same steering.
    let mut leader = match behaviour {
        Behaviour::Follow => {
            let mut c = Character::new(model.clone(), options)?;
            c.set_terrain(terrain.clone());
            Some((c, Steering::new(a.seed ^ 0x5EED_1EAD, usize::MAX)))
        }
        Behaviour::Wander => None,
    };

    let mut csv = match &a.output {
        Some(path) => {
            let out = OutputFile::create(path)?;
            let file = out.file().try_clone().with_context(|| format!("writing {}", path.display()))?;
            let mut w = BufWriter::with_capacity(1 << 20, file);
            writeln!(w, "{}", header(crowd.dogs()[0].experts()))
                .with_context(|| format!("writing {}", path.display()))?;
            Some((out, w))
        }
        None => None,
    };
    if let Err(e) = ctrlc::set_handler(|| INTERRUPTED.store(true, Ordering::SeqCst)) {
        tracing::warn!("no Ctrl-C handler ({e}): an interrupted run leaves its temporary file");
    }

    let frames = (a.seconds * MANN_FPS).round().max(1.0) as usize;
    let bar = ProgressBar::new(frames as u64);
    bar.set_style(
        ProgressStyle::with_template("[{elapsed_precise}] {bar:40} {pos}/{len} frames ({eta} left)")
            .context("progress bar template")?,
    );
    if frames < 600 {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let (mut total, mut network, mut steering, mut prepare, mut apply, mut separation) =
        (Vec::with_capacity(frames), Vec::with_capacity(frames), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut rejected, mut separated, mut returned) = (0usize, 0usize, 0usize);
    let (mut stepped, mut used, mut per_interval) =
        (0usize, Vec::with_capacity(frames), [0usize; controller::lod::MAX_LEVELS]);
    let mut min_separation = f32::INFINITY;
    let mut min_body_gap = f32::INFINITY;
    let mut all_finite = true;
    let mut max_from_spawn = 0.0f32;
    let mut outside = 0usize;
    let world = crowd.world();
    let mut line = String::with_capacity(1 << 16);
    let mut pack = Vec::with_capacity(a.dogs);
    // --quality: every dog's displayed joints per frame, and its frames at each interval.
    let mut tracks: Vec<Vec<[Vec3; 27]>> =
        if a.quality { vec![Vec::with_capacity(frames); a.dogs] } else { Vec::new() };
    let mut at_interval = vec![[0usize; controller::lod::MAX_LEVELS]; if a.quality { a.dogs } else { 0 }];
    for f in 0..frames {
        if INTERRUPTED.load(Ordering::SeqCst) {
            bar.abandon();
            bail!("interrupted after {f} frames{}", if a.output.is_some() { ": no CSV was written" } else { "" });
        }
        if let Some((c, s)) = &mut leader {
            // The leader wanders, minding the pack as a walker would.
            pack.clear();
            pack.extend(
                crowd.dogs().iter().map(|d| DogState::from_world(d.root_position(), d.root_direction(), d.speed_mps())),
            );
            let me = DogState::from_world(c.root_position(), c.root_direction(), c.speed_mps());
            let signal = s.control(&me, &pack, None, Behaviour::Wander, &world, 1.0 / MANN_FPS);
            let _ = c.step(&signal);
        }
        let r = crowd.step(leader.as_ref().map(|(c, _)| c));
        total.push(r.total_ms);
        network.push(r.network_ms);
        steering.push(r.steering_ms);
        prepare.push(r.prepare_ms);
        apply.push(r.apply_ms);
        separation.push(r.separation_ms);
        stepped += r.stepped;
        used.push(r.budget_used_ms);
        for (sum, n) in per_interval.iter_mut().zip(r.per_interval) {
            *sum += n;
        }
        rejected += r.rejected;
        separated += r.separated_pairs;
        returned += r.returned;
        min_separation = min_separation.min(r.min_separation_m);
        min_body_gap = min_body_gap.min(r.min_body_gap_m);
        for (d, start) in crowd.dogs().iter().zip(&spawn) {
            let p = d.root_position();
            all_finite &= p.is_finite() && d.joint_positions().iter().all(|j| j.is_finite());
            max_from_spawn = max_from_spawn.max(Vec3::new(p.x - start.x, 0.0, p.z - start.z).length());
            if !world.contains(glam::Vec2::new(p.x, p.z)) {
                outside += 1;
            }
        }
        if a.quality {
            for (i, d) in crowd.dogs().iter().enumerate() {
                let j = d.joint_positions();
                if j.len() == 27 {
                    tracks[i].push(std::array::from_fn(|k| j[k]));
                }
                let level = lod.intervals.iter().position(|&v| v == crowd.update_interval(i)).unwrap_or(0);
                at_interval[i][level] += 1;
            }
        }
        if let Some((out, w)) = &mut csv {
            line.clear();
            for (i, d) in crowd.dogs().iter().enumerate() {
                row(&mut line, f as u64, i, d);
            }
            w.write_all(line.as_bytes()).with_context(|| format!("writing {}", out.final_path().display()))?;
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    if let Some((out, mut w)) = csv {
        w.flush().with_context(|| format!("writing {}", out.final_path().display()))?;
        drop(w);
        let bytes = out.commit()?;
        tracing::info!(path = %a.output.as_ref().map(|p| p.display().to_string()).unwrap_or_default(), mib = bytes >> 20, "wrote the crowd CSV");
    }

    let longest_stuck = crowd.steering().iter().map(Steering::longest_stuck_s).fold(0.0f32, f32::max);
    let (total, network) = (sorted(total), sorted(network));
    let median = |v: Vec<f32>| percentile(&sorted(v), 0.5);
    let c = model.config();
    let report = serde_json::json!({
        "model": source.to_string(),
        "experts": c.experts,
        "hidden": c.hidden,
        "dogs": a.dogs,
        "frames": frames,
        "seconds": r4(frames as f32 / MANN_FPS),
        "threads": a.threads,
        "seed": a.seed,
        "behaviour": a.behaviour,
        "terrain": a.terrain.describe(),
        "median_ms_per_frame": r4(percentile(&total, 0.5)),
        "p90_ms_per_frame": r4(percentile(&total, 0.9)),
        "max_ms_per_frame": r4(percentile(&total, 1.0)),
        "network_ms_per_frame": r4(percentile(&network, 0.5)),
        "steering_ms_per_frame": r4(median(steering)),
        "prepare_ms_per_frame": r4(median(prepare)),
        "apply_ms_per_frame": r4(median(apply)),
        "separation_ms_per_frame": r4(median(separation)),
        "p10_ms_per_frame": r4(percentile(&total, 0.1)),
        "lod": a.lod,
        "budget_ms": lod.budget_ms,
        "intervals": lod.intervals,
        "budget_used_ms_per_frame": r4(median(used.clone())),
        "p90_budget_used_ms_per_frame": r4(percentile(&sorted(used), 0.9)),
        "stepped_per_frame": r4(stepped as f32 / frames as f32),
        // Mean dogs at each interval over the frames.
        "dogs_per_interval": per_interval.iter().take(lod.intervals.len()).map(|&n| r4(n as f32 / frames as f32)).collect::<Vec<_>>(),
        "bytes_per_dog": Crowd::bytes_needed(&model, 1),
        "all_finite": all_finite,
        "rejected_frames": rejected,
        "min_separation_m": r4(min_separation),
        // Infinite (fewer than two dogs) is not JSON: null then.
        "min_body_gap_m": min_body_gap.is_finite().then(|| r4(min_body_gap)),
        "separation_pushes": separated,
        "world_half_extent_m": world.half_extent_m,
        "world_exits": outside,
        "returned_to_world": returned,
        "max_distance_from_spawn_m": r4(max_from_spawn),
        "longest_stuck_s": r4(longest_stuck),
    });
    let mut report = report;
    if a.quality {
        report["quality_by_interval"] = quality_by_interval(&tracks, &at_interval, &lod.intervals);
    }
    if a.json {
        println!("{report}");
    } else {
        println!(
            "{} dogs, {} frames: {:.2} ms per frame (median; p90 {:.2}), network {:.2} ms; \
             min separation {:.2} m, min body gap {:.3} m, longest stuck {:.1} s, {} world exits, {} rejected frames{}",
            a.dogs,
            frames,
            percentile(&total, 0.5),
            percentile(&total, 0.9),
            percentile(&network, 0.5),
            min_separation,
            min_body_gap,
            longest_stuck,
            outside,
            rejected,
            if all_finite { "" } else { "; NOT FINITE" }
        );
    }
    Ok(())
}

/// Names of the quality rows, one per interval.
const INTERVAL_NAMES: [&str; controller::lod::MAX_LEVELS] = ["level 0", "level 1", "level 2", "level 3", "level 4"];

/// The motion measures of the dogs at each update interval: each dog under
/// the interval it had most often, its joints after the first
/// [`crate::stances::SETTLE_S`]; the paws' stance measures as `mann eval`
/// takes them, and the mean joint jerk (m/s³, all 27 joints).
fn quality_by_interval(
    tracks: &[Vec<[Vec3; 27]>],
    at_interval: &[[usize; controller::lod::MAX_LEVELS]],
    intervals: &[u32],
) -> serde_json::Value {
    let settle = (crate::stances::SETTLE_S * MANN_FPS) as usize;
    let mut table = crate::stances::GaitTable::default();
    let mut jerk = [(0.0f64, 0usize, 0usize); controller::lod::MAX_LEVELS];
    for (track, counts) in tracks.iter().zip(at_interval) {
        let level = (0..intervals.len()).max_by_key(|&l| (counts[l], std::cmp::Reverse(l))).unwrap_or(0);
        let steady = &track[settle.min(track.len())..];
        table.add_named(INTERVAL_NAMES[level], steady);
        let (sum, samples, dogs) = &mut jerk[level];
        *dogs += 1;
        for w in steady.windows(4) {
            for (((a, b), c), d) in w[0].iter().zip(&w[1]).zip(&w[2]).zip(&w[3]) {
                let third = *d - 3.0 * *c + 3.0 * *b - *a;
                *sum += (third.length() * MANN_FPS * MANN_FPS * MANN_FPS) as f64;
                *samples += 1;
            }
        }
    }
    let paws = table.to_json();
    let mut out = serde_json::Map::new();
    for (l, &interval) in intervals.iter().enumerate() {
        let (sum, samples, dogs) = jerk[l];
        out.insert(
            interval.to_string(),
            serde_json::json!({
                "dogs": dogs,
                "joint_jerk_m_per_s3": (samples > 0).then(|| sum / samples as f64),
                "paws": paws.get(INTERVAL_NAMES[l]).cloned().unwrap_or(serde_json::Value::Null),
            }),
        );
    }
    serde_json::Value::Object(out)
}
