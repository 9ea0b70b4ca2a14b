//! The dog's coat: the breed pattern and the fur, as a function of a point
//! on the surface, baked into the atlas ([`crate::atlas`]) as an albedo
//! map, a tangent-space normal map and a roughness map.
//!
//! Fur lies back and down the body. Its strands are value noise stretched
//! along that direction (a fixed linear map of space, so they stay smooth
//! everywhere): brighter and darker streaks in the albedo, and ridges the
//! normal map tilts the light across. The nose, eyes and pads are glossier
//! than the coat.

use glam::{Vec2, Vec3, Vec4};

use crate::mesh::DogMesh;
use crate::sculpt::{Body, Region};

/// The baked coat: square RGBA8 maps of one atlas.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CoatMaps {
    /// Side of every map (texels).
    pub size: u32,
    /// Base colour, sRGB, alpha 255.
    pub albedo: Vec<u8>,
    /// Tangent-space normals (glTF: +X along +U, +Y up the image).
    pub normal: Vec<u8>,
    /// glTF metallic-roughness: G roughness, B metallic (0).
    pub roughness: Vec<u8>,
}

/// Side of the coat's maps (texels): about 2 mm a texel on the dog.
pub const COAT_SIZE: u32 = 1024;

/// The direction the hair lies in, before it is laid onto the surface.
const FLOW: Vec3 = Vec3::new(0.0, -0.6, -0.8);
/// A strand clump's width and length (m).
const STRAND_WIDTH_M: f32 = 0.003;
const STRAND_LENGTH_M: f32 = 0.05;
/// How far strands tilt the normal (a fraction of the field's gradient × width).
const STRAND_TILT: f32 = 0.6;

/// Coat colours (linear RGB).
const COAT: Vec3 = Vec3::new(0.30, 0.14, 0.05);
const SADDLE: Vec3 = Vec3::new(0.014, 0.010, 0.007);
const LIGHT: Vec3 = Vec3::new(0.78, 0.60, 0.40);
const DARK: Vec3 = Vec3::new(0.018, 0.015, 0.014);

/// Smooth value noise in [0, 1] on the unit lattice (trilinear, smoothstep
/// weights), lattice values from SplitMix64: deterministic on every platform.
pub(crate) fn value_noise(p: Vec3) -> f32 {
    let cell = p.floor();
    let f = p - cell;
    let f = f * f * (Vec3::splat(3.0) - 2.0 * f);
    // A lattice point's value: the project's generator seeded by the point.
    let hash = |x: i32, y: i32, z: i32| {
        let mut seed = (u64::from(x as u32) << 42) ^ (u64::from(y as u32) << 21) ^ u64::from(z as u32);
        splitmix::unit(splitmix::next(&mut seed))
    };
    let (x, y, z) = (cell.x as i32, cell.y as i32, cell.z as i32);
    let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
    let plane = |z: i32| {
        lerp(lerp(hash(x, y, z), hash(x + 1, y, z), f.x), lerp(hash(x, y + 1, z), hash(x + 1, y + 1, z), f.x), f.y)
    };
    lerp(plane(z), plane(z + 1), f.z)
}

/// The breed pattern at surface point `p` (normal `n`), from the regions of
/// the shapes nearest it, and how rough it is there (1 matte fur, lower on
/// the nose, eyes and pads).
pub(crate) fn pattern(body: &Body, p: Vec3, n: Vec3) -> (Vec3, f32) {
    let dists: Vec<f32> = body.shapes.iter().map(|s| s.sdf.eval(p)).collect();
    let dmin = dists.iter().copied().fold(f32::INFINITY, f32::min);
    let mut color = Vec3::ZERO;
    let mut dark_share = 0.0;
    let mut total = 0.0;
    for (s, &d) in body.shapes.iter().zip(&dists) {
        // Nose, eyes and pads are small: let them win their surface.
        let sharp = if s.region == Region::Dark { 0.0015 } else { 0.004 };
        let w = (-(d - dmin) / sharp).exp();
        if w < 1e-4 {
            continue;
        }
        let pad = s.region == Region::Paw && p.y < 0.012 && n.y < -0.3;
        let c = match s.region {
            Region::Coat => COAT,
            Region::Saddle => SADDLE,
            Region::Light => LIGHT,
            Region::Dark => DARK,
            // Light socks with dark pads underneath.
            Region::Paw if pad => DARK,
            Region::Paw => LIGHT,
        };
        if s.region == Region::Dark || pad {
            dark_share += w;
        }
        color += c * w;
        total += w;
    }
    color /= total.max(1e-6);
    let bare = dark_share / total.max(1e-6);
    if p.y > 0.25 {
        // Underside and chest front lighter; a dark saddle along the back.
        let under = ((-n.y - 0.2) / 0.5).clamp(0.0, 1.0);
        let front = ((n.z - 0.4) / 0.4).clamp(0.0, 1.0)
            * ((0.45 - p.y) / 0.1).clamp(0.0, 1.0)
            * ((0.06 - p.x.abs()) / 0.03).clamp(0.0, 1.0);
        color = color.lerp(LIGHT, under.max(front) * 0.85);
        // The saddle is a blanket over the back and upper flanks, from the
        // croup to the withers, as on a German Shepherd.
        let back = ((n.y + 0.4) / 0.3).clamp(0.0, 1.0)
            * ((p.z + 0.12) / 0.06).clamp(0.0, 1.0)
            * ((0.36 - p.z) / 0.08).clamp(0.0, 1.0)
            * ((p.y - 0.36) / 0.04).clamp(0.0, 1.0);
        color = color.lerp(SADDLE, back * 0.9);
    }
    // Fur is never one flat colour: a soft brightness mottle of ±8 % at a
    // few centimetres.
    color *= 1.0 + 0.16 * (value_noise(p * 40.0) - 0.5);
    (color, 1.0 - 0.6 * bare)
}

/// The strands' field at `p` in [0, 1]: two octaves of noise, long along
/// the hair's flow and narrow across it.
fn strands(p: Vec3) -> f32 {
    let flow = FLOW.normalize();
    let along = p.dot(flow);
    let q = (p - flow * along) / STRAND_WIDTH_M + flow * (along / STRAND_LENGTH_M);
    0.65 * value_noise(q) + 0.35 * value_noise(q * 2.3 + Vec3::splat(17.0))
}

/// The coat's albedo (linear), surface normal and roughness at a point.
fn fur(body: &Body, p: Vec3, n: Vec3) -> (Vec3, Vec3, f32) {
    let (base, rough) = pattern(body, p, n);
    let h = strands(p);
    // Bare skin (nose, pads) has no strands.
    let hairy = ((rough - 0.4) / 0.6).clamp(0.0, 1.0);
    let albedo = base * (1.0 + hairy * 0.5 * (h - 0.5));
    let e = STRAND_WIDTH_M * 0.25;
    let g = Vec3::new(
        strands(p + Vec3::X * e) - strands(p - Vec3::X * e),
        strands(p + Vec3::Y * e) - strands(p - Vec3::Y * e),
        strands(p + Vec3::Z * e) - strands(p - Vec3::Z * e),
    ) / (2.0 * e);
    let g = g - n * n.dot(g);
    let normal = (n - g * (STRAND_TILT * STRAND_WIDTH_M * hairy)).normalize_or(n);
    (albedo, normal, rough)
}

/// Linear → sRGB byte.
fn srgb(v: f32) -> u8 {
    let v = v.clamp(0.0, 1.0);
    let s = if v <= 0.003_130_8 { v * 12.92 } else { 1.055 * v.powf(1.0 / 2.4) - 0.055 };
    (s * 255.0).round() as u8
}

fn unorm(v: f32) -> u8 {
    ((v * 0.5 + 0.5).clamp(0.0, 1.0) * 255.0).round() as u8
}

/// Bakes the coat over `mesh`'s atlas (its `uvs` and `tangents` set):
/// every texel a triangle covers gets the coat at the 3-D point it maps
/// to, the gutters the average of their baked neighbours.
pub(crate) fn bake(body: &Body, mesh: &DogMesh, size: u32) -> CoatMaps {
    let side = size as usize;
    let texels = side * side;
    let mut albedo = vec![Vec3::ZERO; texels];
    let mut normal = vec![Vec3::Z; texels];
    let mut rough = vec![1.0f32; texels];
    let mut covered = vec![false; texels];
    for t in mesh.indices.chunks_exact(3) {
        let [a, b, c] = [t[0] as usize, t[1] as usize, t[2] as usize];
        let uv = [a, b, c].map(|v| mesh.uvs[v] * size as f32);
        let lo = uv[0].min(uv[1]).min(uv[2]).floor().max(Vec2::ZERO);
        let hi = uv[0].max(uv[1]).max(uv[2]).ceil().min(Vec2::splat(size as f32 - 1.0));
        let area = (uv[1] - uv[0]).perp_dot(uv[2] - uv[0]);
        if area.abs() < 1e-12 {
            continue;
        }
        for y in lo.y as usize..=hi.y as usize {
            for x in lo.x as usize..=hi.x as usize {
                let q = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                let w0 = (uv[1] - q).perp_dot(uv[2] - q) / area;
                let w1 = (uv[2] - q).perp_dot(uv[0] - q) / area;
                let w2 = 1.0 - w0 - w1;
                if w0 < -1e-4 || w1 < -1e-4 || w2 < -1e-4 {
                    continue;
                }
                let p = mesh.positions[a] * w0 + mesh.positions[b] * w1 + mesh.positions[c] * w2;
                let n = (mesh.normals[a] * w0 + mesh.normals[b] * w1 + mesh.normals[c] * w2).normalize_or(Vec3::Y);
                let tv: Vec4 = mesh.tangents[a] * w0 + mesh.tangents[b] * w1 + mesh.tangents[c] * w2;
                let tan = (tv.truncate() - n * n.dot(tv.truncate())).normalize_or(Vec3::X);
                let bit = n.cross(tan) * mesh.tangents[a].w;
                let (col, nrm, r) = fur(body, p, n);
                let i = y * side + x;
                albedo[i] = col;
                normal[i] = Vec3::new(nrm.dot(tan), nrm.dot(bit), nrm.dot(n));
                rough[i] = r;
                covered[i] = true;
            }
        }
    }
    dilate(side, &mut covered, &mut albedo, &mut normal, &mut rough);
    let mut maps = CoatMaps {
        size,
        albedo: Vec::with_capacity(4 * texels),
        normal: Vec::with_capacity(4 * texels),
        roughness: Vec::with_capacity(4 * texels),
    };
    for i in 0..texels {
        let (c, n) = (albedo[i], normal[i].normalize_or(Vec3::Z));
        maps.albedo.extend_from_slice(&[srgb(c.x), srgb(c.y), srgb(c.z), 255]);
        maps.normal.extend_from_slice(&[unorm(n.x), unorm(n.y), unorm(n.z), 255]);
        maps.roughness.extend_from_slice(&[0, (rough[i].clamp(0.0, 1.0) * 255.0).round() as u8, 0, 255]);
    }
    maps
}

/// Fills every texel no triangle covers with its nearest baked texel's
/// values (a breadth-first flood from all baked texels at once), so the
/// gutters continue each chart and the mipmaps a glancing view reads
/// average a chart with itself, not with its neighbours in the atlas.
fn dilate(side: usize, covered: &mut [bool], albedo: &mut [Vec3], normal: &mut [Vec3], rough: &mut [f32]) {
    let mut queue: std::collections::VecDeque<usize> = (0..side * side).filter(|&i| covered[i]).collect();
    while let Some(i) = queue.pop_front() {
        let (x, y) = (i % side, i / side);
        let next = [
            (x > 0, i.wrapping_sub(1)),
            (x + 1 < side, i + 1),
            (y > 0, i.wrapping_sub(side)),
            (y + 1 < side, i + side),
        ];
        for (inside, j) in next {
            if inside && !covered[j] {
                (albedo[j], normal[j], rough[j], covered[j]) = (albedo[i], normal[i], rough[i], true);
                queue.push_back(j);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strands_are_long_along_the_flow_and_short_across_it() {
        let flow = FLOW.normalize();
        let across = flow.cross(Vec3::X).normalize();
        let (mut along_diff, mut across_diff) = (0.0, 0.0);
        for k in 0..200 {
            let p = Vec3::new(0.013 * k as f32, 0.4, 0.1 + 0.007 * k as f32);
            along_diff += (strands(p + flow * 0.005) - strands(p)).abs();
            across_diff += (strands(p + across * 0.005) - strands(p)).abs();
        }
        assert!(across_diff > 2.0 * along_diff, "across {across_diff}, along {along_diff}");
    }

    #[test]
    fn srgb_bytes_are_the_standard_curve() {
        assert_eq!((srgb(0.0), srgb(1.0), srgb(0.2159)), (0, 255, 128));
    }
}
