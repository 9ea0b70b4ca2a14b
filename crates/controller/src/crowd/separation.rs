//! Keeping a crowd's dogs apart: after each frame roots closer than
//! [`MIN_SEPARATION_M`] and bodies (spines from the hips to the tip of the
//! head, seen from above) closer than their width are pushed apart, and
//! dogs outside the world brought back in; and the measures of how close
//! they came ([`body_gap_m`]).

use glam::{Vec2, Vec3};
use motion::skeleton::mann;

use crate::character::Character;
use crate::steering::WorldBound;

/// Roots closer than this are pushed apart after each frame (m).
pub const MIN_SEPARATION_M: f32 = 0.55;

/// Half the width of a dog's body seen from above (m): the built-in dog's
/// mesh is 0.248 m wide. [`body_gap_m`] measures with it.
pub const BODY_HALF_WIDTH_M: f32 = 0.125;

/// The separation pass keeps spines (hips to the tip of the head) this far
/// apart (m): twice the half width and a margin, so that the bodies stay
/// clear after the next frame's motion too.
const BODY_CLEARANCE_M: f32 = 2.0 * BODY_HALF_WIDTH_M + 0.02;

/// Roots farther apart than this cannot have bodies within
/// [`BODY_CLEARANCE_M`] of each other (a body reaches ≈ 0.75 m from its root).
const BODY_REACH_M: f32 = 2.0;

/// Pairs farther apart than this along x are not compared by the separation
/// pass: [`BODY_REACH_M`] and a margin for the pass's own pushes.
const SWEEP_REACH_M: f32 = BODY_REACH_M + 0.5;

/// `order` (one entry per dog) sorted by the dogs' x, ties by index, so the
/// pass's order is deterministic.
fn sort_by_x(order: &mut [u32], positions: &[Vec2]) {
    for (k, o) in order.iter_mut().enumerate() {
        *o = k as u32;
    }
    order.sort_unstable_by(|&a, &b| positions[a as usize].x.total_cmp(&positions[b as usize].x).then(a.cmp(&b)));
}

/// The spine from the hips to the tip of the head, in network joint order.
const SPINE: [usize; 6] = [mann::HIPS, mann::SPINE, mann::SPINE1, mann::NECK, mann::HEAD, mann::HEAD_SITE];

/// The gap between two dogs' bodies seen from above (m; negative: they
/// overlap), from their displayed joint positions: the horizontal distance
/// between their spines (hips to the tip of the head, as polylines) less
/// twice [`BODY_HALF_WIDTH_M`]. A measure of the output alone, independent
/// of how the separation pass pushes.
pub fn body_gap_m(a: &[Vec3], b: &[Vec3]) -> f32 {
    let spine = |j: &[Vec3]| SPINE.map(|i| horizontal(j[i]));
    spine_offset(&spine(a), &spine(b)).length() - 2.0 * BODY_HALF_WIDTH_M
}

/// The shortest vector from spine `b` to spine `a` (horizontal polylines).
fn spine_offset(a: &Spine, b: &Spine) -> Vec2 {
    let mut best = Vec2::splat(f32::INFINITY);
    for sa in a.windows(2) {
        for sb in b.windows(2) {
            let v = segment_offset(sa[0], sa[1], sb[0], sb[1]);
            if v.length_squared() < best.length_squared() {
                best = v;
            }
        }
    }
    best
}

/// A spine seen from above: [`SPINE`]'s joints, horizontal.
type Spine = [Vec2; SPINE.len()];

/// The separation pass's working memory, one entry per dog (kept allocated).
#[derive(Debug, Default)]
pub(super) struct Separation {
    positions: Vec<Vec2>,
    /// Dogs by root x, for the sweep.
    by_x: Vec<u32>,
    /// Each dog's spine relative to its root (horizontal).
    bodies: Vec<Body>,
    /// Dogs the pass brought back inside the world this frame.
    clamped: Vec<bool>,
}

impl Separation {
    /// Room for `dogs` dogs. May allocate.
    pub(super) fn resize(&mut self, dogs: usize) {
        self.positions.resize(dogs, Vec2::ZERO);
        self.by_x.resize(dogs, 0);
        self.bodies.resize(dogs, NO_BODY);
        self.clamped.resize(dogs, false);
    }

    /// Pushes roots closer than [`MIN_SEPARATION_M`] apart, and bodies
    /// (hips to head tip) closer than their width (half each; all of it from
    /// the leader, which is not ours to move), and brings dogs outside the
    /// world back in. Returns the pairs pushed, the dogs returned, the
    /// smallest root distance and the smallest [`body_gap_m`] afterwards.
    pub(super) fn keep_apart(
        &mut self,
        dogs: &mut [Character],
        leader: Option<&Character>,
        world: &WorldBound,
    ) -> (usize, usize, f32, f32) {
        let n = dogs.len();
        for ((p, body), dog) in self.positions.iter_mut().zip(self.bodies.iter_mut()).zip(&*dogs) {
            *p = horizontal(dog.root_position());
            *body = Body::of(dog, *p);
        }
        let leader_body = leader.map(|l| {
            let r = horizontal(l.root_position());
            (r, Body::of(l, r))
        });
        let mut pairs = 0;
        self.clamped.fill(false);
        // Relaxation passes (rarely more than a few) settle chains of crowding dogs; the world's edge
        // is applied in each, so that the last pass sees it (clamping after
        // the passes pressed dogs at the edge into each other).
        for _ in 0..16 {
            let mut moved = false;
            // Sweep and prune: dogs sorted by root x, each paired only with
            // those within reach along x (a pass moves dogs by centimetres,
            // which the margin covers), so a pass costs about n·k, not n².
            sort_by_x(&mut self.by_x, &self.positions);
            for a in 0..n {
                let i = self.by_x[a] as usize;
                if let Some((lp, lb)) = leader_body {
                    let push = separation(self.positions[i], &self.bodies[i], lp, &lb, i);
                    if push != Vec2::ZERO {
                        self.positions[i] += push;
                        pairs += 1;
                        moved = true;
                    }
                }
                for b in a + 1..n {
                    let j = self.by_x[b] as usize;
                    if self.positions[j].x - self.positions[i].x > SWEEP_REACH_M {
                        break;
                    }
                    // Out of reach along z: `separation` would not push.
                    if (self.positions[j].y - self.positions[i].y).abs() >= BODY_REACH_M {
                        continue;
                    }
                    // The lower index first, as the pair's fixed direction for coincident roots.
                    let (i, j) = (i.min(j), i.max(j));
                    let push = separation(self.positions[i], &self.bodies[i], self.positions[j], &self.bodies[j], i);
                    if push != Vec2::ZERO {
                        self.positions[i] += push * 0.5;
                        self.positions[j] -= push * 0.5;
                        pairs += 1;
                        moved = true;
                    }
                }
            }
            for (p, clamped) in self.positions.iter_mut().zip(self.clamped.iter_mut()) {
                if !world.contains(*p) {
                    *p = world.clamp(*p);
                    *clamped = true;
                    moved = true;
                }
            }
            if !moved {
                break;
            }
        }
        let returned = self.clamped.iter().filter(|&&c| c).count();
        for (p, dog) in self.positions.iter_mut().zip(dogs.iter_mut()) {
            let shift = *p - horizontal(dog.root_position());
            dog.translate(Vec3::new(shift.x, 0.0, shift.y));
        }
        // The measures, from the dogs as displayed (their joints, moved).
        for (body, dog) in self.bodies.iter_mut().zip(&*dogs) {
            *body = Body::of(dog, Vec2::ZERO);
        }
        let leader = leader.map(|l| (horizontal(l.root_position()), Body::of(l, Vec2::ZERO)));
        let (mut closest, mut gap) = (f32::INFINITY, f32::INFINITY);
        let measure = |closest: &mut f32, gap: &mut f32, (ra, a): (Vec2, &Body), (rb, b): (Vec2, &Body)| {
            *closest = closest.min(ra.distance(rb));
            // A pair whose boxes are farther apart than the smallest gap so
            // far cannot have a smaller one.
            if box_distance(a, Vec2::ZERO, b, Vec2::ZERO) - 2.0 * BODY_HALF_WIDTH_M < *gap {
                *gap = gap.min(spine_offset(&a.spine, &b.spine).length() - 2.0 * BODY_HALF_WIDTH_M);
            }
        };
        let (roots, spines) = (&self.positions, &self.bodies);
        sort_by_x(&mut self.by_x, roots);
        for a in 0..n {
            let i = self.by_x[a] as usize;
            if let Some((lr, ls)) = &leader {
                measure(&mut closest, &mut gap, (roots[i], &spines[i]), (*lr, ls));
            }
            // Roots farther apart along x (or z) than the closest so far cannot be
            // closer, nor bodies (which reach less than half of BODY_REACH_M
            // from their roots) have a smaller gap than the smallest so far.
            for &j in &self.by_x[a + 1..] {
                let j = j as usize;
                let reach = closest.max(gap + BODY_REACH_M);
                if roots[j].x - roots[i].x > reach {
                    break;
                }
                // The same bound along z.
                if (roots[j].y - roots[i].y).abs() > reach {
                    continue;
                }
                measure(&mut closest, &mut gap, (roots[i], &spines[i]), (roots[j], &spines[j]));
            }
        }
        (pairs, returned, closest, gap)
    }
}

/// The distance between the bounding boxes of two spines (0 if they overlap).
fn box_distance(a: &Body, pa: Vec2, b: &Body, pb: Vec2) -> f32 {
    ((a.lo + pa) - (b.hi + pb)).max((b.lo + pb) - (a.hi + pa)).max(Vec2::ZERO).length()
}

/// A spine and its bounding box, relative to a point (the dog's root, or
/// the world's origin).
#[derive(Debug, Clone, Copy)]
struct Body {
    spine: Spine,
    lo: Vec2,
    hi: Vec2,
}

impl Body {
    /// `dog`'s spine relative to `root`.
    fn of(dog: &Character, root: Vec2) -> Body {
        let j = dog.joint_positions();
        let spine = SPINE.map(|i| horizontal(j[i]) - root);
        let (lo, hi) = spine.iter().fold((spine[0], spine[0]), |(lo, hi), &p| (lo.min(p), hi.max(p)));
        Body { spine, lo, hi }
    }
    fn at(&self, origin: Vec2) -> Spine {
        self.spine.map(|p| p + origin)
    }
}

const NO_BODY: Body = Body { spine: [Vec2::ZERO; SPINE.len()], lo: Vec2::ZERO, hi: Vec2::ZERO };

/// How far to move dog `a` (root `pa`, spine `ba` relative to it) away from
/// dog `b` so that their roots are [`MIN_SEPARATION_M`] and their spines
/// [`BODY_CLEARANCE_M`] apart (zero if they are); `index` picks a fixed
/// direction for coincident dogs (deterministic).
fn separation(pa: Vec2, ba: &Body, pb: Vec2, bb: &Body, index: usize) -> Vec2 {
    let away = pa - pb;
    if away.length_squared() >= BODY_REACH_M * BODY_REACH_M {
        return Vec2::ZERO;
    }
    let d = away.length();
    let fallback = if d > 1e-5 { away / d } else { Vec2::from_angle(index as f32 * 2.4) };
    let mut push = Vec2::ZERO;
    if d < MIN_SEPARATION_M - 1e-4 {
        push = fallback * (MIN_SEPARATION_M - d);
    }
    // Crossing bodies have no direction between them: they part along their
    // roots, and the push grows until the gap is there (two or three rounds).
    for _ in 0..4 {
        // Boxes this far apart hold spines at least as far apart.
        if box_distance(ba, pa + push, bb, pb) >= BODY_CLEARANCE_M {
            break;
        }
        let v = spine_offset(&ba.at(pa + push), &bb.at(pb));
        let gap = v.length();
        if gap >= BODY_CLEARANCE_M - 1e-4 {
            break;
        }
        let dir = if gap > 1e-5 { v / gap } else { fallback };
        push += dir * (BODY_CLEARANCE_M - gap);
    }
    push
}

/// The shortest vector from segment q0–q1 to segment p0–p1 (zero if they
/// cross), after Ericson, *Real-Time Collision Detection*, §5.1.9.
fn segment_offset(p0: Vec2, p1: Vec2, q0: Vec2, q1: Vec2) -> Vec2 {
    let (d1, d2, r) = (p1 - p0, q1 - q0, p0 - q0);
    let (a, e, f) = (d1.dot(d1), d2.dot(d2), d2.dot(r));
    const EPS: f32 = 1e-10;
    let (s, t) = if a <= EPS && e <= EPS {
        (0.0, 0.0)
    } else if a <= EPS {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(r);
        if e <= EPS {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(d2);
            let denom = a * e - b * b;
            let s = if denom > EPS { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
            let t = (b * s + f) / e;
            if t < 0.0 {
                ((-c / a).clamp(0.0, 1.0), 0.0)
            } else if t > 1.0 {
                (((b - c) / a).clamp(0.0, 1.0), 1.0)
            } else {
                (s, t)
            }
        }
    };
    (p0 + d1 * s) - (q0 + d2 * t)
}

/// A world point seen from above (x, z).
pub(super) fn horizontal(p: Vec3) -> Vec2 {
    Vec2::new(p.x, p.z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_offsets_are_the_shortest_vectors() {
        let v = |x: f32, y: f32| Vec2::new(x, y);
        // Parallel, side by side: 1 apart, pointing from q to p.
        assert!((segment_offset(v(0.0, 1.0), v(2.0, 1.0), v(0.0, 0.0), v(2.0, 0.0)) - v(0.0, 1.0)).length() < 1e-6);
        // Crossing: zero.
        assert!(segment_offset(v(-1.0, 0.0), v(1.0, 0.0), v(0.0, -1.0), v(0.0, 1.0)).length() < 1e-6);
        // End to end on one line, 0.5 apart.
        assert!((segment_offset(v(1.5, 0.0), v(3.0, 0.0), v(0.0, 0.0), v(1.0, 0.0)) - v(0.5, 0.0)).length() < 1e-6);
        // A T: p's end 0.3 from the middle of q.
        assert!((segment_offset(v(0.0, 0.3), v(0.0, 2.0), v(-1.0, 0.0), v(1.0, 0.0)) - v(0.0, 0.3)).length() < 1e-6);
        // Points.
        assert!((segment_offset(v(1.0, 1.0), v(1.0, 1.0), v(0.0, 0.0), v(0.0, 0.0)) - v(1.0, 1.0)).length() < 1e-6);
    }

    #[test]
    fn a_dog_nose_to_tail_behind_another_is_pushed_clear() {
        // Both face +y, roots 0.7 m apart (more than MIN_SEPARATION_M, so
        // only the bodies are too close): a's head reaches 0.15 m into b's
        // rear, along one line.
        let spine: Spine = std::array::from_fn(|i| Vec2::new(0.0, -0.05 + 0.17 * i as f32));
        let body = Body { spine, lo: spine[0], hi: spine[SPINE.len() - 1] };
        let (pa, pb) = (Vec2::ZERO, Vec2::new(0.0, 0.7));
        let push = separation(pa, &body, pb, &body, 0);
        assert!(push.y < 0.0 && push.x.abs() < 1e-6, "{push}");
        let moved = pa + push;
        let after = spine_offset(&body.at(moved), &body.at(pb)).length();
        assert!((after - BODY_CLEARANCE_M).abs() < 1e-4, "{after}");
        // Side by side just beyond the root separation: nothing to do.
        let beside = Vec2::new(MIN_SEPARATION_M + 0.01, 0.0);
        assert_eq!(separation(pa, &body, beside, &body, 0), Vec2::ZERO);
    }
}
