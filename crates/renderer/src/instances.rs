//! Instanced drawing of many copies of one model: bounding spheres from a
//! matrix palette, frustum planes, and what the last frame drew.

use glam::{Mat4, Vec3, Vec4};

use crate::model::Vertex;

/// The most instances one frame draws, over all its [`ModelDraw`](crate::ModelDraw)s
/// (fewer if the model's palette is so long that their palettes would not
/// fit the device's storage buffer limit). Instances beyond it are not
/// drawn and are counted in [`FrameStats::clamped`].
pub const MAX_INSTANCES: usize = 1024;

/// A sphere in world space (metres): an instance's bounds for culling.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoundingSphere {
    pub center: Vec3,
    pub radius: f32,
}

impl BoundingSphere {
    pub fn new(center: Vec3, radius: f32) -> BoundingSphere {
        BoundingSphere { center, radius }
    }
}

/// What the last [`Renderer::render`](crate::Renderer::render) drew.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrameStats {
    /// Instances the frame asked for (after the [`MAX_INSTANCES`] clamp).
    pub instances: u32,
    /// Instances inside the camera's frustum: drawn in the scene pass.
    pub drawn: u32,
    /// Of those, drawn at a reduced level of detail (small on screen, or
    /// beyond the triangle budget).
    pub lod: u32,
    /// Of those, at the coarse level (beyond the triangle budget).
    pub coarse: u32,
    /// Character triangles drawn in the scene pass.
    pub triangles: u32,
    /// Instances inside the shadow map's box: drawn in the shadow pass.
    pub shadow_casters: u32,
    /// Instances beyond the capacity, not drawn at all.
    pub clamped: u32,
    /// Indexed draw calls recorded for meshes (both passes).
    pub mesh_draw_calls: u32,
    /// Radius (m) of the sphere the shadow map covered.
    pub shadow_radius_m: f32,
}

/// For each palette slot, a bind-space sphere around the vertices it
/// moves (any weight); `None` for slots no vertex uses. A skinned vertex
/// is a convex blend of its slots' images of it, each inside that slot's
/// transformed sphere, so the union of the transformed spheres bounds the
/// posed mesh whatever the pose.
pub(crate) fn slot_spheres<'a>(
    palette_len: usize,
    primitives: impl Iterator<Item = &'a [Vertex]> + Clone,
) -> Vec<Option<(Vec3, f32)>> {
    let mut lo = vec![Vec3::splat(f32::INFINITY); palette_len];
    let mut hi = vec![Vec3::splat(f32::NEG_INFINITY); palette_len];
    let slots = |v: &'a Vertex| (0..4).filter(|&k| v.weights[k] != 0.0).map(|k| v.joints[k] as usize);
    for vertices in primitives.clone() {
        for v in vertices {
            let p = Vec3::from_array(v.position);
            for j in slots(v).filter(|&j| j < palette_len) {
                lo[j] = lo[j].min(p);
                hi[j] = hi[j].max(p);
            }
        }
    }
    let centers: Vec<Vec3> = lo.iter().zip(&hi).map(|(l, h)| (*l + *h) * 0.5).collect();
    let mut radius = vec![f32::NEG_INFINITY; palette_len];
    for vertices in primitives {
        for v in vertices {
            let p = Vec3::from_array(v.position);
            for j in slots(v).filter(|&j| j < palette_len) {
                radius[j] = radius[j].max((p - centers[j]).length());
            }
        }
    }
    centers.into_iter().zip(radius).map(|(c, r)| (r >= 0.0).then_some((c, r))).collect()
}

/// The sphere around every slot's sphere moved by its palette matrix
/// (conservative: it contains the posed mesh). `None` if no slot is used
/// or the palette is not finite.
pub(crate) fn palette_sphere(spheres: &[Option<(Vec3, f32)>], palette: &[Mat4]) -> Option<BoundingSphere> {
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    let moved = || {
        spheres.iter().zip(palette).filter_map(|(s, m)| {
            let (c, r) = (*s)?;
            let scale = m.x_axis.truncate().length_squared().max(m.y_axis.truncate().length_squared());
            let scale = scale.max(m.z_axis.truncate().length_squared()).sqrt();
            Some((m.transform_point3(c), r * scale))
        })
    };
    for (c, r) in moved() {
        // (min and max would skip a NaN.)
        if !(c.is_finite() && r.is_finite()) {
            return None;
        }
        lo = lo.min(c - Vec3::splat(r));
        hi = hi.max(c + Vec3::splat(r));
    }
    let center = (lo + hi) * 0.5;
    let radius = moved().map(|(c, r)| (c - center).length() + r).fold(f32::NEG_INFINITY, f32::max);
    (radius.is_finite() && center.is_finite()).then_some(BoundingSphere { center, radius })
}

/// The six planes of a clip-space volume with depth 0..1 (wgpu's), as
/// `n·p + d ≥ 0` inside, normalised (Gribb & Hartmann).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Frustum([Vec4; 6]);

impl Frustum {
    pub(crate) fn from_view_proj(m: Mat4) -> Frustum {
        let (r0, r1, r2, r3) = (m.row(0), m.row(1), m.row(2), m.row(3));
        let planes = [r3 + r0, r3 - r0, r3 + r1, r3 - r1, r2, r3 - r2].map(|p| {
            let n = p.truncate().length();
            if n > 0.0 { p / n } else { p }
        });
        Frustum(planes)
    }

    /// Whether any of the sphere may be inside (a NaN sphere is inside:
    /// drawing it shows the caller's bug).
    pub(crate) fn intersects(&self, s: &BoundingSphere) -> bool {
        !self.0.iter().any(|p| p.truncate().dot(s.center) + p.w < -s.radius)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vertex(p: [f32; 3], joints: [u32; 4], weights: [f32; 4]) -> Vertex {
        Vertex {
            position: p,
            normal: [0.0, 1.0, 0.0],
            uv: [0.0; 2],
            color: [1.0; 4],
            joints,
            weights,
            tangent: [1.0, 0.0, 0.0, 1.0],
        }
    }

    #[test]
    fn the_palette_sphere_contains_every_skinned_vertex() {
        let vertices: Vec<Vertex> = (0..50)
            .map(|i| {
                let t = i as f32 * 0.37;
                let w = (t.sin() * 0.5 + 0.5).clamp(0.0, 1.0);
                vertex([t.cos(), t * 0.1, t.sin() * 0.3], [0, 1, 0, 0], [w, 1.0 - w, 0.0, 0.0])
            })
            .collect();
        let spheres = slot_spheres(3, std::iter::once(&vertices[..]));
        assert!(spheres[2].is_none(), "slot 2 moves no vertex");
        let palette = [
            Mat4::from_translation(Vec3::new(5.0, 0.0, -2.0)) * Mat4::from_rotation_y(0.8),
            Mat4::from_translation(Vec3::new(5.5, 0.3, -2.0)) * Mat4::from_scale(Vec3::splat(1.5)),
            Mat4::from_translation(Vec3::splat(1e6)),
        ];
        let s = palette_sphere(&spheres, &palette).expect("a sphere");
        for v in &vertices {
            let p = crate::model::skin_position(v, &palette);
            assert!((p - s.center).length() <= s.radius + 1e-4, "{p} outside {s:?}");
        }
        // Tight enough to be useful: well under the unused slot's distance, a few metres.
        assert!(s.radius < 5.0 && (s.center - Vec3::new(5.2, 0.0, -2.0)).length() < 2.0, "{s:?}");
    }

    #[test]
    fn the_frustum_keeps_what_is_in_front_and_drops_what_is_behind() {
        let view = glam::camera::rh::view::look_at_mat4(Vec3::new(0.0, 1.0, 5.0), Vec3::ZERO, Vec3::Y);
        let proj = glam::camera::rh::proj::directx::perspective(0.7, 1.5, 0.05, 100.0);
        let f = Frustum::from_view_proj(proj * view);
        assert!(f.intersects(&BoundingSphere::new(Vec3::ZERO, 0.5)));
        assert!(!f.intersects(&BoundingSphere::new(Vec3::new(0.0, 1.0, 8.0), 0.5)), "behind the camera");
        assert!(!f.intersects(&BoundingSphere::new(Vec3::new(30.0, 0.0, 0.0), 0.5)), "far to the right");
        assert!(f.intersects(&BoundingSphere::new(Vec3::new(0.0, 1.0, 5.8), 1.0)), "reaching in front of the eye");
        assert!(!f.intersects(&BoundingSphere::new(Vec3::new(0.0, 0.0, -200.0), 0.5)), "beyond the far plane");
    }
}
