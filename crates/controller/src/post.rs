//! The post-processing: the pose as shown ([`DisplayPose`]) from the
//! network's own, in order: joint rotations from the predicted axes, fixed
//! bone lengths and aimed rotations (`bones`), the terrain adaptation
//! (`ground`), and paw locking — every paw placed by leg IK where the
//! contact detector and paw lock (`contact`) put it, on the display's
//! ground. Nothing here feeds back into the network.

use glam::{Mat4, Quat, Vec2, Vec3};
use motion::{LEGS, MANN_FPS};
use terrain::Terrain;

use crate::bones::{self, JOINTS, Rig, solve_leg};
use crate::contact::PawLock;
use crate::ground::{self, GroundState, Surface};
use crate::network::NetPose;
use crate::settings::{CharacterOptions, PostSettings};

/// The pose as shown, with what the post-processing carries between
/// frames (the paw locks, the terrain adaptation's filter).
#[derive(Debug, Clone)]
pub(crate) struct DisplayPose {
    pub locks: [PawLock; 4],
    /// World positions (metres, y up).
    pub positions: [Vec3; JOINTS],
    pub rotations: [Quat; JOINTS],
    /// Rotation and translation per joint, for skinning.
    pub matrices: [Mat4; JOINTS],
    /// The terrain adaptation's filtered ground samples.
    pub ground: GroundState,
}

impl DisplayPose {
    /// Every joint at the origin, unrotated; no paw held.
    pub(crate) fn origin() -> DisplayPose {
        DisplayPose {
            locks: [PawLock::default(); 4],
            positions: [Vec3::ZERO; JOINTS],
            rotations: [Quat::IDENTITY; JOINTS],
            matrices: [Mat4::IDENTITY; JOINTS],
            ground: GroundState::default(),
        }
    }

    /// Lets go of every held paw.
    pub(crate) fn release_paws(&mut self) {
        self.locks = [PawLock::default(); 4];
    }

    /// One frame of post-processing of the network's pose `net`, the root
    /// heading `heading` and moving at `velocity` (m/s), on `terrain`
    /// (`None`: flat ground at y = 0). Allocates nothing.
    pub(crate) fn update(
        &mut self,
        rig: &Rig,
        options: &CharacterOptions,
        net: &NetPose,
        terrain: Option<&Terrain>,
        heading: Vec3,
        velocity: Vec3,
    ) {
        let n = net;
        for j in 0..JOINTS {
            self.rotations[j] = bones::rotation_from_axes(n.forwards[j], n.ups[j]);
        }
        if options.fixed_bone_lengths {
            bones::fix_bone_lengths(rig, &n.positions, &self.rotations, &mut self.positions);
        } else {
            self.positions = n.positions;
        }
        bones::aim_rotations(rig, &self.positions, &mut self.rotations);
        if let Some(t) = terrain {
            ground::adapt(&mut self.ground, t, heading, velocity, &mut self.positions, &mut self.rotations);
        }
        lock_paws(
            &options.post,
            &mut self.locks,
            &net.positions,
            &net.previous_positions,
            options.ik,
            &Surface::new(terrain),
            &mut self.positions,
            &mut self.rotations,
        );
        for j in 0..JOINTS {
            self.matrices[j] = Mat4::from_rotation_translation(self.rotations[j], self.positions[j]);
        }
    }

    /// Shifts the shown pose and the held paws by `d` (horizontal).
    pub(crate) fn translate(&mut self, d: Vec3) {
        for j in 0..JOINTS {
            self.positions[j] += d;
            self.matrices[j].w_axis += d.extend(0.0);
        }
        for lock in &mut self.locks {
            lock.translate(Vec2::new(d.x, d.z));
        }
    }
}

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
