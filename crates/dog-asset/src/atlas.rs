//! Texture coordinates for the generated mesh: one cylindrical chart per
//! body part, packed into one square atlas.
//!
//! Each triangle belongs to the body part of its heaviest joint (a leg,
//! the tail, the neck and head, the spine, the hips: [`parts`]); each
//! part is unrolled around its long axis (the principal axis of its
//! vertices): U the angle around it times the part's mean radius, V the
//! distance along it. So seams are few (a ring where parts meet, one line
//! along each part, on its underside or behind), which keeps the split
//! vertices few: the renderer's simplified levels of detail keep every
//! seam, and on a software rasteriser a crowd's cost is its vertices.
//! Charts are packed by their shapes with a gutter, at one texel density
//! for the whole dog. The coat is baked from 3-D positions
//! ([`crate::coat`]), so both sides of a seam show the same colour.

use std::collections::HashMap;

use glam::{Mat3, Vec2, Vec3, Vec4};

use crate::mesh::DogMesh;

/// Texels left empty around every chart (filled from the chart when
/// baking, so bilinear filtering and mipmaps never read a neighbour).
const GUTTER: f32 = 8.0;
/// The packer's cell (texels): charts are placed on this grid.
const CELL: u32 = 2;
/// A triangle faces its part's axis (a cap, an ear's face) below this
/// cosine between its normal and the radial direction, and is charted by
/// a plane instead.
const FACING_AXIS: f32 = 0.4;
/// The spacing at which cylinder charts are checked for folds (m).
const FOLD_SAMPLE_M: f32 = 0.0015;

/// The body part of every joint, for charts: the first joint of its
/// unbranched chain (a leg, the tail, the neck and head, the spine), so a
/// chart holds one limb-like part.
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

/// A part's cylinder: centre, long axis, the zero-angle direction (away
/// from the seam) and its mean radius.
struct Cylinder {
    centre: Vec3,
    axis: Vec3,
    e1: Vec3,
    e2: Vec3,
    radius: f32,
}

impl Cylinder {
    fn fit(points: &[Vec3]) -> Cylinder {
        let n = points.len().max(1) as f32;
        let centre = points.iter().copied().sum::<Vec3>() / n;
        let mut cov = Mat3::ZERO;
        for p in points {
            let d = *p - centre;
            cov += Mat3::from_cols(d * d.x, d * d.y, d * d.z);
        }
        // The principal axis by power iteration (the covariance is small
        // and symmetric; 64 steps settle it to far below a degree).
        let mut axis = Vec3::new(0.3, 0.5, 0.8).normalize();
        for _ in 0..64 {
            axis = (cov * axis).normalize_or(axis);
        }
        // The seam goes underneath (a leg's: behind it).
        let down = if (Vec3::NEG_Y - axis * axis.dot(Vec3::NEG_Y)).length() > 0.5 { Vec3::NEG_Y } else { Vec3::NEG_Z };
        let e1 = -(down - axis * axis.dot(down)).normalize();
        let e2 = axis.cross(e1);
        let radius = points.iter().map(|p| (*p - centre - axis * axis.dot(*p - centre)).length()).sum::<f32>() / n;
        Cylinder { centre, axis, e1, e2, radius: radius.max(1e-3) }
    }

    /// The unit direction from the axis to `p`.
    fn radial(&self, p: Vec3) -> Vec3 {
        let d = p - self.centre;
        (d - self.axis * self.axis.dot(d)).normalize_or(self.e1)
    }

    fn radial_distance(&self, p: Vec3) -> f32 {
        let d = p - self.centre;
        (d - self.axis * self.axis.dot(d)).length()
    }

    /// A triangle's corners: vertex, whether it is the copy once round the
    /// seam, chart coordinates (angle · radius, −along the axis). A
    /// triangle across the seam takes its negative angles once round.
    fn corners(&self, positions: &[Vec3], vs: [usize; 3]) -> [Corner; 3] {
        let angles = vs.map(|v| self.angle(positions[v]));
        let spread = angles.iter().copied().fold(f32::NEG_INFINITY, f32::max)
            - angles.iter().copied().fold(f32::INFINITY, f32::min);
        std::array::from_fn(|k| {
            let wrapped = spread > std::f32::consts::PI && angles[k] < 0.0;
            let a = angles[k] + if wrapped { std::f32::consts::TAU } else { 0.0 };
            let d = positions[vs[k]] - self.centre;
            (vs[k], wrapped, Vec2::new(a * self.radius, -d.dot(self.axis)))
        })
    }

    /// The angle around the axis, in (−π, π] (±π on the seam).
    fn angle(&self, p: Vec3) -> f32 {
        let d = p - self.centre;
        d.dot(self.e2).atan2(d.dot(self.e1))
    }
}

/// Splits `mesh` along chart seams and gives it `uvs` (in [0, 1], V down
/// as glTF has it) and `tangents` (xyz along +U on the surface, w the
/// bitangent sign), for a square atlas of `size` texels. `part` is
/// [`parts`] of the skeleton the mesh is weighted to.
pub(crate) fn unwrap(mesh: &mut DogMesh, part: &[usize], size: u32) {
    let tris = mesh.indices.len() / 3;
    let tri =
        |t: usize| [mesh.indices[3 * t] as usize, mesh.indices[3 * t + 1] as usize, mesh.indices[3 * t + 2] as usize];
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
    let mut part_ids: Vec<usize> = tri_part.clone();
    part_ids.sort_unstable();
    part_ids.dedup();
    let normal_of = |t: usize| tri(t).iter().map(|&v| mesh.normals[v]).sum::<Vec3>().normalize_or(Vec3::Y);
    let centroid = |t: usize| tri(t).iter().map(|&v| mesh.positions[v]).sum::<Vec3>() / 3.0;

    let mut laid: Vec<Chart> = Vec::new();
    // Triangles no cylinder maps one to one (facing along its axis, or
    // hidden behind an outer layer at the same angle and height), for
    // planar charts.
    let mut planar: Vec<usize> = Vec::new();
    for &part_id in &part_ids {
        let members: Vec<usize> = (0..tris).filter(|&t| tri_part[t] == part_id).collect();
        let mut points: Vec<Vec3> = members.iter().flat_map(|&t| tri(t)).map(|v| mesh.positions[v]).collect();
        points.sort_unstable_by(|a, b| a.to_array().partial_cmp(&b.to_array()).expect("finite positions"));
        points.dedup();
        let cyl = Cylinder::fit(&points);
        let (round, flat): (Vec<usize>, Vec<usize>) =
            members.iter().partition(|&&t| normal_of(t).dot(cyl.radial(centroid(t))) >= FACING_AXIS);
        planar.extend(flat);
        let hidden = {
            let corners: Vec<ChartTriangle> =
                round.iter().map(|&t| (t, cyl.corners(&mesh.positions, tri(t)))).collect();
            hidden_triangles(&corners, |t| cyl.radial_distance(centroid(t)))
        };
        planar.extend(hidden.iter().copied());
        let mapping = Mapping::Cylinder(cyl);
        let corners = round
            .iter()
            .filter(|t| hidden.binary_search(t).is_err())
            .map(|&t| (t, mapping.corners(&mesh.positions, tri(t))))
            .collect();
        laid.push(Chart::new(mapping, corners));
    }

    // Planar charts: connected patches of one axis and part, projected along it.
    let class: HashMap<usize, (usize, usize)> =
        planar.iter().map(|&t| (t, (axis_of(normal_of(t)), tri_part[t]))).collect();
    let mut by_edge: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
    for &t in &planar {
        let [a, b, c] = tri(t);
        for (x, y) in [(a, b), (b, c), (c, a)] {
            by_edge.entry((x.min(y), x.max(y))).or_default().push(t);
        }
    }
    planar.sort_unstable();
    let mut seen = std::collections::HashSet::new();
    for &seed in &planar {
        if !seen.insert(seed) {
            continue;
        }
        let mut members = vec![seed];
        let mut i = 0;
        while i < members.len() {
            let [a, b, c] = tri(members[i]);
            i += 1;
            for (x, y) in [(a, b), (b, c), (c, a)] {
                for &o in &by_edge[&(x.min(y), x.max(y))] {
                    if class[&o] == class[&seed] && seen.insert(o) {
                        members.push(o);
                    }
                }
            }
        }
        let (u, v) = plane_axes(class[&seed].0);
        let mapping = Mapping::Plane { u, v };
        let corners = members.iter().map(|&t| (t, mapping.corners(&mesh.positions, tri(t)))).collect();
        laid.push(Chart::new(mapping, corners));
    }

    // Charts placed by their shapes (not their boxes) at the largest
    // density that fits: largest first, each at the first free spot.
    let mut order: Vec<usize> = (0..laid.len()).collect();
    order.sort_by(|&a, &b| laid[b].corners.len().cmp(&laid[a].corners.len()).then(a.cmp(&b)));
    let grid = (size / CELL) as usize;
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
            for (_, corners) in &laid[c].corners {
                let q = corners.map(|(_, _, p)| (p - laid[c].lo) * density + Vec2::splat(GUTTER));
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

    // Split the vertices: one copy per chart (and side of its seam) that uses it.
    let mut out = DogMesh { indices: vec![0; mesh.indices.len()], ..Default::default() };
    for c in &laid {
        let mut remap: HashMap<(usize, bool), u32> = HashMap::new();
        for (t, corners) in &c.corners {
            for (k, &(x, wrapped, q)) in corners.iter().enumerate() {
                let index = *remap.entry((x, wrapped)).or_insert_with(|| {
                    let (p, n) = (mesh.positions[x], mesh.normals[x]);
                    // glTF's bitangent, (n × t)·w, points up the image (−V).
                    let (along_u, up) = c.mapping.directions(p);
                    let t = (along_u - n * n.dot(along_u)).normalize_or(along_u);
                    let w = if n.cross(t).dot(up) >= 0.0 { 1.0 } else { -1.0 };
                    out.positions.push(p);
                    out.normals.push(n);
                    out.colors.push(mesh.colors[x]);
                    out.joints.push(mesh.joints[x]);
                    out.weights.push(mesh.weights[x]);
                    out.uvs.push((c.offset + (q - c.lo) * fits) / side);
                    out.tangents.push(Vec4::new(t.x, t.y, t.z, w));
                    (out.positions.len() - 1) as u32
                });
                out.indices[3 * t + k] = index;
            }
        }
    }
    *mesh = out;
}

/// A triangle of a chart: its index and its corners ([`Corner`]).
type ChartTriangle = (usize, [Corner; 3]);
/// A corner: the vertex, whether it is the copy once round a cylinder's
/// seam, and its chart coordinates (m).
type Corner = (usize, bool, Vec2);

/// How a chart maps the surface to the plane (m).
enum Mapping {
    /// Unrolled round a part's axis: (angle · radius, −along the axis).
    Cylinder(Cylinder),
    /// Projected along an axis: (p · u, p · v).
    Plane { u: Vec3, v: Vec3 },
}

impl Mapping {
    fn corners(&self, positions: &[Vec3], vs: [usize; 3]) -> [Corner; 3] {
        match self {
            Mapping::Cylinder(c) => c.corners(positions, vs),
            Mapping::Plane { u, v } => {
                std::array::from_fn(|k| (vs[k], false, Vec2::new(positions[vs[k]].dot(*u), positions[vs[k]].dot(*v))))
            }
        }
    }

    /// At `p`: the direction +U runs on the surface, and "up the image" (−V).
    fn directions(&self, p: Vec3) -> (Vec3, Vec3) {
        match self {
            Mapping::Cylinder(c) => (c.axis.cross(c.radial(p)), c.axis),
            Mapping::Plane { u, v } => (*u, -*v),
        }
    }
}

/// A chart: its triangles' corners (see [`Cylinder::corners`]), their
/// extent and where the packer put it (texels).
struct Chart {
    mapping: Mapping,
    corners: Vec<ChartTriangle>,
    lo: Vec2,
    hi: Vec2,
    offset: Vec2,
}

impl Chart {
    fn new(mapping: Mapping, corners: Vec<ChartTriangle>) -> Chart {
        let (mut lo, mut hi) = (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY));
        for (_, c) in &corners {
            for (_, _, q) in c {
                lo = lo.min(*q);
                hi = hi.max(*q);
            }
        }
        Chart { mapping, corners, lo, hi, offset: Vec2::ZERO }
    }
}

/// The triangles of a chart that lie over another's spot (sampled every
/// [`FOLD_SAMPLE_M`]) and are not the outermost there (`radius`), sorted.
fn hidden_triangles(corners: &[ChartTriangle], radius: impl Fn(usize) -> f32) -> Vec<usize> {
    let mut owner: HashMap<(i32, i32), usize> = HashMap::new();
    let mut hidden = Vec::new();
    for (t, c) in corners {
        let q = c.map(|(_, _, p)| p / FOLD_SAMPLE_M);
        let area = (q[1] - q[0]).perp_dot(q[2] - q[0]);
        if area.abs() < 1e-9 {
            continue;
        }
        let (lo, hi) = (q[0].min(q[1]).min(q[2]).floor(), q[0].max(q[1]).max(q[2]).ceil());
        for y in lo.y as i32..hi.y as i32 {
            for x in lo.x as i32..hi.x as i32 {
                let s = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                let w0 = (q[1] - s).perp_dot(q[2] - s) / area;
                let w1 = (q[2] - s).perp_dot(q[0] - s) / area;
                if w0 <= 1e-3 || w1 <= 1e-3 || 1.0 - w0 - w1 <= 1e-3 {
                    continue;
                }
                match owner.get(&(x, y)).copied() {
                    None => {
                        owner.insert((x, y), *t);
                    }
                    Some(o) if o != *t => {
                        let inner = if radius(o) >= radius(*t) { *t } else { o };
                        hidden.push(inner);
                        if inner == o {
                            owner.insert((x, y), *t);
                        }
                    }
                    Some(_) => {}
                }
            }
        }
    }
    hidden.sort_unstable();
    hidden.dedup();
    hidden
}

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

/// A planar chart's two world directions (u, v) for a projection axis,
/// with u × v the axis (outwards).
fn plane_axes(class: usize) -> (Vec3, Vec3) {
    let s = if class.is_multiple_of(2) { 1.0 } else { -1.0 };
    match class / 2 {
        0 => (Vec3::new(0.0, 0.0, s), Vec3::NEG_Y),
        1 => (Vec3::new(s, 0.0, 0.0), Vec3::NEG_Z),
        _ => (Vec3::new(-s, 0.0, 0.0), Vec3::NEG_Y),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_projection_plane_faces_its_axis() {
        for class in 0..6 {
            let (u, v) = plane_axes(class);
            let mut axis = Vec3::ZERO;
            axis[class / 2] = if class % 2 == 0 { 1.0 } else { -1.0 };
            assert_eq!(axis_of(axis), class);
            assert!(u.cross(v).dot(axis) > 0.99, "class {class}");
        }
    }

    #[test]
    fn a_cylinder_fits_along_a_rod_and_unrolls_it_without_overlap() {
        // A rod along +X, radius 0.1: points round it at several stations.
        let points: Vec<Vec3> = (0..20)
            .flat_map(|i| (0..16).map(move |k| (i, k)))
            .map(|(i, k)| {
                let a = k as f32 / 16.0 * std::f32::consts::TAU;
                Vec3::new(i as f32 * 0.05, 0.1 * a.cos(), 0.1 * a.sin())
            })
            .collect();
        let c = Cylinder::fit(&points);
        assert!(c.axis.x.abs() > 0.999, "axis {}", c.axis);
        assert!((c.radius - 0.1).abs() < 1e-3, "radius {}", c.radius);
        // The seam is underneath: straight down is ±π, straight up 0.
        assert!((c.angle(c.centre + Vec3::NEG_Y * 0.1).abs() - std::f32::consts::PI).abs() < 1e-3);
        assert!(c.angle(c.centre + Vec3::Y * 0.1).abs() < 1e-3);
    }
}
