//! The project's own dog: a skinned glTF 2.0 model generated from a plain
//! skeleton description (names, parents, bind-pose joint transforms).
//!
//! The body is a signed-distance field of smoothly blended shapes (chest,
//! belly, rump, neck, skull, muzzle, nose, ears, tapering legs, paws, tail)
//! polygonised with surface nets; vertices are projected onto the surface
//! and get SDF-gradient normals, so the mesh is smooth. Colours come from
//! the shape regions (coat, lighter belly/muzzle/socks, dark nose and pads),
//! skin weights from distances to the bones of the nearby shapes (≤ 4).
//! Everything is deterministic: the same skeleton gives the same bytes.

use glam::{Mat3, Mat4, Quat, Vec3, Vec4};

/// A skeleton in its bind posture: what the dog is sculpted around.
#[derive(Clone, Debug, PartialEq)]
pub struct SkeletonDesc {
    pub names: Vec<String>,
    /// Parents come before children.
    pub parents: Vec<Option<usize>>,
    /// World transform of each joint in the bind posture (metres, y up).
    pub bind_world: Vec<Mat4>,
}

impl SkeletonDesc {
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    pub fn position(&self, joint: usize) -> Vec3 {
        self.bind_world[joint].w_axis.truncate()
    }
}

/// The 27 MANN joints in the network's order, with parents.
pub const MANN_JOINTS: [(&str, Option<usize>); 27] = [
    ("Hips", None),
    ("Spine", Some(0)),
    ("Spine1", Some(1)),
    ("Neck", Some(2)),
    ("Head", Some(3)),
    ("HeadSite", Some(4)),
    ("LeftShoulder", Some(2)),
    ("LeftArm", Some(6)),
    ("LeftForeArm", Some(7)),
    ("LeftHand", Some(8)),
    ("LeftHandSite", Some(9)),
    ("RightShoulder", Some(2)),
    ("RightArm", Some(11)),
    ("RightForeArm", Some(12)),
    ("RightHand", Some(13)),
    ("RightHandSite", Some(14)),
    ("LeftUpLeg", Some(0)),
    ("LeftLeg", Some(16)),
    ("LeftFoot", Some(17)),
    ("LeftFootSite", Some(18)),
    ("RightUpLeg", Some(0)),
    ("RightLeg", Some(20)),
    ("RightFoot", Some(21)),
    ("RightFootSite", Some(22)),
    ("Tail", Some(0)),
    ("Tail1", Some(24)),
    ("Tail1Site", Some(25)),
];

/// Bone lengths (m) of the MANN dog: the lengths of the OFFSETs in
/// `mocap/mann-dog/*.bvh` / 100 (checked against the file by a test).
pub const MANN_BONE_LENGTHS_M: [f32; 27] = [
    0.0, 0.0, 0.19, 0.225080, 0.140000, 0.17, 0.117203, 0.08, 0.152, 0.178, 0.072, 0.117203, 0.080014, 0.152, 0.178,
    0.072, 0.108364, 0.16, 0.18, 0.108, 0.108364, 0.16, 0.18, 0.108, 0.068749, 0.12, 0.12,
];

/// Bind posture of the left side and the midline, metres, right-handed,
/// y up, facing +z, the dog's left at +x. Directions of the bones come from
/// the real dog's averaged idle pose (`poses/reference-poses.json`, mirrored
/// and left/right symmetrised), lengths from [`MANN_BONE_LENGTHS_M`]; the
/// neck is raised 25° and the tail lifted for a more alert silhouette.
const MANN_STANDING_LEFT: [(&str, [f32; 3]); 18] = [
    ("Hips", [0.0, 0.4626, 0.0]),
    ("Spine", [0.0, 0.4626, 0.0]),
    ("Spine1", [0.0, 0.4337, 0.1878]),
    ("Neck", [0.0, 0.4418, 0.4127]),
    ("Head", [0.0, 0.5408, 0.5117]),
    ("HeadSite", [0.0, 0.5113, 0.6791]),
    ("LeftShoulder", [0.043, 0.4091, 0.3877]),
    ("LeftArm", [0.0889, 0.3642, 0.4354]),
    ("LeftForeArm", [0.1059, 0.2557, 0.3304]),
    ("LeftHand", [0.0718, 0.0835, 0.3596]),
    ("LeftHandSite", [0.0604, 0.0200, 0.3916]),
    ("LeftUpLeg", [0.0478, 0.3865, -0.0606]),
    ("LeftLeg", [0.0628, 0.2513, 0.0237]),
    ("LeftFoot", [0.0414, 0.1263, -0.1041]),
    ("LeftFootSite", [0.0350, 0.0191, -0.1152]),
    ("Tail", [0.0, 0.4559, -0.0684]),
    ("Tail1", [0.0, 0.3711, -0.1533]),
    ("Tail1Site", [0.0, 0.3011, -0.2508]),
];

/// The MANN skeleton in the standing bind posture used for `assets/dog.glb`.
///
/// Joint frames follow the right-handed MANN convention (the BVH mirrored in
/// X, bones along local +X except Foot→FootSite along −Y): the hips frame has
/// +X backwards, +Y up, +Z to the left; Spine is the hips frame turned 180°
/// about Z (as in the capture); every other joint takes its parent's frame
/// turned by the smallest rotation that aims its bone at its child.
pub fn mann_standing_skeleton() -> SkeletonDesc {
    let names: Vec<String> = MANN_JOINTS.iter().map(|(n, _)| n.to_string()).collect();
    let parents: Vec<Option<usize>> = MANN_JOINTS.iter().map(|(_, p)| *p).collect();
    let position = |name: &str| -> Vec3 {
        let (mirror, key) = match name.strip_prefix("Right") {
            Some(rest) => (true, format!("Left{rest}")),
            None => (false, name.to_string()),
        };
        let p =
            MANN_STANDING_LEFT.iter().find(|(n, _)| *n == key).map(|(_, p)| Vec3::from_array(*p)).unwrap_or(Vec3::ZERO);
        if mirror { Vec3::new(-p.x, p.y, p.z) } else { p }
    };
    let positions: Vec<Vec3> = names.iter().map(|n| position(n)).collect();
    let mut rotations = vec![Quat::IDENTITY; names.len()];
    for j in 0..names.len() {
        let name = names[j].as_str();
        rotations[j] = match (name, parents[j]) {
            ("Hips", _) => Quat::from_mat3(&Mat3::from_cols(-Vec3::Z, Vec3::Y, Vec3::X)),
            ("Spine", Some(p)) => rotations[p] * Quat::from_rotation_z(std::f32::consts::PI),
            (_, Some(p)) => {
                let child = (0..names.len()).find(|&c| parents[c] == Some(j));
                match child {
                    // End sites carry their parent's rotation.
                    None => rotations[p],
                    Some(c) => {
                        let axis = if names[c].ends_with("FootSite") { -Vec3::Y } else { Vec3::X };
                        let from = rotations[p] * axis;
                        let to = (positions[c] - positions[j]).normalize();
                        (Quat::from_rotation_arc(from, to) * rotations[p]).normalize()
                    }
                }
            }
            (_, None) => Quat::IDENTITY,
        };
    }
    let bind_world = positions.iter().zip(&rotations).map(|(p, r)| Mat4::from_rotation_translation(*r, *p)).collect();
    SkeletonDesc { names, parents, bind_world }
}

// ---------------------------------------------------------------- shapes

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Region {
    Coat,
    Saddle,
    Light,
    Dark,
    Paw,
}

#[derive(Clone, Copy, Debug)]
enum Sdf {
    /// Round cone from `a` (radius `ra`) to `b` (radius `rb`); `flatten`
    /// squeezes it along a unit axis (ears).
    Cone {
        a: Vec3,
        b: Vec3,
        ra: f32,
        rb: f32,
        flatten: Option<(Vec3, f32)>,
    },
    Ellipsoid {
        c: Vec3,
        r: Vec3,
    },
}

impl Sdf {
    fn eval(&self, p: Vec3) -> f32 {
        match *self {
            Sdf::Cone { a, b, ra, rb, flatten } => match flatten {
                None => round_cone(p, a, b, ra, rb),
                Some((axis, s)) => {
                    // Stretch space along `axis` around the cone's base; the
                    // result is divided by `s` to stay a distance bound.
                    let q = p - a;
                    let q = q + axis * (q.dot(axis) * (s - 1.0));
                    round_cone(a + q, a, b, ra, rb) / s
                }
            },
            Sdf::Ellipsoid { c, r } => {
                let q = p - c;
                let k0 = (q / r).length();
                let k1 = (q / (r * r)).length();
                if k1 < 1e-9 { -r.min_element() } else { k0 * (k0 - 1.0) / k1 }
            }
        }
    }
}

/// Exact SDF of a round cone (Quílez).
fn round_cone(p: Vec3, a: Vec3, b: Vec3, r1: f32, r2: f32) -> f32 {
    let ba = b - a;
    let l2 = ba.dot(ba);
    let rr = r1 - r2;
    let a2 = l2 - rr * rr;
    let il2 = 1.0 / l2;
    let pa = p - a;
    let y = pa.dot(ba);
    let z = y - l2;
    let x2 = (pa * l2 - ba * y).length_squared();
    let y2 = y * y * l2;
    let z2 = z * z * l2;
    let k = rr.signum() * rr * rr * x2;
    if z.signum() * a2 * z2 > k {
        return (x2 + z2).sqrt() * il2 - r2;
    }
    if y.signum() * a2 * y2 < k {
        return (x2 + y2).sqrt() * il2 - r1;
    }
    ((x2 * a2 * il2).sqrt() + y * rr) * il2 - r1
}

/// Polynomial smooth minimum with blend radius `k`.
fn smin(a: f32, b: f32, k: f32) -> f32 {
    if k <= 0.0 {
        return a.min(b);
    }
    let h = (k - (a - b).abs()).max(0.0) / k;
    a.min(b) - h * h * k * 0.25
}

struct Shape {
    sdf: Sdf,
    /// Blend radius with everything before it (m).
    blend: f32,
    region: Region,
    /// Joints whose bones may weight this shape's vertices.
    bones: Vec<usize>,
}

struct Body {
    shapes: Vec<Shape>,
    /// Bone segment of each joint (joint → its child), for skin weights.
    segments: Vec<Option<(Vec3, Vec3)>>,
}

impl Body {
    fn distance(&self, p: Vec3) -> f32 {
        let mut d = f32::INFINITY;
        for s in &self.shapes {
            d = smin(d, s.sdf.eval(p), s.blend);
        }
        d
    }

    fn gradient(&self, p: Vec3, eps: f32) -> Vec3 {
        let dx = Vec3::X * eps;
        let dy = Vec3::Y * eps;
        let dz = Vec3::Z * eps;
        Vec3::new(
            self.distance(p + dx) - self.distance(p - dx),
            self.distance(p + dy) - self.distance(p - dy),
            self.distance(p + dz) - self.distance(p - dz),
        ) / (2.0 * eps)
    }
}

/// Sculpts the dog around a MANN-named skeleton. Missing joints are an error
/// naming the joint.
fn sculpt(skel: &SkeletonDesc) -> Result<Body, String> {
    let idx = |n: &str| skel.index_of(n).ok_or_else(|| format!("the skeleton has no joint '{n}'"));
    let pos = |n: &str| idx(n).map(|i| skel.position(i));
    let hips = pos("Hips")?;
    let spine1 = pos("Spine1")?;
    let neck = pos("Neck")?;
    let head = pos("Head")?;
    let nose = pos("HeadSite")?;
    let (ih, is, is1, ine, ihd) = (idx("Hips")?, idx("Spine")?, idx("Spine1")?, idx("Neck")?, idx("Head")?);
    let fwd_head = (nose - head).normalize();
    let mut shapes: Vec<Shape> = Vec::new();
    let mut add =
        |sdf: Sdf, blend: f32, region: Region, bones: Vec<usize>| shapes.push(Shape { sdf, blend, region, bones });

    // Torso: deep chest, tucked belly, rounded rump; the back line sits
    // about 5 cm above the spine joints.
    let chest_c = spine1.lerp(neck, 0.45) + Vec3::new(0.0, -0.05, 0.0);
    add(Sdf::Ellipsoid { c: chest_c, r: Vec3::new(0.085, 0.13, 0.15) }, 0.0, Region::Coat, vec![is1, is]);
    add(
        Sdf::Cone {
            a: spine1 + Vec3::new(0.0, -0.005, 0.0),
            b: hips + Vec3::new(0.0, -0.02, 0.0),
            ra: 0.092,
            rb: 0.074,
            flatten: None,
        },
        0.08,
        Region::Coat,
        vec![is, is1, ih],
    );
    add(
        Sdf::Ellipsoid { c: hips + Vec3::new(0.0, -0.035, -0.035), r: Vec3::new(0.078, 0.082, 0.095) },
        0.06,
        Region::Coat,
        vec![ih, is],
    );
    // Withers: a low ridge over the shoulder blades.
    add(
        Sdf::Cone {
            a: spine1 + Vec3::new(0.0, 0.02, 0.05),
            b: neck + Vec3::new(0.0, 0.03, -0.03),
            ra: 0.06,
            rb: 0.065,
            flatten: None,
        },
        0.06,
        Region::Coat,
        vec![is1],
    );

    // Neck and head.
    add(
        Sdf::Cone {
            a: neck + Vec3::new(0.0, 0.0, -0.03),
            b: head + Vec3::new(0.0, -0.015, 0.01),
            ra: 0.072,
            rb: 0.05,
            flatten: None,
        },
        0.05,
        Region::Coat,
        vec![ine, is1, ihd],
    );
    let skull_c = head + fwd_head * 0.035 + Vec3::new(0.0, 0.005, 0.0);
    add(Sdf::Ellipsoid { c: skull_c, r: Vec3::new(0.056, 0.054, 0.066) }, 0.03, Region::Coat, vec![ihd]);
    let muzzle_a = head + fwd_head * 0.075 + Vec3::new(0.0, -0.012, 0.0);
    let muzzle_b = nose - fwd_head * 0.018 + Vec3::new(0.0, -0.004, 0.0);
    add(Sdf::Cone { a: muzzle_a, b: muzzle_b, ra: 0.038, rb: 0.024, flatten: None }, 0.03, Region::Light, vec![ihd]);
    // Lower jaw, so the muzzle is deeper than wide near the skull.
    add(
        Sdf::Cone {
            a: muzzle_a + Vec3::new(0.0, -0.018, -0.01),
            b: muzzle_b + Vec3::new(0.0, -0.016, -0.012),
            ra: 0.026,
            rb: 0.014,
            flatten: None,
        },
        0.02,
        Region::Light,
        vec![ihd],
    );
    add(
        Sdf::Ellipsoid { c: nose + fwd_head * 0.004 + Vec3::new(0.0, 0.008, 0.0), r: Vec3::new(0.019, 0.015, 0.014) },
        0.006,
        Region::Dark,
        vec![ihd],
    );
    // Eyes: small dark bumps either side of the brow.
    for side in [1.0f32, -1.0] {
        let eye = skull_c + fwd_head * 0.05 + Vec3::new(side * 0.03, 0.02, 0.0);
        add(Sdf::Ellipsoid { c: eye, r: Vec3::splat(0.0105) }, 0.004, Region::Dark, vec![ihd]);
    }
    // Ears: flattened cones standing up and slightly out, facing forward.
    for side in [1.0f32, -1.0] {
        let base = skull_c + Vec3::new(side * 0.032, 0.035, -0.01);
        let tip = base + Vec3::new(side * 0.028, 0.072, -0.014);
        let facing = Vec3::new(0.0, 0.15, 1.0).normalize();
        add(
            Sdf::Cone { a: base, b: tip, ra: 0.029, rb: 0.008, flatten: Some((facing, 2.4)) },
            0.012,
            Region::Saddle,
            vec![ihd],
        );
    }

    // Legs taper to paws; each limb bone is a round cone.
    for side in ["Left", "Right"] {
        let j = |n: &str| idx(&format!("{side}{n}"));
        let p = |n: &str| pos(&format!("{side}{n}"));
        let (sh, arm, fore, hand, hand_site) = (p("Shoulder")?, p("Arm")?, p("ForeArm")?, p("Hand")?, p("HandSite")?);
        let (jsh, jarm, jfore, jhand) = (j("Shoulder")?, j("Arm")?, j("ForeArm")?, j("Hand")?);
        // The capture's elbows stand out; the flesh sits a little inside them.
        let inward = Vec3::new(0.85, 1.0, 1.0);
        add(
            Sdf::Cone { a: sh + Vec3::new(0.0, 0.04, -0.02), b: arm * inward, ra: 0.046, rb: 0.04, flatten: None },
            0.05,
            Region::Coat,
            vec![jsh, is1],
        );
        add(
            Sdf::Cone { a: arm * inward, b: fore * inward, ra: 0.04, rb: 0.027, flatten: None },
            0.035,
            Region::Coat,
            vec![jarm, jsh],
        );
        add(
            Sdf::Cone { a: fore * inward, b: hand, ra: 0.025, rb: 0.018, flatten: None },
            0.015,
            Region::Coat,
            vec![jfore, jarm],
        );
        add(
            Sdf::Cone { a: hand, b: hand_site, ra: 0.019, rb: 0.02, flatten: None },
            0.012,
            Region::Light,
            vec![jhand, jfore],
        );
        let fwd = Vec3::new(hand_site.x - hand.x, 0.0, (hand_site.z - hand.z).abs() + 0.02).normalize() * 0.012;
        add(
            Sdf::Ellipsoid { c: Vec3::new(hand_site.x, 0.021, hand_site.z) + fwd, r: Vec3::new(0.025, 0.021, 0.033) },
            0.012,
            Region::Paw,
            vec![jhand],
        );

        let (up, leg, foot, foot_site) = (p("UpLeg")?, p("Leg")?, p("Foot")?, p("FootSite")?);
        let (jup, jleg, jfoot) = (j("UpLeg")?, j("Leg")?, j("Foot")?);
        // Thigh: a broad muscle from the hip towards the stifle.
        add(
            Sdf::Cone { a: up + Vec3::new(0.0, 0.01, -0.01), b: leg, ra: 0.064, rb: 0.036, flatten: None },
            0.05,
            Region::Coat,
            vec![jup, ih],
        );
        add(Sdf::Cone { a: leg, b: foot, ra: 0.034, rb: 0.019, flatten: None }, 0.02, Region::Coat, vec![jleg, jup]);
        add(
            Sdf::Cone { a: foot, b: foot_site, ra: 0.019, rb: 0.02, flatten: None },
            0.012,
            Region::Light,
            vec![jfoot, jleg],
        );
        add(
            Sdf::Ellipsoid { c: Vec3::new(foot_site.x, 0.021, foot_site.z + 0.018), r: Vec3::new(0.025, 0.021, 0.033) },
            0.012,
            Region::Paw,
            vec![jfoot],
        );
    }

    // Tail: two tapering segments, lighter tip.
    let (tail, tail1, tail_site) = (pos("Tail")?, pos("Tail1")?, pos("Tail1Site")?);
    let (it, it1) = (idx("Tail")?, idx("Tail1")?);
    add(
        Sdf::Cone { a: tail + Vec3::new(0.0, 0.0, 0.02), b: tail1, ra: 0.033, rb: 0.024, flatten: None },
        0.035,
        Region::Saddle,
        vec![it, ih],
    );
    add(Sdf::Cone { a: tail1, b: tail_site, ra: 0.022, rb: 0.01, flatten: None }, 0.012, Region::Saddle, vec![it1, it]);

    // Bone segments for skin weights: each joint to its first child; the
    // hips bone reaches back over the rump.
    let mut segments = vec![None; skel.names.len()];
    for (j, segment) in segments.iter_mut().enumerate() {
        let child = (0..skel.names.len()).find(|&c| skel.parents[c] == Some(j));
        if let Some(c) = child {
            let (a, b) = (skel.position(j), skel.position(c));
            if (b - a).length() > 1e-4 {
                *segment = Some((a, b));
            }
        }
    }
    segments[ih] = Some((hips + Vec3::new(0.0, -0.02, -0.09), hips));
    Ok(Body { shapes, segments })
}

// ---------------------------------------------------------------- mesh

/// The generated mesh (bind posture, world space).
#[derive(Clone, Debug, Default)]
pub struct DogMesh {
    pub positions: Vec<Vec3>,
    pub normals: Vec<Vec3>,
    /// Linear RGBA.
    pub colors: Vec<Vec4>,
    pub joints: Vec<[u16; 4]>,
    pub weights: Vec<[f32; 4]>,
    pub indices: Vec<u32>,
}

/// Grid cell size of the polygonisation (m): about 15 k triangles.
pub const CELL_M: f32 = 0.0125;

/// Polygonises the dog with surface nets and computes colours and weights.
pub fn build_mesh(skel: &SkeletonDesc) -> Result<DogMesh, String> {
    let body = sculpt(skel)?;
    let (lo, hi) = bounds(&body);
    let h = CELL_M;
    let n = ((hi - lo) / h).ceil().as_uvec3() + 1;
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
    Ok(DogMesh { positions, normals, colors, joints, weights, indices })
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

    // Colour: regions blended by how close each shape is, then belly/chest
    // lightening and a darker back.
    let coat = Vec3::new(0.30, 0.14, 0.05);
    let saddle = Vec3::new(0.055, 0.03, 0.014);
    let light = Vec3::new(0.78, 0.60, 0.40);
    let dark = Vec3::new(0.018, 0.015, 0.014);
    let mut color = Vec3::ZERO;
    let mut total = 0.0;
    for (s, &d) in body.shapes.iter().zip(&dists) {
        // Nose, eyes and pads are small: let them win their surface.
        let sharp = if s.region == Region::Dark { 0.0015 } else { 0.004 };
        let w = (-(d - dmin) / sharp).exp();
        if w < 1e-4 {
            continue;
        }
        let c = match s.region {
            Region::Coat => coat,
            Region::Saddle => saddle,
            Region::Light => light,
            Region::Dark => dark,
            // Light socks with dark pads underneath.
            Region::Paw => {
                if p.y < 0.012 && n.y < -0.3 {
                    dark
                } else {
                    light
                }
            }
        };
        color += c * w;
        total += w;
    }
    color /= total.max(1e-6);
    let torso = p.y > 0.25;
    if torso {
        // Underside and chest front lighter; a dark saddle along the back.
        let under = ((-n.y - 0.2) / 0.5).clamp(0.0, 1.0);
        let front = ((n.z - 0.4) / 0.4).clamp(0.0, 1.0) * ((0.45 - p.y) / 0.1).clamp(0.0, 1.0);
        color = color.lerp(light, under.max(front) * 0.85);
        let back = ((n.y - 0.35) / 0.35).clamp(0.0, 1.0)
            * (p.z / 0.08).clamp(0.0, 1.0)
            * ((0.42 - p.z) / 0.08).clamp(0.0, 1.0);
        color = color.lerp(saddle, back * 0.85);
    }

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

// ---------------------------------------------------------------- glTF

/// Builds the dog and encodes it as a binary glTF 2.0 (`.glb`).
pub fn make_dog_glb(skel: &SkeletonDesc) -> Result<Vec<u8>, String> {
    let mesh = build_mesh(skel)?;
    Ok(encode_glb(skel, &mesh))
}

/// Encodes a skinned mesh on `skel` as `.glb`: one node per joint (local
/// translation and rotation), a mesh node with the skin, inverse bind
/// matrices = inverse bind-world transforms.
pub fn encode_glb(skel: &SkeletonDesc, mesh: &DogMesh) -> Vec<u8> {
    let mut bin: Vec<u8> = Vec::new();
    let mut views = Vec::new();
    let mut push_view = |bin: &mut Vec<u8>, bytes: &[u8], target: Option<u32>| {
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let offset = bin.len();
        bin.extend_from_slice(bytes);
        let target = target.map_or(String::new(), |t| format!(",\"target\":{t}"));
        views.push(format!("{{\"buffer\":0,\"byteOffset\":{offset},\"byteLength\":{}{target}}}", bytes.len()));
        views.len() - 1
    };
    let f32s = |v: &mut Vec<u8>, xs: &[f32]| {
        for x in xs {
            v.extend_from_slice(&x.to_le_bytes());
        }
    };
    let count = mesh.positions.len();
    let mut buf = Vec::new();
    for p in &mesh.positions {
        f32s(&mut buf, &p.to_array());
    }
    let v_pos = push_view(&mut bin, &buf, Some(34962));
    buf.clear();
    for n in &mesh.normals {
        f32s(&mut buf, &n.to_array());
    }
    let v_nrm = push_view(&mut bin, &buf, Some(34962));
    buf.clear();
    for c in &mesh.colors {
        f32s(&mut buf, &c.to_array());
    }
    let v_col = push_view(&mut bin, &buf, Some(34962));
    buf.clear();
    for j in &mesh.joints {
        for x in j {
            buf.extend_from_slice(&x.to_le_bytes());
        }
    }
    let v_jnt = push_view(&mut bin, &buf, Some(34962));
    buf.clear();
    for w in &mesh.weights {
        f32s(&mut buf, w);
    }
    let v_wgt = push_view(&mut bin, &buf, Some(34962));
    buf.clear();
    for i in &mesh.indices {
        buf.extend_from_slice(&i.to_le_bytes());
    }
    let v_idx = push_view(&mut bin, &buf, Some(34963));
    buf.clear();
    for m in &skel.bind_world {
        f32s(&mut buf, &m.inverse().to_cols_array());
    }
    let v_ibm = push_view(&mut bin, &buf, None);

    let (lo, hi) = mesh
        .positions
        .iter()
        .fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let arr = |v: Vec3| format!("[{},{},{}]", v.x, v.y, v.z);
    let accessors = [
        format!(
            "{{\"bufferView\":{v_pos},\"componentType\":5126,\"count\":{count},\"type\":\"VEC3\",\"min\":{},\"max\":{}}}",
            arr(lo),
            arr(hi)
        ),
        format!("{{\"bufferView\":{v_nrm},\"componentType\":5126,\"count\":{count},\"type\":\"VEC3\"}}"),
        format!("{{\"bufferView\":{v_col},\"componentType\":5126,\"count\":{count},\"type\":\"VEC4\"}}"),
        format!("{{\"bufferView\":{v_jnt},\"componentType\":5123,\"count\":{count},\"type\":\"VEC4\"}}"),
        format!("{{\"bufferView\":{v_wgt},\"componentType\":5126,\"count\":{count},\"type\":\"VEC4\"}}"),
        format!(
            "{{\"bufferView\":{v_idx},\"componentType\":5125,\"count\":{},\"type\":\"SCALAR\"}}",
            mesh.indices.len()
        ),
        format!("{{\"bufferView\":{v_ibm},\"componentType\":5126,\"count\":{},\"type\":\"MAT4\"}}", skel.names.len()),
    ];

    let mut nodes = Vec::new();
    for (j, name) in skel.names.iter().enumerate() {
        let local = match skel.parents[j] {
            Some(p) => skel.bind_world[p].inverse() * skel.bind_world[j],
            None => skel.bind_world[j],
        };
        let (_, r, t) = local.to_scale_rotation_translation();
        let r = r.normalize();
        let children: Vec<String> =
            (0..skel.names.len()).filter(|&c| skel.parents[c] == Some(j)).map(|c| c.to_string()).collect();
        let children =
            if children.is_empty() { String::new() } else { format!(",\"children\":[{}]", children.join(",")) };
        nodes.push(format!(
            "{{\"name\":\"{name}\",\"translation\":{},\"rotation\":[{},{},{},{}]{children}}}",
            arr(t),
            r.x,
            r.y,
            r.z,
            r.w
        ));
    }
    let mesh_node = nodes.len();
    nodes.push("{\"name\":\"Dog\",\"mesh\":0,\"skin\":0}".to_string());
    let roots: Vec<String> = (0..skel.names.len())
        .filter(|&j| skel.parents[j].is_none())
        .map(|j| j.to_string())
        .chain([mesh_node.to_string()])
        .collect();
    let joint_list: Vec<String> = (0..skel.names.len()).map(|j| j.to_string()).collect();
    let json = format!(
        concat!(
            "{{\"asset\":{{\"version\":\"2.0\",\"generator\":\"mann make-dog\"}},",
            "\"scene\":0,\"scenes\":[{{\"name\":\"Dog\",\"nodes\":[{roots}]}}],",
            "\"nodes\":[{nodes}],",
            "\"skins\":[{{\"name\":\"MANN\",\"joints\":[{joints}],\"inverseBindMatrices\":6,\"skeleton\":{root}}}],",
            "\"meshes\":[{{\"name\":\"Dog\",\"primitives\":[{{\"attributes\":{{\"POSITION\":0,\"NORMAL\":1,\"COLOR_0\":2,\"JOINTS_0\":3,\"WEIGHTS_0\":4}},\"indices\":5,\"material\":0}}]}}],",
            "\"materials\":[{{\"name\":\"Coat\",\"pbrMetallicRoughness\":{{\"baseColorFactor\":[1,1,1,1],\"metallicFactor\":0,\"roughnessFactor\":0.9}}}}],",
            "\"accessors\":[{accessors}],",
            "\"bufferViews\":[{views}],",
            "\"buffers\":[{{\"byteLength\":{bin_len}}}]}}"
        ),
        roots = roots.join(","),
        nodes = nodes.join(","),
        joints = joint_list.join(","),
        root = roots[0],
        accessors = accessors.join(","),
        views = views.join(","),
        bin_len = bin.len().div_ceil(4) * 4,
    );
    let mut json = json.into_bytes();
    while json.len() % 4 != 0 {
        json.push(b' ');
    }
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    out
}
