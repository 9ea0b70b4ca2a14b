//! Control signals for the dogs nobody steers: a small deterministic
//! steering layer, one [`Steering`] per dog with its own seeded generator.
//!
//! Each frame a dog picks a world direction to go (wander: a heading that
//! drifts, with pauses; follow: its own place in a loose pack around the
//! leader), adds separation from its neighbours and a push away from the
//! world's edge, and turns that into the [`ControlSignal`] a player would
//! give: move forward at a deflection, turn toward the direction. Pauses
//! bring occasional sit, lie or stand; a moving dog now and then jumps.
//! Gait, pace and timing differ per dog, so no two dogs move in lockstep.

use glam::{Vec2, Vec3};
use rand_core::{RngCore, SeedableRng};
use rand_pcg::Pcg32;

use crate::input::ControlSignal;
use crate::{Action, Gait};

/// What the dogs do when not steered by the user.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Behaviour {
    /// A loose pack around the leader (the user's dog); wander without one.
    #[default]
    Follow,
    /// Each dog roams on its own, with pauses.
    Wander,
}

/// Centre distance below which neighbours push each other away (m).
pub const SEPARATION_RADIUS_M: f32 = 1.6;
/// Neighbours farther than this are ignored by a dog's steering (m): three
/// separation radii, room for both to close in over the look-ahead.
pub const STEERING_REACH_M: f32 = 3.0 * SEPARATION_RADIUS_M;
/// A dog wanting to move this slowly for this long is stuck (m/s, s).
const STUCK_SPEED_MPS: f32 = 0.12;
const STUCK_AFTER_S: f32 = 2.5;
/// How far ahead separation looks at where the dogs are going (s).
const LOOK_AHEAD_S: f32 = 0.5;
/// Pack places: spiral spacing (m), and how far behind the leader the
/// pack's centre lies (m).
const PACK_SPACING_M: f32 = 1.1;
const PACK_BEHIND_M: f32 = 1.5;
/// Within this distance of the world's edge, dogs turn back inward (m).
const EDGE_MARGIN_M: f32 = 6.0;

/// The world the crowd stays in: a square centred at the origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldBound {
    pub half_extent_m: f32,
}

impl WorldBound {
    pub fn contains(&self, p: Vec2) -> bool {
        p.x.abs() <= self.half_extent_m && p.y.abs() <= self.half_extent_m
    }
    /// `p` moved into the square.
    pub fn clamp(&self, p: Vec2) -> Vec2 {
        p.clamp(Vec2::splat(-self.half_extent_m), Vec2::splat(self.half_extent_m))
    }
}

/// A dog as steering sees it (horizontal: x, z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DogState {
    pub position: Vec2,
    /// Unit heading.
    pub heading: Vec2,
    pub speed_mps: f32,
}

impl DogState {
    pub fn from_world(position: Vec3, direction: Vec3, speed_mps: f32) -> Self {
        let heading = Vec2::new(direction.x, direction.z).try_normalize().unwrap_or(Vec2::Y);
        DogState { position: Vec2::new(position.x, position.z), heading, speed_mps }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    /// Standing about (or, in a pack, waiting near its place).
    Pause,
    /// Going somewhere: wander heading (radians, world yaw of the x-z direction).
    Roam { heading: f32 },
    /// A static action held for a while.
    Hold(Action),
    /// Unsticking: heading away at a trot.
    Recover { heading: f32 },
}

/// One dog's steering state (a few dozen bytes; no heap).
#[derive(Debug, Clone)]
pub struct Steering {
    rng: Pcg32,
    mode: Mode,
    mode_left_s: f32,
    /// Preferred gait and deflection (speed scale) while roaming.
    gait: Gait,
    pace: f32,
    /// Place in the pack, relative to the leader (x right, y forward of it).
    pack_slot: Vec2,
    /// How far from its slot a following dog tolerates (m).
    slack_m: f32,
    jump_left_s: f32,
    next_jump_s: f32,
    stuck_s: f32,
    longest_stuck_s: f32,
}

fn yaw_dir(yaw: f32) -> Vec2 {
    Vec2::new(yaw.sin(), yaw.cos())
}

impl Steering {
    /// Steering of dog `index` of a crowd seeded with `seed`: the same pair
    /// always gives the same dog.
    pub fn new(seed: u64, index: usize) -> Self {
        let mut rng = Pcg32::seed_from_u64(seed ^ (index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let gait = match rng.next_u32() % 10 {
            0..=2 => Gait::Walk,
            3..=6 => Gait::Pace,
            _ => Gait::Trot,
        };
        let pace = uniform(&mut rng, 0.7, 1.0);
        // Pack places on a sunflower spiral behind the leader: about 2 m
        // apart whatever the pack's size, so resting dogs do not jostle (the
        // outer ones further behind); a little jitter so the pack does not
        // look like a pattern.
        let i = (index % crate::MAX_DOGS) as f32;
        let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
        let r = PACK_SPACING_M * (i + 1.5).sqrt();
        let jitter = Vec2::new(uniform(&mut rng, -0.3, 0.3), uniform(&mut rng, -0.3, 0.3));
        let pack_slot = Vec2::from_angle(i * golden) * r + jitter - Vec2::new(0.0, PACK_BEHIND_M + 0.5 * r);
        let mut s = Steering {
            mode: Mode::Pause,
            mode_left_s: 0.0,
            gait,
            pace,
            pack_slot,
            slack_m: uniform(&mut rng, 0.8, 1.8),
            jump_left_s: 0.0,
            next_jump_s: uniform(&mut rng, 8.0, 40.0),
            stuck_s: 0.0,
            longest_stuck_s: 0.0,
            rng,
        };
        // Dogs start their first choice at different moments.
        s.mode_left_s = s.uniform(0.2, 3.0);
        s
    }

    fn uniform(&mut self, lo: f32, hi: f32) -> f32 {
        uniform(&mut self.rng, lo, hi)
    }
    fn chance(&mut self, p: f32) -> bool {
        self.uniform(0.0, 1.0) < p
    }

    /// Seconds this dog has currently been stuck (wanting to move, not moving).
    pub fn stuck_s(&self) -> f32 {
        self.stuck_s
    }
    /// The longest it has been stuck.
    pub fn longest_stuck_s(&self) -> f32 {
        self.longest_stuck_s
    }
    /// The dog's preferred gait.
    pub fn gait(&self) -> Gait {
        self.gait
    }

    /// Picks what to do next when the current mode runs out.
    fn next_mode(&mut self, me: &DogState) {
        let heading = me.heading.x.atan2(me.heading.y);
        let was_moving = matches!(self.mode, Mode::Roam { .. } | Mode::Recover { .. });
        let (mode, seconds) = match was_moving && self.chance(0.45) {
            true => {
                let r = self.uniform(0.0, 1.0);
                if r < 0.2 {
                    (Mode::Hold(Action::Sit), self.uniform(3.0, 8.0))
                } else if r < 0.3 {
                    (Mode::Hold(Action::Lie), self.uniform(4.0, 10.0))
                } else if r < 0.36 {
                    (Mode::Hold(Action::Stand), self.uniform(1.5, 3.0))
                } else {
                    (Mode::Pause, self.uniform(1.0, 5.0))
                }
            }
            _ => (Mode::Roam { heading: heading + self.uniform(-1.2, 1.2) }, self.uniform(4.0, 14.0)),
        };
        self.mode = mode;
        self.mode_left_s = seconds;
    }

    /// This frame's control signal. `neighbours` are the other dogs (the
    /// dog itself may be among them: it is skipped by distance; those
    /// beyond [`STEERING_REACH_M`] may be left out), `leader`
    /// the user's dog. Allocates nothing.
    pub fn control<'a>(
        &mut self,
        me: &DogState,
        neighbours: impl IntoIterator<Item = &'a DogState>,
        leader: Option<&'a DogState>,
        behaviour: Behaviour,
        world: &WorldBound,
        dt: f32,
    ) -> ControlSignal {
        self.mode_left_s -= dt;
        if self.mode_left_s <= 0.0 {
            self.next_mode(me);
        }
        if let Mode::Roam { heading } = &mut self.mode {
            // The wander heading drifts like a random walk.
            *heading += uniform(&mut self.rng, -1.0, 1.0) * 1.5 * dt;
        }

        // Where to go, and how eagerly (deflection 0..1).
        let (mut goal, mut deflection, mut gait) = match (behaviour, leader, self.mode) {
            (_, _, Mode::Recover { heading }) => (yaw_dir(heading), 0.9, Gait::Trot),
            (Behaviour::Follow, Some(l), mode) => {
                let right = Vec2::new(-l.heading.y, l.heading.x);
                let slot = l.position + right * self.pack_slot.x + l.heading * self.pack_slot.y;
                let to = slot - me.position;
                let d = to.length();
                if d < self.slack_m {
                    // At its place: hold actions and pauses there, keep pace with a moving leader.
                    let keep = (l.speed_mps / Gait::Pace.speed_mps()).min(1.0);
                    match mode {
                        Mode::Hold(_) | Mode::Pause if keep < 0.3 => (Vec2::ZERO, 0.0, self.gait),
                        _ => (to + l.heading * keep, keep.max(0.25), leader_gait(l.speed_mps)),
                    }
                } else {
                    // Catch up: the further, the faster.
                    let gait = if d > 8.0 {
                        Gait::Canter
                    } else if d > 3.5 || l.speed_mps > 1.5 {
                        Gait::Trot
                    } else {
                        self.gait
                    };
                    (to, ((d - self.slack_m) / 2.0).clamp(0.4, 1.0), gait)
                }
            }
            (_, _, Mode::Roam { heading }) => (yaw_dir(heading), self.pace, self.gait),
            _ => (Vec2::ZERO, 0.0, self.gait),
        };
        let mut action = match self.mode {
            Mode::Hold(a) if deflection == 0.0 => Some(a),
            _ => None,
        };

        // Separation: neighbours inside the radius push, harder the closer.
        let mut push = Vec2::ZERO;
        let mut crowded = 0.0f32;
        let mut brake = 0.0f32;
        let my_velocity = me.heading * me.speed_mps;
        for other in neighbours.into_iter().chain(leader) {
            let now = me.position - other.position;
            if now.length_squared() < 1e-8 || now.length_squared() > 9.0 * SEPARATION_RADIUS_M * SEPARATION_RADIUS_M {
                continue; // itself, or far away
            }
            // The network answers with a lag: look at where both will be shortly, too.
            let soon = now + (my_velocity - other.heading * other.speed_mps) * LOOK_AHEAD_S;
            let away = if soon.length_squared() < now.length_squared() { soon } else { now };
            let d = away.length();
            if d < SEPARATION_RADIUS_M {
                let w = (SEPARATION_RADIUS_M - d) / SEPARATION_RADIUS_M;
                push += away / d.max(1e-3) * w * 4.0;
                crowded = crowded.max(w);
                // Someone ahead: slow down rather than walk into them.
                if me.heading.dot(-now) > 0.0 {
                    brake = brake.max(w);
                }
            }
        }
        // The world's edge: turn back inward before reaching it.
        let inside = world.half_extent_m - me.position.abs().max_element();
        if inside < EDGE_MARGIN_M {
            let inward = -me.position.normalize_or_zero();
            push += inward * (1.0 - inside / EDGE_MARGIN_M).clamp(0.0, 1.0) * 3.0;
            if let Mode::Roam { heading } = &mut self.mode {
                *heading = inward.x.atan2(inward.y);
            }
        }
        if push.length_squared() > 0.04 {
            goal = goal.normalize_or_zero() * deflection.max(0.3) + push;
            deflection = (deflection.max(crowded * 0.6) * (1.0 - 0.7 * brake)).max(0.3);
            // Being jostled interrupts an action.
            if crowded > 0.5 {
                action = None;
            }
            if gait == Gait::Canter && crowded > 0.3 {
                gait = Gait::Trot;
            }
        }

        // Stuck: wanting to move but not moving, for a while → head off elsewhere.
        let wants_to_move = deflection > 0.0 && goal.length_squared() > 1e-6;
        if wants_to_move && me.speed_mps < STUCK_SPEED_MPS {
            self.stuck_s += dt;
        } else {
            self.stuck_s = 0.0;
        }
        self.longest_stuck_s = self.longest_stuck_s.max(self.stuck_s);
        if self.stuck_s > STUCK_AFTER_S && !matches!(self.mode, Mode::Recover { .. }) {
            let away = if push.length_squared() > 1e-6 { push } else { -goal };
            let heading = away.x.atan2(away.y) + self.uniform(-0.8, 0.8);
            self.mode = Mode::Recover { heading };
            self.mode_left_s = self.uniform(1.5, 3.0);
        }

        // Occasional running jumps.
        if self.jump_left_s > 0.0 {
            self.jump_left_s -= dt;
            if wants_to_move {
                action = Some(Action::Jump);
            }
        } else if wants_to_move && me.speed_mps > 1.0 && crowded == 0.0 {
            self.next_jump_s -= dt;
            if self.next_jump_s <= 0.0 {
                self.jump_left_s = 0.7;
                self.next_jump_s = self.uniform(10.0, 45.0);
            }
        }

        if !wants_to_move {
            return ControlSignal { move_dir: Vec2::ZERO, turn: 0.0, gait, action };
        }
        // Into the dog's frame: forward along its heading, turn toward the goal.
        let dir = goal.normalize_or_zero();
        let right = Vec2::new(-me.heading.y, me.heading.x);
        let angle = dir.dot(right).atan2(dir.dot(me.heading));
        let turn = if angle.abs() < 4f32.to_radians() { 0.0 } else { (angle / 45f32.to_radians()).clamp(-1.0, 1.0) };
        // Slow down for sharp turns, as a dog would.
        let forward = deflection.min(1.0) * (1.0 - 0.5 * (angle.abs() / std::f32::consts::PI));
        ControlSignal { move_dir: Vec2::new(0.0, forward), turn, gait, action }
    }
}

/// A gait that keeps up with the leader's speed.
fn leader_gait(speed_mps: f32) -> Gait {
    if speed_mps > 3.0 {
        Gait::Canter
    } else if speed_mps > 1.5 {
        Gait::Trot
    } else if speed_mps > 0.9 {
        Gait::Pace
    } else {
        Gait::Walk
    }
}

fn uniform(rng: &mut Pcg32, lo: f32, hi: f32) -> f32 {
    // 24 random bits: every f32 step in [0, 1).
    let u = (rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32;
    lo + (hi - lo) * u
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dog(x: f32, z: f32) -> DogState {
        DogState { position: Vec2::new(x, z), heading: Vec2::Y, speed_mps: 1.0 }
    }
    const WORLD: WorldBound = WorldBound { half_extent_m: 50.0 };

    #[test]
    fn same_seed_same_signals_other_seed_differs() {
        let run = |seed| {
            let mut s = Steering::new(seed, 3);
            (0..600)
                .map(|_| s.control(&dog(0.0, 0.0), &[], None, Behaviour::Wander, &WORLD, 1.0 / motion::MANN_FPS))
                .collect::<Vec<_>>()
        };
        assert_eq!(run(1), run(1));
        assert_ne!(run(1), run(2));
    }

    #[test]
    fn a_close_neighbour_pushes_away() {
        let mut s = Steering::new(0, 0);
        // The neighbour 0.4 m to the dog's right (−x for a +z heading): it should turn left (negative turn).
        let c = s.control(&dog(0.0, 0.0), &[dog(-0.4, 0.0)], None, Behaviour::Wander, &WORLD, 1.0 / motion::MANN_FPS);
        assert!(c.turn < 0.0, "{c:?}");
        assert!(c.move_dir.y > 0.0, "{c:?}");
    }

    #[test]
    fn near_the_edge_dogs_turn_inward() {
        let mut s = Steering::new(5, 1);
        // At the +z edge heading +z: turning back either way is fine, but it must turn hard.
        let c = s.control(&dog(0.0, 49.5), &[], None, Behaviour::Wander, &WORLD, 1.0 / motion::MANN_FPS);
        assert!(c.turn.abs() > 0.9, "{c:?}");
    }

    #[test]
    fn followers_head_for_the_leader() {
        let mut s = Steering::new(9, 4);
        let leader = DogState { position: Vec2::new(20.0, 0.0), heading: Vec2::Y, speed_mps: 2.0 };
        let c = s.control(&dog(0.0, 0.0), &[], Some(&leader), Behaviour::Follow, &WORLD, 1.0 / motion::MANN_FPS);
        // The leader is at +x, the dog's left: a left (negative) turn, at speed.
        assert!(c.turn < -0.5 && c.move_dir.y > 0.3, "{c:?}");
        assert_eq!(c.gait, Gait::Canter);
    }
}
