//! Key postures of the dog in root space (x left, y up, z forward; metres
//! and degrees) and their blends. Values are set by eye from the dog's
//! anatomy and checked against `poses/reference-poses.json` (see
//! `docs/synthetic-data.md`), never copied from it.

/// One posture: torso angles, hips height, where the paws rest and how the
/// lowest limb segments point. Every field blends linearly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Posture {
    /// Height of the Hips joint (the tail root) above the ground.
    pub hips_y: f32,
    /// Pelvis pitch, nose up positive.
    pub pelvis_pitch_deg: f32,
    /// Elevation of the bones Hips→Spine1, Spine1→Neck, Neck→Head, Head→nose.
    pub spine_deg: f32,
    pub chest_deg: f32,
    pub neck_deg: f32,
    pub head_deg: f32,
    /// Fore paws: half track width, forward position, height above the ground.
    pub fore_x: f32,
    pub fore_z: f32,
    pub fore_y: f32,
    /// Hind paws, as the fore paws.
    pub hind_x: f32,
    pub hind_z: f32,
    pub hind_y: f32,
    /// Lowest segment (wrist→paw, hock→paw): angle from straight down, toes forward positive.
    pub fore_low_deg: f32,
    pub hind_low_deg: f32,
    /// 1 where the paws bear weight (on the ground), 0 where they are lifted.
    pub fore_contact: f32,
    pub hind_contact: f32,
    /// Tail elevation of its two bones.
    pub tail_deg: f32,
    pub tail_tip_deg: f32,
    /// Where the knees point besides forward: outwards and upwards (a sitting
    /// or lying dog splays its knees; the captures show them wide of the hips).
    pub knee_out: f32,
    pub knee_up: f32,
    /// How far the tail sweeps to one side when at rest (degrees; the side is chosen per episode).
    pub tail_side_deg: f32,
    /// Forward shift of the hips when entering this posture (rearing up and
    /// sitting move the hips back over the hind paws).
    pub root_shift_z: f32,
}

impl Posture {
    pub fn lerp(&self, o: &Posture, t: f32) -> Posture {
        let l = |a: f32, b: f32| a + (b - a) * t;
        Posture {
            hips_y: l(self.hips_y, o.hips_y),
            pelvis_pitch_deg: l(self.pelvis_pitch_deg, o.pelvis_pitch_deg),
            spine_deg: l(self.spine_deg, o.spine_deg),
            chest_deg: l(self.chest_deg, o.chest_deg),
            neck_deg: l(self.neck_deg, o.neck_deg),
            head_deg: l(self.head_deg, o.head_deg),
            fore_x: l(self.fore_x, o.fore_x),
            fore_z: l(self.fore_z, o.fore_z),
            fore_y: l(self.fore_y, o.fore_y),
            hind_x: l(self.hind_x, o.hind_x),
            hind_z: l(self.hind_z, o.hind_z),
            hind_y: l(self.hind_y, o.hind_y),
            fore_low_deg: l(self.fore_low_deg, o.fore_low_deg),
            hind_low_deg: l(self.hind_low_deg, o.hind_low_deg),
            fore_contact: l(self.fore_contact, o.fore_contact),
            hind_contact: l(self.hind_contact, o.hind_contact),
            tail_deg: l(self.tail_deg, o.tail_deg),
            tail_tip_deg: l(self.tail_tip_deg, o.tail_tip_deg),
            knee_out: l(self.knee_out, o.knee_out),
            knee_up: l(self.knee_up, o.knee_up),
            tail_side_deg: l(self.tail_side_deg, o.tail_side_deg),
            root_shift_z: l(self.root_shift_z, o.root_shift_z),
        }
    }

    /// Where paw `i` (fore left, fore right, hind left, hind right) rests, in root space.
    pub fn paw(&self, i: usize) -> glam::Vec3 {
        let side = if i.is_multiple_of(2) { 1.0 } else { -1.0 };
        if i < 2 {
            glam::Vec3::new(side * self.fore_x, self.fore_y, self.fore_z)
        } else {
            glam::Vec3::new(side * self.hind_x, self.hind_y, self.hind_z)
        }
    }

    pub fn contact(&self, i: usize) -> f32 {
        if i < 2 { self.fore_contact } else { self.hind_contact }
    }

    pub fn low_deg(&self, i: usize) -> f32 {
        if i < 2 { self.fore_low_deg } else { self.hind_low_deg }
    }
}

/// Height of the paw joints (`*Site`) above the ground when a paw stands:
/// the joint sits inside the paw, as in the captures.
pub const PAW_HEIGHT_M: f32 = 0.02;

/// Standing square, the base of idle and of locomotion.
pub const SQUARE: Posture = Posture {
    hips_y: 0.46,
    pelvis_pitch_deg: 0.0,
    spine_deg: -8.0,
    chest_deg: 2.0,
    neck_deg: 22.0,
    head_deg: 4.0,
    fore_x: 0.055,
    fore_z: 0.40,
    fore_y: PAW_HEIGHT_M,
    hind_x: 0.045,
    hind_z: -0.10,
    hind_y: PAW_HEIGHT_M,
    fore_low_deg: 28.0,
    hind_low_deg: 0.0,
    fore_contact: 1.0,
    hind_contact: 1.0,
    tail_deg: -55.0,
    tail_tip_deg: -60.0,
    knee_out: 0.0,
    knee_up: 0.0,
    tail_side_deg: 0.0,
    root_shift_z: 0.0,
};

/// Sitting: pelvis rolled under, hocks on the ground, front legs straight.
pub const SIT: Posture = Posture {
    hips_y: 0.10,
    pelvis_pitch_deg: 95.0,
    spine_deg: 44.0,
    chest_deg: 46.0,
    neck_deg: 38.0,
    head_deg: 14.0,
    fore_x: 0.06,
    fore_z: 0.44,
    fore_y: PAW_HEIGHT_M,
    hind_x: 0.09,
    hind_z: 0.30,
    hind_y: PAW_HEIGHT_M,
    fore_low_deg: 45.0,
    hind_low_deg: 80.0,
    fore_contact: 1.0,
    hind_contact: 1.0,
    tail_deg: -8.0,
    tail_tip_deg: -3.0,
    knee_out: 0.8,
    knee_up: 0.4,
    tail_side_deg: 35.0,
    root_shift_z: -0.15,
};

/// Lying like a sphinx: chest on the ground, forearms forward, head up.
pub const LIE: Posture = Posture {
    hips_y: 0.165,
    pelvis_pitch_deg: 45.0,
    spine_deg: -26.0,
    chest_deg: 27.0,
    neck_deg: 38.0,
    head_deg: 16.0,
    fore_x: 0.09,
    fore_z: 0.71,
    fore_y: PAW_HEIGHT_M,
    hind_x: 0.085,
    hind_z: 0.12,
    hind_y: PAW_HEIGHT_M,
    fore_low_deg: 88.0,
    hind_low_deg: 88.0,
    fore_contact: 1.0,
    hind_contact: 1.0,
    tail_deg: -30.0,
    tail_tip_deg: -10.0,
    knee_out: 1.0,
    knee_up: 0.6,
    tail_side_deg: 0.0,
    root_shift_z: -0.1,
};

/// Rearing up on the hind legs, fore paws held in front of the chest.
pub const REARING: Posture = Posture {
    hips_y: 0.27,
    pelvis_pitch_deg: 68.0,
    spine_deg: 68.0,
    chest_deg: 74.0,
    neck_deg: 72.0,
    head_deg: 62.0,
    fore_x: 0.055,
    fore_z: 0.36,
    fore_y: 0.52,
    hind_x: 0.085,
    hind_z: 0.19,
    hind_y: PAW_HEIGHT_M,
    fore_low_deg: 40.0,
    hind_low_deg: 50.0,
    fore_contact: 0.0,
    hind_contact: 1.0,
    tail_deg: -55.0,
    tail_tip_deg: -50.0,
    knee_out: 0.25,
    knee_up: 0.0,
    tail_side_deg: 0.0,
    root_shift_z: -0.25,
};

/// Crouched before a take-off and after a landing.
pub const CROUCH: Posture = Posture {
    hips_y: 0.38,
    pelvis_pitch_deg: -4.0,
    spine_deg: -10.0,
    chest_deg: -4.0,
    neck_deg: 18.0,
    head_deg: -2.0,
    hind_z: -0.08,
    tail_deg: -35.0,
    tail_tip_deg: -30.0,
    ..SQUARE
};

/// In flight: legs tucked, fore paws reaching, head looking at the landing.
/// The hips height is relative to the ballistic rise of the body.
pub const AIRBORNE: Posture = Posture {
    hips_y: 0.46,
    pelvis_pitch_deg: 0.0,
    spine_deg: -10.0,
    chest_deg: 0.0,
    neck_deg: -8.0,
    head_deg: -30.0,
    fore_x: 0.05,
    fore_z: 0.52,
    fore_y: 0.18,
    hind_x: 0.05,
    hind_z: -0.02,
    hind_y: 0.17,
    fore_low_deg: -30.0,
    hind_low_deg: -40.0,
    fore_contact: 0.0,
    hind_contact: 0.0,
    tail_deg: -20.0,
    tail_tip_deg: -10.0,
    knee_out: 0.0,
    knee_up: 0.0,
    tail_side_deg: 0.0,
    root_shift_z: 0.0,
};

/// Moving: the square posture adjusted for a gait at `speed_mps` (head
/// lower at the trot, tail carried higher as speed rises).
pub fn locomotion(speed_mps: f32) -> Posture {
    let s = (speed_mps / 4.0).clamp(0.0, 1.0);
    Posture {
        hips_y: 0.455 - 0.025 * s,
        fore_z: 0.43,
        hind_z: -0.08,
        neck_deg: 20.0 - 12.0 * s,
        head_deg: 2.0 - 6.0 * s,
        fore_x: 0.05 - 0.015 * s,
        hind_x: 0.042 - 0.012 * s,
        tail_deg: -25.0 + 25.0 * s,
        tail_tip_deg: -12.0 + 25.0 * s,
        ..SQUARE
    }
}
