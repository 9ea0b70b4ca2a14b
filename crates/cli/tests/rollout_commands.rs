//! `mann rollout` end to end on the reference parameter folder (random
//! weights, the `mann-2018` schema): CSV layout, script and model errors.

use std::process::Command;

fn mann() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mann"))
}

use motion::MANN_JOINTS as JOINTS;

#[test]
fn rollout_writes_one_row_per_frame_with_the_documented_header() {
    let Some(shared) = test_support::shared_data("rollout_writes_one_row_per_frame_with_the_documented_header") else {
        return;
    };
    let model = shared.join("mann-reference/ai4animation-k4-h64");
    let tmp = tempfile::tempdir().unwrap();
    let script = tmp.path().join("s.json");
    std::fs::write(
        &script,
        r#"{"duration_s": 2, "commands": [{"at_s": 0, "move": [0, 1], "gait": "trot"}, {"at_s": 1, "action": "sit"}]}"#,
    )
    .unwrap();
    for extra in [None, Some("--no-ik")] {
        let csv = tmp.path().join("out.csv");
        let mut cmd = mann();
        cmd.arg("rollout").arg("--model").arg(&model).arg("--script").arg(&script).arg("-o").arg(&csv);
        cmd.args(extra);
        let out = cmd.output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let text = std::fs::read_to_string(&csv).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let mut expected =
            String::from("frame,time_s,root_x,root_z,root_yaw_deg,speed_mps,idle,move,jump,sit,stand,lie");
        for k in 0..4 {
            expected += &format!(",gate_{k}");
        }
        expected += ",contact_LeftHandSite,contact_RightHandSite,contact_LeftFootSite,contact_RightFootSite";
        for j in JOINTS {
            expected += &format!(",{j}_x,{j}_y,{j}_z");
        }
        assert_eq!(lines[0], expected);
        assert_eq!(lines.len(), 1 + 120, "2 s at 60 Hz");
        let columns = lines[0].split(',').count();
        for (i, l) in lines[1..].iter().enumerate() {
            let v: Vec<&str> = l.split(',').collect();
            assert_eq!(v.len(), columns, "row {i}");
            assert_eq!(v[0], i.to_string());
            assert!(v.iter().all(|x| x.parse::<f64>().is_ok_and(f64::is_finite)), "row {i}: {l}");
        }
    }
}

/// Runs `mann rollout` with a model that does not exist on the script
/// `script_json` (written as `name`) and returns its stderr; the run must fail.
fn failed_rollout(name: &str, script_json: &str) -> String {
    let tmp = tempfile::tempdir().unwrap();
    let script = tmp.path().join(name);
    std::fs::write(&script, script_json).unwrap();
    let out = mann()
        .args(["rollout", "--model", "/nonexistent/model.safetensors", "--script"])
        .arg(&script)
        .arg("-o")
        .arg(tmp.path().join("o.csv"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn a_malformed_script_names_the_field() {
    let err = failed_rollout("bad.json", r#"{"duration_s": 5, "commands": [{"at_s": 0, "gait": "gallop"}]}"#);
    assert!(err.contains("bad.json") && err.contains("commands[0].gait") && err.contains("gallop"), "{err}");
}

#[test]
fn a_missing_model_is_named() {
    let err = failed_rollout("s.json", r#"{"duration_s": 1, "commands": []}"#);
    assert!(err.contains("/nonexistent/model.safetensors"), "{err}");
}
