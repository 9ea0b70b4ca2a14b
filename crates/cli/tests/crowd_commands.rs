//! `mann crowd` end to end on the built-in model: the JSON report, the CSV
//! layout and values, and clear errors before any work for bad input.

use std::process::Command;

fn mann() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mann"))
}

fn fails_with(args: &[&str], expected: &[&str]) {
    let out = mann().arg("crowd").args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} succeeded");
    assert!(!err.contains("panicked"), "{err}");
    for e in expected {
        assert!(err.contains(e), "{args:?}: expected `{e}` in: {err}");
    }
}

#[test]
fn bad_crowds_are_refused_before_any_work() {
    fails_with(&["--dogs", "0", "--seconds", "1"], &["--dogs 0", "at least one dog"]);
    fails_with(&["--dogs", "1000000", "--seconds", "1"], &["--dogs 1000000", "at most 1024"]);
    fails_with(&["--dogs", "4", "--seconds", "0"], &["--seconds 0"]);
    fails_with(&["--dogs", "4", "--seconds", "1e9"], &["--seconds"]);
    fails_with(&["--dogs", "4", "--seconds", "1", "--threads", "0"], &["--threads 0"]);
    fails_with(&["--dogs", "4", "--seconds", "1", "--terrain", "nowhere"], &["--terrain nowhere"]);
    let tmp = tempfile::tempdir().unwrap();
    // A model that does not fit the controller (300 outputs instead of 363).
    let model = tmp.path().join("small.safetensors");
    let config = mann_core::MannConfig { outputs: 300, ..mann_core::MannConfig::paper_io(2, 16) };
    let p = mann_core::MannParameters::random(config, 1);
    mann_core::io::save_safetensors(&p, &model, mann_core::Precision::F32).unwrap();
    let m = model.to_str().unwrap();
    fails_with(&["--model", m, "--dogs", "4", "--seconds", "1"], &["small.safetensors", "does not fit", "300"]);
    fails_with(&["--model", "/no/such/model.safetensors", "--dogs", "4", "--seconds", "1"], &["/no/such/model"]);
    // An output folder that does not exist: refused, nothing left behind.
    let csv = tmp.path().join("missing/out.csv");
    fails_with(&["--dogs", "2", "--seconds", "1", "-o", csv.to_str().unwrap()], &["does not exist"]);
}

#[test]
fn a_short_crowd_reports_and_writes_every_dog_every_frame() {
    let tmp = tempfile::tempdir().unwrap();
    let csv = tmp.path().join("crowd.csv");
    let out = mann()
        .args(["crowd", "--dogs", "8", "--seconds", "2", "--seed", "3", "--threads", "2", "--json", "-o"])
        .arg(&csv)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(j["dogs"], 8);
    assert_eq!(j["frames"], 120);
    let num = |k: &str| j[k].as_f64().unwrap_or_else(|| panic!("{k} missing in {j}"));
    let (median, p90, network) = (num("median_ms_per_frame"), num("p90_ms_per_frame"), num("network_ms_per_frame"));
    assert!(median > 0.0 && p90 >= median && network > 0.0 && network <= p90, "{j}");
    assert_eq!(j["all_finite"], true);
    assert_eq!(j["rejected_frames"], 0);
    assert_eq!(j["world_exits"], 0);
    assert!(num("min_separation_m") >= 0.5, "{j}");
    // Bodies (spines, from the displayed joints) never overlap.
    assert!(num("min_body_gap_m") >= 0.0, "{j}");
    assert!(num("max_distance_from_spawn_m") > 0.05, "the dogs never moved: {j}");
    assert!(num("longest_stuck_s") < 2.0, "{j}");
    assert!(num("bytes_per_dog") > 1000.0, "{j}");

    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let experts = j["experts"].as_u64().unwrap() as usize;
    let mut expected = String::from("frame,dog,root_x,root_z,root_yaw_deg,speed_mps,idle,move,jump,sit,stand,lie");
    for k in 0..experts {
        expected += &format!(",gate_{k}");
    }
    assert_eq!(lines[0], expected);
    assert_eq!(lines.len(), 1 + 120 * 8, "one row per dog per frame");
    let columns = lines[0].split(',').count();
    for (i, l) in lines[1..].iter().enumerate() {
        let v: Vec<f64> = l.split(',').map(|x| x.parse::<f64>().unwrap()).collect();
        assert_eq!(v.len(), columns, "row {i}");
        assert_eq!((v[0] as usize, v[1] as usize), (i / 8, i % 8), "row {i}");
        assert!(v.iter().all(|x| x.is_finite()), "row {i}: {l}");
        let actions: f64 = v[6..12].iter().sum();
        let gates: f64 = v[12..].iter().sum();
        assert!((actions - 1.0).abs() < 1e-2 && (gates - 1.0).abs() < 1e-2, "row {i}: {l}");
        assert!(v[5] >= 0.0 && v[5] < 10.0, "row {i}: speed {}", v[5]);
    }
    // The dogs do not share one blend: in the last frame, not every dog's gating row is the same.
    let last: Vec<&str> = lines[lines.len() - 8..].iter().map(|l| l.splitn(13, ',').nth(12).unwrap()).collect();
    assert!(last.iter().any(|g| *g != last[0]), "{last:?}");
}

/// Levels of detail on the command line: bad budgets and interval lists are
/// refused before any work; a run reports the budget, the dogs per rate and,
/// with `--quality`, the motion measures per interval.
#[test]
fn the_animation_budget_is_checked_reported_and_measured() {
    fails_with(&["--dogs", "4", "--seconds", "1", "--budget-ms", "0"], &["--budget-ms", "budget 0"]);
    fails_with(&["--dogs", "4", "--seconds", "1", "--budget-ms=-3"], &["budget -3"]);
    fails_with(&["--dogs", "4", "--seconds", "1", "--intervals", "2,4"], &["intervals [2, 4]"]);
    fails_with(&["--dogs", "300", "--seconds", "1", "--quality"], &["--quality", "256"]);
    let out = mann()
        .args(["crowd", "--dogs", "12", "--seconds", "3", "--behaviour", "wander", "--spawn-radius-m", "30"])
        .args(["--budget-ms", "0.2", "--quality", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["lod"].as_str(), Some("on"), "{v}");
    assert!((v["budget_ms"].as_f64().unwrap() - 0.2).abs() < 1e-6, "{v}");
    let per: Vec<f64> = v["dogs_per_interval"].as_array().unwrap().iter().filter_map(|x| x.as_f64()).collect();
    assert_eq!(per.len(), 5);
    assert!((per.iter().sum::<f64>() - 12.0).abs() < 1e-3, "{per:?}");
    assert!(v["stepped_per_frame"].as_f64().unwrap() < 12.0, "a 0.2 ms budget steps fewer than all 12: {v}");
    let q = v["quality_by_interval"].as_object().unwrap();
    let mut intervals: Vec<u32> = q.keys().map(|k| k.parse().unwrap()).collect();
    intervals.sort_unstable();
    assert_eq!(intervals, [1, 2, 4, 8, 16]);
    let dogs: u64 = q.values().map(|x| x["dogs"].as_u64().unwrap()).sum();
    assert_eq!(dogs, 12, "every dog in one interval's row: {q:?}");
    assert_eq!(v["rejected_frames"], 0);
}
