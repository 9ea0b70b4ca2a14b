//! `mann info`, `predict`, `bench` and `train` with PFNN models.

use std::path::Path;
use std::process::Command;

use mann_core::{MannConfig, MannParameters, Precision, catmull_rom_weights, io};

fn mann() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mann"))
}

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|f| f.to_le_bytes()).collect()
}

#[test]
fn info_and_predict_show_and_run_a_pfnn() {
    let tmp = tempfile::tempdir().unwrap();
    let model = tmp.path().join("pfnn.safetensors");
    io::save_safetensors(&MannParameters::random(MannConfig::paper_pfnn(16), 3), &model, Precision::F32).unwrap();
    let out = mann().arg("info").arg(&model).arg("--json").output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!((v["model"].as_str(), v["control_points"].as_u64()), (Some("pfnn"), Some(4)));
    assert_eq!((v["row_inputs"].as_u64(), v["outputs"].as_u64()), (Some(481), Some(364)));
    let out = mann().arg("info").arg(&model).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("PFNN model") && text.contains("4 control points"), "{text}");
    assert!(!text.contains("gating:"), "{text}");

    // Rows of 480 features and the phase; the "gating" file gets the coefficients.
    let phases = [0.0f32, 0.375, 0.9];
    let mut x = vec![];
    for p in phases {
        x.extend(std::iter::repeat_n(0.1f32, 480));
        x.push(p);
    }
    let (xi, yo, go) = (tmp.path().join("x.bin"), tmp.path().join("y.bin"), tmp.path().join("g.bin"));
    std::fs::write(&xi, f32_bytes(&x)).unwrap();
    let mut predict = mann();
    predict.arg("predict").arg(&model).arg("--input").arg(&xi).arg("--output").arg(&yo).arg("--gating").arg(&go);
    let out = predict.output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(std::fs::metadata(&yo).unwrap().len(), 3 * 364 * 4);
    let g: Vec<f32> =
        std::fs::read(&go).unwrap().chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().unwrap())).collect();
    let want: Vec<f32> = phases.iter().flat_map(|&p| catmull_rom_weights(p)).collect();
    assert_eq!(g, want);
}

#[test]
fn bench_runs_a_random_pfnn() {
    let args = ["bench", "--model-kind", "pfnn", "--hidden", "32", "--batch", "3", "--steps", "30", "--json"];
    let out = mann().args(args).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!((v["model"].as_str(), v["experts"].as_u64()), (Some("pfnn"), Some(4)));
    assert!(v["ratio_to_stream_floor"].as_f64().unwrap() > 0.0);
}

/// A `mann dataset` folder of 480 → 363 rows without phase.f32.
fn dataset_without_phase(dir: &Path) {
    let rows = 20;
    std::fs::write(dir.join("input.f32"), f32_bytes(&vec![0.5; rows * 480])).unwrap();
    std::fs::write(dir.join("output.f32"), f32_bytes(&vec![0.25; rows * 363])).unwrap();
    let manifest = serde_json::json!({
        "schema": "mann-2018", "fps": 60.0, "input_dim": 480, "output_dim": 363, "rows": rows,
        "input_file": "input.f32", "output_file": "output.f32", "dtype": "f32-le",
        "clips": [{"source": "a.bvh", "row_start": 0, "row_end": 10}, {"source": "b.bvh", "row_start": 10, "row_end": 20}],
    });
    std::fs::write(dir.join("manifest.json"), manifest.to_string()).unwrap();
}

#[test]
fn a_pfnn_asked_of_a_dataset_without_phase_says_how_to_make_one() {
    let tmp = tempfile::tempdir().unwrap();
    let ds = tmp.path().join("nophase");
    std::fs::create_dir(&ds).unwrap();
    dataset_without_phase(&ds);
    let model = tmp.path().join("p.safetensors");
    let out =
        mann().arg("train").arg(&ds).args(["--model", "pfnn", "--epochs", "1", "-o"]).arg(&model).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("nophase") && err.contains("phase.f32") && err.contains("mann dataset"), "{err}");
    assert!(!err.contains("panicked") && !model.exists(), "{err}");
    let out =
        mann().arg("train").arg(&ds).args(["--model", "pfnn", "--experts", "8", "-o"]).arg(&model).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("4 control points"), "{err}");
    let out = mann().arg("train").arg(&ds).args(["--model", "lstm", "-o"]).arg(&model).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("mann or pfnn"), "{err}");
}

/// A random PFNN of the dog's schema whose phase advances about 0.03 cycles a frame.
fn walking_pfnn(path: &Path) {
    let mut p = MannParameters::random(MannConfig::paper_pfnn(16), 4);
    let last = p.y_mean.len() - 1;
    (p.y_mean[last], p.y_std[last]) = (0.03, 0.003);
    io::save_safetensors(&p, path, Precision::F32).unwrap();
}

#[test]
fn rollout_and_eval_drive_the_dog_with_a_pfnn() {
    let tmp = tempfile::tempdir().unwrap();
    let model = tmp.path().join("pfnn.safetensors");
    walking_pfnn(&model);
    let script = tmp.path().join("s.json");
    std::fs::write(&script, r#"{"duration_s": 2, "commands": [{"at_s": 0, "move": [0, 1], "gait": "trot"}]}"#).unwrap();
    let csv = tmp.path().join("out.csv");
    let out =
        mann().arg("rollout").arg("--model").arg(&model).arg("--script").arg(&script).arg("-o").arg(&csv).output();
    let out = out.unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let header: Vec<&str> = lines[0].split(',').collect();
    // The 4 coefficients, then the phase, before the contacts.
    let gate = header.iter().position(|h| *h == "gate_0").unwrap();
    assert_eq!(&header[gate..gate + 6], ["gate_0", "gate_1", "gate_2", "gate_3", "phase", "contact_LeftHandSite"]);
    assert_eq!(lines.len(), 1 + 120);
    let phases: Vec<f64> = lines[1..].iter().map(|l| l.split(',').nth(gate + 4).unwrap().parse().unwrap()).collect();
    assert!(phases.iter().all(|p| (0.0..1.0).contains(p)), "{phases:?}");
    let cycles: f64 = phases.windows(2).map(|w| (w[1] - w[0]).rem_euclid(1.0)).sum();
    assert!((2.5..4.5).contains(&cycles), "about 0.03 × 119 cycles: {cycles}");

    let json = tmp.path().join("eval.json");
    let quick = ["--long-run-s", "2", "--corpus-minutes", "0.3"];
    let out = mann().arg("eval").arg("--model").arg(&model).args(quick).arg("-o").arg(&json).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let r = &v[0];
    assert_eq!((r["kind"].as_str(), r["experts"].as_u64()), (Some("pfnn"), Some(4)));
    let rates = r["phase"]["rate_hz_per_mode"].as_object().expect("a PFNN reports its phase advance per mode");
    assert!(rates.values().all(|x| x.as_f64().is_some_and(|x| (0.0..=15.0).contains(&x))), "{rates:?}");
    assert!(r["stances"]["network"].is_object() && r["long_run"]["finite"].is_boolean());
    let report = String::from_utf8_lossy(&out.stdout);
    assert!(report.contains("PFNN, 4 control points") && report.contains("PFNN phase advance per mode"), "{report}");
}
