//! Fuzz smoke: a few thousand deterministic mutations of valid inputs per
//! parser, each of which must end in `Ok` or an error (never a panic, never
//! more than a couple of seconds). Seeds come from the project's own code and
//! assets (the generator, the shipped rig map, scripts and dog), never from
//! the shared data. The longer-running fuzz targets live in `fuzz/`.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use mann_core::{MannParameters, Precision, io};
use mann_tests::mutate::{Rng, mutate_bytes, mutate_json, run_cases};
use motion::{BvhExport, BvhImport, Clip, RigMap};

/// Each case may take this long in the debug profile (a real parse takes milliseconds).
const PER_CASE: Duration = Duration::from_secs(3);

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A short generated take on the MANN rig (`frames` frames at 60 Hz).
fn synth_clip(frames: usize) -> (Clip, quadruped_synth::Take) {
    let mut take =
        quadruped_synth::Take::generate(11, &quadruped_synth::TakeConfig { seconds: 1.0, ..Default::default() });
    let n = take.clip.joints();
    take.clip.translations.truncate(frames * n);
    take.clip.rotations.truncate(frames * n);
    take.labels.truncate(frames);
    take.phase.truncate(frames);
    (take.clip.clone(), take)
}

/// Mutations of `seeds`: raw byte edits, and for JSON seeds, structural edits.
fn cases(seeds: &[Vec<u8>], n: usize, seed: u64, json: bool) -> Vec<Vec<u8>> {
    let mut rng = Rng::new(seed);
    let values: Vec<Option<serde_json::Value>> =
        seeds.iter().map(|s| if json { serde_json::from_slice(s).ok() } else { None }).collect();
    (0..n)
        .map(|_| {
            let i = rng.below(seeds.len());
            match &values[i] {
                Some(v) if rng.below(2) == 0 => {
                    let m = mutate_json(&mut rng, v);
                    let text = serde_json::to_vec(&m).unwrap();
                    if rng.below(4) == 0 { mutate_bytes(&mut rng, &text, seeds) } else { text }
                }
                _ => mutate_bytes(&mut rng, &seeds[i], seeds),
            }
        })
        .collect()
}

fn write(path: &Path, bytes: &[u8]) {
    std::fs::write(path, bytes).unwrap();
}

#[test]
fn bvh_mutations_never_panic() {
    let (clip, _) = synth_clip(12);
    let dog = motion::write_bvh(&clip, &BvhExport::inverse_of(&BvhImport::mann_dog()));
    let small = "HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n\
JOINT B\n{\nOFFSET 0 10 0\nCHANNELS 3 Yrotation Xrotation Zrotation\nEnd Site\n{\nOFFSET 0 5 0\n}\n}\n}\n\
MOTION\nFrames: 3\nFrame Time: 0.00833333\n1 2 3 10 20 30 40 50 60\n1 2 3 10 20 30 40 50 60\n0 0 0 0 0 0 0 0 0\n";
    let seeds = vec![dog.into_bytes(), small.as_bytes().to_vec()];
    let imports = [BvhImport::mann_dog(), BvhImport { target_fps: None, ..BvhImport::default() }];
    let (ok, total) = run_cases("bvh", cases(&seeds, 3000, 1, false), PER_CASE, |case| {
        let text = String::from_utf8_lossy(case);
        let mut any = false;
        for import in &imports {
            if let Ok(clip) = motion::parse_bvh(&text, "fuzz.bvh", import) {
                any = true;
                // What `mann labels` / `mann dataset` do next with a MANN clip.
                if clip.skeleton.names == motion::Skeleton::mann().names {
                    let l = motion::LabelledClip::new(clip);
                    let _ = l.features().row_frames();
                }
            }
        }
        any
    });
    assert!(ok > 0 && ok < total, "{ok} of {total} accepted: the seeds or the mutations are broken");
}

#[test]
fn rig_map_mutations_never_panic() {
    let toml = std::fs::read(repo().join("assets/rigs/labrador.toml")).unwrap();
    let labrador = RigMap::read(&repo().join("assets/rigs/labrador.toml")).unwrap();
    let json = serde_json::to_vec_pretty(&labrador).unwrap();
    let identity = serde_json::to_vec_pretty(&RigMap::identity()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let (clip, _) = synth_clip(12);
    for (ext, seeds, seed) in [("toml", vec![toml], 2), ("json", vec![json, identity], 3)] {
        let path = dir.path().join(format!("map.{ext}"));
        let (ok, total) =
            run_cases(&format!("rig map ({ext})"), cases(&seeds, 1200, seed, ext == "json"), PER_CASE, |c| {
                write(&path, c);
                match RigMap::read(&path) {
                    Ok(map) => {
                        let _ = motion::retarget::retarget(&clip, &map);
                        true
                    }
                    Err(_) => false,
                }
            });
        assert!(ok < total, "every mutated {ext} map accepted");
    }
}

/// Safetensors: the JSON header (sizes are strings in its metadata) mutated
/// as JSON, then the whole file as bytes.
fn safetensors_cases(seeds: &[Vec<u8>], n: usize, seed: u64) -> Vec<Vec<u8>> {
    let mut rng = Rng::new(seed);
    (0..n)
        .map(|_| {
            let s = rng.pick(seeds);
            if rng.below(2) == 0 {
                let len = u64::from_le_bytes(s[..8].try_into().unwrap()) as usize;
                let header: serde_json::Value = serde_json::from_slice(&s[8..8 + len]).unwrap();
                let mut h = mutate_json(&mut rng, &header);
                // The trainer's checkpoint keeps its loop state as JSON in a string.
                if let Some(state) = h.pointer_mut("/__metadata__/state")
                    && let Some(inner) = state.as_str().and_then(|t| serde_json::from_str(t).ok())
                {
                    *state = serde_json::Value::String(mutate_json(&mut rng, &inner).to_string());
                }
                let text = serde_json::to_vec(&h).unwrap();
                let mut out = (text.len() as u64).to_le_bytes().to_vec();
                out.extend_from_slice(&text);
                out.extend_from_slice(&s[8 + len..]);
                out
            } else {
                mutate_bytes(&mut rng, s, seeds)
            }
        })
        .collect()
}

#[test]
fn model_file_mutations_never_panic() {
    let dir = tempfile::tempdir().unwrap();
    let p = MannParameters::random(test_support::small_mann_config(), 5);
    let mut seeds = Vec::new();
    for (name, precision) in [("f32.safetensors", Precision::F32), ("f16.safetensors", Precision::F16)] {
        io::save_safetensors(&p, &dir.path().join(name), precision).unwrap();
        seeds.push(std::fs::read(dir.path().join(name)).unwrap());
    }
    let path = dir.path().join("case.safetensors");
    let mut x = vec![0.0; 8];
    let (mut y, mut g) = (vec![0.0; 5], vec![0.0; 2]);
    let (ok, total) = run_cases("model file", safetensors_cases(&seeds, 2500, 4), PER_CASE, |c| {
        write(&path, c);
        match io::load_safetensors(&path) {
            Ok(m) => {
                if let Ok(net) = mann_core::Mann::new(&m, Precision::F32) {
                    let mut s = net.scratch();
                    x.iter_mut().enumerate().for_each(|(i, v)| *v = i as f32 * 0.1);
                    let _ = net.evaluate(&x, &mut y, &mut g, &mut s);
                }
                true
            }
            Err(_) => false,
        }
    });
    assert!(ok > 0 && ok < total, "{ok} of {total}");
}

/// The small model as an AI4Animation folder (the original trainer's files
/// and the reference exporter's `shapes.json`).
fn write_ai4animation(p: &MannParameters, dir: &Path) {
    let bin = |name: &str, v: &[f32]| {
        write(&dir.join(format!("{name}.bin")), &v.iter().flat_map(|f| f.to_le_bytes()).collect::<Vec<u8>>())
    };
    bin("Xmean", &p.x_mean);
    bin("Xstd", &p.x_std);
    bin("Ymean", &p.y_mean);
    bin("Ystd", &p.y_std);
    for (l, d) in p.gating.iter().enumerate() {
        bin(&format!("wc{l}_w"), &d.weight);
        bin(&format!("wc{l}_b"), &d.bias);
    }
    for (l, e) in p.experts.iter().enumerate() {
        let (w, b) = (e.inputs * e.outputs, e.outputs);
        for k in 0..e.experts {
            bin(&format!("cp{l}_a{k}"), &e.weight[k * w..(k + 1) * w]);
            bin(&format!("cp{l}_b{k}"), &e.bias[k * b..(k + 1) * b]);
        }
    }
    let c = &p.config;
    let shapes = serde_json::json!({"experts": c.experts, "hidden": c.hidden, "gating_hidden": c.gating_hidden,
        "inputs": c.inputs, "outputs": c.outputs, "gating_indices": c.gating_indices,
        "dtype": "float32 little-endian, C order (row-major)"});
    write(&dir.join("shapes.json"), &serde_json::to_vec_pretty(&shapes).unwrap());
}

#[test]
fn ai4animation_folder_mutations_never_panic() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("trained");
    std::fs::create_dir(&dir).unwrap();
    let p = MannParameters::random(test_support::small_mann_config(), 6);
    write_ai4animation(&p, &dir);
    assert_eq!(io::load_ai4animation(&dir, None).unwrap().experts, p.experts, "the seed folder loads");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    let originals: Vec<Vec<u8>> = files.iter().map(|f| std::fs::read(f).unwrap()).collect();
    let mut rng = Rng::new(7);
    let picks: Vec<(usize, Vec<u8>, bool)> = (0..1500)
        .map(|_| {
            let i = rng.below(files.len());
            let json = files[i].extension().is_some_and(|e| e == "json");
            let case = cases(&originals[i..=i], 1, rng.next_u64(), json).remove(0);
            (i, case, rng.below(10) == 0)
        })
        .collect();
    let mut k = 0;
    let cases_iter = picks.iter().map(|(_, c, _)| c.clone());
    let (ok, total) = run_cases("ai4animation folder", cases_iter, PER_CASE, |c| {
        let (i, _, delete) = &picks[k];
        k += 1;
        if *delete {
            std::fs::remove_file(&files[*i]).unwrap()
        } else {
            write(&files[*i], c)
        }
        let given: &[usize] = &[0, 3];
        let r = io::load_ai4animation(&dir, if k % 2 == 0 { None } else { Some(given) });
        write(&files[*i], &originals[*i]);
        r.is_ok()
    });
    assert!(ok < total);
}

#[test]
fn control_script_mutations_never_panic() {
    let mut seeds = Vec::new();
    for d in [repo().join("assets/scripts"), repo().join("assets/scripts/eval")] {
        for e in std::fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "json") {
                seeds.push(std::fs::read(p).unwrap());
            }
        }
    }
    seeds.sort();
    assert!(seeds.len() >= 4);
    let (ok, total) =
        run_cases(
            "control script",
            cases(&seeds, 3000, 8, true),
            PER_CASE,
            |c| match controller::Script::from_json_str(&String::from_utf8_lossy(c)) {
                Ok(s) => {
                    assert!(s.duration_s() <= controller::MAX_SCRIPT_DURATION_S);
                    let _ = s.signal_at(s.duration_s() * 0.5);
                    true
                }
                Err(_) => false,
            },
        );
    assert!(ok > 0 && ok < total, "{ok} of {total}");
}

#[test]
fn labels_csv_mutations_never_panic() {
    let (_, take) = synth_clip(20);
    let csv = quadruped_synth::corpus::labels_csv(&take);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("clip.labels.csv");
    let mut rng = Rng::new(9);
    let (ok, total) = run_cases("labels csv", cases(&[csv.into_bytes()], 2500, 10, false), PER_CASE, |c| {
        write(&path, c);
        let frames = if rng.below(4) == 0 { rng.below(40) } else { 20 };
        motion::ActionLabels::read_csv(&path, 60.0, frames).is_ok()
    });
    assert!(ok > 0 && ok < total, "{ok} of {total}");
}

#[test]
fn phase_csv_mutations_never_panic() {
    let (_, take) = synth_clip(20);
    let csv = take.phase_file().to_csv();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("clip.phase.csv");
    let mut rng = Rng::new(10);
    let (ok, total) = run_cases("phase csv", cases(&[csv.into_bytes()], 2500, 11, false), PER_CASE, |c| {
        write(&path, c);
        let frames = if rng.below(4) == 0 { rng.below(40) } else { 20 };
        motion::PhaseFile::read_csv(&path, frames).is_ok()
    });
    assert!(ok > 0 && ok < total, "{ok} of {total}");
}

/// A binary glTF from a JSON document and its buffer.
fn glb(json: &serde_json::Value, bin: &[u8]) -> Vec<u8> {
    let header = gltf::binary::Header { magic: *b"glTF", version: 2, length: 0 };
    let json = serde_json::to_vec(json).unwrap();
    gltf::binary::Glb { header, json: json.into(), bin: Some(bin.into()) }.to_vec().unwrap()
}

/// Splits a `.glb` into its JSON document and binary chunk.
fn unglb(bytes: &[u8]) -> (serde_json::Value, Vec<u8>) {
    let jl = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let json = serde_json::from_slice(&bytes[20..20 + jl]).unwrap();
    let rest = &bytes[20 + jl..];
    let bl = u32::from_le_bytes(rest[..4].try_into().unwrap()) as usize;
    (json, rest[8..8 + bl].to_vec())
}

/// One skinned triangle on two joints: every accessor kind the loader reads.
pub fn tiny_skinned_glb() -> Vec<u8> {
    let mut bin = Vec::new();
    let f = |bin: &mut Vec<u8>, v: &[f32]| v.iter().for_each(|x| bin.extend_from_slice(&x.to_le_bytes()));
    f(&mut bin, &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]); // positions 0..36
    f(&mut bin, &[0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0]); // normals 36..72
    f(&mut bin, &[0.0, 0.0, 1.0, 0.0, 0.0, 1.0]); // uvs 72..96
    for j in [[0u16, 1, 0, 0], [0, 1, 0, 0], [1, 0, 0, 0]] {
        j.iter().for_each(|x| bin.extend_from_slice(&x.to_le_bytes())); // joints 96..120
    }
    f(&mut bin, &[1.0, 0.0, 0.0, 0.0, 0.5, 0.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]); // weights 120..168
    for i in [0u16, 1, 2, 0] {
        bin.extend_from_slice(&i.to_le_bytes()); // indices 168..176 (one padding index)
    }
    for _ in 0..2 {
        f(&mut bin, &[1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]); // IBMs 176..304
    }
    let view = |o: usize, l: usize| serde_json::json!({"buffer": 0, "byteOffset": o, "byteLength": l});
    let json = serde_json::json!({
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": bin.len()}],
        "bufferViews": [view(0, 36), view(36, 36), view(72, 24), view(96, 24), view(120, 48), view(168, 6), view(176, 128)],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5126, "count": 3, "type": "VEC2"},
            {"bufferView": 3, "componentType": 5123, "count": 3, "type": "VEC4"},
            {"bufferView": 4, "componentType": 5126, "count": 3, "type": "VEC4"},
            {"bufferView": 5, "componentType": 5123, "count": 3, "type": "SCALAR"},
            {"bufferView": 6, "componentType": 5126, "count": 2, "type": "MAT4"}
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2, "JOINTS_0": 3, "WEIGHTS_0": 4}, "indices": 5, "material": 0}]}],
        "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.6, 0.4, 1.0]}}],
        "skins": [{"joints": [1, 2], "inverseBindMatrices": 6}],
        "nodes": [
            {"name": "body", "mesh": 0, "skin": 0},
            {"name": "root", "children": [2], "translation": [0, 0, 0]},
            {"name": "tip", "translation": [0, 1, 0]}
        ],
        "scenes": [{"nodes": [0, 1]}],
        "scene": 0
    });
    glb(&json, &bin)
}

fn glb_cases(seed_glb: &[u8], n: usize, seed: u64) -> Vec<Vec<u8>> {
    let (json, bin) = unglb(seed_glb);
    let mut rng = Rng::new(seed);
    (0..n)
        .map(|_| match rng.below(4) {
            0 => mutate_bytes(&mut rng, seed_glb, &[]),
            _ => glb(&mutate_json(&mut rng, &json), &bin),
        })
        .collect()
}

#[test]
fn gltf_mutations_never_panic() {
    let tiny = tiny_skinned_glb();
    renderer::Model::from_slice(&tiny, "tiny.glb").expect("the seed loads");
    let (ok, total) = run_cases("glTF (tiny)", glb_cases(&tiny, 2500, 11), PER_CASE, |c| {
        renderer::Model::from_slice(c, "fuzz.glb").is_ok()
    });
    assert!(ok > 0 && ok < total, "{ok} of {total}");
    // The project's dog: structure mutations of a real character.
    let dog = std::fs::read(repo().join("assets/dog.glb")).unwrap();
    let (_, total) = run_cases("glTF (assets/dog.glb)", glb_cases(&dog, 150, 12), PER_CASE, |c| {
        renderer::Model::from_slice(c, "dog.glb").is_ok()
    });
    assert_eq!(total, 150);
}

/// A tiny `mann dataset` folder: 12 rows of 4 → 3 values in two clips.
fn write_dataset(dir: &Path) -> Vec<u8> {
    let rows = 12;
    let floats = |n: usize, k: f32| (0..n).flat_map(|i| ((i as f32 * k).sin()).to_le_bytes()).collect::<Vec<u8>>();
    write(&dir.join("input.f32"), &floats(rows * 4, 0.37));
    write(&dir.join("output.f32"), &floats(rows * 3, 0.11));
    let clip = |s: &str, a: usize, b: usize| serde_json::json!({"source": s, "mirrored": false, "labels": "auto", "frames": b - a + 111, "first_frame": 60, "row_start": a, "row_end": b});
    let m = serde_json::json!({"schema": "mann-2018", "fps": 60.0, "input_dim": 4, "output_dim": 3, "rows": rows,
        "input_file": "input.f32", "output_file": "output.f32", "dtype": "f32-le",
        "clips": [clip("../clips/a.bvh", 0, 5), clip("../clips/b.bvh", 5, 12)],
        "labels": {}, "input_names": ["a", "b", "c", "d"], "output_names": ["x", "y", "z"]});
    let bytes = serde_json::to_vec_pretty(&m).unwrap();
    write(&dir.join("manifest.json"), &bytes);
    bytes
}

#[test]
fn dataset_manifest_mutations_never_panic() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("ds");
    std::fs::create_dir(&dir).unwrap();
    let manifest = write_dataset(&dir);
    mann_train::Dataset::load(&dir).expect("the seed dataset loads");
    let (ok, total) = run_cases("dataset manifest", cases(&[manifest], 2000, 13, true), PER_CASE, |c| {
        write(&dir.join("manifest.json"), c);
        match mann_train::Dataset::load(&dir) {
            Ok((data, _)) => {
                let _ = mann_train::Trainer::new(mann_train::TrainConfig::tiny(), &data);
                true
            }
            Err(_) => false,
        }
    });
    assert!(ok > 0 && ok < total, "{ok} of {total}");
}

#[test]
fn checkpoint_mutations_never_panic() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("ds");
    std::fs::create_dir(&dir).unwrap();
    write_dataset(&dir);
    let (data, _) = mann_train::Dataset::load(&dir).unwrap();
    let mut t =
        mann_train::Trainer::new(mann_train::TrainConfig { epochs: 3, ..mann_train::TrainConfig::tiny() }, &data)
            .unwrap();
    let never = AtomicBool::new(false);
    t.train(Some(3), &never, |_| {}, |_| Ok(())).unwrap();
    let ck = tmp.path().join("m.checkpoint.safetensors");
    t.save_checkpoint(&ck).unwrap();
    let seed = std::fs::read(&ck).unwrap();
    mann_train::Trainer::resume(&ck, &data).expect("the seed checkpoint resumes");
    let (ok, total) = run_cases("checkpoint", safetensors_cases(&[seed], 1500, 14), PER_CASE, |c| {
        write(&ck, c);
        match mann_train::Trainer::resume(&ck, &data) {
            Ok(mut t) => {
                let _ = t.train(Some(2), &never, |_| {}, |_| Ok(()));
                true
            }
            Err(_) => false,
        }
    });
    assert!(ok > 0 && ok < total, "{ok} of {total}");
}

/// Regression: accessors of the wrong kind reached `unreachable!` or debug
/// assertions inside the `gltf` crate; each is now an error naming it.
#[test]
fn gltf_accessors_of_the_wrong_kind_are_errors_not_panics() {
    let (json, bin) = unglb(&tiny_skinned_glb());
    let cases: [(&str, serde_json::Value, &str); 9] = [
        ("/accessors/5/componentType", 5126.into(), "indices"), // float indices
        ("/accessors/5/type", "VEC2".into(), "indices"),
        ("/accessors/0/componentType", 5123.into(), "Positions"),
        ("/accessors/3/componentType", 5126.into(), "Joints"),
        ("/accessors/4/componentType", 5120.into(), "Weights"),
        ("/accessors/2/componentType", 5125.into(), "TexCoords"),
        ("/accessors/6/type", "VEC4".into(), "inverse bind"),
        ("/accessors/0/count", 1000.into(), "does not fit"),
        ("/bufferViews/1/byteStride", 4.into(), "stride"),
    ];
    for (pointer, value, expect) in cases {
        let mut j = json.clone();
        let (parent, key) = pointer.rsplit_once('/').unwrap();
        j.pointer_mut(parent).unwrap().as_object_mut().unwrap().insert(key.into(), value.clone());
        let r = std::panic::catch_unwind(|| renderer::Model::from_slice(&glb(&j, &bin), "bad.glb"));
        let e = r.unwrap_or_else(|_| panic!("{pointer} = {value} panicked")).err();
        let e = e.unwrap_or_else(|| panic!("{pointer} = {value} was accepted")).to_string();
        assert!(e.contains("bad.glb") && e.contains(expect), "{pointer} = {value}: {e}");
    }
    // A sparse accessor is refused rather than read.
    let mut j = json.clone();
    j["accessors"][0]["sparse"] = serde_json::json!({"count": 1, "indices": {"bufferView": 5, "componentType": 5123},
        "values": {"bufferView": 0}});
    let e = renderer::Model::from_slice(&glb(&j, &bin), "bad.glb").expect_err("sparse refused").to_string();
    assert!(e.contains("sparse"), "{e}");
}

/// Regression (found by the smoke): a POSITION index past the accessor list
/// panicked inside `gltf-json`'s validation.
#[test]
fn gltf_position_index_past_the_accessors_is_an_error() {
    let (mut json, bin) = unglb(&tiny_skinned_glb());
    json["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = 99.into();
    let r = std::panic::catch_unwind(|| renderer::Model::from_slice(&glb(&json, &bin), "bad.glb"));
    let e = r.expect("no panic").expect_err("an error").to_string();
    assert!(e.contains("bad.glb") && e.contains("POSITION"), "{e}");
}
