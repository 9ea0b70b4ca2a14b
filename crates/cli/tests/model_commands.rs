//! `mann info`, `import-ai4animation`, `convert`, `predict` and `bench` end to end.

use std::process::Command;

fn mann() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mann"))
}

fn read_f32(path: &std::path::Path) -> Vec<f32> {
    std::fs::read(path).unwrap().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
}

#[test]
fn import_then_predict_reproduces_the_reference() {
    let Some(shared) = test_support::shared_data("import_then_predict_reproduces_the_reference") else { return };
    let src = shared.join("mann-reference/ai4animation-k4-h64");
    let tmp = tempfile::tempdir().unwrap();
    let model = tmp.path().join("ref.safetensors");
    let st = mann().args(["import-ai4animation"]).arg(&src).arg("-o").arg(&model).status().unwrap();
    assert!(st.success());

    let out = mann().arg("info").arg(&model).arg("--json").output().unwrap();
    assert!(out.status.success());
    let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(info["experts"], 4);
    assert_eq!(info["hidden"], 64);
    assert_eq!(info["gating_indices"][12], 84);

    for m in [model.as_path(), src.as_path()] {
        let (y, g) = (tmp.path().join("y.bin"), tmp.path().join("g.bin"));
        let st = mann()
            .arg("predict")
            .arg(m)
            .arg("--input")
            .arg(src.join("cases_input.bin"))
            .arg("--output")
            .arg(&y)
            .arg("--gating")
            .arg(&g)
            .status()
            .unwrap();
        assert!(st.success());
        for (got, want) in [
            (read_f32(&y), read_f32(&src.join("cases_output.bin"))),
            (read_f32(&g), read_f32(&src.join("cases_gating.bin"))),
        ] {
            assert_eq!(got.len(), want.len());
            let worst = got.iter().zip(&want).map(|(a, b)| (a - b).abs() / b.abs().max(1.0)).fold(0.0, f32::max);
            assert!(worst < 1e-4, "{}: {worst}", m.display());
        }
    }
}

#[test]
fn bad_inputs_fail_with_the_file_named() {
    let tmp = tempfile::tempdir().unwrap();
    let bogus = tmp.path().join("bogus.safetensors");
    std::fs::write(&bogus, b"nope").unwrap();
    let out = mann().arg("info").arg(&bogus).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bogus.safetensors"), "{err}");
    assert!(!err.contains("panicked"), "{err}");

    // A model, then an input file that is not whole rows.
    let model = tmp.path().join("m.safetensors");
    let p = mann_core::MannParameters::random(mann_core::MannConfig::paper_io(2, 16), 1);
    mann_core::io::save_safetensors(&p, &model, mann_core::Precision::F32).unwrap();
    let x = tmp.path().join("x.bin");
    std::fs::write(&x, vec![0u8; 480 * 4 + 4]).unwrap();
    let out = mann()
        .arg("predict")
        .arg(&model)
        .arg("--input")
        .arg(&x)
        .arg("--output")
        .arg(tmp.path().join("y.bin"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("x.bin") && err.contains("rows"), "{err}");
}

/// `MANN_KERNEL` reaches every kernel choice, the probes included, and a
/// bad value stops the command with the variable and the choices named.
#[test]
fn mann_kernel_forces_a_kernel_and_a_bad_one_is_a_clear_error() {
    let bench =
        ["bench", "--experts", "2", "--hidden", "32", "--batch", "3", "--threads", "2", "--steps", "20", "--json"];
    let out = mann().env("MANN_KERNEL", "portable").args(bench).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!((v["kernel"].as_str(), v["simd"].as_str()), (Some("portable"), Some("portable")));
    assert!(v["fma_peak_gflop_per_s"].is_null(), "no vector probe under the portable kernel: {v}");
    let out = mann().env("MANN_KERNEL", "portable").args(["info", "--json"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["kernel"], "portable");
    // The best kernel of this CPU when the variable is unset.
    let out = mann().env_remove("MANN_KERNEL").args(["info", "--json"]).output().unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["kernel"].as_str(), Some(mann_core::cpu::Features::detect().kernels().next().unwrap().name()));

    let lacking = mann_core::Kernel::ALL.into_iter().find(|k| !k.is_supported()).map(|k| k.name());
    for bad in ["sse9"].into_iter().chain(lacking) {
        let out = mann().env("MANN_KERNEL", bad).args(bench).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && out.status.code().is_some(), "MANN_KERNEL={bad}: {err}");
        assert!(err.contains(&format!("MANN_KERNEL={bad}")) && err.contains("portable"), "{err}");
    }
}

#[test]
fn bench_reports_json() {
    let out = mann()
        .args([
            "bench",
            "--experts",
            "2",
            "--hidden",
            "32",
            "--batch",
            "3",
            "--threads",
            "2",
            "--steps",
            "30",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in ["median_us_per_step", "batch", "experts", "hidden", "threads"] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["batch"], 3);
    assert_eq!(v["threads"], 2);
    assert!(v["median_us_per_step"].as_f64().unwrap() > 0.0);
}

#[test]
fn convert_writes_the_built_in_model_in_half_the_bytes_and_names_a_bad_output() {
    let tmp = tempfile::tempdir().unwrap();
    let half = tmp.path().join("half.safetensors");
    let out = mann().args(["convert", "--precision", "f16", "-o"]).arg(&half).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let full =
        std::fs::metadata(concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/models/dog.safetensors")).unwrap().len();
    let written = std::fs::metadata(&half).unwrap().len();
    let ratio = written as f64 / full as f64;
    // The expert weights are nearly all of the file; the rest stays f32.
    assert!((0.49..0.52).contains(&ratio), "{written} of {full} bytes ({ratio:.3})");
    // It is a model the other commands read: the same network, 8 × 512.
    let info = mann().arg("info").arg(&half).arg("--json").output().unwrap();
    assert!(info.status.success(), "{}", String::from_utf8_lossy(&info.stderr));
    let info: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!((info["experts"].as_u64(), info["hidden"].as_u64()), (Some(8), Some(512)), "{info}");

    let nowhere = tmp.path().join("no/such/folder/m.safetensors");
    let out = mann().args(["convert", "--precision", "f16", "-o"]).arg(&nowhere).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("m.safetensors"), "the error names the file: {err}");
    let out = mann().args(["convert", "--precision", "f8", "-o"]).arg(&half).output().unwrap();
    assert!(!out.status.success(), "f8 is not a precision");
}
