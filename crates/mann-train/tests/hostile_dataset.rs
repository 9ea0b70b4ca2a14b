//! Regression tests for hostile dataset folders and training data: paths
//! that leave the folder, sizes that do not match, devices, bad rates and
//! encodings, and values that would make the loss overflow.

use std::path::Path;

use mann_train::Dataset;

fn write_dataset(dir: &Path, manifest: impl Fn(&mut serde_json::Value)) {
    let rows = 6;
    let floats = |n: usize| (0..n).flat_map(|i| (i as f32 * 0.1).to_le_bytes()).collect::<Vec<u8>>();
    std::fs::write(dir.join("input.f32"), floats(rows * 4)).unwrap();
    std::fs::write(dir.join("output.f32"), floats(rows * 2)).unwrap();
    let mut m = serde_json::json!({"schema": "mann-2018", "fps": 60.0, "input_dim": 4, "output_dim": 2, "rows": rows,
        "input_file": "input.f32", "output_file": "output.f32", "dtype": "f32-le",
        "clips": [{"source": "a.bvh", "mirrored": false, "row_start": 0, "row_end": 6}]});
    manifest(&mut m);
    std::fs::write(dir.join("manifest.json"), m.to_string()).unwrap();
}

fn load_error(edit: impl Fn(&mut serde_json::Value)) -> String {
    let dir = tempfile::tempdir().unwrap();
    write_dataset(dir.path(), edit);
    format!("{}", Dataset::load(dir.path()).unwrap_err())
}

#[test]
fn the_valid_folder_loads() {
    let dir = tempfile::tempdir().unwrap();
    write_dataset(dir.path(), |_| {});
    assert_eq!(Dataset::load(dir.path()).unwrap().0.rows(), 6);
}

#[test]
fn manifest_paths_stay_inside_the_dataset_folder() {
    let start = std::time::Instant::now();
    for name in ["/dev/zero", "../input.f32", "/etc/passwd", "", "a/../../x"] {
        let e = load_error(|m| m["input_file"] = name.into());
        assert!(e.contains("manifest.json") && e.contains("input_file"), "{name:?}: {e}");
    }
    // A link inside the folder that leads out of it (to a device) is refused too.
    let dir = tempfile::tempdir().unwrap();
    write_dataset(dir.path(), |m| m["output_file"] = "zero".into());
    std::os::unix::fs::symlink("/dev/zero", dir.path().join("zero")).unwrap();
    let e = Dataset::load(dir.path()).unwrap_err().to_string();
    assert!(e.contains("outside the dataset folder"), "{e}");
    assert!(start.elapsed().as_secs() < 5, "errors come before any large read");
}

#[test]
fn file_sizes_are_checked_against_rows_before_reading() {
    let e = load_error(|m| m["rows"] = 1_000_000_000_000u64.into());
    assert!(e.contains("manifest.json") && e.contains("more than"), "{e}");
    let e = load_error(|m| m["rows"] = 7.into());
    assert!(e.contains("input.f32") && e.contains("96 bytes"), "{e}");
    // A row count whose byte size overflows.
    let e = load_error(|m| m["rows"] = u64::MAX.into());
    assert!(e.contains("manifest.json"), "{e}");
}

#[test]
fn rates_encodings_and_clip_ranges_are_checked() {
    for fps in [0.0, -60.0, 1e9] {
        let e = load_error(|m| m["fps"] = fps.into());
        assert!(e.contains("`fps`"), "{fps}: {e}");
    }
    for dtype in ["f64-le", "f32-be", ""] {
        let e = load_error(|m| m["dtype"] = dtype.into());
        assert!(e.contains("`dtype`"), "{dtype}: {e}");
    }
    assert!(load_error(|m| m["schema"] = "".into()).contains("`schema`"));
    let e = load_error(|m| m["clips"][0]["row_end"] = 99.into());
    assert!(e.contains("a.bvh"), "{e}");
    let e = load_error(|m| {
        m.as_object_mut().unwrap().remove("fps");
    });
    assert!(e.contains("fps"), "{e}");
}

#[test]
fn rows_with_absurd_values_are_rejected() {
    // A few finite 1e38 values made the validation loss infinite.
    let dir = tempfile::tempdir().unwrap();
    write_dataset(dir.path(), |_| {});
    let mut bytes = std::fs::read(dir.path().join("input.f32")).unwrap();
    bytes[4 * 9..4 * 10].copy_from_slice(&1e38f32.to_le_bytes());
    std::fs::write(dir.path().join("input.f32"), bytes).unwrap();
    let e = Dataset::load(dir.path()).unwrap_err().to_string();
    assert!(e.contains("row 2, column 1") && e.contains("1e6"), "{e}");
}

/// Six rows of (phase, increment), row 3 replaced by `row3` when given.
fn write_phase(dir: &Path, row3: Option<[f32; 2]>) {
    let mut rows: Vec<[f32; 2]> = (0..6).map(|r| [r as f32 * 0.1, 0.1]).collect();
    if let Some(r) = row3 {
        rows[3] = r;
    }
    std::fs::write(dir.join("phase.f32"), rows.iter().flatten().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>())
        .unwrap();
}

#[test]
fn phase_loads_when_the_manifest_names_it_and_not_otherwise() {
    let dir = tempfile::tempdir().unwrap();
    write_dataset(dir.path(), |_| {});
    write_phase(dir.path(), None);
    // Without `phase_file` the file beside it is not read: datasets without phase load as before.
    let (d, m) = Dataset::load(dir.path()).unwrap();
    assert!(d.phase.is_none() && m.phase_file.is_none());
    write_dataset(dir.path(), |m| {
        m["phase_file"] = "phase.f32".into();
        m["phase_source"] = "contacts: test".into();
    });
    let (d, m) = Dataset::load(dir.path()).unwrap();
    assert_eq!(m.phase_source.as_deref(), Some("contacts: test"));
    assert_eq!(d.phase.as_ref().map(Vec::len), Some(12));
    assert_eq!(d.row_phase(4), Some((0.4, 0.1)));
}

#[test]
fn bad_phase_files_are_errors_naming_the_file_and_row() {
    let with_phase = |m: &mut serde_json::Value| m["phase_file"] = "phase.f32".into();
    for (row3, what) in [
        ([1.0, 0.1], "row 3: phase 1 is outside [0, 1)"),
        ([-0.2, 0.1], "row 3: phase -0.2"),
        ([f32::NAN, 0.1], "row 3: phase NaN"),
        ([0.3, 0.5], "row 3: phase increment 0.5"),
        ([0.3, -0.1], "row 3: phase increment -0.1"),
        ([0.3, f32::INFINITY], "row 3: phase increment inf"),
    ] {
        let dir = tempfile::tempdir().unwrap();
        write_dataset(dir.path(), with_phase);
        write_phase(dir.path(), Some(row3));
        let e = Dataset::load(dir.path()).unwrap_err().to_string();
        assert!(e.contains("phase.f32") && e.contains(what), "{row3:?}: {e}");
    }
    // Sizes are checked before reading, like the row files; the name stays in the folder.
    let dir = tempfile::tempdir().unwrap();
    write_dataset(dir.path(), with_phase);
    std::fs::write(dir.path().join("phase.f32"), [0u8; 40]).unwrap();
    let e = Dataset::load(dir.path()).unwrap_err().to_string();
    assert!(e.contains("phase.f32") && e.contains("40 bytes") && e.contains("6 rows of 2"), "{e}");
    let e = load_error(|m| m["phase_file"] = "../phase.f32".into());
    assert!(e.contains("manifest.json") && e.contains("phase_file"), "{e}");
    let e = load_error(with_phase);
    assert!(e.contains("phase.f32"), "missing file: {e}");
}
