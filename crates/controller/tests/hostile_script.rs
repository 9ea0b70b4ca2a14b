//! Scripts longer than the rollout limit, or with numbers beyond f32, are
//! errors that say so (not "inf", not a run until the disk fills).

use controller::{MAX_SCRIPT_DURATION_S, Script};

fn error_of(text: &str) -> String {
    Script::from_json_str(text).unwrap_err().to_string()
}

#[test]
fn durations_beyond_an_hour_are_too_long() {
    for d in ["1e9", "3600.5", "1e308", "1e39"] {
        let e = error_of(&format!(r#"{{"duration_s": {d}, "commands": []}}"#));
        assert!(e.contains("`duration_s`") && e.contains("3600"), "{d}: {e}");
        assert!(!e.contains("inf"), "{d} is reported as itself, not as inf: {e}");
    }
    let e = error_of(r#"{"duration_s": 1e308, "commands": []}"#);
    assert!(e.contains("found 1e308"), "{e}");
    // The limit itself is accepted.
    let s = Script::from_json_str(&format!(r#"{{"duration_s": {MAX_SCRIPT_DURATION_S}, "commands": []}}"#)).unwrap();
    assert_eq!(s.duration_s(), MAX_SCRIPT_DURATION_S);
    let e = error_of(r#"{"duration_s": 10, "commands": [{"at_s": 1e308}]}"#);
    assert!(e.contains("commands[0].at_s") && !e.contains("inf"), "{e}");
    let e = error_of(r#"{"duration_s": 10, "commands": [{"at_s": 0, "turn": 1e308}]}"#);
    assert!(e.contains("commands[0].turn") && !e.contains("inf"), "{e}");
}

#[test]
fn script_files_stop_at_the_size_limit() {
    let e = Script::read("/dev/zero").unwrap_err().to_string();
    assert!(e.contains("/dev/zero") && e.contains("larger than"), "{e}");
}
