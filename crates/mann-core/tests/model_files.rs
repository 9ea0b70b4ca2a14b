// Model files in temporary folders: WASI has no temporary directory, so
// not on wasm (`.ci/wasm-tests` runs the kernel and network tests there).
#![cfg(not(target_family = "wasm"))]

mod common;

use std::path::Path;

use mann_core::io::{load_ai4animation, load_model, load_safetensors, load_safetensors_from_bytes, save_safetensors};
use mann_core::{Mann, MannConfig, MannParameters, ModelError, ParamsError, Precision};

fn sample() -> MannParameters {
    let mut p = MannParameters::random(MannConfig::paper_io(3, 24), 4);
    p.info.schema = "mann-2018".into();
    p.info.joint_names = vec!["Hips".into(), "Spine".into()];
    p.info.provenance.insert("epochs".into(), 3.into());
    p
}

/// Writes `p` in the original trainer's folder layout.
fn write_ai4animation(p: &MannParameters, dir: &Path) {
    let put = |name: &str, v: &[f32]| {
        let bytes: Vec<u8> = v.iter().flat_map(|f| f.to_le_bytes()).collect();
        std::fs::write(dir.join(format!("{name}.bin")), bytes).unwrap();
    };
    put("Xmean", &p.x_mean);
    put("Xstd", &p.x_std);
    put("Ymean", &p.y_mean);
    put("Ystd", &p.y_std);
    for (l, d) in p.gating.iter().enumerate() {
        put(&format!("wc{l}_w"), &d.weight);
        put(&format!("wc{l}_b"), &d.bias);
    }
    for (l, e) in p.experts.iter().enumerate() {
        let (wn, bn) = (e.inputs * e.outputs, e.outputs);
        for k in 0..e.experts {
            put(&format!("cp{l}_a{k}"), &e.weight[k * wn..(k + 1) * wn]);
            put(&format!("cp{l}_b{k}"), &e.bias[k * bn..(k + 1) * bn]);
        }
    }
}

#[test]
fn safetensors_round_trip_keeps_everything() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.safetensors");
    let p = sample();
    save_safetensors(&p, &path, Precision::F32).unwrap();
    let q = load_safetensors(&path).unwrap();
    assert_eq!(p, q);
    // No temporary file is left beside it.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn a_model_in_memory_loads_as_its_file_does_and_errors_name_it() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.safetensors");
    let p = sample();
    save_safetensors(&p, &path, Precision::F16).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let name = Path::new("built-in model");
    assert_eq!(load_safetensors_from_bytes(&bytes, name).unwrap(), load_safetensors(&path).unwrap());
    // The same checks: a truncated copy and a wrong size are refused, naming it.
    let e = load_safetensors_from_bytes(&bytes[..bytes.len() / 2], name).unwrap_err().to_string();
    assert!(e.starts_with("built-in model:") && e.contains("safetensors"), "{e}");
    let at = bytes.windows(13).position(|w| w == b"\"hidden\":\"24\"").unwrap();
    let mut wrong = bytes.clone();
    wrong[at..at + 13].copy_from_slice(b"\"hidden\":\"25\"");
    let e = load_safetensors_from_bytes(&wrong, name).unwrap_err().to_string();
    assert!(e.contains("built-in model") && e.contains("experts.0.weight"), "{e}");
}

#[test]
fn f16_model_files_are_half_the_size_and_close() {
    let dir = tempfile::tempdir().unwrap();
    let p = MannParameters::random(MannConfig::paper_io(4, 128), 9);
    let (a, b) = (dir.path().join("a.safetensors"), dir.path().join("b.safetensors"));
    save_safetensors(&p, &a, Precision::F32).unwrap();
    save_safetensors(&p, &b, Precision::F16).unwrap();
    let (sa, sb) = (std::fs::metadata(&a).unwrap().len(), std::fs::metadata(&b).unwrap().len());
    assert!(sb < sa * 6 / 10, "{sb} vs {sa}");
    let q = load_safetensors(&b).unwrap();
    let worst = p.experts[1].weight.iter().zip(&q.experts[1].weight).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
    assert!(worst > 0.0 && worst < 1e-3, "{worst}");
    assert_eq!(p.x_std, q.x_std, "normalisation stays f32");
}

#[test]
fn ai4animation_folder_infers_sizes_and_matches_the_network() {
    let dir = tempfile::tempdir().unwrap();
    let p = sample();
    write_ai4animation(&p, dir.path());
    let q = load_ai4animation(dir.path(), None).unwrap();
    assert_eq!(q.config, p.config);
    assert_eq!(q.experts, p.experts);
    assert_eq!(q.gating, p.gating);
    let net = Mann::new(&q, Precision::F32).unwrap();
    let x = common::inputs(&p, 1, 5);
    let (mut y, mut g) = (vec![0.0; 363], vec![0.0; 3]);
    net.evaluate(&x, &mut y, &mut g, &mut net.scratch()).unwrap();
    let (ry, _) = common::reference(&p, &x);
    for (a, b) in y.iter().zip(&ry) {
        assert!((*a as f64 - b).abs() < 1e-4 * (1.0 + b.abs()));
    }
    assert!(load_model(dir.path()).is_ok(), "a folder loads as AI4Animation");
}

#[test]
fn ai4animation_gating_indices_are_required_unless_paper_sized() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = MannConfig::paper_io(2, 16);
    config.gating_indices = vec![1, 2, 3, 4, 5];
    let p = MannParameters::random(config, 1);
    write_ai4animation(&p, dir.path());
    let e = load_ai4animation(dir.path(), None).unwrap_err().to_string();
    assert!(e.contains("5 inputs") && e.contains("--gating-indices"), "{e}");
    let q = load_ai4animation(dir.path(), Some(&[1, 2, 3, 4, 5])).unwrap();
    assert_eq!(q.config.gating_indices, vec![1, 2, 3, 4, 5]);
    assert!(load_ai4animation(dir.path(), Some(&[1, 2])).is_err());
}

#[test]
fn bad_ai4animation_folders_name_the_file() {
    let p = sample();
    // Missing file.
    let dir = tempfile::tempdir().unwrap();
    write_ai4animation(&p, dir.path());
    std::fs::remove_file(dir.path().join("wc1_w.bin")).unwrap();
    let e = load_ai4animation(dir.path(), None).unwrap_err().to_string();
    assert!(e.contains("wc1_w.bin") && e.contains("missing"), "{e}");
    // Truncated expert file.
    let dir = tempfile::tempdir().unwrap();
    write_ai4animation(&p, dir.path());
    let f = dir.path().join("cp1_a2.bin");
    let bytes = std::fs::read(&f).unwrap();
    std::fs::write(&f, &bytes[..bytes.len() - 8]).unwrap();
    let e = load_ai4animation(dir.path(), None).unwrap_err().to_string();
    assert!(e.contains("cp1_a2.bin"), "{e}");
    // Not a whole number of floats.
    std::fs::write(&f, &bytes[..bytes.len() - 3]).unwrap();
    let e = load_ai4animation(dir.path(), None).unwrap_err().to_string();
    assert!(e.contains("cp1_a2.bin") && e.contains("float32"), "{e}");
    // NaN.
    let dir = tempfile::tempdir().unwrap();
    let mut q = p.clone();
    q.gating[2].weight[1] = f32::NAN;
    write_ai4animation(&q, dir.path());
    let e = load_ai4animation(dir.path(), None).unwrap_err();
    assert!(matches!(e, ModelError::Invalid { source: ParamsError::NotFinite { .. }, .. }), "{e}");
    assert!(e.to_string().contains(&dir.path().display().to_string()), "{e}");
    // Not a folder.
    assert!(load_ai4animation(&dir.path().join("nope"), None).is_err());
}

#[test]
fn bad_safetensors_files_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.safetensors");
    save_safetensors(&sample(), &path, Precision::F32).unwrap();
    let good = std::fs::read(&path).unwrap();

    let missing = dir.path().join("none.safetensors");
    let e = load_safetensors(&missing).unwrap_err().to_string();
    assert!(e.contains("none.safetensors"), "{e}");

    std::fs::write(&path, &good[..good.len() / 2]).unwrap();
    let e = load_safetensors(&path).unwrap_err().to_string();
    assert!(e.contains("m.safetensors") && e.contains("safetensors"), "{e}");

    std::fs::write(&path, b"definitely not a model").unwrap();
    assert!(load_safetensors(&path).is_err());

    // Metadata that disagrees with the tensors: a wrong-sized model.
    let replace = |from: &[u8], to: &[u8]| {
        let at = good.windows(from.len()).position(|w| w == from).expect("metadata entry present");
        let mut b = good.clone();
        b[at..at + to.len()].copy_from_slice(to);
        b
    };
    std::fs::write(&path, replace(b"\"hidden\":\"24\"", b"\"hidden\":\"25\"")).unwrap();
    let e = load_safetensors(&path).unwrap_err().to_string();
    assert!(e.contains("experts.0.weight") && e.contains("25"), "{e}");

    // A NaN inside a tensor.
    let mut p = sample();
    p.y_mean[2] = f32::INFINITY;
    assert!(save_safetensors(&p, &path, Precision::F32).is_err(), "saving refuses non-finite parameters");

    // Wrong format marker.
    std::fs::write(&path, replace(b"\"format\":\"mann\"", b"\"format\":\"gpt2\"")).unwrap();
    let e = load_safetensors(&path).unwrap_err().to_string();
    assert!(e.contains("format"), "{e}");
}

/// Rewrites the metadata of a safetensors file (the tensors stay as they are).
fn with_metadata(bytes: &[u8], edit: impl Fn(&mut serde_json::Map<String, serde_json::Value>)) -> Vec<u8> {
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let mut header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
    edit(header["__metadata__"].as_object_mut().unwrap());
    let text = serde_json::to_vec(&header).unwrap();
    let mut out = (text.len() as u64).to_le_bytes().to_vec();
    out.extend_from_slice(&text);
    out.extend_from_slice(&bytes[8 + n..]);
    out
}

#[test]
fn huge_metadata_sizes_are_checked_against_the_tensors_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.safetensors");
    save_safetensors(&sample(), &good, Precision::F32).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let path = dir.path().join("huge.safetensors");
    // Each of these once made the loader allocate up to 4·10¹⁶ bytes.
    for key in ["outputs", "hidden", "gating_hidden", "inputs", "experts"] {
        for value in ["100000000000", "4000000000", "18446744073709551615"] {
            std::fs::write(&path, with_metadata(&bytes, |m| m[key] = value.into())).unwrap();
            let e = load_safetensors(&path).unwrap_err();
            let msg = e.to_string();
            assert!(msg.contains("huge.safetensors"), "{key}={value}: {msg}");
            assert!(
                matches!(e, ModelError::Shape { .. } | ModelError::Metadata { .. } | ModelError::Invalid { .. }),
                "{key}={value}: {msg}"
            );
        }
    }
    // Gating indices beyond the inputs, or a list the size of the file.
    std::fs::write(&path, with_metadata(&bytes, |m| m["gating_indices"] = "[1, 2, 999999]".into())).unwrap();
    assert!(load_safetensors(&path).is_err());
}

#[test]
fn absurd_values_are_rejected_with_the_tensor_named() {
    let mut p = sample();
    p.experts[1].weight[7] = 1e38;
    let e = p.validate().unwrap_err();
    assert!(matches!(&e, ParamsError::OutOfRange { tensor, index: 7, .. } if tensor == "experts.1.weight"), "{e}");
    let mut p = sample();
    p.x_std[5] = 1e-45;
    let e = p.validate().unwrap_err().to_string();
    assert!(e.contains("x_std") && e.contains("element 5"), "{e}");
    let mut p = sample();
    p.y_std[0] = -1.0;
    assert!(p.validate().is_err(), "negative spread");
    // Zero spread (a constant feature) stays valid, and so does the saver's output.
    let mut p = sample();
    p.x_std[0] = 0.0;
    p.validate().unwrap();
    // Through the AI4Animation importer: Xstd = 1e-45 names the folder's tensor.
    let dir = tempfile::tempdir().unwrap();
    let mut p = sample();
    write_ai4animation(&p, dir.path());
    p.x_std[2] = 1e-45;
    let bytes: Vec<u8> = p.x_std.iter().flat_map(|f| f.to_le_bytes()).collect();
    std::fs::write(dir.path().join("Xstd.bin"), bytes).unwrap();
    let e = load_ai4animation(dir.path(), None).unwrap_err().to_string();
    assert!(e.contains("x_std") && e.contains("1e-45"), "{e}");
}

#[test]
fn ai4animation_shapes_json_must_agree_with_the_files() {
    let dir = tempfile::tempdir().unwrap();
    let p = sample();
    write_ai4animation(&p, dir.path());
    let shapes = |v: serde_json::Value| std::fs::write(dir.path().join("shapes.json"), v.to_string()).unwrap();
    let c = &p.config;
    let good = serde_json::json!({"experts": c.experts, "hidden": c.hidden, "gating_hidden": c.gating_hidden,
        "inputs": c.inputs, "outputs": c.outputs, "cases": 16, "gating_indices": c.gating_indices,
        "dtype": "float32 little-endian, C order (row-major)"});
    shapes(good.clone());
    assert_eq!(load_ai4animation(dir.path(), None).unwrap().config, p.config);
    for (key, value) in [
        ("experts", serde_json::json!(4)),
        ("hidden", serde_json::json!(25)),
        ("inputs", serde_json::json!(481)),
        ("dtype", serde_json::json!("float64")),
        ("gating_indices", serde_json::json!([1, 2, 3])),
        ("outputs", serde_json::json!(-1)),
    ] {
        let mut v = good.clone();
        v[key] = value;
        shapes(v);
        let e = load_ai4animation(dir.path(), None).unwrap_err().to_string();
        assert!(e.contains("shapes.json"), "{key}: {e}");
    }
    std::fs::write(dir.path().join("shapes.json"), "{not json").unwrap();
    assert!(load_ai4animation(dir.path(), None).unwrap_err().to_string().contains("shapes.json"));
}

#[test]
fn model_files_beyond_the_size_limit_are_refused_without_reading_them_whole() {
    // /dev/zero never ends: reading stops at the limit.
    let e = load_safetensors(Path::new("/dev/zero")).unwrap_err().to_string();
    assert!(e.contains("/dev/zero") && e.contains("larger than"), "{e}");
}
