//! Regression tests for hostile rig maps and label files: values that cannot
//! be meaningful are errors naming the file and the field.

use motion::{ActionLabels, RigMap};

fn labrador_text() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/rigs/labrador.toml")).unwrap()
}

fn read_toml(text: &str) -> Result<RigMap, String> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("map.toml");
    std::fs::write(&path, text).unwrap();
    RigMap::read(&path).map_err(|e| e.to_string())
}

#[test]
fn rig_maps_with_nan_or_absurd_numbers_are_rejected() {
    let text = labrador_text();
    read_toml(&text).expect("the shipped map is valid");
    for (field, line, bad) in [
        ("ground_height", "ground_height = 0.0", "ground_height = nan"),
        ("ground_height", "ground_height = 0.0", "ground_height = 1e30"),
        ("ground_height", "ground_height = 0.0", "ground_height = -inf"),
        ("scale", "scale = 0.78", "scale = nan"),
        ("scale", "scale = 0.78", "scale = 1e300"),
        ("unit_scale", "unit_scale = 0.01", "unit_scale = 0.0"),
        ("unit_scale", "unit_scale = 0.01", "unit_scale = inf"),
    ] {
        assert!(text.contains(line), "{line}");
        let e = read_toml(&text.replace(line, bad)).unwrap_err();
        assert!(e.contains("map.toml") && e.contains(&format!("`{field}`")), "{bad}: {e}");
    }
}

#[test]
fn rig_maps_from_devices_or_huge_files_stop_at_the_limit() {
    let e = RigMap::read(std::path::Path::new("/dev/zero")).unwrap_err().to_string();
    assert!(e.contains("/dev/zero") && e.contains("larger than"), "{e}");
}

#[test]
fn label_files_longer_than_their_clip_stop_early() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.labels.csv");
    let mut text = String::from("frame,idle,move,jump,sit,stand,lie\n");
    for f in 0..5 {
        text += &format!("{f},1,0,0,0,0,0\n");
    }
    std::fs::write(&path, &text).unwrap();
    assert_eq!(ActionLabels::read_csv(&path, 60.0, 5).unwrap().len(), 5);
    let e = ActionLabels::read_csv(&path, 60.0, 3).unwrap_err().to_string();
    assert!(e.contains("c.labels.csv") && e.contains("3 frames"), "{e}");
    // A device never ends; the label file's size limit follows from the clip's length.
    assert!(ActionLabels::read_csv(std::path::Path::new("/dev/zero"), 60.0, 10).is_err());
}
