//! Locomotion gaits and the speed each stands for: what the controller asks
//! for and what the generator labels its takes with. (The generator's
//! footfall pattern per gait, phase offsets and duty factors, stays in
//! `quadruped-synth`.)

use serde::{Deserialize, Serialize};

/// A dog's locomotion gait, slowest first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Gait {
    /// 4-beat lateral sequence: left hind, left fore, right hind, right fore.
    Walk,
    /// Lateral pairs together. The default (no modifier held in the original demo).
    #[default]
    Pace,
    /// Diagonal pairs together.
    Trot,
    /// 3-beat: trailing hind, then the diagonal pair, then the leading fore.
    Canter,
}

impl Gait {
    pub const ALL: [Gait; 4] = [Gait::Walk, Gait::Pace, Gait::Trot, Gait::Canter];

    /// Lower-case name, as in scripts and reports.
    pub const fn name(self) -> &'static str {
        match self {
            Gait::Walk => "walk",
            Gait::Pace => "pace",
            Gait::Trot => "trot",
            Gait::Canter => "canter",
        }
    }

    /// The gait of a [`Gait::name`].
    pub fn from_name(name: &str) -> Option<Gait> {
        Gait::ALL.into_iter().find(|g| g.name() == name)
    }

    /// The typical speed of the gait (m/s): where the generator centres its
    /// speeds for it, and what the controller's target velocity aims for at
    /// full stick deflection.
    pub const fn speed_mps(self) -> f32 {
        match self {
            Gait::Walk => 0.7,
            Gait::Pace => 1.2,
            Gait::Trot => 2.0,
            Gait::Canter => 4.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_speeds_rise() {
        for g in Gait::ALL {
            assert_eq!(Gait::from_name(g.name()), Some(g));
            assert_eq!(serde_json::to_string(&g).unwrap(), format!("\"{}\"", g.name()));
        }
        assert_eq!(Gait::from_name("gallop"), None);
        assert!(Gait::ALL.windows(2).all(|w| w[0].speed_mps() < w[1].speed_mps() && w[0] < w[1]));
        assert_eq!(Gait::default(), Gait::Pace);
    }
}
