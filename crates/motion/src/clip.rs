//! Clips (local joint motion per frame), forward kinematics and the per-joint
//! pose the network uses.

use glam::{Quat, Vec3};

use crate::skeleton::Skeleton;

/// Frame rate of everything downstream of import (the paper's 60 Hz).
pub const MANN_FPS: f32 = 60.0;

/// Local motion of a skeleton: per frame, every joint's translation from its
/// parent (the rest offset unless the source animates it; the root's is the
/// root position) and rotation relative to its parent.
#[derive(Debug, Clone, PartialEq)]
pub struct Clip {
    pub skeleton: Skeleton,
    pub fps: f32,
    /// `frames × joints`, row-major by frame.
    pub translations: Vec<Vec3>,
    /// `frames × joints`, row-major by frame.
    pub rotations: Vec<Quat>,
}

/// One joint's world transform.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointTransform {
    pub position: Vec3,
    pub rotation: Quat,
}

/// The per-joint pose the MANN network sees, in world space: position, the
/// joint's forward (local +Z) and up (local +Y) axes and velocity in m/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointPose {
    pub position: Vec3,
    pub forward: Vec3,
    pub up: Vec3,
    pub velocity: Vec3,
}

impl Clip {
    /// A clip of `frames` rest-pose frames.
    pub fn rest(skeleton: Skeleton, fps: f32, frames: usize) -> Self {
        let n = skeleton.len();
        let mut translations = Vec::with_capacity(frames * n);
        for _ in 0..frames {
            translations.extend_from_slice(&skeleton.offsets);
        }
        Clip { skeleton, fps, translations, rotations: vec![Quat::IDENTITY; frames * n] }
    }

    pub fn frames(&self) -> usize {
        self.rotations.len().checked_div(self.skeleton.len()).unwrap_or(0)
    }

    pub fn joints(&self) -> usize {
        self.skeleton.len()
    }

    pub fn duration_s(&self) -> f32 {
        self.frames().saturating_sub(1) as f32 / self.fps
    }

    pub fn root_translation(&self, frame: usize) -> Vec3 {
        self.translations[frame * self.joints()]
    }

    pub fn local_rotations(&self, frame: usize) -> &[Quat] {
        let n = self.joints();
        &self.rotations[frame * n..(frame + 1) * n]
    }

    pub fn local_translations(&self, frame: usize) -> &[Vec3] {
        let n = self.joints();
        &self.translations[frame * n..(frame + 1) * n]
    }

    /// Forward kinematics of one frame into `out` (resized to the joint count).
    pub fn world_transforms_into(&self, frame: usize, out: &mut Vec<JointTransform>) {
        let rot = self.local_rotations(frame);
        let tr = self.local_translations(frame);
        out.clear();
        for j in 0..self.joints() {
            let t = match self.skeleton.parents[j] {
                None => JointTransform { position: tr[j], rotation: rot[j] },
                Some(p) => {
                    let parent = out[p];
                    JointTransform {
                        position: parent.position + parent.rotation * tr[j],
                        rotation: (parent.rotation * rot[j]).normalize(),
                    }
                }
            };
            out.push(t);
        }
    }

    pub fn world_transforms(&self, frame: usize) -> Vec<JointTransform> {
        let mut out = Vec::with_capacity(self.joints());
        self.world_transforms_into(frame, &mut out);
        out
    }

    /// World transforms of every frame.
    pub fn kinematics(&self) -> Kinematics {
        let mut transforms = Vec::with_capacity(self.frames() * self.joints());
        let mut scratch = Vec::with_capacity(self.joints());
        for f in 0..self.frames() {
            self.world_transforms_into(f, &mut scratch);
            transforms.extend_from_slice(&scratch);
        }
        Kinematics { fps: self.fps, joints: self.joints(), transforms }
    }

    /// Resample to `fps` (linear translations, slerped rotations), keeping
    /// the duration. A clip already at that rate is returned unchanged.
    pub fn resampled(&self, fps: f32) -> Clip {
        let frames = self.frames();
        if (self.fps - fps).abs() < 1e-3 || frames < 2 {
            return self.clone();
        }
        let n = self.joints();
        // The tolerance absorbs frame times written with few digits (0.00833333 s).
        let out_frames = ((frames - 1) as f64 * fps as f64 / self.fps as f64 + 1e-3).floor() as usize + 1;
        let mut translations = Vec::with_capacity(out_frames * n);
        let mut rotations = Vec::with_capacity(out_frames * n);
        for i in 0..out_frames {
            let s = i as f64 * self.fps as f64 / fps as f64;
            let a = (s.floor() as usize).min(frames - 1);
            let b = (a + 1).min(frames - 1);
            let t = (s - a as f64) as f32;
            for j in 0..n {
                translations.push(self.translations[a * n + j].lerp(self.translations[b * n + j], t));
                rotations.push(self.rotations[a * n + j].slerp(self.rotations[b * n + j], t).normalize());
            }
        }
        Clip { skeleton: self.skeleton.clone(), fps, translations, rotations }
    }
}

/// World transforms of every frame of a clip.
#[derive(Debug, Clone)]
pub struct Kinematics {
    pub fps: f32,
    pub joints: usize,
    /// `frames × joints`.
    pub transforms: Vec<JointTransform>,
}

impl Kinematics {
    pub fn frames(&self) -> usize {
        self.transforms.len().checked_div(self.joints).unwrap_or(0)
    }

    pub fn frame(&self, frame: usize) -> &[JointTransform] {
        &self.transforms[frame * self.joints..(frame + 1) * self.joints]
    }

    pub fn position(&self, frame: usize, joint: usize) -> Vec3 {
        self.transforms[frame * self.joints + joint].position
    }

    pub fn rotation(&self, frame: usize, joint: usize) -> Quat {
        self.transforms[frame * self.joints + joint].rotation
    }

    /// Velocity in m/s by backward difference (forward difference at frame 0).
    pub fn velocity(&self, frame: usize, joint: usize) -> Vec3 {
        let frames = self.frames();
        if frames < 2 {
            return Vec3::ZERO;
        }
        let (a, b) = if frame == 0 { (0, 1) } else { (frame - 1, frame) };
        (self.position(b, joint) - self.position(a, joint)) * self.fps
    }

    /// The same motion scaled about the world origin (positions only).
    pub fn scaled(&self, scale: f32) -> Kinematics {
        let transforms = self
            .transforms
            .iter()
            .map(|t| JointTransform { position: t.position * scale, rotation: t.rotation })
            .collect();
        Kinematics { fps: self.fps, joints: self.joints, transforms }
    }

    pub fn joint_pose(&self, frame: usize, joint: usize) -> JointPose {
        let r = self.rotation(frame, joint);
        JointPose {
            position: self.position(frame, joint),
            forward: r * Vec3::Z,
            up: r * Vec3::Y,
            velocity: self.velocity(frame, joint),
        }
    }

    /// The network pose of every joint at `frame`.
    pub fn pose(&self, frame: usize) -> Vec<JointPose> {
        (0..self.joints).map(|j| self.joint_pose(frame, j)).collect()
    }
}

impl Clip {
    /// The left/right mirror image: `Left*` and `Right*` joints swap and the
    /// motion reflects across the skeleton's rest symmetry plane, local Z = 0
    /// (the MANN dog's rest pose has its left along +Z). Mirroring twice
    /// gives the clip back.
    pub fn mirrored(&self) -> Clip {
        let n = self.joints();
        let swap: Vec<usize> = (0..n).map(|j| self.skeleton.mirror_of(j)).collect();
        let mut out = self.clone();
        for f in 0..self.frames() {
            for (j, &other) in swap.iter().enumerate() {
                let src = f * n + other;
                let t = self.translations[src];
                let q = self.rotations[src];
                // Reflecting Z conjugates a rotation: keep the Z angle, negate X and Y.
                out.rotations[f * n + j] = Quat::from_xyzw(-q.x, -q.y, q.z, q.w);
                out.translations[f * n + j] = Vec3::new(t.x, t.y, -t.z);
            }
        }
        out
    }
}
