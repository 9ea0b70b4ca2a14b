//! Rig map text (TOML or JSON by the first byte) → validated map.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&kind, body)) = data.split_first() else { return };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(if kind % 2 == 0 { "map.toml" } else { "map.json" });
    std::fs::write(&path, body).unwrap();
    let _ = motion::RigMap::read(&path);
});
