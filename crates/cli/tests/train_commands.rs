//! `mann dataset` → `mann train` → `mann info` on the shared real clips.

use std::process::Command;

fn mann() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mann"))
}

#[test]
fn a_small_model_trained_on_real_clips_beats_the_mean() {
    let Some(shared) = test_support::shared_data("a_small_model_trained_on_real_clips_beats_the_mean") else { return };
    let tmp = tempfile::tempdir().unwrap();
    let (ds, model) = (tmp.path().join("ds"), tmp.path().join("out/dog.safetensors"));
    let mocap = shared.join("mocap");
    // The four MANN dog clips: validation holds out one whole clip.
    let mut clips: Vec<_> = std::fs::read_dir(mocap.join("mann-dog")).unwrap().map(|e| e.unwrap().path()).collect();
    clips.sort();
    let st = mann().arg("dataset").args(&clips).arg("--mirror").arg("-o").arg(&ds).status().unwrap();
    assert!(st.success());
    let st = mann()
        .args(["train"])
        .arg(&ds)
        .args(["--experts", "4", "--hidden", "64", "--epochs", "6", "--learning-rate", "1e-3", "--validation", "0.2"])
        .arg("-o")
        .arg(&model)
        .status()
        .unwrap();
    assert!(st.success());
    for suffix in [".safetensors", ".checkpoint.safetensors", ".loss.csv", ".loss.png"] {
        assert!(tmp.path().join(format!("out/dog{suffix}")).is_file(), "missing dog{suffix}");
    }
    let out = mann().arg("info").arg(&model).arg("--json").output().unwrap();
    assert!(out.status.success());
    let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(info["experts"], 4);
    assert_eq!(info["schema"], "mann-2018");
    assert_eq!(info["joint_names"].as_array().unwrap().len(), 27);
    let p = &info["provenance"];
    // Provenance names files, never this machine's folders.
    let command = p["command"].as_str().unwrap();
    assert!(command.starts_with("mann train ds ") && command.ends_with("-o dog.safetensors"), "{command}");
    assert!(!command.contains('/') && p["dataset"] == "ds", "{p}");
    for clip in p["validation_clips"].as_array().unwrap() {
        assert!(!clip.as_str().unwrap().starts_with('/'), "{clip}");
    }
    let (val, mean) = (p["validation_loss"].as_f64().unwrap(), p["validation_loss_of_mean"].as_f64().unwrap());
    eprintln!("validation loss {val:.4}, predicting the mean {mean:.4}");
    assert!(val < 0.75 * mean, "validation loss {val} is not well below the mean predictor's {mean}");
    let csv = std::fs::read_to_string(tmp.path().join("out/dog.loss.csv")).unwrap();
    assert_eq!(csv.lines().count(), 7, "header and one line per epoch");

    // Resume to 8 epochs: continues, does not start over.
    let st = mann()
        .arg("train")
        .arg(&ds)
        .args(["--experts", "4", "--hidden", "64", "--epochs", "8", "--resume", "-o"])
        .arg(&model)
        .status()
        .unwrap();
    assert!(st.success());
    let csv = std::fs::read_to_string(tmp.path().join("out/dog.loss.csv")).unwrap();
    assert_eq!(csv.lines().count(), 9);
}

#[test]
fn train_bench_prints_samples_per_second() {
    let Some(shared) = test_support::shared_data("train_bench_prints_samples_per_second") else { return };
    let tmp = tempfile::tempdir().unwrap();
    let ds = tmp.path().join("ds");
    let clip = shared.join("mocap/mann-dog/D1_001_KAN01_001.bvh");
    assert!(mann().arg("dataset").arg(&clip).arg("-o").arg(&ds).status().unwrap().success());
    let out = mann()
        .arg("train")
        .arg(&ds)
        .args(["--experts", "2", "--hidden", "32", "--bench", "--bench-batches", "10", "--validation", "0", "-o"])
        .arg(tmp.path().join("unused.safetensors"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["samples_per_s"].as_f64().unwrap() > 0.0);
    assert!(!tmp.path().join("unused.safetensors").exists(), "--bench writes no model");
}

#[test]
fn a_missing_or_broken_dataset_is_a_clear_error() {
    let tmp = tempfile::tempdir().unwrap();
    let out = mann().arg("train").arg(tmp.path()).arg("-o").arg(tmp.path().join("m.safetensors")).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("manifest.json"), "{err}");
    std::fs::write(tmp.path().join("manifest.json"), "{\"schema\": 3}").unwrap();
    let out = mann().arg("train").arg(tmp.path()).arg("-o").arg(tmp.path().join("m.safetensors")).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("manifest.json") && !err.contains("panicked"), "{err}");
}
