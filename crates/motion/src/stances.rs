//! Foot contact measured from the motion itself: where each paw is low,
//! how long it stays there, how far it slides and how high it lifts.
//!
//! Nothing here reads a contact flag. A paw the network never flags as in
//! contact still has stances (or visibly has none), so the measures judge
//! the motion a viewer sees, the same way for the network's output, the
//! post-processed pose and the training corpus.
//!
//! Definitions, per paw over one steady segment: the *stance height* is the
//! 15th percentile of the paw's height; the paw is *low* while within 5 mm
//! of it; a *stance* is a run of at least 4 low frames; its *slide* is the
//! horizontal path the paw travels from the stance's second frame to its
//! second-to-last (touchdown and lift-off frames excluded, where even a
//! real paw rolls); *clearance* is the 98th minus the 5th percentile of
//! height; *duty* the share of low frames. The excluded ends are measured
//! on their own: a stance's *touchdown travel* is the horizontal path from
//! where the paw comes within the low band (interpolated between frames)
//! to the stance's second frame, its *lift-off travel* the path from the
//! second-to-last frame to where it leaves the band. Small values mean the
//! paw reaches and leaves the ground steeply.

use glam::Vec2;

/// Thresholds of the measures (the defaults are the definitions above).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StanceRules {
    /// A paw within this height of its stance height is low, metres.
    pub low_band_m: f32,
    /// The percentile of a paw's height taken as its stance height.
    pub stance_percentile: f32,
    /// Fewer consecutive low frames than this are a graze, not a stance.
    pub min_stance_frames: usize,
}

impl Default for StanceRules {
    fn default() -> Self {
        Self { low_band_m: 0.005, stance_percentile: 0.15, min_stance_frames: 4 }
    }
}

/// One paw over one segment.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PawStances {
    /// Number of stances.
    pub stances: usize,
    /// Mean slide per stance, metres (0 without stances).
    pub slide_mean_m: f32,
    /// Largest slide of one stance, metres.
    pub slide_max_m: f32,
    /// Mean touchdown travel, metres, over the stances whose start is inside the segment.
    pub touchdown_travel_m: f32,
    /// Stances with a measured touchdown travel.
    pub touchdowns: usize,
    /// Mean lift-off travel, metres, over the stances whose end is inside the segment.
    pub liftoff_travel_m: f32,
    /// Stances with a measured lift-off travel.
    pub liftoffs: usize,
    /// 98th minus 5th percentile of height, metres.
    pub clearance_m: f32,
    /// Share of the segment's frames in which the paw is low.
    pub duty: f32,
    /// Stances per second of segment.
    pub stances_per_s: f32,
    /// Frames measured.
    pub frames: usize,
}

impl PawStances {
    /// A paw that never plants in the segment.
    pub fn never_plants(&self) -> bool {
        self.stances == 0
    }
}

/// Measures one paw from its height above the ground and its horizontal
/// position (x, z) per frame, sampled at `fps`.
///
/// Heights are above the ground under the paw (on flat ground, the world
/// height). Non-finite samples make the whole measure empty rather than
/// wrong.
pub fn measure_paw(heights_m: &[f32], horizontal_m: &[Vec2], fps: f32, rules: &StanceRules) -> PawStances {
    let n = heights_m.len().min(horizontal_m.len());
    if n == 0 || fps <= 0.0 || heights_m[..n].iter().any(|h| !h.is_finite()) {
        return PawStances::default();
    }
    let stance_height = percentile(&heights_m[..n], rules.stance_percentile);
    let clearance_m = percentile(&heights_m[..n], 0.98) - percentile(&heights_m[..n], 0.05);
    let low = |k: usize| heights_m[k] <= stance_height + rules.low_band_m;

    let band = stance_height + rules.low_band_m;
    let (mut stances, mut slide_sum, mut slide_max, mut low_frames) = (0usize, 0.0_f32, 0.0_f32, 0usize);
    let (mut touchdowns, mut touchdown_sum, mut liftoffs, mut liftoff_sum) = (0usize, 0.0_f32, 0usize, 0.0_f32);
    // Where the paw crosses the band's top between frames `a` (one side) and `b` (the other).
    let crossing = |a: usize, b: usize| {
        let t = ((heights_m[a] - band) / (heights_m[a] - heights_m[b])).clamp(0.0, 1.0);
        horizontal_m[a].lerp(horizontal_m[b], t)
    };
    let mut k = 0;
    while k < n {
        if !low(k) {
            k += 1;
            continue;
        }
        let start = k;
        while k < n && low(k) {
            k += 1;
        }
        let len = k - start;
        low_frames += len;
        if len >= rules.min_stance_frames.max(3) {
            // From the second frame to the second-to-last.
            let slide: f32 = (start + 1..k - 2).map(|f| horizontal_m[f + 1].distance(horizontal_m[f])).sum();
            stances += 1;
            slide_sum += slide;
            slide_max = slide_max.max(slide);
            if start > 0 {
                touchdowns += 1;
                touchdown_sum += crossing(start - 1, start).distance(horizontal_m[start])
                    + horizontal_m[start].distance(horizontal_m[start + 1]);
            }
            if k < n {
                liftoffs += 1;
                liftoff_sum += horizontal_m[k - 2].distance(horizontal_m[k - 1])
                    + horizontal_m[k - 1].distance(crossing(k, k - 1));
            }
        }
    }
    let seconds = n as f32 / fps;
    PawStances {
        stances,
        slide_mean_m: if stances > 0 { slide_sum / stances as f32 } else { 0.0 },
        slide_max_m: slide_max,
        touchdown_travel_m: if touchdowns > 0 { touchdown_sum / touchdowns as f32 } else { 0.0 },
        touchdowns,
        liftoff_travel_m: if liftoffs > 0 { liftoff_sum / liftoffs as f32 } else { 0.0 },
        liftoffs,
        clearance_m,
        duty: low_frames as f32 / n as f32,
        stances_per_s: stances as f32 / seconds,
        frames: n,
    }
}

/// The stances of one paw as frame ranges, by the rule of [`measure_paw`]:
/// runs of at least `min_stance_frames` frames within `low_band_m` of the
/// paw's `stance_percentile` height. Empty if a height is not finite.
pub fn stance_ranges(heights_m: &[f32], rules: &StanceRules) -> Vec<std::ops::Range<usize>> {
    if heights_m.is_empty() || heights_m.iter().any(|h| !h.is_finite()) {
        return Vec::new();
    }
    let band = percentile(heights_m, rules.stance_percentile) + rules.low_band_m;
    let mut ranges = Vec::new();
    let mut k = 0;
    while k < heights_m.len() {
        let start = k;
        while k < heights_m.len() && heights_m[k] <= band {
            k += 1;
        }
        if k - start >= rules.min_stance_frames.max(3) {
            ranges.push(start..k);
        }
        k += 1;
    }
    ranges
}

/// The `q` quantile (0..1) of `values` by linear interpolation between order statistics.
pub fn percentile(values: &[f32], q: f32) -> f32 {
    if values.is_empty() {
        return f32::NAN;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f32::total_cmp);
    let pos = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f32;
    let (lo, frac) = (pos.floor() as usize, pos.fract());
    let hi = (lo + 1).min(sorted.len() - 1);
    sorted[lo] + (sorted[hi] - sorted[lo]) * frac
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::MANN_FPS as FPS;

    /// A paw stepping at `hz`: planted for `duty` of each cycle (sliding
    /// `slide_m` per stance along x), lifted `lift_m` in a sine arch otherwise.
    fn gait(seconds: f32, hz: f32, duty: f32, lift_m: f32, slide_m: f32) -> (Vec<f32>, Vec<Vec2>) {
        let n = (seconds * FPS) as usize;
        let mut x = 0.0;
        let (mut h, mut p) = (Vec::new(), Vec::new());
        for k in 0..n {
            let phase = (k as f32 / FPS * hz).fract();
            if phase < duty {
                h.push(0.0);
                x += slide_m / (duty / hz * FPS);
            } else {
                let s = (phase - duty) / (1.0 - duty);
                h.push(lift_m * (std::f32::consts::PI * s).sin());
                x += 0.02;
            }
            p.push(Vec2::new(x, 0.0));
        }
        (h, p)
    }

    #[test]
    fn a_clean_walk_is_measured_as_such() {
        let (h, p) = gait(10.0, 1.0, 0.6, 0.05, 0.0);
        let m = measure_paw(&h, &p, FPS, &StanceRules::default());
        assert_eq!(m.stances, 10, "{m:?}");
        assert!((m.stances_per_s - 1.0).abs() < 0.01);
        assert!(m.slide_max_m < 1e-6);
        // The arch's 98th percentile is just under its 5 cm top.
        assert!((m.clearance_m - 0.05).abs() < 0.003, "{m:?}");
        // Low: the stance plus the arch's first and last few mm.
        assert!(m.duty > 0.6 && m.duty < 0.66, "{m:?}");
    }

    #[test]
    fn slide_is_counted_inside_the_stance_only() {
        let (h, p) = gait(10.0, 1.0, 0.5, 0.05, 0.04);
        let m = measure_paw(&h, &p, FPS, &StanceRules::default());
        assert_eq!(m.stances, 10);
        // 30 planted frames slide 4 cm (1.33 mm a frame) and the swing's first frame is
        // still at 0 m, so a stance is 31 low frames; the 28 steps between its second and
        // second-to-last frame are all planted: 3.73 cm. The 2 cm swing step is excluded.
        assert!((m.slide_mean_m - 0.0373).abs() < 0.0005, "{m:?}");
        let (h, p) = gait(10.0, 1.0, 0.5, 0.05, 0.0);
        let still = measure_paw(&h, &p, FPS, &StanceRules::default());
        assert!(still.slide_mean_m < m.slide_mean_m - 0.03, "{still:?} vs {m:?}");
    }

    #[test]
    fn touchdown_and_lift_off_travel_are_the_stance_ends() {
        // Five steps: down from 3 cm in 3-mm frames while moving 2 cm a frame,
        // 20 planted frames, up again the same way.
        let (mut h, mut p, mut x) = (Vec::new(), Vec::new(), 0.0);
        for _ in 0..5 {
            for k in 0..10 {
                x += 0.02;
                h.push(0.03 - 0.003 * k as f32);
                p.push(Vec2::new(x, 0.0));
            }
            for _ in 0..20 {
                h.push(0.0);
                p.push(Vec2::new(x, 0.0));
            }
            for k in 1..=10 {
                x += 0.02;
                h.push(0.003 * k as f32);
                p.push(Vec2::new(x, 0.0));
            }
        }
        let m = measure_paw(&h, &p, FPS, &StanceRules::default());
        assert_eq!((m.stances, m.touchdowns, m.liftoffs), (5, 5, 5), "{m:?}");
        assert!(m.slide_max_m < 1e-6, "{m:?}");
        // The band's top (5 mm) is a third of the way from the 6-mm to the 3-mm frame:
        // 1.33 cm before the stance's first frame (3 mm), which does not move to the next.
        assert!((m.touchdown_travel_m - 0.0133).abs() < 0.0005, "{m:?}");
        // The last planted frame to the 3-mm frame, 2 cm, and on to the crossing, 1.33 cm.
        assert!((m.liftoff_travel_m - 0.0333).abs() < 0.0005, "{m:?}");
    }

    #[test]
    fn a_paw_that_never_touches_down_never_plants() {
        // Hovering with a tremor of 2 cm: never 4 frames within 5 mm of its 15th percentile.
        let h: Vec<f32> = (0..600).map(|k| 0.1 + 0.02 * ((k % 2) as f32)).collect();
        let p = vec![Vec2::ZERO; 600];
        let m = measure_paw(&h, &p, FPS, &StanceRules::default());
        // Half the frames are at the low value, in runs of 1.
        assert!(m.never_plants(), "{m:?}");
        assert!((m.duty - 0.5).abs() < 1e-6);
    }

    #[test]
    fn bounce_shows_as_double_the_stances() {
        let (h1, p1) = gait(10.0, 1.0, 0.6, 0.05, 0.0);
        let (h2, p2) = gait(10.0, 2.0, 0.6, 0.05, 0.0);
        let r = StanceRules::default();
        let (a, b) = (measure_paw(&h1, &p1, FPS, &r), measure_paw(&h2, &p2, FPS, &r));
        assert!((b.stances_per_s - 2.0 * a.stances_per_s).abs() < 0.11, "{a:?} {b:?}");
    }

    #[test]
    fn empty_and_non_finite_input_is_empty() {
        let r = StanceRules::default();
        assert_eq!(measure_paw(&[], &[], FPS, &r), PawStances::default());
        let m = measure_paw(&[0.0, f32::NAN, 0.0, 0.0, 0.0], &[Vec2::ZERO; 5], FPS, &r);
        assert_eq!(m, PawStances::default());
    }

    #[test]
    fn percentiles_interpolate() {
        assert_eq!(percentile(&[3.0, 1.0, 2.0], 0.5), 2.0);
        assert_eq!(percentile(&[0.0, 10.0], 0.15), 1.5);
        assert!(percentile(&[], 0.5).is_nan());
    }

    #[test]
    fn stance_ranges_are_the_runs_measure_paw_counts() {
        // Two stances (6 and 5 low frames) and a 2-frame graze between swings.
        let mut h = vec![0.0; 6];
        h.extend([0.05; 4]);
        h.extend([0.0; 2]);
        h.extend([0.05; 4]);
        h.extend([0.001; 5]);
        h.extend([0.04; 3]);
        let rules = StanceRules::default();
        let ranges = stance_ranges(&h, &rules);
        assert_eq!(ranges, vec![0..6, 16..21]);
        let xz = vec![Vec2::ZERO; h.len()];
        assert_eq!(measure_paw(&h, &xz, FPS, &rules).stances, ranges.len());
        assert!(stance_ranges(&[0.0, f32::NAN], &rules).is_empty());
    }
}
