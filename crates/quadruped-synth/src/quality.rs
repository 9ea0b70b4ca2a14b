//! Quality measures of a take, computed from the clip's forward kinematics
//! (what a user of the BVH sees) against the generator's ground truth.

use std::collections::BTreeMap;

use motion::skeleton::mann;
use motion::{Action, ActionLabels, Kinematics, LabelRules, PawPenetration, PawSlip, RootTrajectory};
use serde::Serialize;

use crate::gait::Gait;
use crate::posture::PAW_HEIGHT_M;
use crate::take::Take;

/// Footfall statistics of one gait (strides of the left hind paw).
#[derive(Debug, Clone, Serialize)]
pub struct GaitStats {
    pub strides: usize,
    /// Touchdown phase of each paw within the left-hind stride (circular
    /// mean), paws in [`motion::LEGS`] order: left fore, right fore, left hind (0), right hind.
    /// Canter strides are given in the right-lead form ([`canter_right_lead_form`]).
    pub phase_offsets: [f32; 4],
    pub duty_factor: f32,
    pub stride_hz: f32,
    pub speed_mps: f32,
}

/// One stride of a paw: speed, stride frequency and duty factor.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct StrideSample {
    pub speed_mps: f32,
    pub stride_hz: f32,
    pub duty_factor: f32,
}

#[derive(Debug, Clone, Serialize)]
pub struct QualityReport {
    pub frames: usize,
    pub seconds: f32,
    /// Mean horizontal paw speed while in ground-truth contact (cm/s).
    pub contact_paw_speed_cm_s: f32,
    /// Largest horizontal paw speed while in contact (cm/s).
    pub contact_paw_speed_max_cm_s: f32,
    /// Deepest paw below its standing height (cm; 0 when none is below).
    pub max_penetration_cm: f32,
    /// Largest difference between a bone's length in the clip and in the skeleton (m).
    pub bone_length_error_m: f32,
    pub gaits: BTreeMap<String, GaitStats>,
    /// Share of frames where `motion`'s automatic labeller's dominant action
    /// equals the generator's.
    pub label_agreement: f32,
    /// Ground-truth mode mix and the labeller's, by action name.
    pub mode_mix: BTreeMap<String, f32>,
    pub labeller_mix: BTreeMap<String, f32>,
}

pub fn measure(take: &Take) -> QualityReport {
    let kin = take.clip.kinematics();
    let n = kin.frames();
    let fps = kin.fps;
    let (mut slip, mut penetration) = (PawSlip::default(), PawPenetration::default());
    let paws = |f: usize| mann::PAWS.map(|paw| kin.position(f, paw));
    for f in 0..n {
        for p in paws(f) {
            penetration.add(p.y, PAW_HEIGHT_M, 0.0);
        }
        if f > 0 {
            slip.add_paws(paws(f - 1), paws(f), take.contacts[f - 1], take.contacts[f], fps);
        }
    }
    let sk = &take.clip.skeleton;
    let mut bone_err = 0.0f32;
    for f in (0..n).step_by(7) {
        for j in 1..sk.len() {
            let p = sk.parents[j].unwrap_or(0);
            let l = (kin.position(f, j) - kin.position(f, p)).length();
            bone_err = bone_err.max((l - sk.bone_length(j)).abs());
        }
    }
    let root = RootTrajectory::from_kinematics(&kin);
    let auto = ActionLabels::detect(&kin, &root, &LabelRules::default());
    let agree = (0..n).filter(|&f| auto.dominant(f) == take.dominant(f)).count();
    let mix = take.mode_mix();
    let auto_mix = auto.shares();
    QualityReport {
        frames: n,
        seconds: n as f32 / fps,
        contact_paw_speed_cm_s: slip.mean_mps().unwrap_or(0.0) as f32 * 100.0,
        contact_paw_speed_max_cm_s: slip.max_mps * 100.0,
        max_penetration_cm: penetration.deepest_m * 100.0,
        bone_length_error_m: bone_err,
        gaits: gait_stats(take, &kin),
        label_agreement: agree as f32 / n.max(1) as f32,
        mode_mix: Action::ALL.iter().map(|a| (a.name().to_string(), mix[a.index()])).collect(),
        labeller_mix: auto_mix.iter().map(|(a, s)| (a.name().to_string(), s.share)).collect(),
    }
}

fn touchdowns(contacts: &[[bool; 4]], paw: usize) -> Vec<usize> {
    (1..contacts.len()).filter(|&f| contacts[f][paw] && !contacts[f - 1][paw]).collect()
}

/// Strides of the left hind paw from contacts, with the root speed of each.
pub fn strides(kin: &Kinematics, contacts: &[[bool; 4]]) -> Vec<(usize, usize, StrideSample)> {
    const LEFT_HIND: usize = 2;
    let td = touchdowns(contacts, LEFT_HIND);
    let fps = kin.fps;
    td.windows(2)
        .filter_map(|w| {
            let (a, b) = (w[0], w[1]);
            let frames = b - a;
            // Longer than 2 s is a pause, not a stride.
            if frames < 6 || frames as f32 > 2.0 * fps {
                return None;
            }
            let on = (a..b).filter(|&f| contacts[f][LEFT_HIND]).count();
            let d = kin.position(b, mann::HIPS) - kin.position(a, mann::HIPS);
            let dist = (d.x * d.x + d.z * d.z).sqrt();
            let secs = frames as f32 / fps;
            Some((
                a,
                b,
                StrideSample { speed_mps: dist / secs, stride_hz: 1.0 / secs, duty_factor: on as f32 / frames as f32 },
            ))
        })
        .collect()
}

fn gait_stats(take: &Take, kin: &Kinematics) -> BTreeMap<String, GaitStats> {
    let tds: Vec<Vec<usize>> = (0..4).map(|p| touchdowns(&take.contacts, p)).collect();
    let mut acc: BTreeMap<Gait, (Vec<[f32; 4]>, Vec<StrideSample>)> = BTreeMap::new();
    for (a, b, s) in strides(kin, &take.contacts) {
        let Some(g) = take.gaits[a] else { continue };
        if (a..=b).any(|f| take.gaits[f] != Some(g)) {
            continue;
        }
        let mut phases = [0.0; 4];
        let mut complete = true;
        for (p, td) in tds.iter().enumerate() {
            match td.iter().find(|&&t| t >= a && t < b) {
                Some(&t) => phases[p] = (t - a) as f32 / (b - a) as f32,
                None => complete = false,
            }
        }
        if complete {
            if g == Gait::Canter {
                phases = canter_right_lead_form(phases);
            }
            let e = acc.entry(g).or_default();
            e.0.push(phases);
            e.1.push(s);
        }
    }
    acc.into_iter()
        .map(|(g, (phases, samples))| {
            let k = samples.len() as f32;
            let phase_offsets = std::array::from_fn(|p| circular_mean(phases.iter().map(|x| x[p])));
            let stats = GaitStats {
                strides: samples.len(),
                phase_offsets,
                duty_factor: samples.iter().map(|s| s.duty_factor).sum::<f32>() / k,
                stride_hz: samples.iter().map(|s| s.stride_hz).sum::<f32>() / k,
                speed_mps: samples.iter().map(|s| s.speed_mps).sum::<f32>() / k,
            };
            (g.name().to_string(), stats)
        })
        .collect()
}

/// A canter stride's touchdown phases (relative to the left hind) in the
/// right-lead form: trailing hind 0, then the leading hind with the
/// trailing fore, then the leading fore. A left-lead stride (the right hind
/// trails, so it lands before the left hind: phase > 0.5) is mirrored, so
/// strides of both leads average to one meaningful figure.
pub fn canter_right_lead_form(phases: [f32; 4]) -> [f32; 4] {
    let [lf, rf, lh, rh] = phases;
    if rh <= 0.5 {
        return phases;
    }
    let rel = |p: f32| (p - rh).rem_euclid(1.0);
    [rel(rf), rel(lf), 0.0, rel(lh)]
}

/// Mean of phases in [0, 1) on the circle.
pub fn circular_mean(phases: impl Iterator<Item = f32>) -> f32 {
    let (mut s, mut c) = (0.0f32, 0.0f32);
    for p in phases {
        let a = p * std::f32::consts::TAU;
        s += a.sin();
        c += a.cos();
    }
    (s.atan2(c) / std::f32::consts::TAU).rem_euclid(1.0)
}

/// Distance between two phases on the circle (0–0.5).
pub fn phase_distance(a: f32, b: f32) -> f32 {
    let d = (a - b).rem_euclid(1.0);
    d.min(1.0 - d)
}

/// Sum of the root-space poses (x right, y up, z forward, as in
/// `poses/reference-poses.json`) of the frames `select` accepts, and their count.
pub fn root_space_pose_sum(take: &Take, select: impl Fn(usize) -> bool) -> (Vec<glam::Vec3>, usize) {
    let kin = take.clip.kinematics();
    let root = RootTrajectory::from_kinematics(&kin);
    let mut sum = vec![glam::Vec3::ZERO; kin.joints];
    let mut count = 0usize;
    for f in (0..kin.frames()).filter(|&f| select(f)) {
        let r = &root.frames[f];
        for (j, s) in sum.iter_mut().enumerate() {
            *s += r.point_to_local(kin.position(f, j));
        }
        count += 1;
    }
    (sum, count)
}

/// Mean root-space pose over the frames whose ground-truth weight of
/// `action` is at least 0.999; `None` when there are none.
pub fn mean_root_space_pose(take: &Take, action: Action) -> Option<Vec<glam::Vec3>> {
    let (sum, count) = root_space_pose_sum(take, |f| take.labels[f][action.index()] >= 0.999);
    (count > 0).then(|| sum.into_iter().map(|s| s / count as f32).collect())
}
