//! Record: the last seconds of the dog's motion (joint world transforms)
//! and the control signals that produced them, saved as a BVH file (for
//! Blender and the rest of the pipeline) plus a control script, or as a
//! binary glTF of the shown character with one animation (as `mann rollout
//! -o run.glb` writes it).

use anyhow::Context as _;
use glam::{Mat4, Quat};
use motion::{BvhExport, BvhImport, Clip, Skeleton};

use controller::ControlSignal;

/// The slot a ring of `capacity` writes next, advancing `start`/`len`: the
/// oldest entry is overwritten once the ring is full.
pub fn ring_push(start: &mut usize, len: &mut usize, capacity: usize) -> usize {
    if *len < capacity {
        *len += 1;
        (*start + *len - 1) % capacity
    } else {
        let s = *start;
        *start = (*start + 1) % capacity;
        s
    }
}

/// Ring buffers of joint world transforms and control signals, one entry
/// per 60 Hz step, allocated once.
pub struct Recorder {
    joints: usize,
    capacity: usize,
    world: Vec<Mat4>,
    signals: Vec<Option<ControlSignal>>,
    start: usize,
    len: usize,
}

impl Recorder {
    pub fn new(joints: usize, capacity: usize) -> Recorder {
        Recorder {
            joints,
            capacity,
            world: vec![Mat4::IDENTITY; joints * capacity],
            signals: vec![None; capacity],
            start: 0,
            len: 0,
        }
    }

    pub fn clear(&mut self) {
        self.start = 0;
        self.len = 0;
    }

    pub fn frames(&self) -> usize {
        self.len
    }

    pub fn push(&mut self, world: &[Mat4], signal: &ControlSignal) {
        let slot = crate::record::ring_push(&mut self.start, &mut self.len, self.capacity);
        let n = self.joints;
        self.world[slot * n..(slot + 1) * n].copy_from_slice(&world[..n]);
        self.signals[slot] = Some(*signal);
    }

    fn frame(&self, i: usize) -> (&[Mat4], Option<&ControlSignal>) {
        let slot = (self.start + i) % self.capacity;
        (&self.world[slot * self.joints..(slot + 1) * self.joints], self.signals[slot].as_ref())
    }

    /// The recorded motion as a clip of the MANN skeleton: root translation
    /// from the hips, every joint's rotation relative to its parent, rest
    /// bone offsets (so the file has fixed bone lengths, as rigs expect).
    pub fn to_clip(&self, skeleton: &Skeleton) -> Clip {
        let n = self.joints;
        let mut clip = Clip::rest(skeleton.clone(), motion::MANN_FPS, self.len);
        for f in 0..self.len {
            let (world, _) = self.frame(f);
            for j in 0..n {
                let (_, rot, pos) = world[j].to_scale_rotation_translation();
                let local_rot = match skeleton.parents[j] {
                    Some(p) => {
                        let (_, parent_rot, _) = world[p].to_scale_rotation_translation();
                        parent_rot.inverse() * rot
                    }
                    None => {
                        clip.translations[f * n + j] = pos;
                        rot
                    }
                };
                clip.rotations[f * n + j] = normalized(local_rot);
            }
        }
        clip
    }

    /// `<stem>.bvh` and `<stem>.script.json`, as (file name, bytes), for
    /// [`platform::save_files`](crate::platform::save_files).
    pub fn bvh_files(&self, stem: &str) -> anyhow::Result<Vec<(String, Vec<u8>)>> {
        if self.len == 0 {
            anyhow::bail!("nothing recorded yet (the dog has not moved since the start or the last reset)");
        }
        let skeleton = Skeleton::mann();
        if skeleton.len() != self.joints {
            anyhow::bail!("the character has {} joints, the MANN skeleton {}", self.joints, skeleton.len());
        }
        let clip = self.to_clip(&skeleton);
        // The MANN captures' convention (centimetres, left-handed), so the
        // file reads back with `BvhImport::mann_dog()` like the originals.
        let bvh = motion::write_bvh(&clip, &BvhExport::inverse_of(&BvhImport::mann_dog()));
        let script = serde_json::to_string_pretty(&self.script_json())?;
        Ok(vec![(format!("{stem}.bvh"), bvh.into_bytes()), (format!("{stem}.script.json"), script.into_bytes())])
    }

    /// `<stem>.glb`: `character` (the shown glTF model) with one animation
    /// of the recorded frames, keyed at 60 Hz. The skeleton's joints are
    /// `joint_names`, standing as `standing` in the posture of the model's
    /// bind pose.
    pub fn gltf_file(
        &self,
        stem: &str,
        character: &renderer::Model,
        joint_names: &[impl AsRef<str>],
        standing: &[Mat4],
    ) -> anyhow::Result<(String, Vec<u8>)> {
        if self.len == 0 {
            anyhow::bail!("nothing recorded yet (the dog has not moved since the start or the last reset)");
        }
        let mut take = dog_asset::Take::new(character, joint_names, standing, motion::MANN_FPS)
            .with_context(|| format!("binding the recording to {}", character.source.display()))?;
        for f in 0..self.len {
            take.push(self.frame(f).0)?;
        }
        Ok((format!("{stem}.glb"), take.encode(motion::MANN_FPS)?))
    }

    /// The control signals in the `controller::Script` format (`--script`
    /// replays them): one command whenever the signal changes.
    pub fn script_json(&self) -> serde_json::Value {
        let mut commands = Vec::new();
        let mut last: Option<&ControlSignal> = None;
        for i in 0..self.len {
            let Some(s) = self.frame(i).1 else { continue };
            if last == Some(s) {
                continue;
            }
            last = Some(s);
            let at_s = i as f32 / motion::MANN_FPS;
            let mut c = serde_json::json!({
                "at_s": (at_s * 1000.0).round() / 1000.0,
                "move": [s.move_dir.x, s.move_dir.y],
                "turn": s.turn,
                "gait": s.gait.name(),
            });
            if let Some(a) = s.requested_action() {
                c["action"] = a.name().into();
            }
            commands.push(c);
        }
        let duration_s = (self.len as f32 / motion::MANN_FPS).max(1.0 / motion::MANN_FPS);
        serde_json::json!({ "duration_s": duration_s, "commands": commands })
    }
}

fn normalized(q: Quat) -> Quat {
    let q = q.normalize();
    if q.is_finite() { q } else { Quat::IDENTITY }
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;

    use super::*;
    use glam::Vec3;

    /// World transforms of the MANN rest pose walked along +z and bent at one joint.
    fn frames(count: usize) -> Vec<Vec<Mat4>> {
        let skeleton = Skeleton::mann();
        let n = skeleton.len();
        (0..count)
            .map(|f| {
                let mut clip = Clip::rest(skeleton.clone(), motion::MANN_FPS, 1);
                clip.translations[0] += Vec3::new(0.0, 0.0, f as f32 * 0.02);
                clip.rotations[3] = Quat::from_rotation_x(f as f32 * 0.01);
                clip.world_transforms(0)
                    .iter()
                    .take(n)
                    .map(|t| Mat4::from_rotation_translation(t.rotation, t.position))
                    .collect()
            })
            .collect()
    }

    #[test]
    fn saved_bvh_reads_back_as_the_recorded_motion_and_the_script_parses() {
        let skeleton = Skeleton::mann();
        let mut rec = Recorder::new(skeleton.len(), 30);
        let walk = ControlSignal { move_dir: glam::Vec2::Y, ..ControlSignal::IDLE };
        let sit = ControlSignal { action: Some(motion::Action::Sit), ..ControlSignal::IDLE };
        let recorded = frames(40);
        for (i, world) in recorded.iter().enumerate() {
            rec.push(world, if i < 30 { &walk } else { &sit });
        }
        // The ring keeps the last 30 frames.
        assert_eq!(rec.frames(), 30);
        let dir = std::env::temp_dir().join(format!("mann-demo-record-{}", std::process::id()));
        let saved = crate::platform::save_files(&dir, &rec.bvh_files("take").expect("record")).expect("save");
        let [bvh, script] = [PathBuf::from(&saved[0]), PathBuf::from(&saved[1])];
        let clip = motion::read_bvh(&bvh, &BvhImport::mann_dog()).expect("read back");
        assert_eq!(clip.frames(), 30);
        for f in [0, 29] {
            let back = clip.world_transforms(f);
            let want = &recorded[10 + f];
            for (j, t) in back.iter().enumerate() {
                let d = t.position.distance(want[j].w_axis.truncate());
                assert!(d < 1e-3, "frame {f} joint {j}: {d} m off");
            }
        }
        let text = std::fs::read_to_string(&script).unwrap();
        let script = controller::Script::from_json_str(&text).expect("the script is a controller script");
        assert!((script.duration_s() - 0.5).abs() < 1e-3);
        assert_eq!(script.signal_at(0.0), walk);
        assert_eq!(script.signal_at(0.4).requested_action(), Some(motion::Action::Sit));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn saving_nothing_is_an_error() {
        let rec = Recorder::new(27, 10);
        let err = rec.bvh_files("x").unwrap_err();
        assert!(err.to_string().contains("nothing recorded"), "{err}");
        let dog = mann_builtin::load_character(&mann_builtin::Source::BuiltIn(mann_builtin::Asset::Character)).unwrap();
        let skeleton = Skeleton::mann();
        let err = rec.gltf_file("x", &dog, &skeleton.names, &frames(1)[0]).unwrap_err();
        assert!(err.to_string().contains("nothing recorded"), "{err}");
    }

    #[test]
    fn saved_gltf_holds_the_built_in_dog_with_the_recorded_frames() {
        let skeleton = Skeleton::mann();
        let mut rec = Recorder::new(skeleton.len(), 30);
        let recorded = frames(40);
        for world in &recorded {
            rec.push(world, &ControlSignal::IDLE);
        }
        let dog = mann_builtin::load_character(&mann_builtin::Source::BuiltIn(mann_builtin::Asset::Character)).unwrap();
        let dir = std::env::temp_dir().join(format!("mann-demo-record-gltf-{}", std::process::id()));
        let glb = rec.gltf_file("take", &dog, &skeleton.names, &recorded[0]).expect("record");
        let path = PathBuf::from(&crate::platform::save_files(&dir, &[glb]).expect("save")[0]);
        let back = renderer::Model::load(&path).expect("a glTF character");
        assert_eq!(back.nodes.len(), dog.nodes.len());
        assert_eq!(back.skins[0].joints.len(), skeleton.len());
        let (doc, buffers, _) = gltf::import(&path).expect("valid glTF");
        let anim = doc.animations().next().expect("an animation");
        assert_eq!(anim.channels().count(), 2 * skeleton.len(), "translation and rotation per joint");
        let hips = doc.nodes().find(|n| n.name() == Some("Hips")).unwrap().index();
        let ch = anim
            .channels()
            .find(|c| {
                c.target().node().index() == hips && c.target().property() == gltf::animation::Property::Translation
            })
            .unwrap();
        let reader = ch.reader(|b| Some(&buffers[b.index()].0[..]));
        assert_eq!(reader.read_inputs().unwrap().count(), 30, "the last 30 frames at 60 Hz");
        let Some(gltf::animation::util::ReadOutputs::Translations(t)) = reader.read_outputs() else { panic!() };
        let t: Vec<[f32; 3]> = t.collect();
        // The ring kept frames 10..40; the hips (a root node) carry the world position.
        for (k, want) in [(0usize, &recorded[10]), (29, &recorded[39])] {
            let d = glam::Vec3::from(t[k]).distance(want[0].w_axis.truncate());
            assert!(d < 1e-4, "key {k}: the hips {d} m off");
        }
        std::fs::remove_dir_all(&dir).ok();
    }
}
