//! `mann rollout --terrain` end to end with the built-in model: the CSV
//! keeps its columns and the network's motion, the pose stands on the
//! terrain; bad heightmaps are errors naming the file and the problem.

use std::path::Path;
use std::process::Command;

use terrain::{BuiltIn, Terrain};

fn mann() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mann"))
}

const SCRIPT: &str = r#"{"duration_s": 3, "commands": [{"at_s": 0, "move": [0, 1], "turn": 0.3, "gait": "trot"}]}"#;

/// Runs `mann rollout` on the script with `extra` arguments; the CSV's lines, or the failure's stderr.
fn rollout(dir: &Path, extra: &[&str]) -> Result<Vec<String>, String> {
    let script = dir.join("trot.json");
    std::fs::write(&script, SCRIPT).unwrap();
    let csv = dir.join("out.csv");
    let out = mann().arg("rollout").arg("--script").arg(&script).arg("-o").arg(&csv).args(extra).output().unwrap();
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).into_owned());
    }
    Ok(std::fs::read_to_string(&csv).unwrap().lines().map(str::to_string).collect())
}

fn model_missing() -> bool {
    test_support::built_in_model(controller::default_model_path()).is_none()
}

#[test]
fn rollout_on_hills_keeps_the_columns_and_the_motion_and_stands_on_the_ground() {
    if model_missing() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let flat = rollout(tmp.path(), &[]).unwrap();
    let hills = rollout(tmp.path(), &["--terrain", "hills"]).unwrap();
    assert_eq!(flat[0], hills[0], "same header");
    assert_eq!(flat.len(), hills.len());
    let header: Vec<&str> = hills[0].split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let t = Terrain::built_in(BuiltIn::Hills);
    let mut lifted = 0.0_f32;
    for (a, b) in flat[1..].iter().zip(&hills[1..]) {
        let (a, b): (Vec<&str>, Vec<&str>) = (a.split(',').collect(), b.split(',').collect());
        // The network walks as on flat ground: root, actions, gating and contacts are the same.
        assert_eq!(a[..col("Hips_x")], b[..col("Hips_x")], "the network's state changed on terrain");
        let v = |row: &[&str], name: &str| row[col(name)].parse::<f32>().unwrap();
        for paw in motion::PAW_SITES {
            let (x, y, z) = (v(&b, &format!("{paw}_x")), v(&b, &format!("{paw}_y")), v(&b, &format!("{paw}_z")));
            assert!(y > t.height(x, z) - 0.01, "{paw} at {y} m, the ground at {} m", t.height(x, z));
        }
        let (x, z) = (v(&b, "Hips_x"), v(&b, "Hips_z"));
        let above = v(&b, "Hips_y") - t.height(x, z);
        assert!((above - v(&a, "Hips_y")).abs() < 0.05, "hips {above} m above the hills, {} on flat", v(&a, "Hips_y"));
        lifted = lifted.max(t.height(x, z));
    }
    assert!(lifted > 0.05, "the run never left the hills' lowest ground ({lifted} m)");
}

#[test]
fn bad_terrains_are_errors_naming_the_file_or_option() {
    if model_missing() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let junk = tmp.path().join("junk.png");
    std::fs::write(&junk, b"not a png at all").unwrap();
    let j = junk.to_str().unwrap();
    let e = rollout(tmp.path(), &["--terrain", j, "--terrain-extent-m", "20", "--terrain-height-m", "2"]).unwrap_err();
    assert!(e.contains("junk.png") && e.contains("PNG"), "{e}");
    let e = rollout(tmp.path(), &["--terrain", j]).unwrap_err();
    assert!(e.contains("--terrain-extent-m"), "{e}");
    let e = rollout(tmp.path(), &["--terrain", "moon"]).unwrap_err();
    assert!(e.contains("moon") && e.contains("flat, hills, steps"), "{e}");
    // A real heightmap with a non-positive extent.
    let png = tmp.path().join("steps.png");
    let steps = Terrain::built_in(BuiltIn::Steps);
    steps.write_png(&png, steps.png_height_m()).unwrap();
    let p = png.to_str().unwrap();
    let e = rollout(tmp.path(), &["--terrain", p, "--terrain-extent-m", "0", "--terrain-height-m", "1"]).unwrap_err();
    assert!(e.contains("steps.png") && e.contains("extent"), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    rollout(tmp.path(), &["--terrain", p, "--terrain-extent-m", "40", "--terrain-height-m", "0.7"]).unwrap();
}
