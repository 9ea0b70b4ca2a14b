//! Texture coordinates for the generated mesh: box-projection charts packed
//! into one square atlas.
//!
//! Every triangle is assigned the axis (±X, ±Y, ±Z of the bind posture)
//! its smooth normal faces most, islands are smoothed away, and each
//! connected patch of one axis becomes a chart, projected orthographically
//! along that axis (so within a chart the texture is undistorted up to
//! 1/cos 55° ≈ 1.7×). Charts are packed on shelves with a gutter, at one
//! texel density for the whole dog. Vertices on chart borders are split.
//! The coat is baked from 3-D positions ([`crate::coat`]), so both sides of
//! a border show the same colour: a box projection's seams are invisible.

use std::collections::HashMap;

use glam::{Vec2, Vec3, Vec4};

use crate::mesh::DogMesh;

/// Texels left empty around every chart (filled by dilation when baking,
/// so bilinear filtering and mipmaps never read the background).
const GUTTER: f32 = 8.0;
/// Passes of the majority filter that folds small islands into their
/// neighbours' axis.
const SMOOTHING_PASSES: usize = 3;
/// The packer's cell (texels): charts are placed on this grid.
const CELL: u32 = 2;

/// The six projection axes: index = 2·axis + (negative ? 1 : 0).
fn axis_of(n: Vec3) -> usize {
    let a = n.abs();
    let axis = if a.x >= a.y && a.x >= a.z {
        0
    } else if a.y >= a.z {
        1
    } else {
        2
    };
    2 * axis + usize::from(n[axis] < 0.0)
}

/// The chart plane's two world directions (u, v) for a projection axis,
/// with u × v the axis (outwards); v is down on the side and front charts,
/// so a chart's picture is upright.
fn plane_axes(class: usize) -> (Vec3, Vec3) {
    let s = if class.is_multiple_of(2) { 1.0 } else { -1.0 };
    match class / 2 {
        0 => (Vec3::new(0.0, 0.0, s), Vec3::NEG_Y),
        1 => (Vec3::new(s, 0.0, 0.0), Vec3::NEG_Z),
        _ => (Vec3::new(-s, 0.0, 0.0), Vec3::NEG_Y),
    }
}

/// The body part of every joint, for charts: the first joint of its
/// unbranched chain (a leg, the tail, the neck and head, the spine), so a
/// side chart holds one part, not the whole silhouette with its legs.
pub(crate) fn parts(parents: &[Option<usize>]) -> Vec<usize> {
    let children = |j: usize| parents.iter().filter(|&&p| p == Some(j)).count();
    (0..parents.len())
        .map(|mut j| {
            while let Some(p) = parents[j] {
                if children(p) > 1 {
                    break;
                }
                j = p;
            }
            j
        })
        .collect()
}

/// Splits `mesh` along chart borders and gives it `uvs` (in [0, 1], V down
/// as glTF has it) and `tangents` (xyz along +U on the surface, w the
/// bitangent sign), for a square atlas of `size` texels. `part` is
/// [`parts`] of the skeleton the mesh is weighted to.
pub(crate) fn unwrap(mesh: &mut DogMesh, part: &[usize], size: u32) {
    let tris = mesh.indices.len() / 3;
    let tri =
        |t: usize| [mesh.indices[3 * t] as usize, mesh.indices[3 * t + 1] as usize, mesh.indices[3 * t + 2] as usize];

    // Axis per triangle from its vertices' smooth normals.
    let mut class: Vec<usize> =
        (0..tris).map(|t| axis_of(tri(t).iter().map(|&v| mesh.normals[v]).sum::<Vec3>())).collect();
    // Body part per triangle: that of its vertices' heaviest joint, by vote.
    let tri_part: Vec<usize> = (0..tris)
        .map(|t| {
            let ps = tri(t).map(|v| {
                let w = &mesh.weights[v];
                let k = (0..4).fold(0, |b, k| if w[k] > w[b] { k } else { b });
                part[mesh.joints[v][k] as usize]
            });
            if ps[1] == ps[2] { ps[1] } else { ps[0] }
        })
        .collect();

    // Triangles sharing an edge.
    let mut edge_tris: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
    for t in 0..tris {
        let [a, b, c] = tri(t);
        for (x, y) in [(a, b), (b, c), (c, a)] {
            edge_tris.entry((x.min(y), x.max(y))).or_default().push(t);
        }
    }
    let mut neighbours: Vec<Vec<usize>> = vec![Vec::new(); tris];
    let mut edges: Vec<_> = edge_tris.into_iter().collect();
    edges.sort_unstable_by_key(|(e, _)| *e);
    for (_, ts) in &edges {
        for &t in ts {
            neighbours[t].extend(ts.iter().copied().filter(|&o| o != t));
        }
    }

    // Majority filter: a triangle whose neighbours mostly chose one other
    // axis that it also faces takes it (no ragged borders, few tiny charts).
    for _ in 0..SMOOTHING_PASSES {
        let before = class.clone();
        for t in 0..tris {
            let mut votes = [0usize; 6];
            for &o in &neighbours[t] {
                votes[before[o]] += 1;
            }
            let (best, &count) = votes.iter().enumerate().max_by_key(|&(c, &v)| (v, usize::MAX - c)).expect("6 axes");
            let n: Vec3 = tri(t).iter().map(|&v| mesh.normals[v]).sum::<Vec3>().normalize_or_zero();
            let (u, v) = plane_axes(best);
            if best != before[t] && count * 2 > neighbours[t].len() && n.dot(u.cross(v)) > 0.2 {
                class[t] = best;
            }
        }
    }

    // Charts: connected patches of one axis (flood fill over shared edges).
    let mut chart = vec![usize::MAX; tris];
    let mut charts: Vec<Vec<usize>> = Vec::new();
    for seed in 0..tris {
        if chart[seed] != usize::MAX {
            continue;
        }
        let id = charts.len();
        let mut members = vec![seed];
        chart[seed] = id;
        let mut i = 0;
        while i < members.len() {
            let t = members[i];
            i += 1;
            for &o in &neighbours[t] {
                if chart[o] == usize::MAX && class[o] == class[seed] && tri_part[o] == tri_part[seed] {
                    chart[o] = id;
                    members.push(o);
                }
            }
        }
        charts.push(members);
    }

    // Each chart's vertices projected (m) and its extent.
    struct Chart {
        class: usize,
        verts: Vec<usize>,
        lo: Vec2,
        hi: Vec2,
        offset: Vec2,
    }
    let mut laid: Vec<Chart> = charts
        .iter()
        .map(|members| {
            let class = class[members[0]];
            let (u, v) = plane_axes(class);
            let mut verts: Vec<usize> = members.iter().flat_map(|&t| tri(t)).collect();
            verts.sort_unstable();
            verts.dedup();
            let (mut lo, mut hi) = (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY));
            for &x in &verts {
                let p = Vec2::new(mesh.positions[x].dot(u), mesh.positions[x].dot(v));
                lo = lo.min(p);
                hi = hi.max(p);
            }
            Chart { class, verts, lo, hi, offset: Vec2::ZERO }
        })
        .collect();

    // Charts placed by their shapes (not their boxes) at the largest
    // density that fits: largest first, each at the first free spot.
    let mut order: Vec<usize> = (0..laid.len()).collect();
    order.sort_by(|&a, &b| charts[b].len().cmp(&charts[a].len()).then(a.cmp(&b)));
    let grid = (size / CELL) as usize;
    let project = |c: &Chart, v: usize| {
        let (u, w) = plane_axes(c.class);
        Vec2::new(mesh.positions[v].dot(u), mesh.positions[v].dot(w))
    };
    let pack = |density: f32, laid: &mut [Chart]| -> bool {
        let mut used = vec![false; grid * grid];
        for &c in &order {
            // The chart's cells: every cell a triangle's box (grown by the
            // gutter) touches, with the chart's corner GUTTER texels in.
            let ext = (laid[c].hi - laid[c].lo) * density + Vec2::splat(2.0 * GUTTER);
            let (w, h) = ((ext.x / CELL as f32).ceil() as usize, (ext.y / CELL as f32).ceil() as usize);
            if w > grid || h > grid {
                return false;
            }
            let mut mask = vec![false; w * h];
            for &t in &charts[c] {
                let q = tri(t).map(|v| (project(&laid[c], v) - laid[c].lo) * density + Vec2::splat(GUTTER));
                let lo = (q[0].min(q[1]).min(q[2]) - Vec2::splat(GUTTER)) / CELL as f32;
                let hi = (q[0].max(q[1]).max(q[2]) + Vec2::splat(GUTTER)) / CELL as f32;
                for y in lo.y.max(0.0) as usize..(hi.y.ceil() as usize).min(h) {
                    for x in lo.x.max(0.0) as usize..(hi.x.ceil() as usize).min(w) {
                        mask[y * w + x] = true;
                    }
                }
            }
            let cells: Vec<(usize, usize)> = (0..w * h).filter(|&i| mask[i]).map(|i| (i % w, i / w)).collect();
            let spot = (0..=grid - h)
                .flat_map(|y| (0..=grid - w).map(move |x| (x, y)))
                .find(|&(x, y)| cells.iter().all(|&(dx, dy)| !used[(y + dy) * grid + x + dx]));
            let Some((x, y)) = spot else { return false };
            for &(dx, dy) in &cells {
                used[(y + dy) * grid + x + dx] = true;
            }
            laid[c].offset = Vec2::new((x * CELL as usize) as f32 + GUTTER, (y * CELL as usize) as f32 + GUTTER);
        }
        true
    };
    // Texels per metre: bisect between one that surely fits and one that does not.
    let side = size as f32;
    let (mut fits, mut fails) = (1.0f32, side * 4.0);
    for _ in 0..12 {
        let mid = 0.5 * (fits + fails);
        if pack(mid, &mut laid) {
            fits = mid;
        } else {
            fails = mid;
        }
    }
    assert!(pack(fits, &mut laid), "the atlas packs at its own density");

    // Split the vertices: one copy per chart that uses it.
    let mut out = DogMesh {
        positions: Vec::new(),
        normals: Vec::new(),
        colors: Vec::new(),
        joints: Vec::new(),
        weights: Vec::new(),
        indices: vec![0; mesh.indices.len()],
        ..Default::default()
    };
    for (id, c) in laid.iter().enumerate() {
        let (u, v) = plane_axes(c.class);
        let mut remap = HashMap::with_capacity(c.verts.len());
        for &x in &c.verts {
            remap.insert(x, out.positions.len() as u32);
            let p = mesh.positions[x];
            let texel = c.offset + (Vec2::new(p.dot(u), p.dot(v)) - c.lo) * fits;
            let n = mesh.normals[x];
            // +U on the surface; glTF's bitangent, (n × t)·w, points up the
            // image (towards −V: a normal map's green is "up").
            let t = (u - n * n.dot(u)).normalize_or(u);
            let w = if n.cross(t).dot(-v) >= 0.0 { 1.0 } else { -1.0 };
            out.positions.push(p);
            out.normals.push(n);
            out.colors.push(mesh.colors[x]);
            out.joints.push(mesh.joints[x]);
            out.weights.push(mesh.weights[x]);
            out.uvs.push(texel / side);
            out.tangents.push(Vec4::new(t.x, t.y, t.z, w));
        }
        for &t in &charts[id] {
            for k in 0..3 {
                out.indices[3 * t + k] = remap[&(mesh.indices[3 * t + k] as usize)];
            }
        }
    }
    *mesh = out;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_projection_plane_faces_its_axis() {
        for class in 0..6 {
            let (u, v) = plane_axes(class);
            let n = u.cross(v);
            let mut axis = Vec3::ZERO;
            axis[class / 2] = if class.is_multiple_of(2) { 1.0 } else { -1.0 };
            assert_eq!(axis_of(axis), class);
            assert!(n.dot(axis) > 0.99, "class {class}: u × v = {n}");
        }
    }
}
