//! Surface nets over the sculpted field, then colours and skin weights per
//! vertex, the atlas and the baked coat.

use glam::{Vec2, Vec3, Vec4};

use crate::coat::{COAT_SIZE, CoatMaps, pattern};
use crate::sculpt::{Body, Sdf, sculpt};
use crate::skeleton::SkeletonDesc;
use crate::{DogError, MAX_CELLS};

/// The generated mesh (bind posture, world space).
#[derive(Clone, Debug, Default)]
pub struct DogMesh {
    pub positions: Vec<Vec3>,
    pub normals: Vec<Vec3>,
    /// Linear RGBA: the coat at the vertex (written as `COLOR_0` only by a
    /// mesh without [`Self::coat`]).
    pub colors: Vec<Vec4>,
    pub joints: Vec<[u16; 4]>,
    pub weights: Vec<[f32; 4]>,
    pub indices: Vec<u32>,
    /// Atlas coordinates in [0, 1] (V down) and tangents (xyz, bitangent
    /// sign): empty, or one per position.
    pub uvs: Vec<Vec2>,
    pub tangents: Vec<Vec4>,
    /// The coat's maps over the atlas, if baked.
    pub coat: Option<CoatMaps>,
}

/// Grid cell size of the polygonisation (m): about 15 k triangles.
pub const CELL_M: f32 = 0.0125;

/// Polygonises the dog with surface nets and computes colours and weights.
pub fn build_mesh(skel: &SkeletonDesc) -> Result<DogMesh, DogError> {
    skel.validate()?;
    let body = sculpt(skel)?;
    let (lo, hi) = bounds(&body);
    let h = CELL_M;
    let cells = ((hi - lo) / h).ceil() + 1.0;
    if cells.element_product() as f64 > MAX_CELLS as f64 {
        return Err(DogError::TooLarge { cells: cells.element_product() as usize });
    }
    let n = cells.as_uvec3();
    let (nx, ny, nz) = (n.x as usize, n.y as usize, n.z as usize);
    let corner = |i: usize, j: usize, k: usize| lo + Vec3::new(i as f32, j as f32, k as f32) * h;
    let at = |i: usize, j: usize, k: usize| (k * (ny + 1) + j) * (nx + 1) + i;
    let mut field = vec![0f32; (nx + 1) * (ny + 1) * (nz + 1)];
    for k in 0..=nz {
        for j in 0..=ny {
            for i in 0..=nx {
                field[at(i, j, k)] = body.distance(corner(i, j, k));
            }
        }
    }

    // One vertex per cell that the surface crosses: the mean of its edge
    // crossings, then projected onto the surface.
    let cell = |i: usize, j: usize, k: usize| (k * ny + j) * nx + i;
    let mut cell_vertex = vec![u32::MAX; nx * ny * nz];
    let mut positions = Vec::new();
    const EDGES: [(usize, usize); 12] =
        [(0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7), (0, 4), (1, 5), (2, 6), (3, 7)];
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let mut d = [0f32; 8];
                let mut p = [Vec3::ZERO; 8];
                for c in 0..8 {
                    let (di, dj, dk) = (c & 1, (c >> 1) & 1, (c >> 2) & 1);
                    d[c] = field[at(i + di, j + dj, k + dk)];
                    p[c] = corner(i + di, j + dj, k + dk);
                }
                let inside = d.iter().filter(|&&x| x < 0.0).count();
                if inside == 0 || inside == 8 {
                    continue;
                }
                let mut sum = Vec3::ZERO;
                let mut count = 0.0;
                for (a, b) in EDGES {
                    if (d[a] < 0.0) != (d[b] < 0.0) {
                        let t = d[a] / (d[a] - d[b]);
                        sum += p[a].lerp(p[b], t);
                        count += 1.0;
                    }
                }
                let mut v = sum / count;
                for _ in 0..3 {
                    let g = body.gradient(v, h * 0.25);
                    let len2 = g.length_squared();
                    if len2 > 1e-8 {
                        v -= g * (body.distance(v) / len2);
                    }
                }
                // Stay near the cell so thin parts keep their topology.
                let center = corner(i, j, k) + Vec3::splat(h * 0.5);
                v = center + (v - center).clamp(Vec3::splat(-h), Vec3::splat(h));
                cell_vertex[cell(i, j, k)] = positions.len() as u32;
                positions.push(v);
            }
        }
    }

    // A quad around every grid edge with a sign change, wound so that it
    // faces outwards (towards increasing distance).
    let mut indices = Vec::new();
    let dims = [nx, ny, nz];
    for k in 0..=nz {
        for j in 0..=ny {
            for i in 0..=nx {
                let here = [i, j, k];
                let d0 = field[at(i, j, k)];
                for axis in 0..3 {
                    if here[axis] >= dims[axis] {
                        continue;
                    }
                    let mut there = here;
                    there[axis] += 1;
                    let d1 = field[at(there[0], there[1], there[2])];
                    if (d0 < 0.0) == (d1 < 0.0) {
                        continue;
                    }
                    let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
                    if here[b] == 0 || here[c] == 0 || here[b] >= dims[b] || here[c] >= dims[c] {
                        continue;
                    }
                    let mut quad = [0u32; 4];
                    let mut ok = true;
                    for (q, (db, dc)) in [(1, 1), (0, 1), (0, 0), (1, 0)].iter().enumerate() {
                        let mut cc = here;
                        cc[b] -= db;
                        cc[c] -= dc;
                        let v = cell_vertex[cell(cc[0], cc[1], cc[2])];
                        ok &= v != u32::MAX;
                        quad[q] = v;
                    }
                    if !ok {
                        continue;
                    }
                    if d0 > 0.0 {
                        quad.reverse();
                    }
                    // Split along the shorter diagonal for even triangles.
                    let [a, b2, c2, d2] = quad;
                    let diag0 = positions[a as usize].distance_squared(positions[c2 as usize]);
                    let diag1 = positions[b2 as usize].distance_squared(positions[d2 as usize]);
                    if diag0 <= diag1 {
                        indices.extend_from_slice(&[a, b2, c2, a, c2, d2]);
                    } else {
                        indices.extend_from_slice(&[a, b2, d2, b2, c2, d2]);
                    }
                }
            }
        }
    }

    let normals: Vec<Vec3> = positions.iter().map(|&p| body.gradient(p, h * 0.5).normalize_or(Vec3::Y)).collect();
    let mut colors = Vec::with_capacity(positions.len());
    let mut joints = Vec::with_capacity(positions.len());
    let mut weights = Vec::with_capacity(positions.len());
    for (p, nrm) in positions.iter().zip(&normals) {
        let (c, j, w) = shade_and_weight(&body, *p, *nrm);
        colors.push(c);
        joints.push(j);
        weights.push(w);
    }
    let mut mesh = DogMesh { positions, normals, colors, joints, weights, indices, ..Default::default() };
    crate::atlas::unwrap(&mut mesh, &crate::atlas::parts(&skel.parents), COAT_SIZE);
    mesh.coat = Some(crate::coat::bake(&body, &mesh, COAT_SIZE));
    Ok(mesh)
}

fn bounds(body: &Body) -> (Vec3, Vec3) {
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    for s in &body.shapes {
        let (a, b) = match s.sdf {
            Sdf::Cone { a, b, ra, rb, .. } => (a.min(b) - Vec3::splat(ra.max(rb)), a.max(b) + Vec3::splat(ra.max(rb))),
            Sdf::Ellipsoid { c, r } => (c - r, c + r),
        };
        lo = lo.min(a);
        hi = hi.max(b);
    }
    let margin = Vec3::splat(CELL_M * 3.0 + 0.02);
    (lo - margin, hi + margin)
}

/// Colour and skin weights of one surface point.
fn shade_and_weight(body: &Body, p: Vec3, n: Vec3) -> (Vec4, [u16; 4], [f32; 4]) {
    let dists: Vec<f32> = body.shapes.iter().map(|s| s.sdf.eval(p)).collect();
    let dmin = dists.iter().copied().fold(f32::INFINITY, f32::min);

    let (color, _) = pattern(body, p, n);

    // Weights: bones of the shapes near this point, by inverse distance to
    // the bone segment.
    let mut cand: Vec<(usize, f32)> = Vec::new();
    for (s, &d) in body.shapes.iter().zip(&dists) {
        if d > dmin + 0.02 {
            continue;
        }
        for &b in &s.bones {
            let Some((a, bb)) = body.segments[b] else { continue };
            let dist = segment_distance(p, a, bb);
            let w = 1.0 / (dist + 0.015).powi(4);
            match cand.iter_mut().find(|(j, _)| *j == b) {
                Some(e) => e.1 = e.1.max(w),
                None => cand.push((b, w)),
            }
        }
    }
    cand.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    cand.truncate(4);
    let sum: f32 = cand.iter().map(|c| c.1).sum();
    let mut joints = [0u16; 4];
    let mut weights = [0f32; 4];
    for (k, (j, w)) in cand.iter().enumerate() {
        joints[k] = *j as u16;
        weights[k] = w / sum;
    }
    // Tiny weights only cost precision: drop them and renormalise.
    let kept: f32 = weights.iter().map(|&w| if w < 0.01 { 0.0 } else { w }).sum();
    for w in &mut weights {
        *w = if *w < 0.01 { 0.0 } else { *w / kept };
    }
    (color.extend(1.0), joints, weights)
}

fn segment_distance(p: Vec3, a: Vec3, b: Vec3) -> f32 {
    let ab = b - a;
    let t = ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
    p.distance(a + ab * t)
}
