//! Gaits: footfall phase offsets, duty factors and stride frequency, chosen
//! from speed.

pub use motion::Gait;

/// The generator's footfall pattern of a [`Gait`]: phase offsets, duty
/// factor and the speed bands that pick it. Paws in [`motion::LEGS`] order
/// (left fore, right fore, left hind, right hind).
pub trait GaitPattern: Sized {
    /// Touchdown phase of each paw within the stride (left hind at 0).
    /// `right_lead` picks the canter's leading fore leg.
    fn offsets(self, right_lead: bool) -> [f32; 4];

    /// Fraction of the stride each paw is on the ground.
    fn duty_factor(self, speed_mps: f32) -> f32;

    /// Gait for a speed, with hysteresis around the current one.
    fn for_speed(speed_mps: f32, current: Self) -> Self;
}

impl GaitPattern for Gait {
    fn offsets(self, right_lead: bool) -> [f32; 4] {
        match self {
            Gait::Walk => [0.25, 0.75, 0.0, 0.5],
            Gait::Pace => [0.0, 0.5, 0.0, 0.5],
            Gait::Trot => [0.5, 0.0, 0.0, 0.5],
            // Right lead: left hind, then right hind with left fore, then right fore.
            Gait::Canter if right_lead => [0.3, 0.6, 0.0, 0.3],
            Gait::Canter => [0.6, 0.3, 0.3, 0.0],
        }
    }

    fn duty_factor(self, speed_mps: f32) -> f32 {
        match self {
            // Walking dogs: about 0.7 slow, 0.62 brisk.
            Gait::Walk => (0.74 - 0.12 * speed_mps).clamp(0.62, 0.72),
            Gait::Pace => 0.52,
            Gait::Trot => (0.5 - 0.04 * speed_mps).clamp(0.36, 0.46),
            Gait::Canter => (0.38 - 0.03 * speed_mps).clamp(0.26, 0.34),
        }
    }

    fn for_speed(speed_mps: f32, current: Gait) -> Gait {
        const BANDS: [(Gait, f32, f32); 4] =
            [(Gait::Walk, 0.0, 0.95), (Gait::Pace, 0.95, 1.55), (Gait::Trot, 1.55, 3.0), (Gait::Canter, 3.0, 99.0)];
        let margin = 0.08;
        if let Some(&(_, lo, hi)) = BANDS.iter().find(|b| b.0 == current)
            && speed_mps > lo - margin
            && speed_mps < hi + margin
        {
            return current;
        }
        BANDS.iter().find(|b| speed_mps < b.2).map(|b| b.0).unwrap_or(Gait::Canter)
    }
}

/// Longest stance (distance the body travels over a planted paw) that the
/// fore legs reach without straining (metres).
pub const MAX_STANCE_M: f32 = 0.36;

/// Strides per second at a speed and duty factor: rises with speed and
/// saturates, as for medium-sized dogs (calibrated against the Labrador
/// clips, see `docs/synthetic-data.md`), but never so slow that the stance
/// outgrows the legs.
pub fn stride_frequency_hz(speed_mps: f32, duty: f32) -> f32 {
    let v = speed_mps.clamp(0.0, 6.0);
    (0.95 + 0.55 * v - 0.03 * v * v).max(v * duty / MAX_STANCE_M)
}

/// Circular interpolation of phase offsets along the shorter way.
pub fn blend_offsets(from: [f32; 4], to: [f32; 4], t: f32) -> [f32; 4] {
    std::array::from_fn(|i| {
        let mut d = to[i] - from[i];
        d -= d.round();
        (from[i] + d * t).rem_euclid(1.0)
    })
}
