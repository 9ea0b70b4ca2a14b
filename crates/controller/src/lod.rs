//! Update-rate levels of detail for a crowd: an animation budget.
//!
//! Engines keep a crowd's cost per frame inside a budget by updating far
//! characters less often and carrying them on in between. Here each dog
//! gets an update interval (1, 2, 4, 8 or 16 frames at 60 Hz by default): from
//! its distance to the viewpoint first, then, farthest first (each dog to
//! the longest interval before the next nearer one), longer ones until the
//! measured network and apply time of a frame fits the budget.
//! A dog steps on the frames where `(frame + index) % interval == 0`, so the
//! dogs of one interval spread evenly over its frames; in between it coasts
//! ([`crate::Character::coast`]). The user's dog and the selected dog step
//! every frame.

/// The update intervals a crowd may give its dogs, in frames; the first is 1.
/// The 16th frame is for the far end of a large crowd: 1 024 dogs at 8
/// frames are 128 network rows a frame, more than a 60 Hz frame holds on
/// two cores.
pub const DEFAULT_INTERVALS: [u32; 5] = [1, 2, 4, 8, 16];

/// The most update intervals (levels) a crowd distinguishes.
pub const MAX_LEVELS: usize = 5;

/// The default budget of a crowd frame's network and apply time (ms): a
/// third of a 60 Hz frame, leaving the rest to steering, rendering and the
/// app on a 2-core machine without a GPU.
pub const DEFAULT_BUDGET_MS: f32 = 5.0;

/// The animation budget's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct LodSettings {
    /// Network + apply time allowed per frame (ms); `None`: every dog steps
    /// every frame (no levels of detail).
    pub budget_ms: Option<f32>,
    /// Update intervals in frames, strictly increasing, the first 1.
    pub intervals: Vec<u32>,
    /// Beyond each distance from the viewpoint (m), a dog takes the next
    /// interval at least (one distance per interval after the first).
    pub distances_m: Vec<f32>,
    /// Costs to plan with instead of the measured ones, (ms per network row,
    /// ms per dog applied or coasted): for deterministic tests.
    pub fixed_costs_ms: Option<(f32, f32)>,
}

impl Default for LodSettings {
    fn default() -> Self {
        LodSettings {
            budget_ms: Some(DEFAULT_BUDGET_MS),
            intervals: DEFAULT_INTERVALS.to_vec(),
            distances_m: vec![12.0, 24.0, 48.0, 96.0],
            fixed_costs_ms: None,
        }
    }
}

/// Settings that cannot work, found before any frame.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LodError {
    #[error("budget {0} ms: expected a positive number of milliseconds")]
    Budget(f32),
    #[error(
        "update intervals {0:?}: expected 1 first, then strictly increasing frame counts up to 64, at most 5 of them"
    )]
    Intervals(Vec<u32>),
    #[error("LOD distances {0:?}: expected one positive, increasing distance (m) per interval after the first")]
    Distances(Vec<f32>),
}

impl LodSettings {
    /// No levels of detail: every dog every frame.
    pub fn off() -> Self {
        LodSettings { budget_ms: None, ..Default::default() }
    }

    pub fn validate(&self) -> Result<(), LodError> {
        if let Some(b) = self.budget_ms
            && !(b.is_finite() && b > 0.0)
        {
            return Err(LodError::Budget(b));
        }
        let iv = &self.intervals;
        if iv.first() != Some(&1)
            || iv.len() > MAX_LEVELS
            || iv.windows(2).any(|w| w[1] <= w[0])
            || iv.iter().any(|&i| i > 64)
        {
            return Err(LodError::Intervals(iv.clone()));
        }
        let d = &self.distances_m;
        if d.len() != iv.len() - 1
            || d.iter().any(|x| !(x.is_finite() && *x > 0.0))
            || d.windows(2).any(|w| w[1] <= w[0])
        {
            return Err(LodError::Distances(d.clone()));
        }
        Ok(())
    }
}

/// Smoothing of the measured costs (per frame).
const COST_SMOOTHING: f32 = 0.05;

/// The per-dog levels and the measured costs they are planned with.
#[derive(Debug, Clone, Default)]
pub(crate) struct LodState {
    /// Index into the intervals, per dog.
    pub(crate) levels: Vec<u8>,
    /// Dogs by distance from the viewpoint, farthest first (kept allocated).
    order: Vec<(f32, u32)>,
    row_ms: Option<f32>,
    dog_ms: Option<f32>,
}

impl LodState {
    pub(crate) fn resize(&mut self, dogs: usize) {
        self.levels.resize(dogs, 0);
        self.order.reserve(dogs.saturating_sub(self.order.len()));
    }

    /// Folds a frame's measured network time per row and apply time per dog in.
    pub(crate) fn measured(&mut self, network_ms: f32, rows: usize, apply_ms: f32, dogs: usize) {
        let fold = |ema: &mut Option<f32>, v: f32| {
            if v.is_finite() {
                *ema = Some(ema.map_or(v, |e| e + (v - e) * COST_SMOOTHING));
            }
        };
        if rows > 0 {
            fold(&mut self.row_ms, network_ms / rows as f32);
        }
        if dogs > 0 {
            fold(&mut self.dog_ms, apply_ms / dogs as f32);
        }
    }

    /// The planned costs (ms per network row, per dog applied).
    pub(crate) fn costs(&self, s: &LodSettings) -> (f32, f32) {
        s.fixed_costs_ms.unwrap_or((self.row_ms.unwrap_or(0.08), self.dog_ms.unwrap_or(0.01)))
    }

    /// Chooses every dog's level for this frame from its distance to the
    /// viewpoint, `distance(i)`, and the budget; `pinned(i)` dogs (the
    /// selected one) stay at interval 1. With the budget off, all are at 1.
    pub(crate) fn plan(
        &mut self,
        s: &LodSettings,
        dogs: usize,
        leader_rows: usize,
        distance: impl Fn(usize) -> f32,
        pinned: impl Fn(usize) -> bool,
    ) {
        self.levels.resize(dogs, 0);
        let Some(budget) = s.budget_ms else {
            self.levels.fill(0);
            return;
        };
        let top = (s.intervals.len() - 1) as u8;
        self.order.clear();
        for i in 0..dogs {
            let d = distance(i);
            self.levels[i] = if pinned(i) { 0 } else { s.distances_m.iter().filter(|&&m| d > m).count() as u8 };
            self.order.push((d, i as u32));
        }
        // Farthest first; ties by index, so the plan is deterministic.
        self.order.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        let (row_ms, dog_ms) = self.costs(s);
        // Rows the budget leaves for the network after every dog's apply
        // (stepped or coasted, both post-process).
        let rows_allowed = ((budget - dogs as f32 * dog_ms) / row_ms.max(1e-6)).max(0.0) - leader_rows as f32;
        let rate = |level: u8| 1.0 / s.intervals[level as usize] as f32;
        let mut rows: f32 = self.levels.iter().map(|&l| rate(l)).sum();
        // Lengthen intervals farthest first, each dog to the longest before
        // the next nearer one, until the expected rows per frame fit: the
        // dogs nearest the viewpoint keep the shortest intervals.
        for &(_, i) in &self.order {
            if rows <= rows_allowed {
                break;
            }
            if pinned(i as usize) {
                continue;
            }
            let l = &mut self.levels[i as usize];
            while *l < top && rows > rows_allowed {
                rows -= rate(*l) - rate(*l + 1);
                *l += 1;
            }
        }
    }

    /// Whether dog `i` steps on `frame` at its level.
    pub(crate) fn steps(&self, s: &LodSettings, i: usize, frame: u64) -> bool {
        let interval = s.intervals[self.levels[i] as usize] as u64;
        (frame + i as u64).is_multiple_of(interval)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_settings_are_refused() {
        assert!(LodSettings::default().validate().is_ok());
        assert!(LodSettings::off().validate().is_ok());
        for b in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            let e = LodSettings { budget_ms: Some(b), ..Default::default() }.validate();
            assert!(matches!(e, Err(LodError::Budget(_))), "{b}: {e:?}");
        }
        let iv =
            |v: Vec<u32>, d: Vec<f32>| LodSettings { intervals: v, distances_m: d, ..Default::default() }.validate();
        assert!(matches!(iv(vec![2, 4], vec![10.0]), Err(LodError::Intervals(_))));
        assert!(matches!(iv(vec![1, 4, 4], vec![1.0, 2.0]), Err(LodError::Intervals(_))));
        assert!(matches!(iv(vec![1, 2], vec![]), Err(LodError::Distances(_))));
        assert!(matches!(iv(vec![1, 2, 4], vec![5.0, 3.0]), Err(LodError::Distances(_))));
        assert!(iv(vec![1, 3], vec![5.0]).is_ok());
    }

    #[test]
    fn the_plan_fits_the_budget_farthest_first_and_spreads_the_steps() {
        let s = LodSettings { fixed_costs_ms: Some((0.1, 0.0)), budget_ms: Some(2.0), ..Default::default() };
        let mut st = LodState::default();
        // 64 dogs all near: 64 rows wanted, 20 allowed (2 ms / 0.1 ms).
        st.plan(&s, 64, 0, |i| i as f32 * 0.1, |i| i == 0);
        let rows: f32 = st.levels.iter().map(|&l| 1.0 / s.intervals[l as usize] as f32).sum();
        assert!(rows <= 20.0 + 1e-3, "{rows}");
        assert_eq!(st.levels[0], 0, "the selected dog steps every frame");
        // Farther dogs never update more often than nearer ones (but the pinned).
        for i in 2..64 {
            assert!(st.levels[i] >= st.levels[i - 1], "{:?}", st.levels);
        }
        // Over 16 frames every dog steps exactly 16 / interval times, and
        // each frame's count stays near the mean.
        let mut per_frame = [0usize; 16];
        for (f, count) in per_frame.iter_mut().enumerate() {
            *count = (0..64).filter(|&i| st.steps(&s, i, f as u64)).count();
        }
        let total: usize = per_frame.iter().sum();
        assert!((total as f32 - rows * 16.0).abs() < 1e-3, "{total} vs {rows}");
        assert!(per_frame.iter().all(|&c| (c as f32 - rows).abs() <= 4.0), "{per_frame:?}");
        // Off: everyone every frame.
        st.plan(&LodSettings::off(), 64, 0, |i| i as f32, |_| false);
        assert!(st.levels.iter().all(|&l| l == 0));
        // Distance alone (a generous budget).
        let far = LodSettings { budget_ms: Some(1e6), ..Default::default() };
        st.plan(&far, 5, 0, |i| [1.0, 13.0, 30.0, 50.0, 100.0][i], |_| false);
        assert_eq!(st.levels, [0, 1, 2, 3, 4]);
    }
}
