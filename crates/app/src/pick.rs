//! Clicking a dog in the scene: a ray from the camera through the clicked
//! point, tested against each dog's bounding sphere; the nearest hit wins.

use glam::{Vec2, Vec3, Vec4};
use renderer::OrbitCamera;

/// A ray from `origin` along the unit vector `dir`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub origin: Vec3,
    pub dir: Vec3,
}

/// The ray through `point` of the viewport rectangle `rect` (min x, min y,
/// max x, max y, y down, any unit: egui points or pixels). The scene's
/// projection is made for that rectangle (`gfx::viewport_shift` only moves
/// it into place in the window), so the rectangle's corners are the NDC
/// square's. `None` for an empty rectangle.
pub fn ray_through(camera: &OrbitCamera, rect: [f32; 4], point: Vec2) -> Option<Ray> {
    let (w, h) = (rect[2] - rect[0], rect[3] - rect[1]);
    if w <= 0.0 || h <= 0.0 {
        return None;
    }
    let ndc = Vec2::new(2.0 * (point.x - rect[0]) / w - 1.0, 1.0 - 2.0 * (point.y - rect[1]) / h);
    let m = camera.matrices(w / h);
    let inverse = (m.proj * m.view).inverse();
    // The renderer's depth runs 0 (near) to 1 (far).
    let unproject = |z: f32| {
        let p = inverse * Vec4::new(ndc.x, ndc.y, z, 1.0);
        p.truncate() / p.w
    };
    let (near, far) = (unproject(0.0), unproject(1.0));
    let dir = (far - near).try_normalize()?;
    Some(Ray { origin: near, dir })
}

/// Distance along `ray` to where it enters the sphere (0 when it starts
/// inside), `None` when it misses or the sphere lies behind.
pub fn hit_sphere(ray: &Ray, center: Vec3, radius: f32) -> Option<f32> {
    let oc = ray.origin - center;
    let b = oc.dot(ray.dir);
    let c = oc.length_squared() - radius * radius;
    let disc = b * b - c;
    if disc < 0.0 {
        return None;
    }
    let root = disc.sqrt();
    let (t0, t1) = (-b - root, -b + root);
    if t1 < 0.0 { None } else { Some(t0.max(0.0)) }
}

/// The index of the sphere (center, radius) the ray hits first, and the distance.
pub fn nearest_hit(ray: &Ray, spheres: impl IntoIterator<Item = (Vec3, f32)>) -> Option<(usize, f32)> {
    let mut best: Option<(usize, f32)> = None;
    for (i, (center, radius)) in spheres.into_iter().enumerate() {
        if let Some(t) = hit_sphere(ray, center, radius)
            && best.is_none_or(|(_, b)| t < b)
        {
            best = Some((i, t));
        }
    }
    best
}

/// Margin added to the joints' sphere for the mesh around the bones (m).
pub const MESH_MARGIN_M: f32 = 0.08;

/// A sphere around a dog: centred on its joints' bounding box, through its
/// farthest joint, plus [`MESH_MARGIN_M`] for the coat around the bones.
pub fn bounding_sphere(joints: &[Vec3]) -> (Vec3, f32) {
    let Some(first) = joints.first() else { return (Vec3::ZERO, 0.0) };
    let (mut lo, mut hi) = (*first, *first);
    for p in joints {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let center = (lo + hi) * 0.5;
    let r = joints.iter().map(|p| p.distance_squared(center)).fold(0.0, f32::max).sqrt();
    (center, r + MESH_MARGIN_M)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> OrbitCamera {
        OrbitCamera {
            target: Vec3::new(1.0, 0.4, -2.0),
            yaw_rad: 0.7,
            pitch_rad: 0.35,
            distance_m: 4.0,
            ..OrbitCamera::default()
        }
    }

    /// Where a world point lands in `rect`, by the camera's own matrices.
    fn project(camera: &OrbitCamera, rect: [f32; 4], p: Vec3) -> Vec2 {
        let (w, h) = (rect[2] - rect[0], rect[3] - rect[1]);
        let m = camera.matrices(w / h);
        let c = m.proj * m.view * p.extend(1.0);
        let ndc = c.truncate() / c.w;
        Vec2::new(rect[0] + (ndc.x + 1.0) * 0.5 * w, rect[1] + (1.0 - ndc.y) * 0.5 * h)
    }

    #[test]
    fn the_ray_through_the_viewport_centre_is_the_view_axis() {
        let c = camera();
        let rect = [300.0, 0.0, 1280.0, 520.0];
        let ray = ray_through(&c, rect, Vec2::new(790.0, 260.0)).unwrap();
        let axis = (c.target - c.eye()).normalize();
        assert!(ray.dir.dot(axis) > 0.99999, "{:?} vs {axis:?}", ray.dir);
        // It starts at the near plane, on the way from the eye to the target.
        assert!((ray.origin - c.eye()).length() < 0.1, "{:?}", ray.origin);
        assert!(ray_through(&c, [10.0, 10.0, 10.0, 50.0], Vec2::ZERO).is_none(), "empty viewport");
    }

    #[test]
    fn a_ray_through_a_points_projection_passes_through_the_point() {
        let c = camera();
        let rect = [250.0, 30.0, 1280.0, 500.0];
        for p in [Vec3::new(1.0, 0.4, -2.0), Vec3::new(2.5, 0.1, -3.0), Vec3::new(-0.5, 1.0, 0.5)] {
            let px = project(&c, rect, p);
            let ray = ray_through(&c, rect, px).unwrap();
            let to_p = p - ray.origin;
            let off_axis = (to_p - ray.dir * to_p.dot(ray.dir)).length();
            assert!(off_axis < 1e-3, "{p:?} at {px:?}: the ray passes {off_axis} m from it");
        }
    }

    #[test]
    fn the_nearest_sphere_on_the_ray_is_picked() {
        let ray = Ray { origin: Vec3::ZERO, dir: Vec3::X };
        // Behind, missing, far and near hits.
        let spheres = [
            (Vec3::new(-3.0, 0.0, 0.0), 0.5),
            (Vec3::new(2.0, 1.0, 0.0), 0.5),
            (Vec3::new(6.0, 0.2, 0.0), 0.5),
            (Vec3::new(4.0, -0.3, 0.0), 0.5),
        ];
        let (i, t) = nearest_hit(&ray, spheres).unwrap();
        assert_eq!(i, 3);
        assert!((t - (4.0 - (0.25f32 - 0.09).sqrt())).abs() < 1e-5, "{t}");
        assert_eq!(nearest_hit(&ray, spheres[..2].iter().copied()), None, "behind and beside");
        // From inside a sphere: that one, at distance 0.
        assert_eq!(hit_sphere(&ray, Vec3::new(0.1, 0.0, 0.0), 0.5), Some(0.0));
    }

    #[test]
    fn clicking_the_projection_of_a_dog_picks_it_not_the_one_behind() {
        let c = camera();
        let rect = [0.0, 0.0, 800.0, 600.0];
        let eye = c.eye();
        let towards = (c.target - eye).normalize();
        // Two dogs on the line of sight, one behind the other, and one aside.
        let dog = |at: Vec3| -> Vec<Vec3> {
            (0..27)
                .map(|j| at + Vec3::new((j % 3) as f32 * 0.2 - 0.2, (j / 9) as f32 * 0.15, (j / 3 % 3) as f32 * 0.1))
                .collect()
        };
        let dogs = [dog(eye + towards * 6.0), dog(eye + towards * 3.0), dog(c.target + Vec3::new(3.0, 0.0, 0.0))];
        let spheres: Vec<(Vec3, f32)> = dogs.iter().map(|d| bounding_sphere(d)).collect();
        for (s, d) in spheres.iter().zip(&dogs) {
            assert!(d.iter().all(|p| p.distance(s.0) + MESH_MARGIN_M <= s.1 + 1e-5), "the sphere holds every joint");
        }
        let at = |p: Vec3| ray_through(&c, rect, project(&c, rect, p)).unwrap();
        assert_eq!(nearest_hit(&at(spheres[0].0), spheres.iter().copied()).map(|h| h.0), Some(1), "the nearer dog");
        assert_eq!(nearest_hit(&at(spheres[2].0), spheres.iter().copied()).map(|h| h.0), Some(2));
        let sky = ray_through(&c, rect, Vec2::new(400.0, 2.0)).unwrap();
        assert_eq!(nearest_hit(&sky, spheres.iter().copied()), None, "the sky is no dog");
        assert_eq!(bounding_sphere(&[]), (Vec3::ZERO, 0.0));
    }
}
