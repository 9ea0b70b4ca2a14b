//! `mann eval --terrain T`: how the pose adapted to a terrain stands on it.
//!
//! Every script of the terrain folder (`assets/scripts/eval/terrain/`) runs
//! three times from a reset: on the terrain with IK, on it without IK, and
//! on flat ground with IK. The network's motion is the same in all three
//! (the terrain only changes what is shown), so frame f of one run is
//! compared with frame f of another.
//!
//! A paw counts as *planted* where the flat run shows it planted: from its
//! positions alone (`motion::stances`' rule: within 5 mm of its
//! 15th-percentile height for at least 4 frames, per script segment) or
//! flagged in contact. Heights are above the surface under the paw; a paw
//! standing on flat ground has its site `ground_m` above it (the settled
//! idle pose's paw height, `PostSettings::ground_m`).

use std::sync::Arc;

use anyhow::{Context, bail};
use controller::{Character, CharacterOptions, Script, Terrain};
use glam::Vec3;
use motion::MANN_FPS;
use motion::PawSlip;
use motion::skeleton::mann;
use motion::stances::percentile;
use serde_json::{Value, json};

use crate::eval_setup::{Args, fmt, read_scripts, segments};

/// Paws on ground steeper than this count as on a slope (degrees).
const SLOPE_DEG: f32 = 5.0;
/// The ramp bucket: the ground under the whole body within this of 12°.
const RAMP_DEG: (f32, f32) = (11.0, 13.0);

type Pose = [Vec3; 27];

struct Run {
    poses: Vec<Pose>,
    contacts: Vec<[bool; 4]>,
}

fn rollout(c: &mut Character, script: &Script) -> Run {
    c.reset();
    let n = (script.duration_s() * MANN_FPS).round() as usize;
    let (mut poses, mut contacts) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for f in 0..n {
        let _ = c.step(&script.signal_at(f as f32 / MANN_FPS));
        let mut p = [Vec3::ZERO; 27];
        p.copy_from_slice(c.joint_positions());
        poses.push(p);
        contacts.push(c.contacts());
    }
    Run { poses, contacts }
}

/// Planted paw-frames of a flat run: low by `motion::stances`' rule within
/// the frames `range`, or flagged in contact.
fn planted(flat: &Run, range: std::ops::Range<usize>, out: &mut [[bool; 4]]) {
    for f in range.clone() {
        out[f] = flat.contacts[f];
    }
    let rules = motion::stances::StanceRules::default();
    for (i, &paw) in mann::PAWS.iter().enumerate() {
        let h: Vec<f32> = flat.poses[range.clone()].iter().map(|p| p[paw].y).collect();
        for stance in motion::stances::stance_ranges(&h, &rules) {
            stance.for_each(|j| out[range.start + j][i] = true);
        }
    }
}

/// The measures of one group of frames (a gait, or everything).
#[derive(Default)]
struct Group {
    frames: usize,
    /// Planted paws' height above the standing height over the surface, terrain with IK and flat with IK (m).
    planted_terrain: Vec<f32>,
    planted_flat: Vec<f32>,
    /// |terrain − flat| of a planted paw's height above its ground, same frame (m).
    planted_gap: Vec<f32>,
    /// Every paw's site height above the surface, with and without IK (m).
    above_ik: Vec<f32>,
    above_no_ik: Vec<f32>,
    /// Hips height above the ground on the terrain minus on flat ground (m).
    hips_gap: Vec<f32>,
    /// Slip of paws flagged in contact (the flat-ground measure of `mann eval`).
    slip_ik: PawSlip,
    slip_no_ik: PawSlip,
    slip_flat: PawSlip,
    /// The same, only paws on ground steeper than `SLOPE_DEG`.
    slope_slip_ik: PawSlip,
    slope_slip_no_ik: PawSlip,
    /// Slip of planted paws (positions or flags), with IK on the terrain and on flat ground.
    planted_slip_ik: PawSlip,
    planted_slip_flat: PawSlip,
    /// Chest (Spine1) rise above the hips against flat ground, and what the slope implies (m).
    ramp_rise: Vec<f32>,
    ramp_implied: Vec<f32>,
    /// Chest rise on raised level ground (a plateau) against flat ground (m).
    plateau_rise: Vec<f32>,
}

fn mean(v: &[f32]) -> f64 {
    if v.is_empty() { f64::NAN } else { v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64 }
}

fn pct(v: &[f32], q: f32) -> f64 {
    if v.is_empty() { f64::NAN } else { percentile(v, q) as f64 }
}

/// How far below the surface a height above it is (0 above it).
fn depth(above: f64) -> f64 {
    (-above).max(0.0)
}

fn abs(v: &[f32]) -> Vec<f32> {
    v.iter().map(|x| x.abs()).collect()
}

impl Group {
    fn to_json(&self) -> Value {
        let cm = |x: f64| x * 100.0;
        let slip = |s: &PawSlip| cm(s.mean_mps().unwrap_or(f64::NAN));
        json!({
            "seconds": self.frames as f64 / MANN_FPS as f64,
            "planted_paw_frames": self.planted_terrain.len(),
            "planted_above_standing_cm": {
                "terrain_mean": cm(mean(&self.planted_terrain)), "terrain_mean_abs": cm(mean(&abs(&self.planted_terrain))),
                "flat_mean_abs": cm(mean(&abs(&self.planted_flat))), "terrain_p99_abs": cm(pct(&abs(&self.planted_terrain), 0.99)),
                "flat_mean": cm(mean(&self.planted_flat)), "flat_p99_abs": cm(pct(&abs(&self.planted_flat), 0.99)),
            },
            "planted_vs_flat_cm": {"mean": cm(mean(&self.planted_gap)), "p99": cm(pct(&self.planted_gap, 0.99)), "max": cm(pct(&self.planted_gap, 1.0))},
            // Depths below the surface; 0 when every paw is above it.
            "below_surface_cm": {
                "ik_p0_1": cm(depth(pct(&self.above_ik, 0.001))), "ik_deepest": cm(depth(pct(&self.above_ik, 0.0))),
                "no_ik_p0_1": cm(depth(pct(&self.above_no_ik, 0.001))), "no_ik_deepest": cm(depth(pct(&self.above_no_ik, 0.0))),
            },
            "hips_vs_flat_cm": {"mean": cm(mean(&self.hips_gap)), "max_abs": cm(pct(&abs(&self.hips_gap), 1.0))},
            "slip_cm_per_s": {
                "ik": slip(&self.slip_ik), "no_ik": slip(&self.slip_no_ik), "flat_ik": slip(&self.slip_flat),
                "slope_ik": slip(&self.slope_slip_ik), "slope_no_ik": slip(&self.slope_slip_no_ik),
                "slope_samples": self.slope_slip_ik.samples,
                "planted_ik": slip(&self.planted_slip_ik), "planted_flat_ik": slip(&self.planted_slip_flat),
            },
            "ramp": {
                "frames": self.ramp_rise.len(), "chest_rise_cm": cm(mean(&self.ramp_rise)),
                "implied_cm": cm(mean(&self.ramp_implied)),
                "plateau_frames": self.plateau_rise.len(), "plateau_rise_cm": cm(mean(&self.plateau_rise)),
            },
        })
    }
}

/// Adds frames `range` of one script's three runs to `g`.
#[allow(clippy::too_many_arguments)]
fn measure(
    g: &mut Group,
    t: &Terrain,
    ground_m: f32,
    ik: &Run,
    no_ik: &Run,
    flat: &Run,
    planted: &[[bool; 4]],
    range: std::ops::Range<usize>,
) {
    let surface = |p: Vec3| t.height(p.x, p.z);
    for f in range.clone() {
        g.frames += 1;
        for (i, &paw) in mann::PAWS.iter().enumerate() {
            let (p, q, r) = (ik.poses[f][paw], no_ik.poses[f][paw], flat.poses[f][paw]);
            g.above_ik.push(p.y - surface(p));
            g.above_no_ik.push(q.y - surface(q));
            if planted[f][i] {
                g.planted_terrain.push(p.y - surface(p) - ground_m);
                g.planted_flat.push(r.y - ground_m);
                g.planted_gap.push((p.y - surface(p) - r.y).abs());
            }
            if f == range.start {
                continue;
            }
            let step = |run: &Run, s: &mut PawSlip| s.add(run.poses[f - 1][paw], run.poses[f][paw], MANN_FPS);
            // The contact flags are the network's, the same in all three runs.
            if flat.contacts[f - 1][i] && flat.contacts[f][i] {
                step(ik, &mut g.slip_ik);
                step(no_ik, &mut g.slip_no_ik);
                step(flat, &mut g.slip_flat);
                if t.slope_deg(p.x, p.z) >= SLOPE_DEG {
                    step(ik, &mut g.slope_slip_ik);
                    step(no_ik, &mut g.slope_slip_no_ik);
                }
            }
            if planted[f - 1][i] && planted[f][i] {
                step(ik, &mut g.planted_slip_ik);
                step(flat, &mut g.planted_slip_flat);
            }
        }
        let (b, a) = (&ik.poses[f], &flat.poses[f]);
        g.hips_gap.push(b[mann::HIPS].y - surface(b[mann::HIPS]) - a[mann::HIPS].y);
        // The chest over the hips, against the same frame on flat ground.
        let rise = |p: &Pose| p[mann::SPINE1].y - p[mann::HIPS].y;
        let (hips, chest) = (b[mann::HIPS], b[mann::SPINE1]);
        let shoulders = 0.5 * (b[mann::LEFT_ARM] + b[mann::RIGHT_ARM]);
        let along = Vec3::new(shoulders.x - hips.x, 0.0, shoulders.z - hips.z).normalize_or_zero();
        // The ground under the body, from 20 cm behind the hips to 20 cm before the shoulders.
        let (back, front) = (hips - along * 0.2, shoulders + along * 0.2);
        let under = [back, hips, chest, shoulders, front].map(|p| t.slope_deg(p.x, p.z));
        let (lo, hi) = under.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), &s| (l.min(s), h.max(s)));
        if lo >= RAMP_DEG.0 && hi <= RAMP_DEG.1 {
            let run = Vec3::new(front.x - back.x, 0.0, front.z - back.z).length();
            let angle = ((surface(front) - surface(back)) / run.max(1e-3)).atan();
            g.ramp_rise.push(rise(b) - rise(a));
            g.ramp_implied.push((chest - hips).length() * angle.sin());
        } else if hi < 0.5 && surface(hips) > 0.3 {
            g.plateau_rise.push(rise(b) - rise(a));
        }
    }
}

fn evaluate_model(
    model: &mann_builtin::Source,
    terrain: &Arc<Terrain>,
    scripts: &[(String, Script)],
) -> anyhow::Result<Value> {
    let mut ik = crate::assets::character(model, CharacterOptions::default())?;
    ik.set_terrain(Some(terrain.clone()));
    let mut no_ik = crate::assets::character(model, CharacterOptions { ik: false, ..Default::default() })?;
    no_ik.set_terrain(Some(terrain.clone()));
    let mut flat = crate::assets::character(model, CharacterOptions::default())?;
    let ground_m = flat.options().post.ground_m;
    let mut groups: std::collections::BTreeMap<String, Group> = Default::default();
    let mut all = Group::default();
    let mut per_script = serde_json::Map::new();
    for (name, script) in scripts {
        let (a, b, c) = (rollout(&mut ik, script), rollout(&mut no_ik, script), rollout(&mut flat, script));
        let mut plant = vec![[false; 4]; c.poses.len()];
        let mut this = Group::default();
        for (s, e, sig) in segments(script, c.poses.len()) {
            planted(&c, s..e, &mut plant);
            let key = if sig.move_dir.length() > 0.0 && sig.action.is_none() {
                sig.gait.name().to_string()
            } else {
                "idle and actions".to_string()
            };
            let g = groups.entry(key).or_default();
            measure(g, terrain, ground_m, &a, &b, &c, &plant, s..e);
            measure(&mut all, terrain, ground_m, &a, &b, &c, &plant, s..e);
            measure(&mut this, terrain, ground_m, &a, &b, &c, &plant, s..e);
        }
        per_script.insert(name.clone(), this.to_json());
    }
    let mut by_group = serde_json::Map::new();
    for (k, g) in &groups {
        by_group.insert(k.clone(), g.to_json());
    }
    Ok(json!({
        "model": model.to_string(),
        "ground_m": ground_m,
        "all": all.to_json(),
        "groups": by_group,
        "scripts": per_script,
    }))
}

fn markdown(r: &Value, terrain: &str) -> String {
    let g = |v: &Value, p: &str| v.pointer(p).cloned().unwrap_or(Value::Null);
    let mut s = format!(
        "### {} on {terrain}\n\nPaw heights are above the surface under the paw; a paw standing on flat ground has its site {} cm \
         above it. *In contact*: flagged by the network's contact detection (as `mann eval` on flat ground); *planted*: \
         where the flat-ground run shows the paw planted, from its positions (`motion::stances`' rule) or flagged. \
         Columns are script segments by commanded gait (all frames of the segment), then everything.\n\n",
        g(r, "/model").as_str().unwrap_or("?"),
        fmt(&Value::from(g(r, "/ground_m").as_f64().unwrap_or(f64::NAN) * 100.0), 1)
    );
    let mut cols: Vec<(String, Value)> = Vec::new();
    if let Some(m) = g(r, "/groups").as_object() {
        cols.extend(m.iter().map(|(k, v)| (k.clone(), v.clone())));
    }
    cols.push(("all".into(), g(r, "/all")));
    s += "| measure |";
    cols.iter().for_each(|(k, _)| s += &format!(" {k} |"));
    s += "\n| --- |";
    cols.iter().for_each(|_| s += " ---: |");
    s += "\n";
    let rows: [(&str, &str, usize); 19] = [
        ("seconds", "/seconds", 0),
        ("planted paw above its standing height, mean (cm)", "/planted_above_standing_cm/terrain_mean", 2),
        ("… mean of its size (cm)", "/planted_above_standing_cm/terrain_mean_abs", 2),
        ("… on flat ground, mean of its size (cm)", "/planted_above_standing_cm/flat_mean_abs", 2),
        ("… 99th percentile of its size (cm)", "/planted_above_standing_cm/terrain_p99_abs", 2),
        ("… on flat ground, 99th percentile (cm)", "/planted_above_standing_cm/flat_p99_abs", 2),
        ("planted paw height vs flat ground, same frame, 99th pct (cm)", "/planted_vs_flat_cm/p99", 2),
        ("paw below the surface, 0.1st percentile, IK (cm)", "/below_surface_cm/ik_p0_1", 2),
        ("… deepest, IK (cm)", "/below_surface_cm/ik_deepest", 2),
        ("… 0.1st percentile, no IK (cm)", "/below_surface_cm/no_ik_p0_1", 2),
        ("hips above the ground vs flat ground, mean (cm)", "/hips_vs_flat_cm/mean", 2),
        ("… largest difference (cm)", "/hips_vs_flat_cm/max_abs", 2),
        ("slip in contact, IK (cm/s)", "/slip_cm_per_s/ik", 2),
        ("… no IK (cm/s)", "/slip_cm_per_s/no_ik", 2),
        ("… on flat ground, IK (cm/s)", "/slip_cm_per_s/flat_ik", 2),
        ("… on slopes over 5°, IK (cm/s)", "/slip_cm_per_s/slope_ik", 2),
        ("… on slopes over 5°, no IK (cm/s)", "/slip_cm_per_s/slope_no_ik", 2),
        ("slip of planted paws, IK (cm/s)", "/slip_cm_per_s/planted_ik", 2),
        ("… on flat ground, IK (cm/s)", "/slip_cm_per_s/planted_flat_ik", 2),
    ];
    for (label, p, d) in rows {
        s += &format!("| {label} |");
        cols.iter().for_each(|(_, v)| s += &format!(" {} |", fmt(&g(v, p), d)));
        s += "\n";
    }
    let all = g(r, "/all");
    let frames = g(&all, "/ramp/frames").as_u64().unwrap_or(0);
    if frames > 0 {
        s += &format!(
            "\nOn 11–13° slopes ({} frames with the ground under the whole body that steep): the chest \
             (Spine1) rises {} cm above the hips against flat ground, the slope along the body implies {} cm. ",
            frames,
            fmt(&g(&all, "/ramp/chest_rise_cm"), 2),
            fmt(&g(&all, "/ramp/implied_cm"), 2)
        );
    }
    let plateau = g(&all, "/ramp/plateau_frames").as_u64().unwrap_or(0);
    if plateau > 0 {
        s += &format!(
            "On raised level ground ({plateau} frames above 30 cm) it rises {} cm (level).",
            fmt(&g(&all, "/ramp/plateau_rise_cm"), 2)
        );
    }
    s += "\n\nPer script:\n\n| script | planted vs flat, 99th pct (cm) | below the surface, 0.1st pct (cm) | hips vs flat, largest (cm) | slip IK / no IK (cm/s) |\n| --- | ---: | ---: | ---: | ---: |\n";
    if let Some(m) = g(r, "/scripts").as_object() {
        for (name, v) in m {
            s += &format!(
                "| {name} | {} | {} | {} | {} / {} |\n",
                fmt(&g(v, "/planted_vs_flat_cm/p99"), 2),
                fmt(&g(v, "/below_surface_cm/ik_p0_1"), 2),
                fmt(&g(v, "/hips_vs_flat_cm/max_abs"), 2),
                fmt(&g(v, "/slip_cm_per_s/ik"), 2),
                fmt(&g(v, "/slip_cm_per_s/no_ik"), 2)
            );
        }
    }
    s
}

/// The terrain evaluation (`mann eval --terrain …`).
pub fn run(a: &Args) -> anyhow::Result<()> {
    let Some(terrain) = a.terrain.load()? else { bail!("--terrain: no terrain given") };
    let (scripts, from) = read_scripts(a.terrain_scripts.as_deref(), &mann_builtin::TERRAIN_EVAL_SCRIPTS)?;
    let models = a.model_sources();
    let mut results = Vec::new();
    for m in &models {
        tracing::info!("evaluating {} on {} with {} scripts from {from}", m, a.terrain.describe(), scripts.len());
        let r = evaluate_model(m, &terrain, &scripts)?;
        print!("{}", markdown(&r, &a.terrain.describe()));
        results.push(r);
    }
    if let Some(out) = &a.output {
        let text = serde_json::to_string_pretty(&Value::from(results))?;
        std::fs::write(out, text).with_context(|| format!("cannot write {}", out.display()))?;
    }
    Ok(())
}
