//! The dog's body as a signed-distance field of smoothly blended shapes on
//! a MANN-named skeleton, with the region (colour) and the bones that may
//! weight each shape.

use glam::Vec3;

use crate::DogError;
use crate::skeleton::SkeletonDesc;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Region {
    Coat,
    Saddle,
    Light,
    Dark,
    Paw,
}

#[derive(Clone, Copy, Debug)]
pub(crate) enum Sdf {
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
    pub(crate) fn eval(&self, p: Vec3) -> f32 {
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

pub(crate) struct Shape {
    pub(crate) sdf: Sdf,
    /// Blend radius with everything before it (m).
    pub(crate) blend: f32,
    pub(crate) region: Region,
    /// Joints whose bones may weight this shape's vertices.
    pub(crate) bones: Vec<usize>,
}

pub(crate) struct Body {
    pub(crate) shapes: Vec<Shape>,
    /// Bone segment of each joint (joint → its child), for skin weights.
    pub(crate) segments: Vec<Option<(Vec3, Vec3)>>,
}

impl Body {
    pub(crate) fn distance(&self, p: Vec3) -> f32 {
        let mut d = f32::INFINITY;
        for s in &self.shapes {
            d = smin(d, s.sdf.eval(p), s.blend);
        }
        d
    }

    pub(crate) fn gradient(&self, p: Vec3, eps: f32) -> Vec3 {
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
pub(crate) fn sculpt(skel: &SkeletonDesc) -> Result<Body, DogError> {
    let idx = |n: &str| skel.index_of(n).ok_or_else(|| DogError::MissingJoint { joint: n.to_string() });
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
    let chest_c = spine1.lerp(neck, 0.45) + Vec3::new(0.0, -0.075, 0.0);
    add(Sdf::Ellipsoid { c: chest_c, r: Vec3::new(0.068, 0.16, 0.15) }, 0.0, Region::Coat, vec![is1, is]);
    add(
        Sdf::Cone {
            a: spine1 + Vec3::new(0.0, -0.015, 0.0),
            b: hips + Vec3::new(0.0, -0.04, 0.0),
            ra: 0.1,
            rb: 0.076,
            // Deeper than wide, as a dog's barrel is.
            flatten: Some((Vec3::X, 1.3)),
        },
        0.08,
        Region::Coat,
        vec![is, is1, ih],
    );
    add(
        Sdf::Ellipsoid { c: hips + Vec3::new(0.0, -0.055, -0.03), r: Vec3::new(0.058, 0.075, 0.09) },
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
            ra: 0.08,
            rb: 0.056,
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
            a: muzzle_a + Vec3::new(0.0, -0.024, -0.01),
            b: muzzle_b + Vec3::new(0.0, -0.018, -0.012),
            ra: 0.032,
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
        let base = skull_c + Vec3::new(side * 0.04, 0.035, 0.015);
        let tip = base + Vec3::new(side * 0.042, 0.098, 0.0);
        let facing = Vec3::new(0.0, 0.15, 1.0).normalize();
        add(
            Sdf::Cone { a: base, b: tip, ra: 0.036, rb: 0.007, flatten: Some((facing, 2.4)) },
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
            Sdf::Cone {
                a: sh + Vec3::new(0.0, 0.04, -0.02),
                b: arm * inward,
                ra: 0.05,
                rb: 0.044,
                flatten: Some((Vec3::X, 1.5)),
            },
            0.05,
            Region::Coat,
            vec![jsh, is1],
        );
        add(
            Sdf::Cone { a: arm * inward, b: fore * inward, ra: 0.048, rb: 0.032, flatten: None },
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
            Sdf::Cone {
                a: up + Vec3::new(0.0, 0.01, -0.01),
                b: leg,
                ra: 0.064,
                rb: 0.04,
                flatten: Some((Vec3::X, 1.6)),
            },
            0.05,
            Region::Coat,
            vec![jup, ih],
        );
        add(Sdf::Cone { a: leg, b: foot, ra: 0.042, rb: 0.028, flatten: None }, 0.02, Region::Coat, vec![jleg, jup]);
        add(
            Sdf::Cone { a: foot, b: foot_site, ra: 0.024, rb: 0.02, flatten: None },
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
        Sdf::Cone { a: tail + Vec3::new(0.0, 0.0, 0.02), b: tail1, ra: 0.05, rb: 0.058, flatten: Some((Vec3::X, 1.4)) },
        0.035,
        Region::Saddle,
        vec![it, ih],
    );
    add(
        Sdf::Cone {
            a: tail1,
            b: tail_site + (tail_site - tail1) * 0.35,
            ra: 0.058,
            rb: 0.03,
            flatten: Some((Vec3::X, 1.4)),
        },
        0.012,
        Region::Saddle,
        vec![it1, it],
    );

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
