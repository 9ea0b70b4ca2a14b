//! The built-in model on terrain (issue 16's targets): paws on the surface
//! over the hills, none deep below it, hips as high above the ground as on
//! flat ground, the body pitching on a 12° ramp and levelling on its
//! plateau; and with no terrain or a flat one the pose of flat ground.
//! Uses `assets/models/dog.safetensors` or `MANN_MODEL`; skipped without.

use std::path::PathBuf;
use std::sync::Arc;

use controller::{Character, CharacterOptions, ControlSignal, Gait, Terrain};
use glam::{Vec2, Vec3};
use motion::skeleton::mann;
use terrain::BuiltIn;

fn model_path() -> Option<PathBuf> {
    test_support::model_path(controller::default_model_path())
}

fn character(terrain: Option<Arc<Terrain>>) -> Option<Character> {
    let mut c = Character::load(&model_path()?, CharacterOptions::default()).expect("the trained model loads");
    c.set_terrain(terrain);
    c.reset();
    Some(c)
}

type Pose = [Vec3; 27];

/// Steps `frames` frames of `signal` and returns the displayed poses and contacts.
fn run(c: &mut Character, signal: &ControlSignal, frames: usize) -> (Vec<Pose>, Vec<[bool; 4]>) {
    let (mut poses, mut contacts) = (Vec::new(), Vec::new());
    for _ in 0..frames {
        let _ = c.step(signal);
        let mut p = [Vec3::ZERO; 27];
        p.copy_from_slice(c.joint_positions());
        poses.push(p);
        contacts.push(c.contacts());
    }
    (poses, contacts)
}

fn moving(gait: Gait, turn: f32) -> ControlSignal {
    ControlSignal { move_dir: Vec2::Y, turn, gait, action: None }
}

/// Paw-frames planted as a viewer sees them on flat ground (the paw within
/// 5 mm of its 15th-percentile height for at least 4 frames, as
/// `motion::stances`), or flagged in contact.
fn planted(flat: &[Pose], contacts: &[[bool; 4]]) -> Vec<[bool; 4]> {
    let mut out: Vec<[bool; 4]> = contacts.to_vec();
    let rules = motion::stances::StanceRules::default();
    for (i, &paw) in mann::PAWS.iter().enumerate() {
        let h: Vec<f32> = flat.iter().map(|p| p[paw].y).collect();
        for stance in motion::stances::stance_ranges(&h, &rules) {
            out[stance].iter_mut().for_each(|c| c[i] = true);
        }
    }
    out
}

#[test]
fn no_terrain_and_flat_terrain_show_the_pose_of_flat_ground() {
    let Some(mut none) = character(None) else { return };
    let mut flat = character(Some(Arc::new(Terrain::flat()))).unwrap();
    // A terrain set and taken away again leaves no trace.
    let mut back = character(Some(Arc::new(Terrain::built_in(BuiltIn::Hills)))).unwrap();
    back.set_terrain(None);
    back.reset();
    let signals = [moving(Gait::Trot, 0.3), moving(Gait::Canter, 0.0), ControlSignal::IDLE];
    for s in &signals {
        let (a, ca) = run(&mut none, s, 100);
        let (b, cb) = run(&mut flat, s, 100);
        let (c, _) = run(&mut back, s, 100);
        assert_eq!(ca, cb, "contacts");
        for f in 0..a.len() {
            for j in 0..27 {
                let d = a[f][j].distance(b[f][j]);
                assert!(d < 1e-4, "frame {f}, {}: {d} m apart on flat terrain", motion::MANN_JOINTS[j]);
                assert_eq!(a[f][j], c[f][j], "frame {f}: a terrain taken away changed the pose");
            }
        }
    }
    assert_eq!(flat.ground_height_m(), 0.0);
}

#[test]
fn over_the_hills_paws_stand_on_the_surface_and_the_hips_keep_their_height() {
    let hills = Arc::new(Terrain::built_in(BuiltIn::Hills));
    let Some(mut flat) = character(None) else { return };
    let mut dog = character(Some(hills.clone())).unwrap();
    let ground_m = dog.options().post.ground_m;
    // One run through the gaits (the characters are fresh from their reset).
    for (gait, frames) in [(Gait::Walk, 300), (Gait::Trot, 200), (Gait::Canter, 180)] {
        let s = moving(gait, 0.25);
        let (a, contacts) = run(&mut flat, &s, frames);
        let (b, _) = run(&mut dog, &s, frames);
        let planted = planted(&a, &contacts);
        let (mut above, mut worst_contact, mut worst_locked, mut hips_gap) = (Vec::new(), 0.0_f32, 0.0_f32, 0.0_f32);
        let mut travelled = 0.0_f32;
        // From 1 s on, when the gait has set in.
        for f in 60..frames {
            for (i, &paw) in mann::PAWS.iter().enumerate() {
                let p = b[f][paw];
                let h = p.y - hills.height(p.x, p.z);
                above.push(h);
                if planted[f][i] {
                    // A planted paw stands as high above the surface as on flat ground in the same frame.
                    worst_contact = worst_contact.max((h - a[f][paw].y).abs());
                }
                if contacts[f][i] {
                    // A paw in contact stands near where a paw stands on flat
                    // ground (it eases onto its anchor over a few frames).
                    worst_locked = worst_locked.max((h - ground_m).abs());
                }
            }
            let hips = b[f][mann::HIPS];
            hips_gap = hips_gap.max((hips.y - hills.height(hips.x, hips.z) - a[f][mann::HIPS].y).abs());
            travelled += (b[f][0] - b[f - 1][0]).length();
        }
        let deepest = -motion::stances::percentile(&above, 0.001);
        let lowest = above.iter().copied().fold(f32::INFINITY, f32::min);
        eprintln!(
            "{}: {travelled:.1} m, planted paws within {:.2} cm of flat, in contact within {:.2} cm of standing, paws above the surface by {:.2} cm at the 0.1st percentile (lowest {:.2}), hips within {:.2} cm",
            gait.name(),
            worst_contact * 100.0,
            worst_locked * 100.0,
            -deepest * 100.0,
            lowest * 100.0,
            hips_gap * 100.0
        );
        assert!(travelled > 0.5 * gait.speed_mps() * (frames - 60) as f32 / 60.0, "{}: {travelled} m", gait.name());
        assert!(worst_contact < 0.01, "{}: a planted paw {worst_contact} m off the surface", gait.name());
        assert!(worst_locked < 0.02, "{}: a paw in contact {worst_locked} m off its standing height", gait.name());
        assert!(deepest < 0.01, "{}: 0.1 % of paw-frames deeper than {deepest} m", gait.name());
        assert!(hips_gap < 0.05, "{}: hips {hips_gap} m off their flat height above ground", gait.name());
    }
}

/// Flat to z = 0.8 m (the dog starts at the origin facing +z), then a 12° ramp up to 0.6 m, then a plateau.
const RAMP_START_M: f32 = 0.8;

fn ramp() -> Terrain {
    let (n, extent) = (161, 16.0);
    let slope = 12.0_f32.to_radians().tan();
    let top = RAMP_START_M + 0.6 / slope;
    let h = (0..n * n)
        .map(|k| {
            let z = (k / n) as f32 * extent / (n - 1) as f32 - extent / 2.0;
            (z.clamp(RAMP_START_M, top) - RAMP_START_M) * slope
        })
        .collect();
    Terrain::from_heights(n, n, extent, h).unwrap()
}

#[test]
fn on_a_12_degree_ramp_the_chest_rises_above_the_hips_and_levels_on_the_plateau() {
    let t = Arc::new(ramp());
    let Some(mut flat) = character(None) else { return };
    let mut dog = character(Some(t.clone())).unwrap();
    let s = moving(Gait::Walk, 0.0);
    let (a, _) = run(&mut flat, &s, 480);
    let (b, _) = run(&mut dog, &s, 480);
    let rise = |p: &Pose| p[mann::SPINE1].y - p[mann::HIPS].y;
    // Slope-implied: the chest–hips distance along the body times sin 12°.
    let (mut on_ramp, mut implied, mut on_top) = (Vec::new(), Vec::new(), Vec::new());
    for f in 0..a.len() {
        let (hips, chest) = (b[f][mann::HIPS], b[f][mann::SPINE1]);
        let slope = |p: Vec3| t.slope_deg(p.x, p.z);
        // Shoulders and hips both well on the ramp, or both on the plateau.
        let (front, back) = (b[f][mann::LEFT_ARM].z.max(chest.z) + 0.2, hips.z - 0.2);
        if slope(Vec3::new(0.0, 0.0, back)) > 11.9 && slope(Vec3::new(0.0, 0.0, front)) > 11.9 {
            on_ramp.push(rise(&b[f]) - rise(&a[f]));
            implied.push((chest - hips).length() * 12.0_f32.to_radians().sin());
        }
        if back > RAMP_START_M + 0.6 / 12.0_f32.to_radians().tan() + 0.5 {
            on_top.push(rise(&b[f]) - rise(&a[f]));
        }
    }
    let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len() as f32;
    assert!(on_ramp.len() > 60 && on_top.len() > 60, "{} frames on the ramp, {} on top", on_ramp.len(), on_top.len());
    let (r, want, level) = (mean(&on_ramp), mean(&implied), mean(&on_top));
    eprintln!(
        "chest over hips on the ramp {:.2} cm (slope implies {:.2}), on the plateau {:.2} cm",
        r * 100.0,
        want * 100.0,
        level * 100.0
    );
    assert!((r - want).abs() < 0.01, "on the ramp the chest rose {r} m above the hips, the slope implies {want}");
    assert!((0.03..0.05).contains(&r), "about 4 cm for this dog: {r}");
    assert!(level.abs() < 0.005, "on the plateau the body tilts by {level} m");
    let last = b.last().unwrap()[mann::HIPS];
    assert!(last.y - t.height(last.x, last.z) > 0.3, "the hips stand on the plateau");
}
