//! Paw locking, the last step of the post-processing: every paw placed by
//! leg IK where the contact detector and paw lock (`contact`) put it, on
//! the display's ground. The steps before it (rotations, bone lengths,
//! aiming) are in `bones`, the terrain adaptation in `ground`. Nothing here
//! feeds back into the network.

use glam::{Quat, Vec2, Vec3};
use motion::{LEGS, MANN_FPS};

use crate::bones::{JOINTS, solve_leg};
use crate::contact::PawLock;
use crate::ground::Surface;
use crate::settings::PostSettings;

/// Height of a displayed paw site standing on the ground at `xz` (world x,
/// z): the one place the display's ground is decided (the surface — the
/// terrain, or flat ground at y = 0 — plus the paw site's standing height).
pub fn paw_ground_height(s: &PostSettings, surface: &Surface, xz: Vec2) -> f32 {
    s.ground_m + surface.height(xz.x, xz.y)
}

/// Contact detection and paw locking for one frame. `raw` are the
/// network's positions (this and the previous frame), `pos`/`rot` the
/// display pose, changed in place when `ik` is on: every paw goes where its
/// [`PawLock`] puts it (held from touchdown to lift-off, handed back after),
/// by leg IK. The ground is `surface` (paws stand `ground_m` above it, none
/// goes below `floor_m` above it).
#[allow(clippy::too_many_arguments)]
pub fn lock_paws(
    s: &PostSettings,
    locks: &mut [PawLock; 4],
    raw: &[Vec3; JOINTS],
    raw_prev: &[Vec3; JOINTS],
    ik: bool,
    surface: &Surface,
    pos: &mut [Vec3; JOINTS],
    rot: &mut [Quat; JOINTS],
) {
    let body = raw[0] - raw_prev[0];
    let body_speed = Vec2::new(body.x, body.z).length() * MANN_FPS;
    for (lock, leg) in locks.iter_mut().zip(LEGS.iter()) {
        let paw = leg.site;
        let mut goal =
            lock.step(s, raw[paw], raw_prev[paw], body_speed, pos[paw], |xz| paw_ground_height(s, surface, xz));
        goal.y = goal.y.max(s.floor_m + surface.height(goal.x, goal.z));
        // Where the leg (hip/shoulder fixed, the lowest segment rigid) can bring the paw toward the goal.
        let (top, foot) = (pos[leg.top], pos[paw] - pos[leg.low]);
        let reach = (pos[leg.mid] - top).length() + (pos[leg.low] - pos[leg.mid]).length();
        let to_low = goal - foot - top;
        if lock.contact() && to_low.length() - reach > s.max_reach_miss_m {
            // The anchor is out of reach (the body is leaving it): let go from where the leg
            // gets to rather than drag the paw. Decided with IK off too, so both show the same contacts.
            goal = top + to_low.normalize_or_zero() * reach + foot;
            lock.release_at(goal);
        }
        if ik {
            solve_leg(leg, goal, pos, rot);
        }
    }
}
