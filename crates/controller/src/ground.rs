//! Adapting the displayed pose to a terrain. The network walks on flat
//! ground (y = 0) as in training; here, after bone lengths and before paw
//! locking, the pose is moved onto the terrain, as the original demo did
//! with its spine and shoulder ray casts and leg IK:
//!
//! * the ground is sampled under the front and hind legs (left and right of
//!   the shoulders and hips, each a short footprint along the body), a
//!   little ahead by the root's velocity so that the low-pass filter that
//!   follows does not lag on a slope;
//! * a plane through those heights gives the body's height, pitch and roll:
//!   the body turns rigidly about its middle, so the chest and hips rise and
//!   fall with the ground under them and bone lengths stay;
//! * the head keeps the network's orientation (it looks ahead, not into an
//!   uphill or down a downhill);
//! * the legs turn with the body (so they reach as far as on flat ground);
//!   then every paw goes, by two-bone leg IK, to the network's height above
//!   its flat ground over the terrain under it. Paw locking then anchors
//!   paws in contact on the surface and holds swing paws above it
//!   ([`Surface`]).
//!
//! Nothing here feeds back into the network; with no terrain nothing runs.

use glam::{Quat, Vec3};
use motion::LEGS;
use motion::MANN_FPS;
use motion::skeleton::mann;
use terrain::Terrain;

use crate::bones::{self, JOINTS};

/// The ground the paws stand on: a terrain, or the flat plane y = 0.
#[derive(Clone, Copy, Debug)]
pub struct Surface<'a>(Option<&'a Terrain>);

impl<'a> Surface<'a> {
    pub fn new(terrain: Option<&'a Terrain>) -> Self {
        Surface(terrain)
    }

    /// Ground height under `(x, z)`: exactly 0 without a terrain.
    pub fn height(&self, x: f32, z: f32) -> f32 {
        match self.0 {
            Some(t) => t.height(x, z),
            None => 0.0,
        }
    }
}

/// Time constant of the low-pass filter on the sampled ground heights (s):
/// long enough to round off stair edges, short enough to follow bumps.
pub const BODY_FILTER_S: f32 = 0.1;
/// The samples lie this far left and right of the body's midline (m): a
/// little wider than the legs, so roll is not too sensitive to small bumps.
pub const HALF_WIDTH_M: f32 = 0.15;
/// Each sample averages the ground at its point and this far before and
/// behind it along the body (m), so a stair edge passes in three steps.
pub const FOOTPRINT_M: f32 = 0.1;
/// The body tilts at most this far from upright (degrees).
pub const MAX_TILT_DEG: f32 = 35.0;
/// Shorter than this (m, horizontally) the shoulders-to-hips line is no
/// baseline for the pitch (a dog rearing up); the samples then lie this far
/// apart around the body's middle along the heading.
const MIN_BASELINE_M: f32 = 0.3;

/// The adaptation's state between frames: the filtered ground heights.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GroundState {
    /// Filtered ground under front-left, front-right, hind-left, hind-right.
    heights: [f32; 4],
    /// `false` until the first frame on a terrain (the filter then starts at the samples).
    primed: bool,
    /// Height of the fitted ground plane under the body's middle (m).
    pub centre_m: f32,
}

impl GroundState {
    /// Forgets the filter: the next frame starts from the ground it samples.
    pub fn reset(&mut self) {
        *self = GroundState::default();
    }
}

fn horizontal(v: Vec3) -> Vec3 {
    Vec3::new(v.x, 0.0, v.z)
}

/// Mean ground height over a footprint along `along` around `p`.
fn footprint_height(t: &Terrain, p: Vec3, along: Vec3) -> f32 {
    let (a, b) = (p - along * FOOTPRINT_M, p + along * FOOTPRINT_M);
    (t.height(a.x, a.z) + t.height(p.x, p.z) + t.height(b.x, b.z)) / 3.0
}

/// Moves the display pose `pos`/`rot` (flat ground at y = 0, after bone
/// lengths and aiming) onto `terrain`; `heading` is the root's direction,
/// `velocity` its velocity (m/s). Allocates nothing.
pub fn adapt(
    state: &mut GroundState,
    terrain: &Terrain,
    heading: Vec3,
    velocity: Vec3,
    pos: &mut [Vec3; JOINTS],
    rot: &mut [Quat; JOINTS],
) {
    let flat_pos = *pos;
    let flat_rot = *rot;
    let (l, r) = (&LEGS, pos);
    let hind = horizontal(0.5 * (r[l[2].top] + r[l[3].top]));
    let front = horizontal(0.5 * (r[l[0].top] + r[l[1].top]));
    let middle = 0.5 * (hind + front);
    let heading = horizontal(heading).try_normalize().unwrap_or(Vec3::Z);
    let (forward, baseline) = match (front - hind).try_normalize() {
        Some(f) if (front - hind).length() >= MIN_BASELINE_M => (f, (front - hind).length()),
        _ => (heading, MIN_BASELINE_M),
    };
    let left = Vec3::Y.cross(forward);
    // Ahead by the distance the filter lags behind (its time constant).
    let lead = horizontal(velocity) * BODY_FILTER_S;
    let half = forward * (0.5 * baseline);
    let side = left * HALF_WIDTH_M;
    let points = [middle + half + side, middle + half - side, middle - half + side, middle - half - side];
    let sampled = points.map(|p| footprint_height(terrain, p + lead, forward));
    if state.primed {
        let a = 1.0 - (-1.0 / (MANN_FPS * BODY_FILTER_S)).exp();
        for (h, s) in state.heights.iter_mut().zip(sampled) {
            *h += (s - *h) * a;
        }
    } else {
        // Without the lead: the filter then tracks the ground under the body from the start.
        state.heights = points.map(|p| footprint_height(terrain, p, forward));
        state.primed = true;
    }
    let [fl, fr, hl, hr] = state.heights;
    let centre = 0.25 * (fl + fr + hl + hr);
    let pitch_slope = (0.5 * (fl + fr) - 0.5 * (hl + hr)) / baseline;
    let roll_slope = (0.5 * (fl + hl) - 0.5 * (fr + hr)) / (2.0 * HALF_WIDTH_M);
    // The plane h = centre + pitch·(forward) + roll·(left) has this normal.
    let mut normal = (Vec3::Y - forward * pitch_slope - left * roll_slope).normalize();
    let max_tilt = MAX_TILT_DEG.to_radians();
    if normal.angle_between(Vec3::Y) > max_tilt {
        let across = horizontal(normal).normalize_or_zero();
        normal = Vec3::Y * max_tilt.cos() + across * max_tilt.sin();
    }
    let tilt = Quat::from_rotation_arc(Vec3::Y, normal);
    state.centre_m = centre;

    // The body turns about its middle at the height of its leg tops.
    let tops_y = 0.25 * l.iter().map(|leg| r[leg.top].y).sum::<f32>();
    let pivot = Vec3::new(middle.x, tops_y, middle.z);
    let lift = Vec3::new(0.0, centre, 0.0);
    for j in 0..JOINTS {
        r[j] = pivot + tilt * (r[j] - pivot) + lift;
        rot[j] = (tilt * rot[j]).normalize();
    }
    // The head keeps the network's orientation.
    let (head, site) = (mann::HEAD, mann::HEAD_SITE);
    r[site] = r[head] + (flat_pos[site] - flat_pos[head]);
    rot[head] = flat_rot[head];
    rot[site] = flat_rot[site];

    for leg in &LEGS {
        // The leg keeps its pose relative to the body (so it reaches as on
        // flat ground); its paw then goes to the network's height above the
        // ground under it.
        let p = r[leg.site];
        let goal = Vec3::new(p.x, flat_pos[leg.site].y + terrain.height(p.x, p.z), p.z);
        if goal.distance_squared(p) > 1e-12 {
            bones::solve_leg(leg, goal, r, rot);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A dog standing on flat ground facing +z (paws at y = 0.01), the MANN joints in network order.
    fn standing() -> ([Vec3; JOINTS], [Quat; JOINTS]) {
        let side = |x: f32, p: [[f32; 3]; 5]| p.map(|[a, b, c]| Vec3::new(a * x, b, c));
        let mut pos = [Vec3::ZERO; JOINTS];
        let spine = [[0.0, 0.45, 0.0], [0.0, 0.45, 0.0], [0.0, 0.45, 0.19], [0.0, 0.47, 0.41], [0.0, 0.52, 0.55]];
        pos[..5].copy_from_slice(&spine.map(Vec3::from_array));
        pos[5] = Vec3::new(0.0, 0.5, 0.72);
        let fore = [[0.04, 0.43, 0.38], [0.06, 0.40, 0.44], [0.06, 0.25, 0.43], [0.06, 0.08, 0.44], [0.06, 0.01, 0.48]];
        let hind = [[0.05, 0.40, 0.04], [0.05, 0.25, 0.10], [0.05, 0.11, 0.0], [0.05, 0.01, 0.02], [0.0, 0.0, 0.0]];
        pos[6..11].copy_from_slice(&side(1.0, fore));
        pos[11..16].copy_from_slice(&side(-1.0, fore));
        pos[16..20].copy_from_slice(&side(1.0, hind)[..4]);
        pos[20..24].copy_from_slice(&side(-1.0, hind)[..4]);
        pos[24] = Vec3::new(0.0, 0.44, -0.07);
        pos[25] = Vec3::new(0.0, 0.42, -0.19);
        pos[26] = Vec3::new(0.0, 0.38, -0.30);
        (pos, [Quat::IDENTITY; JOINTS])
    }

    fn plane(slope_x: f32, slope_z: f32) -> Terrain {
        let n = 41;
        let h = (0..n * n)
            .map(|k| {
                let (x, z) = ((k % n) as f32 * 0.2 - 4.0, (k / n) as f32 * 0.2 - 4.0);
                1.0 + slope_x * x + slope_z * z
            })
            .collect();
        Terrain::from_heights(n, n, 8.0, h).unwrap()
    }

    #[test]
    fn on_a_slope_the_body_pitches_with_it_and_the_paws_stand_on_it() {
        let (flat_pos, flat_rot) = standing();
        assert!(flat_pos[mann::HEAD].z > flat_pos[mann::HIPS].z, "the test dog faces +z");
        let slope = 12.0_f32.to_radians().tan();
        let t = plane(0.0, slope);
        let (mut pos, mut rot) = (flat_pos, flat_rot);
        let mut state = GroundState::default();
        adapt(&mut state, &t, Vec3::Z, Vec3::ZERO, &mut pos, &mut rot);
        // Chest (Spine1) above the hips by the slope over their distance.
        let rise = (pos[mann::SPINE1].y - pos[mann::HIPS].y) - (flat_pos[mann::SPINE1].y - flat_pos[mann::HIPS].y);
        let expected = (flat_pos[mann::SPINE1].z - flat_pos[mann::HIPS].z) * 12.0_f32.to_radians().sin();
        assert!((rise - expected).abs() < 0.003, "chest rose {rise} m over the hips, expected {expected}");
        // Hips as high above the ground under them as on flat ground.
        let hips = pos[mann::HIPS];
        let above = hips.y - t.height(hips.x, hips.z);
        assert!((above - flat_pos[mann::HIPS].y).abs() < 0.01, "hips {above} m above ground");
        for &p in &mann::PAWS {
            let gap = pos[p].y - t.height(pos[p].x, pos[p].z) - flat_pos[p].y;
            assert!(gap.abs() < 1e-3, "{}: {gap} m off its height above the ground", motion::MANN_JOINTS[p]);
        }
        // Bone lengths stay.
        let rig = bones::Rig::mann();
        for j in 1..JOINTS {
            let p = rig.parents[j].unwrap();
            let (a, b) = ((pos[j] - pos[p]).length(), (flat_pos[j] - flat_pos[p]).length());
            assert!((a - b).abs() < 1e-4, "{}: {a} vs {b}", motion::MANN_JOINTS[j]);
        }
        // The head keeps its orientation.
        assert!(rot[mann::HEAD].angle_between(flat_rot[mann::HEAD]) < 1e-5);
        assert!(rot[mann::HIPS].angle_between(flat_rot[mann::HIPS]) > 0.15);
    }

    #[test]
    fn a_cross_slope_rolls_the_body_toward_the_low_side() {
        let (flat_pos, flat_rot) = standing();
        // Ground rising to the dog's left (+x).
        let t = plane(0.15, 0.0);
        let (mut pos, mut rot) = (flat_pos, flat_rot);
        adapt(&mut GroundState::default(), &t, Vec3::Z, Vec3::ZERO, &mut pos, &mut rot);
        let (l, r) = (pos[mann::LEFT_UP_LEG].y, pos[mann::RIGHT_UP_LEG].y);
        let (fl, fr) = (flat_pos[mann::LEFT_UP_LEG], flat_pos[mann::RIGHT_UP_LEG]);
        let expected = (fl.x - fr.x) * 0.15_f32.atan().sin();
        assert!(((l - r) - expected).abs() < 0.003, "left hip {l}, right {r}, expected difference {expected}");
    }

    #[test]
    fn the_filter_follows_a_slope_without_lagging() {
        // Walking up a 10 % slope at 2 m/s: with the look-ahead, the
        // filtered body height matches the ground under the body.
        let t = plane(0.0, 0.1);
        let (flat_pos, flat_rot) = standing();
        let mut state = GroundState::default();
        let v = Vec3::new(0.0, 0.0, 2.0);
        for f in 0..60 {
            let shift = Vec3::new(0.0, 0.0, -2.0 + f as f32 * 2.0 / MANN_FPS);
            let (mut pos, mut rot) = (flat_pos.map(|p| p + shift), flat_rot);
            adapt(&mut state, &t, Vec3::Z, v, &mut pos, &mut rot);
            let hips = pos[mann::HIPS];
            let above = hips.y - t.height(hips.x, hips.z);
            assert!((above - flat_pos[mann::HIPS].y).abs() < 0.01, "frame {f}: hips {above} m above ground");
        }
    }

    #[test]
    fn flat_terrain_changes_nothing() {
        let (flat_pos, flat_rot) = standing();
        let (mut pos, mut rot) = (flat_pos, flat_rot);
        adapt(&mut GroundState::default(), &Terrain::flat(), Vec3::Z, Vec3::Z, &mut pos, &mut rot);
        for j in 0..JOINTS {
            assert!(pos[j].distance(flat_pos[j]) < 1e-5, "{}", motion::MANN_JOINTS[j]);
            assert!(rot[j].angle_between(flat_rot[j]) < 1e-4);
        }
        assert_eq!(Surface::new(None).height(3.0, 4.0), 0.0);
    }
}
