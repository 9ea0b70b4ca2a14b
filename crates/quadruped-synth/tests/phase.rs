//! The ground-truth gait phase: cyclic, continuous, 0 at the left fore
//! paw's touchdown, held outside locomotion; and `motion`'s phase from
//! contacts agrees with it at a trot, for a clip and for its mirror.

use motion::phase::{GaitPhase, PhaseFile, PhaseRules, phase_delta};
use motion::{Action, Gait};
use quadruped_synth::{Take, TakeConfig};

/// `a − b` round the cycle, in [−0.5, 0.5).
fn signed(a: f32, b: f32) -> f32 {
    let d = phase_delta(b, a);
    if d >= 0.5 { d - 1.0 } else { d }
}

fn take() -> Take {
    Take::generate(1, &TakeConfig { seconds: 120.0, ..Default::default() })
}

/// The 5th, 50th and 95th percentiles.
fn spread(mut v: Vec<f32>) -> [f32; 3] {
    v.sort_by(f32::total_cmp);
    [0.05, 0.5, 0.95].map(|q| v[((v.len() - 1) as f32 * q).round() as usize])
}

#[test]
fn truth_is_a_cyclic_phase_zero_at_the_fore_paws_touchdowns() {
    let take = take();
    let file = take.phase_file();
    for side in [&file.left_fore, &file.right_fore] {
        side.check().expect("phases in [0, 1), no jumps");
        assert_eq!(side.len(), take.frames());
    }
    // It goes round: many wraps from near 1 to near 0.
    let wraps = (1..take.frames()).filter(|&f| file.left_fore.phase[f] < file.left_fore.phase[f - 1]).count();
    assert!(wraps > 50, "{wraps} cycles in 2 minutes");
    // Held (increment exactly 0) while sitting, lying or rearing.
    let still: Vec<usize> = (0..take.frames() - 1)
        .filter(|&f| [Action::Sit, Action::Lie, Action::Stand].iter().any(|&a| take.labels[f][a] > 0.999))
        .collect();
    assert!(still.len() > 600, "{} still frames", still.len());
    assert!(still.iter().all(|&f| file.left_fore.increment(f) == 0.0 && file.right_fore.increment(f) == 0.0));
    // Each fore paw touches down (ground truth) at its phase 0 in a steady
    // gait: within the frame that the swing ends in, so up to a frame late.
    for (paw, side) in [(0, &file.left_fore), (1, &file.right_fore)] {
        let frames_late: Vec<f32> = (30..take.frames())
            .filter(|&f| take.contacts[f][paw] && !take.contacts[f - 1][paw])
            .filter(|&f| (f - 30..f).all(|g| take.gaits[g].is_some() && take.gaits[g] == take.gaits[f]))
            .map(|f| signed(side.phase[f], 0.0) / side.increment(f).max(1e-6))
            .collect();
        assert!(frames_late.len() > 50, "{} touchdowns", frames_late.len());
        let [p5, median, p95] = spread(frames_late);
        eprintln!("paw {paw}: touchdown at phase 0 + {median:.2} frames (5 %: {p5:.2}, 95 %: {p95:.2})");
        assert!(p5 > -0.1 && median < 1.0 && p95 < 2.0, "{p5} {median} {p95} frames");
    }
}

/// How many frames the contact phase lags the truth at frames of a steady
/// trot (5th, 50th, 95th percentile) and how many frames were compared.
fn lag(derived: &GaitPhase, truth: &GaitPhase, take: &Take) -> ([f32; 3], usize) {
    let d: Vec<f32> = (60..take.frames() - 60)
        .filter(|&f| (f - 60..f + 60).all(|g| take.gaits[g] == Some(Gait::Trot)))
        .map(|f| signed(truth.phase[f], derived.phase[f]) / truth.increment(f).max(1e-6))
        .collect();
    let n = d.len();
    (spread(d), n)
}

#[test]
fn phase_from_contacts_agrees_with_the_truth_at_a_trot_and_in_the_mirror() {
    let take = take();
    let PhaseFile { left_fore, right_fore } = take.phase_file();
    let rules = PhaseRules::default();
    for (clip, truth, other) in
        [(take.clip.clone(), &left_fore, &right_fore), (take.clip.mirrored(), &right_fore, &left_fore)]
    {
        // The mirrored clip's own left fore paw is the original's right fore paw.
        let derived = GaitPhase::from_clip(&clip.kinematics(), &rules);
        derived.check().unwrap();
        let ([p5, median, p95], n) = lag(&derived, truth, &take);
        eprintln!(
            "trot, {n} frames: contact phase lags the truth by {median:.2} frames (5 %: {p5:.2}, 95 %: {p95:.2})"
        );
        assert!(n > 300, "{n} trot frames");
        assert!(p5 > -1.0 && median.abs() < 1.5 && p95 < 2.5, "{p5} {median} {p95} frames");
        // Not the other fore paw's: at a trot the two are half a cycle apart.
        let ([_, median, _], _) = lag(&derived, other, &take);
        assert!(median.abs() > 5.0, "{median} frames");
    }
}
