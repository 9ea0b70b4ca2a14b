//! The project's own terrains, made from formulas (nothing is shipped as data).

use crate::Terrain;

/// A built-in terrain, by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BuiltIn {
    /// Infinite flat ground at height 0 (what the network was trained on).
    Flat,
    /// Rolling hills, 48 m square, slopes up to about 15°.
    Hills,
    /// Stairs, a plateau and ramps ahead of and beside the start, 40 m square.
    Steps,
}

impl BuiltIn {
    pub const ALL: [BuiltIn; 3] = [BuiltIn::Flat, BuiltIn::Hills, BuiltIn::Steps];

    pub fn name(self) -> &'static str {
        match self {
            BuiltIn::Flat => "flat",
            BuiltIn::Hills => "hills",
            BuiltIn::Steps => "steps",
        }
    }

    /// The terrain named `name` (`flat`, `hills`, `steps`).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|b| b.name() == name)
    }

    pub(crate) fn build(self) -> Terrain {
        match self {
            BuiltIn::Flat => Terrain::flat(),
            BuiltIn::Hills => sampled(48.0, 241, hills_height),
            BuiltIn::Steps => sampled(40.0, 401, steps_height),
        }
    }
}

fn sampled(extent_m: f32, side: usize, height: fn(f32, f32) -> f32) -> Terrain {
    let spacing = extent_m / (side - 1) as f32;
    let mut heights_m: Vec<f32> = (0..side * side)
        .map(|k| {
            let (i, j) = (k % side, k / side);
            height(-0.5 * extent_m + i as f32 * spacing, -0.5 * extent_m + j as f32 * spacing)
        })
        .collect();
    // Lowest point at 0 so the terrain maps onto a PNG's 0..65535 directly.
    let lo = heights_m.iter().copied().fold(f32::INFINITY, f32::min);
    heights_m.iter_mut().for_each(|h| *h -= lo);
    Terrain { width: side, depth: side, extent_m, heights_m }
}

/// Three plane waves in different directions. The slope is bounded by
/// Σ aᵢ·kᵢ = 0.35 (19°) where all three crests would line up; on the
/// 0.2 m grid the steepest is 13.9° (`examples/terrain_stats.rs`).
fn hills_height(x: f32, z: f32) -> f32 {
    use std::f32::consts::TAU;
    // (amplitude m, wavelength m, direction rad, phase rad)
    const WAVES: [(f32, f32, f32, f32); 3] = [(0.55, 25.0, 0.35, 0.0), (0.24, 12.0, 2.1, 1.3), (0.09, 7.0, 4.0, 2.2)];
    WAVES
        .iter()
        .map(|&(a, wavelength, dir, phase)| a * ((TAU / wavelength) * (x * dir.cos() + z * dir.sin()) + phase).sin())
        .sum()
}

/// The start (the origin) is flat. Ahead (+z, |x| < 3 m): five 8 cm stairs
/// 60 cm deep, a plateau at 40 cm, a 7° ramp down. To the dog's left
/// (+x, |z| < 3 m): a 12° ramp from x = 4 m up to 70 cm (the slope of
/// issue 16's pitch target), a plateau to x = 12 m, seven 10 cm steps down.
fn steps_height(x: f32, z: f32) -> f32 {
    let ramp = (12.0_f32).to_radians().tan();
    let ramp_end = 4.0 + 0.7 / ramp;
    let ahead = side_fade(x)
        * match z {
            z if z < 3.0 => 0.0,
            z if z < 6.0 => 0.08 * (((z - 3.0) / 0.6).floor() + 1.0).min(5.0),
            z if z < 9.0 => 0.4,
            z => (0.4 - (z - 9.0) * (7.0_f32).to_radians().tan()).max(0.0),
        };
    let left = side_fade(z)
        * match x {
            x if x < 4.0 => 0.0,
            x if x < ramp_end => (x - 4.0) * ramp,
            x if x < 12.0 => 0.7,
            x => (0.7 - 0.1 * (((x - 12.0) / 0.43).floor() + 1.0)).max(0.0),
        };
    ahead.max(left)
}

/// 1 inside |s| < 3 m, easing to 0 at 4 m, so the blocks' sides are slopes, not cliffs.
fn side_fade(s: f32) -> f32 {
    let t = ((4.0 - s.abs()) / 1.0).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn max_slope_deg(t: &Terrain) -> f32 {
        let mut max = 0.0_f32;
        for j in 0..t.depth() {
            for i in 0..t.width() {
                max = max.max(t.vertex_normal(i, j).y.acos().to_degrees());
            }
        }
        max
    }

    #[test]
    fn hills_roll_up_to_about_15_degrees() {
        let t = BuiltIn::Hills.build();
        let slope = max_slope_deg(&t);
        assert!((10.0..=16.0).contains(&slope), "steepest slope {slope}°");
        let (lo, hi) = t.height_range_m();
        assert_eq!(lo, 0.0);
        assert!(hi > 1.0 && hi < 2.0, "relief {hi} m");
    }

    #[test]
    fn steps_start_flat_and_climb_ahead() {
        let t = BuiltIn::Steps.build();
        assert_eq!(t.height(0.0, 0.0), 0.0);
        assert!((t.height(0.0, 7.5) - 0.4).abs() < 1e-4, "plateau ahead");
        assert!((t.height(10.0, 0.0) - 0.7).abs() < 1e-4, "plateau to the left");
        // The ramp up to it rises at 12°.
        let rise = (t.height(6.0, 0.0) - t.height(5.0, 0.0)).atan().to_degrees();
        assert!((rise - 12.0).abs() < 0.05, "ramp at {rise}°");
        assert!((t.slope_deg(5.5, 0.0) - 12.0).abs() < 0.05);
        // One 8 cm stair rise between the middles of two treads.
        assert!((t.height(0.0, 3.9) - t.height(0.0, 3.3) - 0.08).abs() < 1e-4);
    }

    #[test]
    fn names_round_trip() {
        for b in BuiltIn::ALL {
            assert_eq!(BuiltIn::from_name(b.name()), Some(b));
        }
        assert_eq!(BuiltIn::from_name("moon"), None);
    }
}
