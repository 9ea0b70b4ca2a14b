//! `mann render` end to end: an animated GIF export decoded back (frames,
//! size, delays, motion), bad GIF arguments refused before anything is
//! written, and the built-in model and dog used from a folder without the
//! workspace's assets (lavapipe renders; `XDG_RUNTIME_DIR` must be set).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn mann() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mann"));
    // The defaults under test must not come from the caller's environment.
    c.env_remove("MANN_MODEL").env_remove("MANN_CHARACTER");
    c
}

fn workspace(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(relative)
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Every frame of a GIF composed onto the screen, as a viewer shows it.
fn decode_frames(path: &Path) -> (u16, u16, gif::Repeat, Vec<u16>, Vec<Vec<u8>>) {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut d = options.read_info(std::fs::File::open(path).unwrap()).unwrap();
    let (w, h) = (d.width(), d.height());
    let mut screen = vec![0u8; w as usize * h as usize * 4];
    let (mut delays, mut frames) = (Vec::new(), Vec::new());
    while let Some(f) = d.read_next_frame().unwrap() {
        assert_eq!(f.dispose, gif::DisposalMethod::Keep);
        for y in 0..f.height as usize {
            for x in 0..f.width as usize {
                let src = &f.buffer[(y * f.width as usize + x) * 4..][..4];
                if src[3] != 0 {
                    let at = ((f.top as usize + y) * w as usize + f.left as usize + x) * 4;
                    screen[at..at + 4].copy_from_slice(src);
                }
            }
        }
        delays.push(f.delay);
        frames.push(screen.clone());
    }
    (w, h, d.repeat(), delays, frames)
}

#[test]
fn a_short_gif_export_has_the_frames_size_and_delays_asked_for_and_the_dog_moves() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("trot.gif");
    // 0.5 s of trot at 10 fps: 5 frames.
    let run = mann()
        .args(["render", "--script"])
        .arg(workspace("assets/scripts/trot-sit.json"))
        .args(["--from-s", "2", "--to-s", "2.5", "--fps", "10", "--size", "96x54", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", stderr(&run));
    let (w, h, repeat, delays, frames) = decode_frames(&out);
    assert_eq!((w, h), (96, 54));
    assert_eq!(repeat, gif::Repeat::Infinite);
    assert_eq!(delays, [10; 5]);
    assert_eq!(frames.len(), 5);
    // The first frame is whole (opaque everywhere) and shows more than the sky.
    assert!(frames[0].chunks_exact(4).all(|p| p[3] == 255));
    let colours: std::collections::BTreeSet<&[u8]> = frames[0].chunks_exact(4).collect();
    assert!(colours.len() > 20, "{} colours", colours.len());
    for (i, pair) in frames.windows(2).enumerate() {
        let changed = pair[0].chunks_exact(4).zip(pair[1].chunks_exact(4)).filter(|(a, b)| a != b).count();
        assert!(changed > 50, "frames {i} and {} differ in {changed} pixels only", i + 1);
    }
    // Only the GIF is left in the folder: the temporary file was renamed.
    assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 1);
}

/// Runs `mann render` on the trot-sit script with `args`, expects a failure
/// whose message contains every one of `expected`, and nothing written.
fn refused(args: &[&str], output: &Path, expected: &[&str]) {
    let dir = output.parent().unwrap();
    let before = std::fs::read_dir(dir).map(|d| d.count()).unwrap_or(0);
    let run = mann().arg("render").args(args).arg("-o").arg(output).output().unwrap();
    let err = stderr(&run);
    assert!(!run.status.success(), "{args:?} succeeded");
    for e in expected {
        assert!(err.contains(e), "{args:?}: expected `{e}` in: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
    assert!(!err.contains("GPU adapter"), "{args:?}: rendering started before the error: {err}");
    let after = std::fs::read_dir(dir).map(|d| d.count()).unwrap_or(0);
    assert_eq!(before, after, "{args:?} wrote into {}", dir.display());
}

#[test]
fn bad_gif_exports_are_refused_before_rendering_and_write_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let script = workspace("assets/scripts/trot-sit.json");
    let script = script.to_str().unwrap();
    let out = tmp.path().join("out.gif");
    let with = |extra: &[&'static str]| -> Vec<&str> {
        let mut a = vec!["--script", script];
        a.extend_from_slice(extra);
        a
    };
    refused(&with(&["--from-s", "3", "--to-s", "2"]), &out, &["--from-s 3 is not before --to-s 2"]);
    refused(&with(&["--from-s", "2", "--to-s", "2"]), &out, &["not before"]);
    refused(&with(&["--from-s", "-1", "--to-s", "2"]), &out, &["--from-s -1", "0 or more"]);
    refused(&with(&["--from-s", "1", "--to-s", "99"]), &out, &["--to-s 99", "trot-sit.json", "14 s"]);
    refused(&with(&["--from-s", "0", "--to-s", "1", "--fps", "0"]), &out, &["--fps 0"]);
    refused(&with(&["--from-s", "0", "--to-s", "1", "--fps", "61"]), &out, &["--fps 61", "1 to 50"]);
    refused(&with(&["--from-s", "0", "--to-s", "1", "--size", "0x10"]), &out, &["0x10"]);
    refused(&with(&["--from-s", "0", "--to-s", "1", "--size", "4096x4096"]), &out, &["4096x4096", "2048"]);
    // Unwritable outputs: a missing folder, a folder.
    let missing = tmp.path().join("no/such/folder/out.gif");
    refused(&with(&["--from-s", "0", "--to-s", "1"]), &missing, &["no/such/folder", "does not exist"]);
    let folder = tmp.path().join("folder.gif");
    std::fs::create_dir(&folder).unwrap();
    refused(&with(&["--from-s", "0", "--to-s", "1"]), &folder, &["folder.gif", "is a folder"]);
    std::fs::remove_dir(&folder).unwrap();
    // Scripts: missing, invalid.
    let nowhere = tmp.path().join("nowhere.json");
    refused(&["--script", nowhere.to_str().unwrap(), "--from-s", "0", "--to-s", "1"], &out, &["nowhere.json"]);
    let bad = tmp.path().join("bad.json");
    std::fs::write(&bad, r#"{"duration_s": 5, "commands": [{"at_s": 0, "gait": "gallop"}]}"#).unwrap();
    refused(&["--script", bad.to_str().unwrap(), "--from-s", "0", "--to-s", "1"], &out, &["bad.json", "gallop"]);
    std::fs::remove_file(&bad).unwrap();
    // A GIF needs the times, and the times need a GIF.
    refused(&with(&["--at-s", "1"]), &out, &["--from-s"]);
    refused(&with(&["--from-s", "0", "--to-s", "1"]), &tmp.path().join("out.png"), &[".gif"]);
    assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 0);
}

#[test]
fn the_built_in_model_and_dog_work_from_a_folder_without_the_assets() {
    let tmp = tempfile::tempdir().unwrap();
    let script = tmp.path().join("walk.json");
    std::fs::write(&script, r#"{"duration_s": 1, "commands": [{"at_s": 0, "move": [0, 1], "gait": "walk"}]}"#).unwrap();
    let info = mann().arg("info").arg("--json").current_dir(tmp.path()).output().unwrap();
    assert!(info.status.success(), "{}", stderr(&info));
    let v: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!(v["source"], "built-in model (assets/models/dog.safetensors)");
    assert_eq!(v["schema"], "mann-2018");
    let rollout =
        mann().args(["rollout", "--script", "walk.json", "-o", "walk.csv"]).current_dir(tmp.path()).output().unwrap();
    assert!(rollout.status.success(), "{}", stderr(&rollout));
    let csv = std::fs::read_to_string(tmp.path().join("walk.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 60);
    let png = mann()
        .args(["render", "--script", "walk.json", "--at-s", "1", "--size", "64x36", "-o", "walk.png"])
        .current_dir(tmp.path())
        .output()
        .unwrap();
    assert!(png.status.success(), "{}", stderr(&png));
    assert!(stderr(&png).contains("built-in model"), "{}", stderr(&png));
    assert!(tmp.path().join("walk.png").is_file());
}

#[test]
fn an_environment_override_that_is_missing_names_the_variable_and_the_path() {
    let tmp = tempfile::tempdir().unwrap();
    let missing = tmp.path().join("gone.safetensors");
    let out = mann().arg("info").env("MANN_MODEL", &missing).output().unwrap();
    assert!(!out.status.success());
    let err = stderr(&out);
    assert!(err.contains("MANN_MODEL=") && err.contains("gone.safetensors"), "{err}");
    let missing = tmp.path().join("gone.glb");
    let out = mann()
        .args(["render", "--size", "32x32", "-o"])
        .arg(tmp.path().join("x.png"))
        .env("MANN_CHARACTER", &missing)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = stderr(&out);
    assert!(err.contains("MANN_CHARACTER=") && err.contains("gone.glb"), "{err}");
    assert!(!tmp.path().join("x.png").exists());
    // The flag wins over the environment.
    let model = workspace("assets/models/dog.safetensors");
    let out = mann().arg("info").arg(&model).env("MANN_MODEL", tmp.path().join("gone")).output().unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
}

/// `mann silhouette`: a character against itself matches in every view (one
/// camera per pose and view, whatever the character), against the artist's
/// dog it does not; a reference that is no glTF is named in the error.
#[test]
fn silhouettes_compare_characters_in_the_same_poses_and_cameras() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("self.json");
    let out = mann()
        .args(["silhouette", "--size", "160x120", "--reference"])
        .arg(workspace("assets/dog.glb"))
        .arg("--json")
        .arg(&json)
        .arg("--masks")
        .arg(dir.path().join("masks"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let views = doc["views"].as_array().unwrap();
    assert_eq!(views.len(), 8, "4 poses × 2 views");
    for v in views {
        assert_eq!(v["iou"].as_f64(), Some(1.0), "{v}");
        assert!(v["character_px"].as_u64().unwrap() > 160 * 120 / 50, "{v}: the dog covers too little");
    }
    assert!(dir.path().join("masks/sit-front-reference.png").exists());

    let bad = dir.path().join("notes.glb");
    std::fs::write(&bad, "not a model").unwrap();
    let out = mann().args(["silhouette", "--reference"]).arg(&bad).output().unwrap();
    assert!(!out.status.success());
    assert!(stderr(&out).contains("notes.glb"), "{}", stderr(&out));

    let Some(shared) = test_support::shared_data("silhouettes against Dog.glb") else { return };
    let json = dir.path().join("artist.json");
    let out = mann()
        .args(["silhouette", "--size", "160x120", "--reference"])
        .arg(shared.join("characters/Dog.glb"))
        .arg("--json")
        .arg(&json)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let (min, mean) = (doc["min_iou"].as_f64().unwrap(), doc["mean_iou"].as_f64().unwrap());
    // Two different dogs: alike (the same pose and camera), not the same.
    assert!(min > 0.3 && mean < 0.99, "IoU lowest {min}, mean {mean}");
}

/// `mann make-dog` writes a whole dog over an older file; into a folder that does not exist it fails before building,
/// naming the folder, and leaves nothing behind.
#[test]
fn make_dog_replaces_a_file_whole_and_refuses_a_missing_folder() {
    let dir = tempfile::tempdir().unwrap();
    let out_path = dir.path().join("dog.glb");
    std::fs::write(&out_path, "an older dog").unwrap();
    let out = mann().args(["make-dog", "-o"]).arg(&out_path).output().unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    // A whole binary glTF (the bytes themselves may differ across CPUs' maths
    // libraries; crates/dog-asset tests the committed file's topology).
    let glb = std::fs::read(&out_path).unwrap();
    assert!(glb.starts_with(b"glTF") && glb.len() > 100_000, "{} bytes", glb.len());
    let declared = u32::from_le_bytes(glb[8..12].try_into().unwrap()) as usize;
    assert_eq!(declared, glb.len(), "the GLB header's length is the file's");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1, "only the dog in the folder");

    let missing = dir.path().join("no-such-folder/dog.glb");
    let out = mann().args(["make-dog", "-o"]).arg(&missing).output().unwrap();
    assert!(!out.status.success());
    assert!(stderr(&out).contains("no-such-folder") && stderr(&out).contains("does not exist"), "{}", stderr(&out));
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}
