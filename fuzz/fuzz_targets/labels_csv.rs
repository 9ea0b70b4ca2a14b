//! Label CSV (first byte: the clip's frame count) → labels.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&frames, body)) = data.split_first() else { return };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.labels.csv");
    std::fs::write(&path, body).unwrap();
    if let Ok(l) = motion::ActionLabels::read_csv(&path, 60.0, frames as usize) {
        let _ = l.shares();
    }
});
