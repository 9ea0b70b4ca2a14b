//! Paw contact from what the motion does, and the displayed paw's
//! hand-over between planted and free.
//!
//! The network's paws rarely stop dead: they skim in, slide a few
//! millimetres a frame and roll out, and at some gaits never get below the
//! training labels' 0.3 m/s (at a canter the left hind paw is never flagged).
//! So the detector judges each paw by its height above its own *stance
//! level* (the lowest point of its last stance) and by its horizontal speed
//! against the body's, with hysteresis ([`ContactRules`]):
//!
//! - **touchdown** (only while armed): within `touchdown_m` of the stance
//!   level and slower than `touchdown_speed_mps + touchdown_speed_per_body ×`
//!   the body's speed — or the labels' thresholds (the network's contact
//!   flag, [`motion::ContactThresholds`]) would enter contact, which also
//!   finds the first stance at a new stance level;
//! - **lift-off**: more than `liftoff_m` above the stance level;
//! - **re-arm**: after a lift-off the paw may touch down again only once it
//!   has swung for `min_swing_s` and risen above `rearm_m`, or after
//!   `rearm_timeout_s` (a paw shuffling without lifting): a paw that wobbles
//!   inside one stance does not touch down twice.
//!
//! The displayed paw ([`PawLock`]) stops where it is shown at touchdown (no
//! jump: the anchor is the displayed position), stays there until lift-off,
//! and is then handed back to the network's paw over about `release_s`
//! (a critically damped offset, so it leaves at rest). Its height is the
//! network paw's height above its stance level, on the display's ground:
//! the network's stance level (which differs per paw and gait by a few
//! millimetres, and which fixed bone lengths shift) becomes the ground, so
//! the displayed paw is low exactly while the network's paw is.

use glam::{Vec2, Vec3};
use motion::{ContactThresholds, MANN_FPS};

use crate::settings::{ContactRules, PostSettings};

/// The contact detector of one paw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PawContact {
    contact: bool,
    armed: bool,
    /// Time since the last lift-off, seconds.
    swing_s: f32,
    /// The lowest height of the current or last stance (NaN before the first frame).
    level_m: f32,
}

impl Default for PawContact {
    fn default() -> Self {
        PawContact { contact: false, armed: true, swing_s: f32::INFINITY, level_m: f32::NAN }
    }
}

impl PawContact {
    /// In contact after the last update.
    pub fn contact(&self) -> bool {
        self.contact
    }

    /// The paw's stance level (world height of the network's paw), NaN before the first update.
    pub fn level_m(&self) -> f32 {
        self.level_m
    }

    /// One frame of the network's paw: `paw` now, `previous` one frame
    /// (`dt` seconds) before, the body moving at `body_speed_mps`;
    /// `ground_m` is the height of a paw standing on the network's ground
    /// (for the labels' thresholds). Returns the contact state.
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        rules: &ContactRules,
        flag: &ContactThresholds,
        ground_m: f32,
        paw: Vec3,
        previous: Vec3,
        body_speed_mps: f32,
        dt: f32,
    ) -> bool {
        if !paw.is_finite() || !previous.is_finite() || dt <= 0.0 {
            return self.contact;
        }
        if !self.level_m.is_finite() {
            self.level_m = paw.y;
        }
        let step = paw - previous;
        let horizontal_mps = Vec2::new(step.x, step.z).length() / dt;
        // The labels would enter contact here (their hysteresis is not kept:
        // held, it would plant a paw hovering up to 5 cm high).
        let flagged = flag.next(false, paw.y - ground_m, step.length() / dt);
        let above = paw.y - self.level_m;
        if self.contact {
            self.level_m = self.level_m.min(paw.y);
            if above > rules.liftoff_m {
                self.contact = false;
                self.armed = false;
                self.swing_s = 0.0;
            }
        } else {
            self.swing_s += dt;
            if (above > rules.rearm_m && self.swing_s >= rules.min_swing_s) || self.swing_s >= rules.rearm_timeout_s {
                self.armed = true;
            }
            let slow = horizontal_mps < rules.touchdown_speed_mps + rules.touchdown_speed_per_body * body_speed_mps;
            if self.armed && ((above < rules.touchdown_m && slow) || flagged) {
                self.contact = true;
                self.level_m = paw.y;
            }
        }
        self.contact
    }

    /// Ends the stance now (the leg cannot hold the paw), as a lift-off.
    pub fn lift_off(&mut self) {
        if self.contact {
            self.contact = false;
            self.armed = false;
            self.swing_s = 0.0;
        }
    }
}

/// Contact and display lock of one paw: where the displayed paw goes.
///
/// Planted, the displayed paw stays at its anchor. Released, it is the
/// network's paw plus an offset that starts as the gap between the two and
/// closes like a critically damped spring: the displayed paw leaves at rest
/// (no velocity jump) and catches up without overshoot, at a pace set by
/// the gap rather than by how far the network's paw has swung.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PawLock {
    detector: PawContact,
    /// Where the paw is held (horizontal, world x and z).
    anchor: Vec2,
    /// Displayed minus network paw (horizontal) while released, and its rate.
    offset: Vec2,
    offset_rate: Vec2,
    /// The network paw last frame (horizontal), for its velocity at lift-off.
    last_free: Vec2,
    /// The stance level the displayed height is measured from: follows the
    /// detector's, eased so a new level does not make the paw jump.
    shown_level_m: f32,
}

impl Default for PawLock {
    fn default() -> Self {
        PawLock {
            detector: PawContact::default(),
            anchor: Vec2::ZERO,
            offset: Vec2::ZERO,
            offset_rate: Vec2::ZERO,
            last_free: Vec2::NAN,
            shown_level_m: f32::NAN,
        }
    }
}

impl PawLock {
    /// In contact after the last step.
    pub fn contact(&self) -> bool {
        self.detector.contact()
    }

    /// Moves the held anchor (and the paw's memory) with a character that
    /// is shifted as a whole.
    pub fn translate(&mut self, d: Vec2) {
        self.anchor += d;
        self.last_free += d;
    }

    /// The detector.
    pub fn detector(&self) -> &PawContact {
        &self.detector
    }

    /// Lets go of a held paw that the leg could only bring to `reached`
    /// (world; the anchor is out of reach, e.g. as the body takes off): it
    /// is handed back to the network's paw from there, as after a lift-off.
    pub fn release_at(&mut self, reached: Vec3) {
        if self.detector.contact() {
            self.detector.lift_off();
            self.offset = Vec2::new(reached.x, reached.z) - self.last_free;
        }
    }

    /// One 60 Hz frame. `paw` and `previous` are the network's paw now and
    /// a frame before, `body_speed_mps` the body's horizontal speed,
    /// `shown` the paw as displayed before locking (the network's, or with
    /// fixed bone lengths), `ground(xz)` the height of a displayed paw
    /// standing on the ground at `xz`. Returns the displayed paw's goal.
    pub fn step(
        &mut self,
        s: &PostSettings,
        paw: Vec3,
        previous: Vec3,
        body_speed_mps: f32,
        shown: Vec3,
        ground: impl Fn(Vec2) -> f32,
    ) -> Vec3 {
        let dt = 1.0 / MANN_FPS;
        let was = self.detector.contact();
        let contact = self.detector.update(&s.detector, &s.thresholds, s.ground_m, paw, previous, body_speed_mps, dt);
        let free = Vec2::new(shown.x, shown.z);
        let free_velocity = if self.last_free.is_finite() { (free - self.last_free) / dt } else { Vec2::ZERO };
        self.last_free = free;
        let xz = if contact {
            if !was {
                // Held where it is displayed now (mid-release: network paw plus offset), so it does not jump.
                self.anchor = free + self.offset;
            }
            let off = self.anchor - free;
            let drift = off.length();
            if drift > s.max_drift_m {
                // The network's paw slid away: the anchor follows on a leash rather than over-stretch the leg.
                self.anchor -= off * ((drift - s.max_drift_m) / drift);
            }
            self.offset = self.anchor - free;
            self.offset_rate = -free_velocity;
            self.anchor
        } else {
            // Critically damped: offset (1 + ωt)·e^(−ωt) is down to 10 % at ωt = 3.9.
            let w = 3.9 / s.release_s.max(dt);
            let decay = (-w * dt).exp();
            let (e, r) = (self.offset, self.offset_rate);
            self.offset = (e + (r + w * e) * dt) * decay;
            self.offset_rate = (r - w * (r + w * e) * dt) * decay;
            free + self.offset
        };

        let level = self.detector.level_m();
        if !self.shown_level_m.is_finite() {
            self.shown_level_m = level;
        }
        self.shown_level_m += (level - self.shown_level_m) * (dt / s.level_ease_s.max(dt)).min(1.0);
        let height = if self.shown_level_m.is_finite() && paw.y.is_finite() {
            (paw.y - self.shown_level_m).max(0.0)
        } else {
            0.0
        };
        Vec3::new(xz.x, ground(xz) + height, xz.y)
    }
}
