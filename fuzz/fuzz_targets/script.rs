//! Control script JSON → script → the signal at a few times.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(s) = controller::Script::from_json_str(&String::from_utf8_lossy(data)) {
        assert!(s.duration_s() <= controller::MAX_SCRIPT_DURATION_S);
        for t in [0.0, s.duration_s() * 0.5, s.duration_s()] {
            let _ = s.signal_at(t);
        }
    }
});
