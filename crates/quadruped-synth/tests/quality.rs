//! The measured quality: planted paws, no penetration, exact bones,
//! footfall patterns per gait, the mode mix, and agreement with `motion`'s
//! automatic labeller. Measured on a corpus of default takes (what
//! `mann synth` writes: independent 120 s takes).

use std::sync::OnceLock;

use quadruped_synth::corpus::clip_seed;
use quadruped_synth::quality::{GaitStats, canter_right_lead_form, circular_mean, phase_distance};
use quadruped_synth::{QualityReport, Take, TakeConfig, measure};

/// 20 default takes of seed 1: 40 minutes, half of `mann synth --seed 1`.
fn reports() -> &'static [QualityReport] {
    static R: OnceLock<Vec<QualityReport>> = OnceLock::new();
    R.get_or_init(|| (0..20).map(|i| measure(&Take::generate(clip_seed(1, i), &TakeConfig::default()))).collect())
}

fn frames() -> f32 {
    reports().iter().map(|q| q.frames as f32).sum()
}

/// Pooled statistics of one gait over all takes.
fn gait(name: &str) -> (usize, [f32; 4], f32) {
    let stats: Vec<&GaitStats> = reports().iter().filter_map(|q| q.gaits.get(name)).collect();
    let strides: usize = stats.iter().map(|s| s.strides).sum();
    let phase = |p: usize| circular_mean(stats.iter().flat_map(|s| std::iter::repeat_n(s.phase_offsets[p], s.strides)));
    let duty = stats.iter().map(|s| s.duty_factor * s.strides as f32).sum::<f32>() / strides.max(1) as f32;
    let phases = [phase(0), phase(1), phase(2), phase(3)];
    eprintln!("{name}: {strides} strides, touchdowns LF RF LH RH {phases:.3?}, duty {duty:.3}");
    (strides, phases, duty)
}

const LF: usize = 0;
const RF: usize = 1;
const LH: usize = 2;
const RH: usize = 3;

#[test]
fn stance_paws_stay_planted() {
    let worst = reports().iter().map(|q| q.contact_paw_speed_cm_s).fold(0.0, f32::max);
    let mean = reports().iter().map(|q| q.contact_paw_speed_cm_s * q.frames as f32).sum::<f32>() / frames();
    eprintln!("paw speed in contact: {mean:.3} cm/s mean, worst take {worst:.3} cm/s");
    assert!(mean <= 0.5, "mean horizontal paw speed in contact {mean} cm/s > 0.5");
    assert!(worst <= 0.5, "a take slips {worst} cm/s on average");
}

#[test]
fn no_paw_below_the_ground() {
    let deepest = reports().iter().map(|q| q.max_penetration_cm).fold(0.0, f32::max);
    eprintln!("deepest paw: {deepest:.4} cm below the ground");
    assert!(deepest <= 0.5, "a paw goes {deepest} cm below the ground");
}

#[test]
fn bone_lengths_are_exact() {
    let err = reports().iter().map(|q| q.bone_length_error_m).fold(0.0, f32::max);
    eprintln!("largest bone length error {err:.2e} m");
    assert!(err < 1e-5, "a bone changes length by {err} m");
}

#[test]
fn trot_diagonal_pairs_together() {
    let (n, p, _) = gait("trot");
    assert!(n >= 50, "only {n} trot strides");
    assert!(phase_distance(p[LF], p[RH]) <= 0.05, "LF/RH {p:?}");
    assert!(phase_distance(p[RF], p[LH]) <= 0.05, "RF/LH {p:?}");
    assert!((phase_distance(p[LF], p[LH]) - 0.5).abs() <= 0.05, "lateral pairs not half a cycle apart: {p:?}");
}

#[test]
fn pace_lateral_pairs_together() {
    let (n, p, _) = gait("pace");
    assert!(n >= 20, "only {n} pace strides");
    assert!(phase_distance(p[LF], p[LH]) <= 0.05, "LF/LH {p:?}");
    assert!(phase_distance(p[RF], p[RH]) <= 0.05, "RF/RH {p:?}");
    assert!((phase_distance(p[LF], p[RF]) - 0.5).abs() <= 0.05, "sides not half a cycle apart: {p:?}");
}

#[test]
fn walk_is_a_four_beat_lateral_sequence() {
    let (n, p, duty) = gait("walk");
    assert!(n >= 50, "only {n} walk strides");
    // Left hind, left fore, right hind, right fore, a quarter cycle apart.
    for (paw, want) in [(LF, 0.25), (RH, 0.5), (RF, 0.75)] {
        assert!(phase_distance(p[paw], want) <= 0.05, "paw {paw} lands at {}, want {want}: {p:?}", p[paw]);
    }
    assert!((0.6..=0.75).contains(&duty), "walk duty factor {duty}");
}

#[test]
fn canter_is_three_beat() {
    let (n, p, duty) = gait("canter");
    assert!(n >= 20, "only {n} canter strides");
    // Right-lead form: trailing hind (0), then leading hind with trailing fore, then leading fore.
    assert!(phase_distance(p[RH], p[LF]) <= 0.05, "diagonal beat split: {p:?}");
    let beats = [p[LH], p[RH], p[RF]];
    assert!(beats[0] < beats[1] && beats[1] < beats[2], "beats out of order: {p:?}");
    for (a, b) in [(0, 1), (1, 2), (2, 0)] {
        assert!(phase_distance(beats[a], beats[b]) >= 0.15, "beats {a} and {b} too close: {p:?}");
    }
    assert!(duty < 0.45, "canter duty factor {duty}");
}

#[test]
fn canter_lead_normalisation() {
    // Left lead (right hind trails, at -0.3 = 0.7) mirrors onto the right-lead pattern.
    let left = canter_right_lead_form([0.3, 0.0, 0.0, 0.7]);
    for (a, b) in left.iter().zip([0.3, 0.6, 0.0, 0.3]) {
        assert!(phase_distance(*a, b) < 1e-5, "{left:?}");
    }
    assert_eq!(canter_right_lead_form([0.3, 0.6, 0.0, 0.3]), [0.3, 0.6, 0.0, 0.3]);
}

#[test]
fn mode_mix_near_the_target() {
    let target = [("idle", 0.28), ("move", 0.45), ("jump", 0.04), ("sit", 0.11), ("stand", 0.04), ("lie", 0.08)];
    let mut report = String::new();
    let mut worst: f32 = 0.0;
    for (name, want) in target {
        let got = reports().iter().map(|q| q.mode_mix[name] * q.frames as f32).sum::<f32>() / frames();
        report += &format!("{name} {:.1} % (target {:.0} %); ", got * 100.0, want * 100.0);
        // Within a third of the target share, and within 4 points.
        worst = worst.max(((got - want).abs() - (want / 3.0).min(0.04)).max(0.0));
    }
    eprintln!("mode mix: {report}");
    assert!(worst == 0.0, "mode mix off target: {report}");
}

#[test]
fn automatic_labeller_agrees() {
    let agree = reports().iter().map(|q| q.label_agreement * q.frames as f32).sum::<f32>() / frames();
    let worst = reports().iter().map(|q| q.label_agreement).fold(1.0, f32::min);
    eprintln!("labeller agreement {:.1} % of frames (worst take {:.1} %)", agree * 100.0, worst * 100.0);
    assert!(agree >= 0.9, "motion's labeller agrees on only {:.1} % of frames", agree * 100.0);
    assert!(worst >= 0.8, "a take agrees on only {:.1} %", worst * 100.0);
}
