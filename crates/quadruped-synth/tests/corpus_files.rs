//! The corpus on disk: deterministic for a seed whatever the thread count,
//! labels files in the exact format `motion` reads, and BVH that `motion`'s
//! importer turns back into the same joint positions.

use std::path::Path;

use motion::{ActionLabels, BvhExport, BvhImport, parse_bvh, write_bvh};
use quadruped_synth::corpus::labels_csv;
use quadruped_synth::{CorpusConfig, Take, TakeConfig, write_corpus};

fn corpus(dir: &Path, seed: u64, threads: usize) {
    let config = CorpusConfig { minutes: 0.5, seed, clip_seconds: 12.0, threads, ..Default::default() };
    let report = write_corpus(&config, dir, &|_| {}).expect("corpus");
    assert_eq!(report.clips.len(), 3);
    assert_eq!(report.frames, 30 * 60);
}

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .expect("read dir")
        .map(|e| {
            let p = e.expect("entry").path();
            (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).expect("read"))
        })
        .collect();
    v.sort();
    v
}

#[test]
fn same_seed_same_bytes_different_seed_differs() {
    let (a, b, c) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    corpus(a.path(), 7, 1);
    corpus(b.path(), 7, 2);
    corpus(c.path(), 8, 2);
    let (fa, fb, fc) = (files(a.path()), files(b.path()), files(c.path()));
    let names: Vec<&str> = fa.iter().map(|f| f.0.as_str()).collect();
    assert_eq!(
        names,
        [
            "report.json",
            "synth_0000.bvh",
            "synth_0000.labels.csv",
            "synth_0000.phase.csv",
            "synth_0001.bvh",
            "synth_0001.labels.csv",
            "synth_0001.phase.csv",
            "synth_0002.bvh",
            "synth_0002.labels.csv",
            "synth_0002.phase.csv"
        ],
        "no temporary files may be left behind"
    );
    for (x, y) in fa.iter().zip(&fb) {
        assert!(x.1 == y.1, "{} differs between 1 and 2 threads for the same seed", x.0);
    }
    for (x, y) in fa.iter().zip(&fc).filter(|(x, _)| x.0.ends_with(".bvh")) {
        assert!(x.1 != y.1, "{} is the same for seeds 7 and 8", x.0);
    }
}

#[test]
fn labels_file_format() {
    let take = Take::generate(11, &TakeConfig { seconds: 40.0, ..Default::default() });
    let text = labels_csv(&take);
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("frame,idle,move,jump,sit,stand,lie"));
    let mut rows = 0;
    for (f, line) in lines.enumerate() {
        let cols: Vec<&str> = line.split(',').collect();
        assert_eq!(cols.len(), 7, "row {f}: {line}");
        assert_eq!(cols[0].parse::<usize>().unwrap(), f);
        let w: Vec<f64> = cols[1..].iter().map(|c| c.parse().unwrap()).collect();
        assert!(w.iter().all(|&x| (0.0..=1.0).contains(&x)), "row {f}: {line}");
        let sum: f64 = w.iter().sum();
        assert!((sum - 1.0).abs() < 1e-5, "row {f} sums to {sum}: {line}");
        rows += 1;
    }
    assert_eq!(rows, take.frames());
    // Soft transitions exist (not only one-hot rows).
    assert!(take.labels.iter().any(|w| w.iter().filter(|&&x| x > 0.01).count() > 1));
    // And `motion` reads it back as the same weights.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.labels.csv");
    std::fs::write(&path, &text).unwrap();
    let read = ActionLabels::read_csv(&path, 60.0, take.frames()).expect("motion reads the labels");
    for f in 0..take.frames() {
        for a in 0..6 {
            assert!((read.weights[f][a] - take.labels[f][a]).abs() < 1e-5);
        }
    }
}

#[test]
fn bvh_round_trip_keeps_joint_positions() {
    let take = Take::generate(5, &TakeConfig { seconds: 120.0, ..Default::default() });
    let text = write_bvh(&take.clip, &BvhExport::inverse_of(&BvhImport::mann_dog()));
    let back = parse_bvh(&text, "synth.bvh", &BvhImport::mann_dog()).expect("motion imports its BVH");
    assert_eq!(back.skeleton.names, motion::Skeleton::mann().names);
    assert_eq!(back.frames(), take.frames());
    let (a, b) = (take.clip.kinematics(), back.kinematics());
    let mut worst = 0.0f32;
    for f in 0..take.frames() {
        for j in 0..27 {
            worst = worst.max((a.position(f, j) - b.position(f, j)).length());
        }
    }
    eprintln!("BVH round trip: largest joint position change {:.4} mm", worst * 1000.0);
    assert!(worst < 1e-4, "joints moved by {worst} m through BVH");
}

#[test]
fn bad_requests_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    for config in [
        CorpusConfig { minutes: -1.0, ..Default::default() },
        CorpusConfig { minutes: f32::NAN, ..Default::default() },
        CorpusConfig { minutes: 1.0, clip_seconds: 0.0, ..Default::default() },
    ] {
        assert!(write_corpus(&config, dir.path(), &|_| {}).is_err(), "{config:?}");
    }
}
