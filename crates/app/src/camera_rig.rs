//! Camera presets — follow, side, top, free orbit — and smooth blends
//! between them. Each frame a preset names where the camera should be
//! (target, yaw, pitch, distance) for the dog's current position and
//! heading; the camera moves there through critically damped springs, so
//! a switch never jumps, never overshoots, and ends in about a second at
//! any frame rate.

use glam::Vec3;
use renderer::OrbitCamera;

/// Where the camera looks from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CameraPreset {
    /// Behind the dog and a little to its left, turning with it.
    Follow,
    /// From the dog's left, level with it: the gait in profile.
    Side,
    /// From above, the dog's heading up the screen.
    Top,
    /// The user's own orbit (drag, wheel, right stick); the target follows
    /// the dog while *follow camera* is on.
    Free,
}

impl CameraPreset {
    /// In the order of their keys (1–4) and of the C key's cycle.
    pub const ALL: [CameraPreset; 4] =
        [CameraPreset::Follow, CameraPreset::Side, CameraPreset::Top, CameraPreset::Free];

    pub fn name(self) -> &'static str {
        match self {
            CameraPreset::Follow => "follow",
            CameraPreset::Side => "side",
            CameraPreset::Top => "top",
            CameraPreset::Free => "free",
        }
    }

    /// Its button's text: the key and the name.
    pub fn label(self) -> &'static str {
        match self {
            CameraPreset::Follow => "1 follow",
            CameraPreset::Side => "2 side",
            CameraPreset::Top => "3 top",
            CameraPreset::Free => "4 free",
        }
    }

    /// The preset's key: 1, 2, 3, 4.
    pub fn key(self) -> char {
        (b'1' + self as u8) as char
    }

    /// The next preset of the C key's cycle.
    pub fn next(self) -> CameraPreset {
        CameraPreset::ALL[(self as usize + 1) % CameraPreset::ALL.len()]
    }

    /// Parses a preset name (as the `--camera` option takes it).
    pub fn parse(s: &str) -> Result<CameraPreset, String> {
        CameraPreset::ALL.into_iter().find(|p| p.name() == s).ok_or_else(|| {
            let names: Vec<_> = CameraPreset::ALL.iter().map(|p| p.name()).collect();
            format!("camera preset '{s}' is not one of {}", names.join(", "))
        })
    }
}

/// What the camera frames this frame: the point to look at, the dog's
/// forward direction (horizontal, need not be unit length) and velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Subject {
    pub focus: Vec3,
    pub forward: Vec3,
    pub velocity: Vec3,
}

/// An orbit around the target.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Orbit {
    yaw_rad: f32,
    pitch_rad: f32,
    distance_m: f32,
}

/// Angular frequency of the blend springs (1/s): a switch covers 95 % of
/// the way in 0.6 s and 99.9 % in 1.1 s. The dog's position is followed by
/// the same spring, aimed ahead of the dog by the spring's lag at its
/// velocity (2v/ω), so that a dog at a steady speed stays centred.
pub const BLEND_OMEGA: f32 = 8.0;
/// `OrbitCamera::orbit`'s pitch limits, kept by the free orbit too.
const PITCH_LIMIT_RAD: f32 = 1.45;

/// The camera and the presets' state. The app owns one; the viewport and
/// the gamepad steer it through [`CameraRig::orbit`] and [`CameraRig::zoom`].
#[derive(Clone, Debug)]
pub struct CameraRig {
    pub camera: OrbitCamera,
    preset: CameraPreset,
    /// The free orbit's yaw, pitch and distance, kept while another preset
    /// is shown so that choosing *free* again returns to it.
    free: Orbit,
    /// The wheel's zoom of the other presets (multiplies their distances).
    zoom: f32,
    /// Spring velocities: target x, y, z, yaw, pitch, distance.
    velocity: [f32; 6],
}

impl CameraRig {
    /// A rig showing the free orbit of `camera`.
    pub fn new(camera: OrbitCamera) -> CameraRig {
        let free = Orbit { yaw_rad: camera.yaw_rad, pitch_rad: camera.pitch_rad, distance_m: camera.distance_m };
        CameraRig { camera, preset: CameraPreset::Free, free, zoom: 1.0, velocity: [0.0; 6] }
    }

    pub fn preset(&self) -> CameraPreset {
        self.preset
    }

    /// Blends to `preset` from wherever the camera is (mid-blend included).
    pub fn select(&mut self, preset: CameraPreset) {
        self.preset = preset;
    }

    /// Puts the camera where its preset wants it for `subject`, at rest (no blend).
    pub fn snap(&mut self, subject: &Subject, follow: bool) {
        let (target, orbit) = self.goal(subject, follow);
        let c = &mut self.camera;
        c.target = target;
        c.yaw_rad = c.yaw_rad + wrap_pi(orbit.yaw_rad - c.yaw_rad);
        c.pitch_rad = orbit.pitch_rad;
        c.distance_m = orbit.distance_m;
        self.velocity = [0.0; 6];
    }

    /// The user turns the camera (drag, right stick): directly, no blend.
    /// In a preset other than *free* this switches to the free orbit from
    /// where the camera is now.
    pub fn orbit(&mut self, d_yaw_rad: f32, d_pitch_rad: f32) {
        if d_yaw_rad == 0.0 && d_pitch_rad == 0.0 {
            return;
        }
        if self.preset != CameraPreset::Free {
            self.preset = CameraPreset::Free;
            let c = &self.camera;
            self.free = Orbit { yaw_rad: c.yaw_rad, pitch_rad: c.pitch_rad, distance_m: c.distance_m };
            // The user has the camera now: the blend's swing stops.
            self.velocity[3..].fill(0.0);
        }
        self.camera.orbit(d_yaw_rad, d_pitch_rad);
        self.free.yaw_rad += d_yaw_rad;
        self.free.pitch_rad = (self.free.pitch_rad + d_pitch_rad).clamp(-PITCH_LIMIT_RAD, PITCH_LIMIT_RAD);
    }

    /// The wheel: multiplies the distance (`factor` < 1 moves closer), directly.
    pub fn zoom(&mut self, factor: f32) {
        let before = self.camera.distance_m;
        self.camera.zoom(factor);
        // The clamped factor, so the goal moves exactly as the camera did.
        let applied = self.camera.distance_m / before;
        match self.preset {
            CameraPreset::Free => self.free.distance_m = (self.free.distance_m * applied).clamp(0.2, 100.0),
            _ => self.zoom = (self.zoom * applied).clamp(0.1, 20.0),
        }
    }

    /// Moves the camera `dt_s` towards its preset's view of `subject`.
    /// `follow`: whether the free orbit's target follows the dog.
    pub fn update(&mut self, subject: &Subject, follow: bool, dt_s: f32) {
        if dt_s <= 0.0 {
            return;
        }
        let (target, orbit) = self.goal(subject, follow);
        let c = &mut self.camera;
        let v = &mut self.velocity;
        for (axis, goal) in [target.x, target.y, target.z].into_iter().enumerate() {
            c.target[axis] = spring(c.target[axis], &mut v[axis], goal, dt_s);
        }
        // The shortest way round: yaw is unbounded (orbiting adds to it).
        let yaw_goal = c.yaw_rad + wrap_pi(orbit.yaw_rad - c.yaw_rad);
        c.yaw_rad = spring(c.yaw_rad, &mut v[3], yaw_goal, dt_s);
        c.pitch_rad = spring(c.pitch_rad, &mut v[4], orbit.pitch_rad, dt_s);
        c.distance_m = spring(c.distance_m, &mut v[5], orbit.distance_m, dt_s);
    }

    /// Where the preset wants the camera now.
    fn goal(&self, subject: &Subject, follow: bool) -> (Vec3, Orbit) {
        let f = Vec3::new(subject.forward.x, 0.0, subject.forward.z);
        let f = if f.length_squared() > 1e-8 { f.normalize() } else { Vec3::Z };
        // Yaw whose eye sits along `dir` from the target (`OrbitCamera::eye`).
        let yaw_towards = |dir: Vec3| dir.x.atan2(dir.z);
        let behind = yaw_towards(-f);
        // The dog's left: +x when it faces +z (its right is −x).
        let left = yaw_towards(Vec3::new(f.z, 0.0, -f.x));
        let z = self.zoom;
        // A critically damped spring trails a steady motion by 2v/ω.
        let v = subject.velocity;
        let lead = Vec3::new(v.x, 0.0, v.z) * (2.0 / BLEND_OMEGA);
        let focus = subject.focus + lead;
        match self.preset {
            CameraPreset::Follow => (focus, Orbit { yaw_rad: behind + 0.45, pitch_rad: 0.32, distance_m: 3.0 * z }),
            CameraPreset::Side => (focus, Orbit { yaw_rad: left, pitch_rad: 0.08, distance_m: 3.2 * z }),
            CameraPreset::Top => (focus, Orbit { yaw_rad: behind, pitch_rad: 1.4, distance_m: 4.5 * z }),
            CameraPreset::Free => (if follow { focus } else { self.camera.target }, self.free),
        }
    }
}

/// One step of a critically damped spring pulling `x` (with velocity `v`)
/// towards a fixed `goal`: the exact solution over `dt_s`, so the result
/// does not depend on how the time is split into frames. From rest it
/// approaches `goal` monotonically: `x(t) = goal + (x₀ − goal)(1 + ωt)e^(−ωt)`.
fn spring(x: f32, v: &mut f32, goal: f32, dt_s: f32) -> f32 {
    let w = BLEND_OMEGA;
    let x0 = x - goal;
    let decay = (-w * dt_s).exp();
    let a = (*v + w * x0) * dt_s;
    *v = (*v - w * a) * decay;
    goal + (x0 + a) * decay
}

/// `a` wrapped into (−π, π].
fn wrap_pi(a: f32) -> f32 {
    let tau = std::f32::consts::TAU;
    let r = a.rem_euclid(tau);
    if r > std::f32::consts::PI { r - tau } else { r }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn start() -> CameraRig {
        CameraRig::new(OrbitCamera { distance_m: 2.6, pitch_rad: 0.3, yaw_rad: 0.8, ..OrbitCamera::default() })
    }

    const DOG: Subject = Subject { focus: Vec3::new(0.0, 0.35, 0.0), forward: Vec3::Z, velocity: Vec3::ZERO };

    fn state(c: &OrbitCamera) -> [f32; 6] {
        [c.target.x, c.target.y, c.target.z, c.yaw_rad, c.pitch_rad, c.distance_m]
    }

    /// The preset's resting camera for `subject`.
    fn goal_of(preset: CameraPreset, subject: &Subject) -> [f32; 6] {
        let mut rig = start();
        rig.select(preset);
        rig.snap(subject, true);
        state(&rig.camera)
    }

    #[test]
    fn presets_look_at_the_dog_from_behind_the_side_and_above() {
        let dog =
            Subject { focus: Vec3::new(2.0, 0.35, -1.0), forward: Vec3::new(1.0, 0.0, 0.0), velocity: Vec3::ZERO };
        let eye = |p| {
            let mut rig = start();
            rig.select(p);
            rig.snap(&dog, true);
            assert_eq!(rig.camera.target, dog.focus);
            rig.camera.eye() - dog.focus
        };
        let behind = eye(CameraPreset::Follow);
        assert!(behind.x < -1.5 && behind.y > 0.5, "follow sits behind the dog (facing +x), above it: {behind}");
        let side = eye(CameraPreset::Side);
        // Right of +z is −x, so right of +x is +z and its left −z.
        assert!(side.z < -2.5 && side.x.abs() < 0.1 && side.y.abs() < 0.5, "side is level, on the left: {side}");
        let top = eye(CameraPreset::Top);
        assert!(top.y > 4.0 && top.x < 0.0, "top looks down, heading up the screen: {top}");
    }

    #[test]
    fn a_blend_starts_smoothly_never_overshoots_and_converges_in_about_a_second() {
        for (from, to) in [(CameraPreset::Free, CameraPreset::Side), (CameraPreset::Side, CameraPreset::Top)] {
            let mut rig = start();
            rig.select(from);
            rig.snap(&DOG, true);
            let a = state(&rig.camera);
            let b = goal_of(to, &DOG);
            rig.select(to);
            let mut prev = a;
            let mut max_step = [0.0f32; 6];
            for frame in 0..90 {
                rig.update(&DOG, true, 1.0 / 60.0);
                let now = state(&rig.camera);
                for i in 0..6 {
                    let total = b[i] - a[i];
                    // Monotone: each frame moves towards the goal and never past it.
                    assert!((now[i] - prev[i]) * total >= -1e-6, "{from:?}→{to:?} axis {i} turned back at {frame}");
                    assert!((now[i] - b[i]) * total <= 1e-5, "{from:?}→{to:?} axis {i} overshot at {frame}");
                    max_step[i] = max_step[i].max((now[i] - prev[i]).abs());
                    if frame == 0 {
                        // No jump: the first frame covers under 1 % of the way.
                        assert!((now[i] - a[i]).abs() <= 0.01 * total.abs() + 1e-6, "axis {i} jumped");
                    }
                }
                prev = now;
            }
            for i in 0..6 {
                let total = (b[i] - a[i]).abs();
                assert!((prev[i] - b[i]).abs() <= 0.002 * total + 1e-5, "axis {i} not there after 1.5 s");
                // The fastest frame moves at most ωT/e ≈ 5 % of the way.
                assert!(max_step[i] <= 0.06 * total + 1e-6, "axis {i}: a step of {} of {total}", max_step[i]);
            }
            assert!(b[4] != a[4] || b[3] != a[3], "the presets differ");
        }
    }

    #[test]
    fn blends_do_not_depend_on_the_frame_rate() {
        let mut fast = start();
        let mut slow = start();
        fast.select(CameraPreset::Top);
        slow.select(CameraPreset::Top);
        for _ in 0..30 {
            fast.update(&DOG, true, 1.0 / 60.0);
        }
        for _ in 0..5 {
            slow.update(&DOG, true, 0.1);
        }
        let (f, s) = (state(&fast.camera), state(&slow.camera));
        for i in 0..6 {
            assert!((f[i] - s[i]).abs() < 1e-3, "axis {i}: 60 fps {} vs 10 fps {}", f[i], s[i]);
        }
        // Half a second in: well under way but not there yet.
        let (a, b) = (state(&start().camera), goal_of(CameraPreset::Top, &DOG));
        let done = (f[4] - a[4]) / (b[4] - a[4]);
        assert!(done > 0.8 && done < 0.95, "pitch {done:.3} of the way after 0.5 s");
    }

    #[test]
    fn switching_mid_blend_keeps_the_motion_continuous() {
        let mut rig = start();
        rig.select(CameraPreset::Top);
        for _ in 0..15 {
            rig.update(&DOG, true, 1.0 / 60.0);
        }
        let before = state(&rig.camera);
        rig.update(&DOG, true, 1.0 / 60.0);
        let mid = state(&rig.camera);
        rig.select(CameraPreset::Side);
        rig.update(&DOG, true, 1.0 / 60.0);
        let after = state(&rig.camera);
        for i in 0..6 {
            // The frame after the switch moves no further than the motion under way plus one frame's pull.
            let under_way = (mid[i] - before[i]).abs();
            assert!((after[i] - mid[i]).abs() <= under_way + 0.02, "axis {i} jumped at the switch");
        }
    }

    #[test]
    fn yaw_blends_the_short_way_round() {
        let mut rig = start();
        // Many turns of orbiting leave yaw far from (−π, π].
        rig.orbit(4.0 * std::f32::consts::TAU, 0.0);
        let yaw = rig.camera.yaw_rad;
        rig.select(CameraPreset::Follow);
        for _ in 0..120 {
            rig.update(&DOG, true, 1.0 / 60.0);
        }
        let d = rig.camera.yaw_rad - yaw;
        assert!(d.abs() <= std::f32::consts::PI, "turned {d} rad to reach the follow view");
        assert!(wrap_pi(rig.camera.yaw_rad - (std::f32::consts::PI + 0.45)).abs() < 1e-3);
    }

    #[test]
    fn dragging_takes_over_in_the_free_orbit_and_the_free_view_is_kept() {
        let mut rig = start();
        rig.select(CameraPreset::Side);
        for _ in 0..120 {
            rig.update(&DOG, true, 1.0 / 60.0);
        }
        let side = rig.camera;
        rig.orbit(0.3, 0.0);
        assert_eq!(rig.preset(), CameraPreset::Free, "a drag in a preset is a free orbit");
        assert!((rig.camera.yaw_rad - side.yaw_rad - 0.3).abs() < 1e-6, "the drag turns the camera at once");
        rig.update(&DOG, true, 1.0 / 60.0);
        assert!((rig.camera.yaw_rad - side.yaw_rad - 0.3).abs() < 1e-4, "and it stays where it was dragged");
        rig.zoom(0.5);
        assert!((rig.camera.distance_m - side.distance_m * 0.5).abs() < 1e-4);
        let free = rig.camera;
        // Away to the top view and back: the free orbit comes back as left.
        rig.select(CameraPreset::Top);
        for _ in 0..120 {
            rig.update(&DOG, true, 1.0 / 60.0);
        }
        rig.select(CameraPreset::Free);
        for _ in 0..120 {
            rig.update(&DOG, true, 1.0 / 60.0);
        }
        for (a, b) in state(&rig.camera).into_iter().zip(state(&free)) {
            assert!((a - b).abs() < 1e-3, "{:?} vs {:?}", rig.camera, free);
        }
        // The wheel in a preset zooms that preset.
        rig.select(CameraPreset::Follow);
        rig.snap(&DOG, true);
        let d = rig.camera.distance_m;
        rig.zoom(2.0);
        rig.update(&DOG, true, 1.0 / 60.0);
        assert!((rig.camera.distance_m - 2.0 * d).abs() < 1e-3, "{} vs {}", rig.camera.distance_m, 2.0 * d);
    }

    #[test]
    fn presets_have_keys_names_and_a_cycle() {
        let keys: String = CameraPreset::ALL.iter().map(|p| p.key()).collect();
        assert_eq!(keys, "1234");
        let mut p = CameraPreset::Follow;
        for _ in 0..4 {
            assert_eq!(CameraPreset::parse(p.name()), Ok(p));
            assert_eq!(p.label(), format!("{} {}", p.key(), p.name()));
            p = p.next();
        }
        assert_eq!(p, CameraPreset::Follow);
        assert!(CameraPreset::parse("orbit").unwrap_err().contains("follow, side, top, free"));
    }

    #[test]
    fn a_dog_at_a_steady_speed_stays_centred() {
        let mut rig = start();
        rig.select(CameraPreset::Follow);
        let v = Vec3::new(0.0, 0.0, 3.0);
        let mut dog = Subject { velocity: v, ..DOG };
        rig.snap(&dog, true);
        for _ in 0..180 {
            dog.focus += v / 60.0;
            rig.update(&dog, true, 1.0 / 60.0);
        }
        let off = rig.camera.target - dog.focus;
        // What is left is half a frame's motion (the goal is held over each step); without the lead 2v/ω = 0.75 m.
        assert!(off.length() < 0.03, "the camera trails a dog at 3 m/s by {off}");
    }
}
