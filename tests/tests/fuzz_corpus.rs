//! Seed corpora for the fuzz targets in `fuzz/`, from the project's own
//! code and assets only (the generator, the shipped rig map, scripts and
//! dog, models and checkpoints made here); never from the shared data.
//! Run: `cargo test -p mann-tests --test fuzz_corpus -- --ignored`.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use mann_core::{MannParameters, Precision, io};
use motion::{BvhExport, BvhImport};

fn put(dir: &Path, name: &str, bytes: &[u8]) {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join(name), bytes).unwrap();
}

#[test]
#[ignore = "writes fuzz/corpus; run on demand"]
fn write_fuzz_corpus() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let corpus = repo.join("fuzz/corpus");
    let c = |t: &str| -> PathBuf { corpus.join(t) };

    // BVH and labels: short generated takes.
    for (i, seconds) in [(0u64, 0.5f32), (1, 1.0), (2, 2.0)] {
        let take = quadruped_synth::Take::generate(i, &quadruped_synth::TakeConfig { seconds, ..Default::default() });
        let bvh = motion::write_bvh(&take.clip, &BvhExport::inverse_of(&BvhImport::mann_dog()));
        put(&c("bvh"), &format!("take{i}.bvh"), bvh.as_bytes());
        let mut csv = vec![take.frames().min(255) as u8];
        let mut t = take.clone();
        t.labels.truncate(255);
        csv.extend_from_slice(quadruped_synth::corpus::labels_csv(&t).as_bytes());
        put(&c("labels_csv"), &format!("take{i}.csv"), &csv);
    }

    // Rig maps: the shipped Labrador map (TOML, and as JSON) and the identity map.
    let toml = std::fs::read(repo.join("assets/rigs/labrador.toml")).unwrap();
    let labrador = motion::RigMap::read(&repo.join("assets/rigs/labrador.toml")).unwrap();
    put(&c("rig_map"), "labrador.toml", &[[0u8].as_slice(), &toml].concat());
    let json = serde_json::to_vec_pretty(&labrador).unwrap();
    put(&c("rig_map"), "labrador.json", &[[1u8].as_slice(), &json].concat());
    let id = serde_json::to_vec_pretty(&motion::RigMap::identity()).unwrap();
    put(&c("rig_map"), "identity.json", &[[1u8].as_slice(), &id].concat());

    // Control scripts: the shipped ones.
    for d in [repo.join("assets/scripts"), repo.join("assets/scripts/eval")] {
        for e in std::fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "json") {
                put(&c("script"), &p.file_name().unwrap().to_string_lossy(), &std::fs::read(&p).unwrap());
            }
        }
    }

    // Characters: the project's dog.
    put(&c("gltf"), "dog.glb", &std::fs::read(repo.join("assets/dog.glb")).unwrap());

    // Models: small random ones in both precisions, and as an AI4Animation folder.
    let config = test_support::small_mann_config();
    let p = MannParameters::random(config.clone(), 5);
    let tmp = tempfile::tempdir().unwrap();
    for (name, precision) in [("f32.safetensors", Precision::F32), ("f16.safetensors", Precision::F16)] {
        io::save_safetensors(&p, &tmp.path().join(name), precision).unwrap();
        put(&c("model_file"), name, &std::fs::read(tmp.path().join(name)).unwrap());
    }
    let mut folder = Vec::new();
    let mut file = |bytes: &[u8]| {
        folder.extend_from_slice(&(bytes.len() as u32).to_le_bytes());
        folder.extend_from_slice(bytes);
    };
    let f = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    for v in [&p.x_mean, &p.x_std, &p.y_mean, &p.y_std] {
        file(&f(v));
    }
    for d in &p.gating {
        file(&f(&d.weight));
        file(&f(&d.bias));
    }
    for k in 0..2 {
        for e in &p.experts {
            let (w, b) = (e.inputs * e.outputs, e.outputs);
            file(&f(&e.weight[k * w..(k + 1) * w]));
            file(&f(&e.bias[k * b..(k + 1) * b]));
        }
    }
    // The file order of the target: all of expert 0's layers, then expert 1's.
    let shapes = serde_json::json!({"experts": 2, "hidden": 4, "gating_hidden": 3, "inputs": 8, "outputs": 5,
        "gating_indices": [0, 3], "dtype": "float32 little-endian, C order (row-major)"});
    file(shapes.to_string().as_bytes());
    put(&c("ai4animation"), "small", &folder);

    // Raw rows: three rows of five.
    let rows: Vec<u8> = std::iter::once(5u8).chain((0..15).flat_map(|i| (i as f32 * 0.25).to_le_bytes())).collect();
    put(&c("raw_rows"), "rows", &rows);

    // Dataset manifest in `mann dataset`'s form, matching the target's fixed rows.
    let clip = |s: &str, a: usize, b: usize| {
        serde_json::json!({"source": s, "mirrored": false, "labels": "auto", "frames": b - a + 111,
            "first_frame": 60, "row_start": a, "row_end": b})
    };
    let m = serde_json::json!({"schema": "mann-2018", "fps": 60.0, "input_dim": 4, "output_dim": 3, "rows": 12,
        "input_file": "input.f32", "output_file": "output.f32", "dtype": "f32-le",
        "clips": [clip("../clips/a.bvh", 0, 5), clip("../clips/b.bvh", 5, 12)],
        "labels": {}, "input_names": ["a", "b", "c", "d"], "output_names": ["x", "y", "z"]});
    put(&c("manifest"), "manifest.json", &serde_json::to_vec_pretty(&m).unwrap());

    // Checkpoint of a few batches on the checkpoint target's fixed dataset.
    let n = 12;
    let x: Vec<f32> = (0..n * 4).map(|i| (i as f32 * 0.37).sin()).collect();
    let y: Vec<f32> = (0..n * 3).map(|i| (i as f32 * 0.11).sin()).collect();
    let clips = vec![
        mann_train::ClipRows { name: "a".into(), rows: 0..5 },
        mann_train::ClipRows { name: "b".into(), rows: 5..12 },
    ];
    let d = mann_train::Dataset { inputs: 4, outputs: 3, x, y, clips, phase: None };
    let cfg = mann_train::TrainConfig { epochs: 3, ..mann_train::TrainConfig::tiny() };
    let mut t = mann_train::Trainer::new(cfg, &d).unwrap();
    t.train(Some(3), &AtomicBool::new(false), |_| {}, |_| Ok(())).unwrap();
    let ck = tmp.path().join("c.safetensors");
    t.save_checkpoint(&ck).unwrap();
    put(&c("checkpoint"), "three-batches", &std::fs::read(&ck).unwrap());
    eprintln!("wrote seed corpora under {}", corpus.display());
}
