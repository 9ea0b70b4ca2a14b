//! A dataset folder: the input is the manifest; the row files are fixed
//! (12 rows of 4 → 3 values); an accepted dataset starts a trainer.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let dir = tempfile::tempdir().unwrap();
    let floats = |n: usize| (0..n).flat_map(|i| ((i as f32) * 0.3).sin().to_le_bytes()).collect::<Vec<u8>>();
    std::fs::write(dir.path().join("input.f32"), floats(48)).unwrap();
    std::fs::write(dir.path().join("output.f32"), floats(36)).unwrap();
    std::fs::write(dir.path().join("manifest.json"), data).unwrap();
    if let Ok((d, _)) = mann_train::Dataset::load(dir.path()) {
        let config = mann_train::TrainConfig::tiny();
        let _ = mann_train::Trainer::new(config, &d);
    }
});
