//! BVH import/export on real and synthetic files.

mod common;

use common::*;
use glam::{Quat, Vec3};
use motion::skeleton::mann;
use motion::{BvhErrorKind, BvhExport, BvhImport, Handedness, Skeleton, parse_bvh, write_bvh};

#[test]
fn mann_skeleton_matches_the_mann_dog_files() {
    let Some(data) = shared_data("mann_skeleton_matches_the_mann_dog_files") else { return };
    let reference = Skeleton::mann();
    for name in MANN_CLIPS {
        let clip = mann_clip(&data, name);
        assert_eq!(clip.skeleton.names, reference.names, "{name}");
        assert_eq!(clip.skeleton.parents, reference.parents, "{name}");
        for (j, (a, b)) in clip.skeleton.offsets.iter().zip(&reference.offsets).enumerate() {
            assert!((*a - *b).length() < 1e-6, "{name}: {} offset {a} vs {b}", reference.names[j]);
        }
        assert_eq!(clip.fps, 60.0);
    }
}

/// Share of frames whose Left* hip joint is on the dog's left (right-handed: left = up × forward).
fn left_side_share(clip: &motion::Clip) -> f32 {
    let k = clip.kinematics();
    let ok = (0..clip.frames())
        .filter(|&f| {
            let forward = k.position(f, mann::NECK) - k.position(f, mann::HIPS);
            let left = Vec3::Y.cross(forward);
            let lateral = (k.position(f, mann::LEFT_UP_LEG) - k.position(f, mann::RIGHT_UP_LEG))
                + (k.position(f, mann::LEFT_SHOULDER) - k.position(f, mann::RIGHT_SHOULDER));
            lateral.dot(left) > 0.0
        })
        .count();
    ok as f32 / clip.frames() as f32
}

#[test]
fn left_joints_are_on_the_dogs_left_in_the_right_handed_world() {
    let Some(data) = shared_data("left_joints_are_on_the_dogs_left_in_the_right_handed_world") else { return };
    for name in MANN_CLIPS {
        let clip = mann_clip(&data, name);
        let share = left_side_share(&clip);
        assert!(share > 0.99, "{name}: Left* joints on the dog's left in only {:.1} % of frames", share * 100.0);
        // Reading the left-handed file without mirroring puts them on the right.
        let path = data.join(format!("mocap/mann-dog/{name}.bvh"));
        let raw = motion::read_bvh(&path, &BvhImport { handedness: Handedness::RightHanded, ..BvhImport::mann_dog() })
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(left_side_share(&raw) < 0.01, "{name}: unmirrored import should put Left* on the right");
    }
    let map = labrador_map();
    let lab = labrador_source(&data, "dog_quad_walkrun_001", &map);
    let k = lab.kinematics();
    let idx = |n: &str| lab.skeleton.index_of(n).unwrap_or_else(|| panic!("{n}"));
    let (hips, head, l, r) = (idx("b_Hips"), idx("b_Head"), idx("b_LeftLegUpper"), idx("b_RightLegUpper"));
    let ok = (0..lab.frames())
        .filter(|&f| {
            let left = Vec3::Y.cross(k.position(f, head) - k.position(f, hips));
            (k.position(f, l) - k.position(f, r)).dot(left) > 0.0
        })
        .count();
    assert!(ok as f32 > 0.99 * lab.frames() as f32, "Labrador Left* on the left in {ok}/{} frames", lab.frames());
}

#[test]
fn forward_kinematics_reproduces_documented_heights() {
    let Some(data) = shared_data("forward_kinematics_reproduces_documented_heights") else { return };
    let median_height = |clip: &motion::Clip, j: usize| {
        let k = clip.kinematics();
        percentile((0..clip.frames()).map(|f| k.position(f, j).y).collect(), 0.5)
    };
    // Heights from the data README (metres): hips, chest (Spine1), head.
    let standing = mann_clip(&data, "D1_001_KAN01_001");
    let h = median_height(&standing, mann::HIPS);
    assert!((0.44..=0.48).contains(&h), "D1_001 hips {h}");
    for paw in mann::PAWS {
        let p = median_height(&standing, paw);
        assert!((-0.01..0.04).contains(&p), "D1_001 paw {} at {p} m", standing.skeleton.names[paw]);
    }
    for (name, hips, chest, head) in [("D1_003_KAN01_001", 0.06, 0.22, 0.47), ("D1_005_KAN01_001", 0.17, 0.08, 0.27)] {
        let clip = mann_clip(&data, name);
        for (j, want) in [(mann::HIPS, hips), (mann::SPINE1, chest), (mann::HEAD, head)] {
            let got = median_height(&clip, j);
            assert!((got - want).abs() < 0.015, "{name} {}: {got} m, README says {want}", clip.skeleton.names[j]);
        }
    }
}

fn max_position_error(a: &motion::Clip, b: &motion::Clip) -> f32 {
    assert_eq!(a.frames(), b.frames());
    assert_eq!(a.skeleton.names, b.skeleton.names);
    let (ka, kb) = (a.kinematics(), b.kinematics());
    ka.transforms.iter().zip(&kb.transforms).map(|(x, y)| (x.position - y.position).length()).fold(0.0, f32::max)
}

#[test]
fn export_import_round_trip_is_within_a_tenth_of_a_millimetre() {
    let Some(data) = shared_data("export_import_round_trip_is_within_a_tenth_of_a_millimetre") else { return };
    for name in MANN_CLIPS {
        let clip = mann_clip(&data, name);
        let text = write_bvh(&clip, &BvhExport::inverse_of(&BvhImport::mann_dog()));
        let back = parse_bvh(&text, name, &BvhImport::mann_dog()).unwrap_or_else(|e| panic!("{e}"));
        let err = max_position_error(&clip, &back);
        assert!(err < 1e-4, "{name}: round trip error {err} m");
        eprintln!("{name}: round trip max error {:.3} mm", err * 1000.0);
    }
    // The Labrador at its own 120 fps: translation channels on every joint.
    let map = labrador_map();
    let path = data.join("mocap/labrador/dog_jump_002.bvh");
    let native = BvhImport { target_fps: None, ..map.bvh_import() };
    let clip = motion::read_bvh(&path, &native).unwrap_or_else(|e| panic!("{e}"));
    let text = write_bvh(&clip, &BvhExport::inverse_of(&native));
    let back = parse_bvh(&text, "labrador", &native).unwrap_or_else(|e| panic!("{e}"));
    assert!((back.fps - clip.fps).abs() < 1e-3);
    let err = max_position_error(&clip, &back);
    assert!(err < 1e-4, "labrador round trip error {err} m");
}

#[test]
fn labrador_rig_imports_and_resamples_to_60_hz() {
    let Some(data) = shared_data("labrador_rig_imports_and_resamples_to_60_hz") else { return };
    let map = labrador_map();
    let path = data.join("mocap/labrador/dog_quad_walkrun_001.bvh");
    let native = motion::read_bvh(&path, &BvhImport { target_fps: None, ..map.bvh_import() }).unwrap();
    assert_eq!(native.joints(), 76);
    assert_eq!(native.frames(), 1157);
    assert!((native.fps - 120.0).abs() < 0.01, "{}", native.fps);
    let clip = motion::read_bvh(&path, &map.bvh_import()).unwrap();
    assert_eq!(clip.fps, 60.0);
    assert_eq!(clip.frames(), (1157 - 1) / 2 + 1);
    assert!((clip.duration_s() - native.duration_s()).abs() < 0.02);
    // Every 60 Hz frame lands on an even 120 Hz frame (the clock is 120.0012 Hz).
    let (kn, k) = (native.kinematics(), clip.kinematics());
    for f in (0..clip.frames()).step_by(37) {
        for j in 0..76 {
            let err = (k.position(f, j) - kn.position(2 * f, j)).length();
            assert!(err < 2e-3, "frame {f} joint {j}: {err}");
        }
    }
    let hips = clip.skeleton.index_of("b_Hips").unwrap();
    let h = percentile((0..clip.frames()).map(|f| k.position(f, hips).y).collect(), 0.5);
    assert!((0.5..0.62).contains(&h), "Labrador hips at {h} m");
}

const TWO_JOINTS: &str = "HIERARCHY
ROOT Base
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation
  JOINT Arm
  {
    OFFSET 10 0 0
    CHANNELS 4 Yposition Yrotation Zrotation Xrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.0333333
1 2 3 10 20 30 7 40 50 60
1 2 3 10 20 30 7 40 50 60
1 2 3 10 20 30 7 40 50 60
";

fn raw() -> BvhImport {
    BvhImport { unit_scale: 1.0, handedness: Handedness::RightHanded, target_fps: None }
}

#[test]
fn any_channel_order_and_translation_channels_on_any_joint() {
    let clip = parse_bvh(TWO_JOINTS, "two.bvh", &raw()).unwrap();
    assert_eq!(clip.skeleton.names, ["Base", "Arm", "ArmSite"]);
    assert!((clip.fps - 30.0).abs() < 1e-3);
    let deg = f32::to_radians;
    let base = Quat::from_rotation_x(deg(10.0)) * Quat::from_rotation_y(deg(20.0)) * Quat::from_rotation_z(deg(30.0));
    let arm = Quat::from_rotation_y(deg(40.0)) * Quat::from_rotation_z(deg(50.0)) * Quat::from_rotation_x(deg(60.0));
    assert!(clip.rotations[0].angle_between(base) < 1e-3);
    assert!(clip.rotations[1].angle_between(arm) < 1e-3);
    // Yposition replaces the offset's y; x and z keep the offset.
    assert_eq!(clip.translations[1], Vec3::new(10.0, 7.0, 0.0));
    let w = clip.world_transforms(0);
    let site = w[1].position + (base * arm) * Vec3::new(0.0, 5.0, 0.0);
    assert!((w[2].position - site).length() < 1e-4);
    let expected_arm = Vec3::new(1.0, 2.0, 3.0) + base * Vec3::new(10.0, 7.0, 0.0);
    assert!((w[1].position - expected_arm).length() < 1e-4);
}

#[test]
fn resampling_slerps_rotations() {
    // 30 Hz, the root turning 0°, 90°, 180° about Y: 60 Hz midpoints at 45° and 135°.
    let text = "HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n\
End Site\n{\nOFFSET 1 0 0\n}\n}\nMOTION\nFrames: 3\nFrame Time: 0.0333333\n0 0 0 0 0 0\n2 0 0 0 90 0\n4 0 0 0 180 0\n";
    let clip = parse_bvh(text, "turn.bvh", &BvhImport { target_fps: Some(60.0), ..raw() }).unwrap();
    assert_eq!(clip.fps, 60.0);
    assert_eq!(clip.frames(), 5);
    for (f, deg) in [(1, 45.0f32), (2, 90.0), (3, 135.0)] {
        let want = Quat::from_rotation_y(deg.to_radians());
        let got = clip.rotations[f * 2];
        assert!(got.angle_between(want) < 1e-3, "frame {f}: {got} vs {deg}°");
        assert!((clip.root_translation(f).x - f as f32).abs() < 1e-3);
    }
}

fn error_of(text: &str) -> (usize, BvhErrorKind) {
    match parse_bvh(text, "bad.bvh", &raw()) {
        Ok(_) => panic!("accepted a malformed file:\n{text}"),
        Err(e) => {
            assert!(e.to_string().starts_with("bad.bvh:"), "{e}");
            (e.line, e.kind)
        }
    }
}

#[test]
fn malformed_files_give_typed_errors_with_line_numbers() {
    let lines: Vec<&str> = TWO_JOINTS.lines().collect();
    let with = |line: usize, replacement: &str| {
        let mut l = lines.clone();
        l[line - 1] = replacement;
        l.join("\n")
    };
    // Bad hierarchy: the `{` of line 7 is missing.
    let (line, kind) = error_of(&with(7, "  "));
    assert!(matches!(kind, BvhErrorKind::Hierarchy(_)), "{kind:?}");
    assert_eq!(line, 8);
    let (line, kind) = error_of(&with(14, "}}"));
    assert!(matches!(kind, BvhErrorKind::Hierarchy(_)), "{kind:?}");
    assert_eq!(line, 14);
    // Wrong channel count: 4 declared, 3 names follow, so `End` is read as a channel.
    let (line, kind) = error_of(&with(9, "    CHANNELS 4 Yposition Yrotation Zrotation"));
    assert!(matches!(kind, BvhErrorKind::Channels(_)), "{kind:?}");
    assert_eq!(line, 10);
    let (line, kind) = error_of(&with(5, "  CHANNELS 9 Xposition"));
    assert!(matches!(kind, BvhErrorKind::Channels(_)), "{kind:?}");
    assert_eq!(line, 5);
    // A short motion line.
    let (line, kind) = error_of(&with(19, "1 2 3 10 20 30 7 40 50"));
    assert_eq!(kind, BvhErrorKind::ChannelCount { expected: 10, found: 9 });
    assert_eq!(line, 19);
    // NaN and garbage values.
    let (line, kind) = error_of(&with(20, "1 2 3 10 20 30 7 NaN 50 60"));
    assert_eq!(kind, BvhErrorKind::NotFinite("NaN".into()));
    assert_eq!(line, 20);
    let (line, kind) = error_of(&with(21, "1 2 3 10 x 30 7 40 50 60"));
    assert_eq!(line, 21);
    assert!(matches!(kind, BvhErrorKind::NotFinite(_)));
    // Fewer frames than declared.
    let (_, kind) = error_of(&lines[..20].join("\n"));
    assert_eq!(kind, BvhErrorKind::MissingFrames { expected: 3, found: 2 });
    let (line, kind) = error_of(&with(18, "Frame Time: -1"));
    assert!(matches!(kind, BvhErrorKind::MotionHeader(_)));
    assert_eq!(line, 18);
    let (line, kind) = error_of(&with(17, "Frames: many"));
    assert!(matches!(kind, BvhErrorKind::MotionHeader(_)));
    assert_eq!(line, 17);
}

#[test]
fn truncated_real_files_never_panic() {
    let Some(data) = shared_data("truncated_real_files_never_panic") else { return };
    let text = std::fs::read_to_string(data.join("mocap/mann-dog/D1_003_KAN01_001.bvh")).unwrap();
    let header = text.find("MOTION").unwrap() + 200;
    let mut errors = 0;
    for cut in (0..header).step_by(7).chain([text.len() / 2]) {
        let mut cut = cut;
        while !text.is_char_boundary(cut) {
            cut += 1;
        }
        if parse_bvh(&text[..cut], "cut.bvh", &BvhImport::mann_dog()).is_err() {
            errors += 1;
        }
    }
    assert!(errors > 100, "truncations should be rejected, {errors} were");
}

#[test]
fn hostile_headers_are_errors_not_allocations() {
    let lines: Vec<&str> = TWO_JOINTS.lines().collect();
    let with = |line: usize, replacement: &str| {
        let mut l = lines.clone();
        l[line - 1] = replacement;
        l.join("\n")
    };
    // A frame count far beyond the lines present: missing frames, not a huge buffer.
    let (_, kind) = error_of(&with(17, "Frames: 18446744073709551615"));
    assert_eq!(kind, BvhErrorKind::MissingFrames { expected: usize::MAX, found: 3 });
    // Frame times that would resample 3 frames into billions, or are not a rate.
    for t in ["1e9", "2", "1e-40", "0", "inf"] {
        let (line, kind) = error_of(&with(18, &format!("Frame Time: {t}")));
        assert!(matches!(kind, BvhErrorKind::MotionHeader(_)), "{t}: {kind:?}");
        assert_eq!(line, 18, "{t}");
    }
    // The limits themselves are accepted.
    for t in ["1", "0.0001"] {
        parse_bvh(&with(18, &format!("Frame Time: {t}")), "ok.bvh", &raw()).unwrap_or_else(|e| panic!("{t}: {e}"));
    }
}

#[test]
fn no_single_token_edit_of_a_valid_file_panics() {
    // Every token of a small valid file replaced by each of a few hostile
    // values, and every line deleted: the parser must answer Ok or Err.
    let lines: Vec<&str> = TWO_JOINTS.lines().collect();
    let replacements =
        ["", "{", "}", "NaN", "-1", "1e39", "99999999999999999999", "End", "JOINT", "CHANNELS", "MOTION"];
    let mut cases = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        let mut l = lines.clone();
        l.remove(i);
        cases.push(l.join("\n"));
        let tokens: Vec<&str> = line.split_whitespace().collect();
        for t in 0..tokens.len() {
            for r in replacements {
                let mut edited = tokens.clone();
                edited[t] = r;
                let mut l = lines.clone();
                let joined = edited.join(" ");
                l[i] = &joined;
                cases.push(l.join("\n"));
            }
        }
    }
    let mut rejected = 0;
    for text in &cases {
        let imports = [raw(), BvhImport { target_fps: Some(60.0), ..raw() }];
        for import in &imports {
            match std::panic::catch_unwind(|| parse_bvh(text, "edit.bvh", import)) {
                Ok(Err(e)) => {
                    assert!(e.line >= 1 && e.line <= lines.len() + 1, "line {} out of range: {e}", e.line);
                    rejected += 1;
                }
                Ok(Ok(_)) => {}
                Err(_) => panic!("parser panicked on:\n{text}"),
            }
        }
    }
    // Most edits break the file; the rest are valid BVH (e.g. another number).
    assert!(rejected * 2 > cases.len(), "only {rejected} of {} edits rejected", 2 * cases.len());
}

fn nested(depth: usize) -> String {
    let mut s = String::from("HIERARCHY\nROOT J0\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation Yrotation Xrotation\n");
    for i in 1..depth {
        s += &format!("JOINT J{i}\n{{\nOFFSET 0 1 0\nCHANNELS 0\n");
    }
    s += &"}\n".repeat(depth);
    s += "MOTION\nFrames: 1\nFrame Time: 0.0166667\n0 0 0\n";
    s
}

#[test]
fn deep_and_wide_hierarchies_are_errors_not_stack_overflows() {
    // 20 000 nested joints overflowed the stack of the recursive parser.
    let (line, kind) = error_of(&nested(20_000));
    assert!(matches!(&kind, BvhErrorKind::TooLarge(_)), "{kind:?}");
    assert!(line > 1000, "the error points into the hierarchy: line {line}");
    let (_, kind) = error_of(&nested(motion::MAX_BVH_DEPTH + 2));
    assert!(matches!(&kind, BvhErrorKind::TooLarge(m) if m.contains("nested deeper")), "{kind:?}");
    // The depth limit itself is accepted.
    let clip = parse_bvh(&nested(motion::MAX_BVH_DEPTH + 1), "deep.bvh", &raw()).unwrap();
    assert_eq!(clip.skeleton.len(), motion::MAX_BVH_DEPTH + 1);
    // Too many joints side by side.
    let mut wide = String::from("HIERARCHY\nROOT R\n{\nOFFSET 0 0 0\nCHANNELS 0\n");
    for i in 0..motion::MAX_BVH_JOINTS {
        wide += &format!("JOINT J{i}\n{{\nOFFSET 0 1 0\nCHANNELS 0\n}}\n");
    }
    wide += "}\nMOTION\nFrames: 1\nFrame Time: 0.0166667\n\n";
    let (_, kind) = error_of(&wide);
    assert!(matches!(&kind, BvhErrorKind::TooLarge(m) if m.contains("joints")), "{kind:?}");
    // A hierarchy of junk tokens stops early instead of being collected.
    let junk = format!("HIERARCHY\n{}", "x ".repeat(motion::MAX_BVH_JOINTS * 30));
    assert!(matches!(error_of(&junk).1, BvhErrorKind::TooLarge(_)));
}

#[test]
fn clips_longer_than_the_sample_limit_are_rejected_before_resampling() {
    // 80 000 frames at 1 Hz would be 4.8 million frames at 60 Hz.
    let mut text = String::from(
        "HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation Yrotation Xrotation\nEnd Site\n{\nOFFSET 0 1 0\n}\n}\n",
    );
    text += "MOTION\nFrames: 80000\nFrame Time: 1\n";
    text += &"0 0 0\n".repeat(80_000);
    let r = parse_bvh(&text, "long.bvh", &BvhImport { target_fps: Some(60.0), ..raw() });
    let e = r.expect_err("too long once resampled");
    assert!(matches!(&e.kind, BvhErrorKind::TooLarge(m) if m.contains("60 Hz")), "{e}");
    // The same clip kept at its own rate is within the limit.
    assert_eq!(parse_bvh(&text, "long.bvh", &raw()).unwrap().frames(), 80_000);
}
