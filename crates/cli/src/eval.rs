//! `mann eval`: measures a model in the character loop from the shipped
//! evaluation scripts (`assets/scripts/eval/*.json`) and a long random run:
//! paw slip in contact and ground penetration (with and without IK),
//! jitter, time to 90 % of a commanded speed, heading error, time to each
//! action's pose and its distance to the real pose, long-run stability and
//! how differently the experts are used per mode. Prints a Markdown report.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use controller::{Action, Character, CharacterOptions, ControlSignal, Gait, Script};
use glam::{Vec2, Vec3};
use motion::MANN_FPS;
use motion::{ActionWeights, MANN_JOINTS, PawPenetration, PawSlip, RootFrame};
use serde_json::{Value, json};

pub use crate::eval_setup::Args;
use crate::eval_setup::{fmt, read_scripts, segments};
use crate::stances::{self, GaitTable};

/// One frame of a rollout.
#[derive(Clone)]
struct Frame {
    signal: ControlSignal,
    root: RootFrame,
    target_direction: Vec3,
    speed: f32,
    actions: ActionWeights,
    gating: Vec<f32>,
    /// A PFNN's phase after the frame.
    phase: Option<f32>,
    contacts: [bool; 4],
    joints: [Vec3; 27],
}

fn record(c: &Character, signal: ControlSignal) -> Frame {
    let mut joints = [Vec3::ZERO; 27];
    joints.copy_from_slice(c.joint_positions());
    Frame {
        signal,
        root: RootFrame { position: c.root_position(), forward: c.root_direction() },
        target_direction: c.target_direction(),
        speed: c.speed_mps(),
        actions: c.action_weights(),
        gating: c.gating_weights().to_vec(),
        phase: c.phase(),
        contacts: c.contacts(),
        joints,
    }
}

fn rollout(c: &mut Character, script: &Script) -> Vec<Frame> {
    c.reset();
    let n = (script.duration_s() * MANN_FPS).round() as usize;
    (0..n)
        .map(|f| {
            let s = script.signal_at(f as f32 / MANN_FPS);
            let _ = c.step(&s);
            record(c, s)
        })
        .collect()
}

const PAWS: [usize; 4] = motion::skeleton::mann::PAWS;

/// Horizontal paw speed over consecutive frames in contact.
fn slip(frames: &[Frame]) -> PawSlip {
    let mut slip = PawSlip::default();
    for w in frames.windows(2) {
        let paws = |f: &Frame| PAWS.map(|p| f.joints[p]);
        slip.add_paws(paws(&w[0]), paws(&w[1]), w[0].contacts, w[1].contacts, MANN_FPS);
    }
    slip
}

/// Paws below the floor (y = 0).
fn penetration(frames: &[Frame]) -> PawPenetration {
    let mut pen = PawPenetration::default();
    for f in frames {
        for &p in &PAWS {
            // 1 mm tolerance: IK puts paws exactly on the floor, give or take rounding.
            pen.add(f.joints[p].y, 0.0, 0.001);
        }
    }
    pen
}

/// Sum of joint jerk magnitudes (m/s³) and the sample count.
fn jerk(frames: &[Frame]) -> (f64, usize) {
    let (mut sum, mut n) = (0.0f64, 0usize);
    for w in frames.windows(4) {
        for j in 0..27 {
            let d3 = w[3].joints[j] - 3.0 * w[2].joints[j] + 3.0 * w[1].joints[j] - w[0].joints[j];
            sum += (d3.length() * MANN_FPS * MANN_FPS * MANN_FPS) as f64;
            n += 1;
        }
    }
    (sum, n)
}

fn angle_deg(a: Vec3, b: Vec3) -> f32 {
    let (a, b) = (Vec2::new(a.x, a.z), Vec2::new(b.x, b.z));
    a.angle_to(b).to_degrees().abs()
}

type Pose = [Vec3; 27];

fn read_reference_poses(path: &Path) -> anyhow::Result<BTreeMap<String, Pose>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let v: Value = serde_json::from_str(&text).with_context(|| format!("{}: not valid JSON", path.display()))?;
    let poses =
        v.get("poses").and_then(Value::as_object).with_context(|| format!("{}: no `poses` object", path.display()))?;
    let mut out = BTreeMap::new();
    for (name, joints) in poses {
        let mut pose = [Vec3::ZERO; 27];
        for (j, joint) in MANN_JOINTS.iter().enumerate() {
            let a = joints
                .get(joint)
                .and_then(Value::as_array)
                .filter(|a| a.len() == 3)
                .with_context(|| format!("{}: poses.{name}.{joint}: expected [x, y, z]", path.display()))?;
            let c = |i: usize| a[i].as_f64().map(|x| x as f32).unwrap_or(f32::NAN);
            pose[j] = Vec3::new(c(0), c(1), c(2));
        }
        out.insert(name.clone(), pose);
    }
    Ok(out)
}

/// Mean joint distance (m) of a frame's root-space pose to a reference pose.
fn pose_distance(f: &Frame, reference: &Pose) -> f32 {
    let sum: f32 = f.joints.iter().zip(reference).map(|(j, r)| (f.root.point_to_local(*j) - *r).length()).sum();
    sum / 27.0
}

/// A deterministic random control sequence: a new command every 1–4 s.
fn random_signals(seconds: f32, seed: u64) -> Vec<ControlSignal> {
    let mut state = seed;
    let mut next = move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 33) as f32 / (1u64 << 31) as f32
    };
    let n = (seconds * MANN_FPS) as usize;
    let mut out = Vec::with_capacity(n);
    let mut signal = ControlSignal::IDLE;
    let mut left = 0usize;
    while out.len() < n {
        if left == 0 {
            left = ((1.0 + 3.0 * next()) * MANN_FPS) as usize;
            let gait = Gait::ALL[(next() * 4.0) as usize % 4];
            let r = next();
            signal = if r < 0.15 {
                ControlSignal::IDLE
            } else if r < 0.55 {
                ControlSignal { move_dir: Vec2::new(next() * 2.0 - 1.0, next()), turn: 0.0, gait, action: None }
            } else if r < 0.75 {
                ControlSignal { move_dir: Vec2::Y, turn: next() * 2.0 - 1.0, gait, action: None }
            } else {
                let action = [Action::Jump, Action::Sit, Action::Lie, Action::Stand][(next() * 4.0) as usize % 4];
                let move_dir = if action == Action::Jump { Vec2::Y } else { Vec2::ZERO };
                ControlSignal { move_dir, turn: 0.0, gait, action: Some(action) }
            };
        }
        out.push(signal);
        left -= 1;
    }
    out
}

/// Trot speed over the last 2 s of a 4-s trot and hips height after a 4-s sit, from the current state.
fn probe(c: &mut Character) -> (f32, f32) {
    let trot = ControlSignal { move_dir: Vec2::Y, turn: 0.0, gait: Gait::Trot, action: None };
    let mut speed = 0.0;
    for f in 0..240 {
        let _ = c.step(&trot);
        if f >= 120 {
            speed += c.speed_mps() / 120.0;
        }
    }
    for _ in 0..120 {
        let _ = c.step(&ControlSignal::IDLE);
    }
    let sit = ControlSignal { action: Some(Action::Sit), ..ControlSignal::IDLE };
    for _ in 0..240 {
        let _ = c.step(&sit);
    }
    (speed, c.joint_positions()[0].y)
}

/// The mode of a frame whose dominant action weighs more than 0.9: the
/// action's name, or the commanded gait's while moving.
fn mode_of(f: &Frame) -> Option<&'static str> {
    let top = f.actions.dominant();
    if f.actions[top] < 0.9 {
        return None;
    }
    Some(if top == Action::Move { f.signal.gait.name() } else { top.name() })
}

fn evaluate_model(
    model: &mann_builtin::Source,
    scripts: &[(String, Script)],
    references: Option<&BTreeMap<String, Pose>>,
    long_run_s: f32,
    corpus: &Value,
    pose_blend: f32,
) -> anyhow::Result<Value> {
    let load = crate::assets::character;
    let base = CharacterOptions { pose_blend, ..Default::default() };
    let mut ik = load(model, base)?;
    let mut raw = load(model, CharacterOptions { ik: false, ..base })?;
    // The network alone: no paw locking, no bone-length fixing.
    let mut net = load(model, CharacterOptions { ik: false, fixed_bone_lengths: false, ..base })?;
    let (mut stances_net, mut stances_post) = (GaitTable::default(), GaitTable::default());
    let k = ik.gating_weights().len();
    let (mut slip_ik, mut slip_raw) = (PawSlip::default(), PawSlip::default());
    let (mut jerk_ik, mut jerk_raw) = ((0.0, 0), (0.0, 0));
    let (mut pen_ik, mut pen_raw) = (PawPenetration::default(), PawPenetration::default());
    let add = |a: &mut (f64, usize), b: (f64, usize)| {
        a.0 += b.0;
        a.1 += b.1;
    };
    let mut speed_rows = Vec::new();
    let mut pose_rows = Vec::new();
    let mut jump_rows = Vec::new();
    let (mut steer_err, mut steer_n, mut drift_deg, mut drift_s) = (0.0f64, 0usize, 0.0f64, 0.0f64);
    let (mut turn_rate, mut turn_n) = (0.0f64, 0usize);
    let mut gating: BTreeMap<&'static str, (Vec<f64>, usize)> = BTreeMap::new();
    // A PFNN's phase advance per mode: summed cycles and frames.
    let mut phase_rate: BTreeMap<&'static str, (f64, usize)> = BTreeMap::new();
    for (name, script) in scripts {
        let a = rollout(&mut ik, script);
        let b = rollout(&mut raw, script);
        let alone = rollout(&mut net, script);
        slip_ik.merge(&slip(&a));
        slip_raw.merge(&slip(&b));
        add(&mut jerk_ik, jerk(&a));
        add(&mut jerk_raw, jerk(&b));
        pen_ik.merge(&penetration(&a));
        pen_raw.merge(&penetration(&b));
        for f in &a {
            if let Some(m) = mode_of(f) {
                let e = gating.entry(m).or_insert_with(|| (vec![0.0; k], 0));
                e.0.iter_mut().zip(&f.gating).for_each(|(s, g)| *s += *g as f64);
                e.1 += 1;
            }
        }
        for w in a.windows(2) {
            if let (Some(m), Some(p0), Some(p1)) = (mode_of(&w[1]), w[0].phase, w[1].phase) {
                let e = phase_rate.entry(m).or_insert((0.0, 0));
                e.0 += f64::from((p1 - p0).rem_euclid(1.0));
                e.1 += 1;
            }
        }
        for (s, e, sig) in segments(script, a.len()) {
            let t = |f: usize| (f - s) as f32 / MANN_FPS;
            match sig.requested_action() {
                Some(action @ (Action::Sit | Action::Lie | Action::Stand)) => {
                    let Some(reference) = references.and_then(|r| r.get(action.name())) else { continue };
                    let d: Vec<f32> = a[s..e].iter().map(|f| pose_distance(f, reference)).collect();
                    let tail = (MANN_FPS as usize).min(d.len());
                    let end = d[d.len() - tail..].iter().sum::<f32>() / tail as f32;
                    let goal = end + 0.1 * (d[0] - end);
                    let reached = d.iter().position(|&x| x <= goal).map(|i| i as f32 / MANN_FPS);
                    let last = &a[e - 1];
                    let hips = last.joints[0].y;
                    let head = last.joints[4].y;
                    pose_rows.push(json!({
                        "script": name, "action": action.name(), "at_s": s as f32 / MANN_FPS,
                        "speed_at_request_mps": a[s].speed,
                        "time_to_pose_s": reached, "distance_cm": end * 100.0, "start_distance_cm": d[0] * 100.0,
                        "hips_m": hips, "reference_hips_m": reference[0].y, "head_m": head, "reference_head_m": reference[4].y,
                        "weight": last.actions[action.index()],
                    }));
                }
                Some(Action::Jump) => {
                    let first = a[s..e].iter().position(|f| f.actions[Action::Jump.index()] > 0.5);
                    let end = (e + 90).min(a.len());
                    let peak = a[s..end].iter().map(|f| f.joints[0].y).fold(0.0f32, f32::max);
                    jump_rows.push(json!({
                        "script": name, "at_s": s as f32 / MANN_FPS, "speed_at_request_mps": a[s].speed,
                        "time_to_jump_s": first.map(|i| i as f32 / MANN_FPS), "peak_hips_m": peak,
                    }));
                }
                _ => {
                    let deflection = sig.move_dir.length().min(1.0);
                    if deflection > 0.0 && sig.turn == 0.0 {
                        let steady = (s + (stances::SETTLE_S * MANN_FPS) as usize).min(e);
                        let joints = |frames: &[Frame]| frames[steady..e].iter().map(|f| f.joints).collect::<Vec<_>>();
                        stances_net.add_segment(sig.gait, &joints(&alone));
                        stances_post.add_segment(sig.gait, &joints(&a));
                        let target = sig.gait.speed_mps() * deflection;
                        if a[s].speed < 0.5 * target {
                            let reached = (s..e).find(|&f| a[f].speed >= 0.9 * target).map(t);
                            let settle = (s + 3 * MANN_FPS as usize).min(e);
                            let mean = if e > settle {
                                a[settle..e].iter().map(|f| f.speed).sum::<f32>() / (e - settle) as f32
                            } else {
                                f32::NAN
                            };
                            speed_rows.push(json!({
                                "script": name, "at_s": s as f32 / MANN_FPS, "gait": sig.gait.name(), "target_mps": target,
                                "time_to_90_s": reached, "steady_mps": mean,
                            }));
                        }
                        // Straight segments, after 1.5 s of settling: heading error to the
                        // commanded (held) direction, and drift.
                        let from = s + (1.5 * MANN_FPS) as usize;
                        if e > from + 30 {
                            drift_deg += angle_deg(a[from].root.forward, a[e - 1].root.forward) as f64;
                            drift_s += (e - 1 - from) as f64 / MANN_FPS as f64;
                            for f in &a[from..e] {
                                steer_err += angle_deg(f.root.forward, f.target_direction) as f64;
                                steer_n += 1;
                            }
                        }
                    }
                    if sig.turn.abs() == 1.0 && deflection > 0.0 && e > s + 60 {
                        // Turn rate at full turn input, after 0.5 s of settling.
                        let from = s + 30;
                        let mut sum = 0.0f64;
                        for w in a[from..e].windows(2) {
                            sum += angle_deg(w[0].root.forward, w[1].root.forward) as f64 * MANN_FPS as f64;
                        }
                        turn_rate += sum / (e - from - 1) as f64;
                        turn_n += 1;
                    }
                }
            }
        }
    }

    // Long run on random input.
    ik.reset();
    let signals = random_signals(long_run_s, 2018);
    let (mut finite, mut hips_sum, mut hips_sq) = (true, 0.0f64, 0.0f64);
    let mut first_bad = None;
    for (f, s) in signals.iter().enumerate() {
        let _ = ik.step(s);
        let ok = ik.joint_positions().iter().all(|p| p.is_finite() && p.abs().max_element() < 1e4)
            && ik.gating_weights().iter().all(|g| g.is_finite());
        if !ok && finite {
            finite = false;
            first_bad = Some(f);
        }
        let h = (ik.joint_positions()[0].y - 0.0) as f64;
        hips_sum += h;
        hips_sq += h * h;
    }
    let n = signals.len().max(1) as f64;
    let hips_std = (hips_sq / n - (hips_sum / n).powi(2)).max(0.0).sqrt();
    let rejected = ik.rejected_frames();
    let after = probe(&mut ik);
    ik.reset();
    let fresh = probe(&mut ik);

    let mean_gating: BTreeMap<&str, Vec<f64>> =
        gating.iter().map(|(m, (s, n))| (*m, s.iter().map(|v| v / *n as f64).collect())).collect();
    let mut distances = BTreeMap::new();
    let modes: Vec<&str> = mean_gating.keys().copied().collect();
    for (i, a) in modes.iter().enumerate() {
        for b in &modes[i + 1..] {
            let d: f64 = mean_gating[a].iter().zip(&mean_gating[b]).map(|(x, y)| (x - y).abs()).sum();
            distances.insert(format!("{a}-{b}"), d);
        }
    }
    let mean = |x: (f64, usize)| if x.1 == 0 { f64::NAN } else { x.0 / x.1 as f64 };
    // Cycles per second while each mode dominates (`null` for a MANN).
    let phase_hz = ik.phase().is_some().then(|| {
        phase_rate.iter().map(|(m, (s, n))| (*m, s / *n as f64 * f64::from(MANN_FPS))).collect::<BTreeMap<_, _>>()
    });
    Ok(json!({
        "model": model.to_string(),
        "kind": ik.kind().name(),
        "pose_blend": pose_blend,
        "experts": k,
        "hidden": ik.model().config().hidden,
        "slip_cm_per_s": {
            "ik": slip_ik.mean_mps().unwrap_or(f64::NAN) * 100.0,
            "no_ik": slip_raw.mean_mps().unwrap_or(f64::NAN) * 100.0,
            "contact_samples": slip_ik.samples,
        },
        "penetration": {
            "ik": {"deepest_cm": pen_ik.deepest_m * 100.0, "share_below_floor": pen_ik.share_below()},
            "no_ik": {"deepest_cm": pen_raw.deepest_m * 100.0, "share_below_floor": pen_raw.share_below()},
        },
        "jerk_m_per_s3": {"ik": mean(jerk_ik), "no_ik": mean(jerk_raw)},
        "speed": speed_rows,
        "heading": {
            "steering_error_deg": if steer_n == 0 { f64::NAN } else { steer_err / steer_n as f64 },
            "straight_drift_deg_per_s": if drift_s == 0.0 { f64::NAN } else { drift_deg / drift_s },
            "full_turn_rate_deg_per_s": if turn_n == 0 { f64::NAN } else { turn_rate / turn_n as f64 },
        },
        "poses": pose_rows,
        "jumps": jump_rows,
        "long_run": {
            "seconds": long_run_s, "finite": finite, "first_bad_frame": first_bad, "rejected_frames": rejected,
            "hips_height_std_m": hips_std,
            "trot_mps_after": after.0, "trot_mps_fresh": fresh.0, "sit_hips_m_after": after.1, "sit_hips_m_fresh": fresh.1,
        },
        "gating": {"mean_per_mode": mean_gating, "l1_distance": distances},
        "phase": {"rate_hz_per_mode": phase_hz},
        "stances": {"network": stances_net.to_json(), "post": stances_post.to_json(), "corpus": corpus.clone()},
    }))
}

fn markdown(r: &Value) -> String {
    let mut s = String::new();
    let g = |p: &str| r.pointer(p).cloned().unwrap_or(Value::Null);
    let what = if g("/kind").as_str() == Some("pfnn") { "PFNN, 4 control points" } else { "K" };
    let k = if what == "K" { format!(" = {}", g("/experts")) } else { String::new() };
    s += &format!("### {} ({what}{k}, H = {})\n\n", g("/model").as_str().unwrap_or("?"), g("/hidden"));
    if let Some(b) =
        g("/pose_blend").as_f64().filter(|b| (*b - f64::from(controller::constants::POSE_BLEND)).abs() > 1e-6)
    {
        s += &format!("Pose blend {b:.2} (the network's state takes this share of its predicted positions).\n\n");
    }
    s += "| measure | with IK | without IK |\n| --- | ---: | ---: |\n";
    s += &format!(
        "| paw slip in contact (cm/s) | {} | {} |\n",
        fmt(&g("/slip_cm_per_s/ik"), 2),
        fmt(&g("/slip_cm_per_s/no_ik"), 2)
    );
    s += &format!(
        "| deepest paw below the floor (cm) | {} | {} |\n",
        fmt(&g("/penetration/ik/deepest_cm"), 2),
        fmt(&g("/penetration/no_ik/deepest_cm"), 2)
    );
    s += &format!(
        "| paw-frames below the floor | {} % | {} % |\n",
        fmt(&Value::from(g("/penetration/ik/share_below_floor").as_f64().unwrap_or(f64::NAN) * 100.0), 1),
        fmt(&Value::from(g("/penetration/no_ik/share_below_floor").as_f64().unwrap_or(f64::NAN) * 100.0), 1)
    );
    s += &format!(
        "| mean joint jerk (m/s³) | {} | {} |\n\n",
        fmt(&g("/jerk_m_per_s3/ik"), 0),
        fmt(&g("/jerk_m_per_s3/no_ik"), 0)
    );
    s += "| gait (from standing) | script, at (s) | target (m/s) | time to 90 % (s) | steady speed (m/s) |\n| --- | --- | ---: | ---: | ---: |\n";
    for row in g("/speed").as_array().into_iter().flatten() {
        s += &format!(
            "| {} | {} {} | {} | {} | {} |\n",
            row["gait"].as_str().unwrap_or("?"),
            row["script"].as_str().unwrap_or("?"),
            fmt(&row["at_s"], 1),
            fmt(&row["target_mps"], 1),
            fmt(&row["time_to_90_s"], 2),
            fmt(&row["steady_mps"], 2)
        );
    }
    s += &format!(
        "\nHeading on straight runs: {}° mean error to the commanded direction, {}°/s drift; full turn input turns {}°/s.\n\n",
        fmt(&g("/heading/steering_error_deg"), 1),
        fmt(&g("/heading/straight_drift_deg_per_s"), 2),
        fmt(&g("/heading/full_turn_rate_deg_per_s"), 0)
    );
    s += "| action | requested at (m/s) | time to pose (s) | distance to real pose (cm) | hips (m), real | head (m), real |\n| --- | ---: | ---: | ---: | ---: | ---: |\n";
    for row in g("/poses").as_array().into_iter().flatten() {
        s += &format!(
            "| {} | {} | {} | {} (from {}) | {} / {} | {} / {} |\n",
            row["action"].as_str().unwrap_or("?"),
            fmt(&row["speed_at_request_mps"], 2),
            fmt(&row["time_to_pose_s"], 2),
            fmt(&row["distance_cm"], 1),
            fmt(&row["start_distance_cm"], 1),
            fmt(&row["hips_m"], 3),
            fmt(&row["reference_hips_m"], 3),
            fmt(&row["head_m"], 3),
            fmt(&row["reference_head_m"], 3)
        );
    }
    s += "\n| jump requested at (m/s) | time to jump weight > 0.5 (s) | peak hips (m) |\n| ---: | ---: | ---: |\n";
    for row in g("/jumps").as_array().into_iter().flatten() {
        s += &format!(
            "| {} | {} | {} |\n",
            fmt(&row["speed_at_request_mps"], 2),
            fmt(&row["time_to_jump_s"], 2),
            fmt(&row["peak_hips_m"], 3)
        );
    }
    s += &format!(
        "\nLong run: {} s of random input, finite: {}, frames with diverged network output: {}, hips height std {} m; trot probe {} m/s after (fresh {}), sit hips {} m after (fresh {}).\n\n",
        fmt(&g("/long_run/seconds"), 0),
        g("/long_run/finite"),
        g("/long_run/rejected_frames"),
        fmt(&g("/long_run/hips_height_std_m"), 3),
        fmt(&g("/long_run/trot_mps_after"), 2),
        fmt(&g("/long_run/trot_mps_fresh"), 2),
        fmt(&g("/long_run/sit_hips_m_after"), 3),
        fmt(&g("/long_run/sit_hips_m_fresh"), 3)
    );
    s += "Mean gating weights per mode (dominant action weight > 0.9):\n\n| mode | gating |\n| --- | --- |\n";
    if let Some(m) = g("/gating/mean_per_mode").as_object() {
        for (mode, v) in m {
            let w: Vec<String> = v.as_array().into_iter().flatten().map(|x| fmt(x, 2)).collect();
            s += &format!("| {mode} | {} |\n", w.join(" "));
        }
    }
    s += "\nL1 distance between mean gating vectors (0 = same use of the experts, 2 = disjoint):\n\n";
    if let Some(m) = g("/gating/l1_distance").as_object() {
        let items: Vec<String> = m.iter().map(|(k, v)| format!("{k} {}", fmt(v, 2))).collect();
        s += &items.join(", ");
        s += "\n";
    }
    if let Some(m) = g("/phase/rate_hz_per_mode").as_object() {
        // A PFNN: its "gating" are the Catmull-Rom coefficients of the phase.
        let items: Vec<String> = m.iter().map(|(k, v)| format!("{k} {}", fmt(v, 2))).collect();
        s += &format!("\nPFNN phase advance per mode (cycles/s): {}\n", items.join(", "));
    }
    s += "\nFoot contact from joint positions alone, on straight segments after 2 s of settling (`motion::stances`: \
          a paw is low within 5 mm of its 15th-percentile height, a stance is ≥ 4 low frames, slide is its horizontal \
          travel from its second to its second-to-last frame; touchdown and lift-off travel the horizontal path within \
          the band before and after that); *net* is the network alone, *post* after paw locking \
          and bone lengths, *corpus* the generator's takes at the same gait:\n\n";
    s += &stances::markdown(&[
        ("net", &g("/stances/network")),
        ("post", &g("/stances/post")),
        ("corpus", &g("/stances/corpus")),
    ]);
    s
}

pub fn run(a: Args) -> anyhow::Result<()> {
    if a.terrain.terrain.is_some() {
        return crate::terrain_eval::run(&a);
    }
    let (scripts, from) = read_scripts(a.scripts.as_deref(), &mann_builtin::EVAL_SCRIPTS)?;
    let references = match a
        .reference_poses
        .clone()
        .or_else(|| std::env::var_os("MANN_SHARED_DATA").map(|d| PathBuf::from(d).join("poses/reference-poses.json")))
    {
        Some(p) => Some(read_reference_poses(&p)?),
        None => {
            tracing::warn!("no reference poses (set MANN_SHARED_DATA or --reference-poses): pose distances skipped");
            None
        }
    };
    let models = a.model_sources();
    tracing::info!("measuring the stances of {} min of generated takes (seed {})", a.corpus_minutes, a.corpus_seed);
    let corpus = stances::default_corpus_table(a.corpus_minutes, a.corpus_seed).to_json();
    let mut results = Vec::new();
    for m in &models {
        tracing::info!(
            "evaluating {} on {} scripts from {from} and {} s of random input",
            m,
            scripts.len(),
            a.long_run_s
        );
        if !(0.0..=1.0).contains(&a.pose_blend) {
            bail!("--pose-blend {} is not in [0, 1]", a.pose_blend);
        }
        let r = evaluate_model(m, &scripts, references.as_ref(), a.long_run_s, &corpus, a.pose_blend)?;
        print!("{}", markdown(&r));
        results.push(r);
    }
    if let Some(out) = &a.output {
        let text = serde_json::to_string_pretty(&Value::from(results))?;
        std::fs::write(out, text).with_context(|| format!("cannot write {}", out.display()))?;
    }
    Ok(())
}
