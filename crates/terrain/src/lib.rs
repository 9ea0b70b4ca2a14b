//! `terrain`: the ground the dog walks on, as a height field.
//!
//! The network runs as if on flat ground (as in the original MANN demo); the
//! world then adapts the pose to the terrain. This crate answers the
//! questions that adaptation asks — the ground height and normal under a
//! point, where a downward ray meets the ground — and loads and writes
//! heightmaps as 16-bit grayscale PNG files.
//!
//! World frame: metres, +Y up. The height field covers a square of side
//! `extent_m` centred at the origin; outside it the edge value holds.
//!
//! ```
//! use terrain::{BuiltIn, Terrain};
//!
//! let hills = Terrain::built_in(BuiltIn::Hills);
//! let y = hills.height(1.5, -2.0);
//! let n = hills.normal(1.5, -2.0);
//! assert!(n.y > 0.9, "rolling hills are never steeper than about 15°");
//! let hit = hills.raycast_down(glam::Vec3::new(1.5, y + 2.0, -2.0), glam::Vec3::NEG_Y, 10.0).unwrap();
//! assert!((hit.point.y - y).abs() < 1e-4);
//! ```

mod builtin;
mod png_io;

use glam::{Vec2, Vec3, Vec3Swizzles};

pub use builtin::BuiltIn;
pub use png_io::{MAX_SIDE, TerrainError};

/// A regular grid of heights over a square centred at the world origin.
///
/// Sample `(i, j)` (column `i` of `width`, row `j` of `depth`) lies at
/// `x = −extent/2 + i·extent/(width−1)`, `z = −extent/2 + j·extent/(depth−1)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Terrain {
    width: usize,
    depth: usize,
    extent_m: f32,
    /// Row-major (`j * width + i`), metres.
    heights_m: Vec<f32>,
}

/// Where a ray met the ground.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayHit {
    /// World position of the hit, on the surface.
    pub point: Vec3,
    /// Unit surface normal there.
    pub normal: Vec3,
    /// Distance along the ray from its origin, metres.
    pub distance_m: f32,
}

impl Terrain {
    /// Infinite flat ground at height 0 (a 2 × 2 grid; the edge value holds everywhere).
    pub fn flat() -> Self {
        Self { width: 2, depth: 2, extent_m: 1.0, heights_m: vec![0.0; 4] }
    }

    /// A terrain from row-major heights in metres.
    pub fn from_heights(width: usize, depth: usize, extent_m: f32, heights_m: Vec<f32>) -> Result<Self, TerrainError> {
        check_size(width, depth).map_err(|what| TerrainError::Invalid { what })?;
        check_positive("extent", extent_m).map_err(|what| TerrainError::Invalid { what })?;
        if heights_m.len() != width * depth {
            return Err(TerrainError::Invalid {
                what: format!("{} heights for a {width} × {depth} grid (expected {})", heights_m.len(), width * depth),
            });
        }
        if let Some(k) = heights_m.iter().position(|h| !h.is_finite()) {
            return Err(TerrainError::Invalid { what: format!("height {k} is {}", heights_m[k]) });
        }
        Ok(Self { width, depth, extent_m, heights_m })
    }

    /// One of the project's own terrains.
    pub fn built_in(which: BuiltIn) -> Self {
        which.build()
    }

    pub fn width(&self) -> usize {
        self.width
    }

    pub fn depth(&self) -> usize {
        self.depth
    }

    /// Side of the covered square, metres.
    pub fn extent_m(&self) -> f32 {
        self.extent_m
    }

    /// Row-major sample heights, metres.
    pub fn heights_m(&self) -> &[f32] {
        &self.heights_m
    }

    /// Lowest and highest sample, metres.
    pub fn height_range_m(&self) -> (f32, f32) {
        self.heights_m.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &h| (lo.min(h), hi.max(h)))
    }

    /// World position of sample `(i, j)`.
    pub fn sample_position(&self, i: usize, j: usize) -> Vec3 {
        let (x, z) = self.sample_xz(i, j);
        Vec3::new(x, self.at(i, j), z)
    }

    /// Bilinear height under `(x, z)`, metres.
    pub fn height(&self, x: f32, z: f32) -> f32 {
        let (i, j, fx, fz) = self.cell(x, z);
        let h00 = self.at(i, j);
        let h10 = self.at(i + 1, j);
        let h01 = self.at(i, j + 1);
        let h11 = self.at(i + 1, j + 1);
        let near = h00 + (h10 - h00) * fx;
        let far = h01 + (h11 - h01) * fx;
        near + (far - near) * fz
    }

    /// Unit surface normal under `(x, z)`: the samples' central-difference
    /// normals blended bilinearly, so it turns smoothly across cell edges
    /// (the facets' own normals jump there, which would make a body
    /// aligned to them twitch).
    pub fn normal(&self, x: f32, z: f32) -> Vec3 {
        let (i, j, fx, fz) = self.cell(x, z);
        let n00 = self.vertex_normal(i, j);
        let n10 = self.vertex_normal(i + 1, j);
        let n01 = self.vertex_normal(i, j + 1);
        let n11 = self.vertex_normal(i + 1, j + 1);
        let n = n00.lerp(n10, fx).lerp(n01.lerp(n11, fx), fz);
        n.try_normalize().unwrap_or(Vec3::Y)
    }

    /// Slope of the ground under `(x, z)` in degrees from horizontal.
    pub fn slope_deg(&self, x: f32, z: f32) -> f32 {
        self.normal(x, z).y.clamp(-1.0, 1.0).acos().to_degrees()
    }

    /// Unit normal at sample `(i, j)` from central differences (one-sided at the edges).
    pub fn vertex_normal(&self, i: usize, j: usize) -> Vec3 {
        let (i0, i1) = (i.saturating_sub(1), (i + 1).min(self.width - 1));
        let (j0, j1) = (j.saturating_sub(1), (j + 1).min(self.depth - 1));
        let dx = (i1 - i0) as f32 * self.spacing().x;
        let dz = (j1 - j0) as f32 * self.spacing().y;
        let dh_dx = (self.at(i1, j) - self.at(i0, j)) / dx;
        let dh_dz = (self.at(i, j1) - self.at(i, j0)) / dz;
        Vec3::new(-dh_dx, 1.0, -dh_dz).normalize()
    }

    /// Where a ray from `origin` along `direction` (pointing downward:
    /// `direction.y < 0`) first meets the ground within `max_distance_m`.
    /// `None` when it does not, or when the origin is already below ground.
    pub fn raycast_down(&self, origin: Vec3, direction: Vec3, max_distance_m: f32) -> Option<RayHit> {
        let dir = direction.try_normalize()?;
        if dir.y >= 0.0 || !origin.is_finite() || max_distance_m.is_nan() || max_distance_m <= 0.0 {
            return None;
        }
        let above = |t: f32| {
            let p = origin + dir * t;
            p.y - self.height(p.x, p.z)
        };
        if above(0.0) < 0.0 {
            return None;
        }
        // March at half a cell so no bump of the height field is stepped
        // over, then bisect the bracketing interval.
        let step = 0.5 * self.spacing().min_element() / dir.xz().length().max(1e-6);
        let step = step.min(max_distance_m).max(1e-4);
        let (mut lo, mut hi) = (0.0_f32, None);
        let mut t = 0.0_f32;
        while t < max_distance_m {
            let next = (t + step).min(max_distance_m);
            if above(next) <= 0.0 {
                hi = Some(next);
                break;
            }
            lo = next;
            t = next;
        }
        let mut hi = hi?;
        for _ in 0..32 {
            let mid = 0.5 * (lo + hi);
            if above(mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let p = origin + dir * hi;
        let point = Vec3::new(p.x, self.height(p.x, p.z), p.z);
        Some(RayHit { point, normal: self.normal(p.x, p.z), distance_m: hi })
    }

    /// Distance between neighbouring samples along x and z, metres.
    pub fn spacing(&self) -> Vec2 {
        Vec2::new(self.extent_m / (self.width - 1) as f32, self.extent_m / (self.depth - 1) as f32)
    }

    fn at(&self, i: usize, j: usize) -> f32 {
        self.heights_m[j.min(self.depth - 1) * self.width + i.min(self.width - 1)]
    }

    fn sample_xz(&self, i: usize, j: usize) -> (f32, f32) {
        let half = 0.5 * self.extent_m;
        let s = self.spacing();
        (-half + i as f32 * s.x, -half + j as f32 * s.y)
    }

    /// The cell holding `(x, z)` (clamped to the grid) and the fractions within it.
    fn cell(&self, x: f32, z: f32) -> (usize, usize, f32, f32) {
        let half = 0.5 * self.extent_m;
        let s = self.spacing();
        let u = ((x + half) / s.x).clamp(0.0, (self.width - 1) as f32);
        let v = ((z + half) / s.y).clamp(0.0, (self.depth - 1) as f32);
        // NaN coordinates clamp to NaN; treat them as the corner rather than index with them.
        let (u, v) = (if u.is_nan() { 0.0 } else { u }, if v.is_nan() { 0.0 } else { v });
        let i = (u.floor() as usize).min(self.width - 2);
        let j = (v.floor() as usize).min(self.depth - 2);
        (i, j, u - i as f32, v - j as f32)
    }
}

fn check_size(width: usize, depth: usize) -> Result<(), String> {
    if width < 2 || depth < 2 {
        return Err(format!("a {width} × {depth} grid: at least 2 × 2 samples are needed"));
    }
    if width > MAX_SIDE || depth > MAX_SIDE {
        return Err(format!("a {width} × {depth} grid: at most {MAX_SIDE} samples a side are accepted"));
    }
    Ok(())
}

fn check_positive(name: &str, value: f32) -> Result<(), String> {
    if value.is_finite() && value > 0.0 && value < 1.0e6 {
        Ok(())
    } else {
        Err(format!("{name} {value} m: expected a positive, finite size below 10⁶ m"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp() -> Terrain {
        // 5 × 3 samples over 4 m: x from −2 to 2 in 1 m steps, h = 0.5·x + 1.
        let heights = (0..3).flat_map(|_| (0..5).map(|i| 0.5 * (i as f32 - 2.0) + 1.0)).collect();
        Terrain::from_heights(5, 3, 4.0, heights).unwrap()
    }

    #[test]
    fn samples_sit_where_the_mapping_says() {
        let t = ramp();
        assert_eq!(t.sample_position(0, 0), Vec3::new(-2.0, 0.0, -2.0));
        assert_eq!(t.sample_position(4, 2), Vec3::new(2.0, 2.0, 2.0));
        assert_eq!(t.height(-2.0, -2.0), 0.0);
        assert!((t.height(0.25, 0.3) - 1.125).abs() < 1e-6);
    }

    #[test]
    fn outside_the_square_the_edge_holds() {
        let t = ramp();
        assert_eq!(t.height(-50.0, 0.0), 0.0);
        assert_eq!(t.height(50.0, 99.0), 2.0);
        assert_eq!(t.height(f32::NAN, 0.0), 0.0);
    }

    #[test]
    fn normal_of_a_plane_is_exact() {
        let t = ramp();
        let expected = Vec3::new(-0.5, 1.0, 0.0).normalize();
        for (x, z) in [(0.0, 0.0), (0.7, -0.3), (-1.2, 0.9)] {
            assert!(t.normal(x, z).abs_diff_eq(expected, 1e-5), "{x} {z}: {}", t.normal(x, z));
        }
        assert!((t.slope_deg(0.1, 0.1) - 0.5_f32.atan().to_degrees()).abs() < 1e-3);
    }

    #[test]
    fn vertical_and_slanted_rays_land_on_the_surface() {
        let t = ramp();
        let hit = t.raycast_down(Vec3::new(0.5, 5.0, 0.0), Vec3::NEG_Y, 10.0).unwrap();
        assert!((hit.point.y - 1.25).abs() < 1e-5 && (hit.distance_m - 3.75).abs() < 1e-4);
        let dir = Vec3::new(1.0, -1.0, 0.0);
        let hit = t.raycast_down(Vec3::new(-2.0, 3.0, 0.0), dir, 10.0).unwrap();
        // Along x = −2 + s, y = 3 − s the ground is h = 0.5·x + 1 = 0.5·s: they meet at s = 2.
        assert!(hit.point.x.abs() < 1e-4, "{hit:?}");
        assert!((hit.distance_m - 2.0 * 2.0_f32.sqrt()).abs() < 1e-4, "{hit:?}");
        assert!((hit.point.y - hit.point.x * 0.5 - 1.0).abs() < 1e-4);
        assert!(t.raycast_down(Vec3::new(0.0, 5.0, 0.0), Vec3::NEG_Y, 1.0).is_none(), "too short");
        assert!(t.raycast_down(Vec3::new(0.0, 0.0, 0.0), Vec3::NEG_Y, 10.0).is_none(), "starts below ground");
        assert!(t.raycast_down(Vec3::new(0.0, 5.0, 0.0), Vec3::Y, 10.0).is_none(), "points up");
    }

    #[test]
    fn bad_grids_are_rejected() {
        assert!(Terrain::from_heights(1, 5, 1.0, vec![0.0; 5]).is_err());
        assert!(Terrain::from_heights(2, 2, 0.0, vec![0.0; 4]).is_err());
        assert!(Terrain::from_heights(2, 2, f32::NAN, vec![0.0; 4]).is_err());
        assert!(Terrain::from_heights(2, 2, 1.0, vec![0.0; 3]).is_err());
        assert!(Terrain::from_heights(2, 2, 1.0, vec![0.0, f32::INFINITY, 0.0, 0.0]).is_err());
    }

    #[test]
    fn flat_is_zero_everywhere() {
        let t = Terrain::flat();
        assert_eq!(t.height(123.0, -7.0), 0.0);
        assert_eq!(t.normal(3.0, 4.0), Vec3::Y);
    }
}
