//! `mann eval` from a folder without the workspace: its default scripts
//! (flat and terrain) are the copies built into the binary, and `--scripts`
//! still overrides them. Runs the small reference network (random weights,
//! the `mann-2018` schema) so the evaluation takes seconds.

use std::process::{Command, Output};

fn mann() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mann"));
    c.env_remove("MANN_MODEL");
    c
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn eval_runs_its_built_in_scripts_from_any_folder_and_scripts_overrides_them() {
    let Some(shared) = test_support::shared_data("eval_runs_its_built_in_scripts_from_any_folder") else { return };
    let model = shared.join("mann-reference/ai4animation-k4-h64");
    let tmp = tempfile::tempdir().unwrap();
    let quick = ["--long-run-s", "2", "--corpus-minutes", "0.3"];

    let out = mann()
        .arg("eval")
        .arg("--model")
        .arg(&model)
        .args(quick)
        .args(["-o", "flat.json"])
        .current_dir(tmp.path())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("4 scripts from built-in scripts (assets/scripts/eval)"), "{}", stderr(&out));
    let report = json(&tmp.path().join("flat.json"));
    let scripts: Vec<&str> =
        report[0]["speed"].as_array().unwrap().iter().filter_map(|r| r["script"].as_str()).collect();
    assert!(scripts.contains(&"gaits"), "speed rows from the built-in gaits script: {scripts:?}");

    let out = mann()
        .args(["eval", "--terrain", "hills", "--model"])
        .arg(&model)
        .args(["-o", "hills.json"])
        .current_dir(tmp.path())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("4 scripts from built-in scripts (assets/scripts/eval/terrain)"), "{}", stderr(&out));
    let report = json(&tmp.path().join("hills.json"));
    let names: Vec<&String> = report[0]["scripts"].as_object().unwrap().keys().collect();
    assert_eq!(names, ["canter", "ramp", "trot", "walk"]);

    // A folder of one's own replaces them.
    let mine = tmp.path().join("mine");
    std::fs::create_dir(&mine).unwrap();
    std::fs::write(
        mine.join("walk.json"),
        r#"{"duration_s": 3, "commands": [{"at_s": 0, "move": [0, 1], "gait": "walk"}]}"#,
    )
    .unwrap();
    let out = mann()
        .args(["eval", "--scripts", "mine", "--model"])
        .arg(&model)
        .args(quick)
        .current_dir(tmp.path())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("1 scripts from mine"), "{}", stderr(&out));
    let out = mann()
        .args(["eval", "--terrain", "steps", "--terrain-scripts", "mine", "--model"])
        .arg(&model)
        .args(["-o", "steps.json"])
        .current_dir(tmp.path())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let report = json(&tmp.path().join("steps.json"));
    let names: Vec<&String> = report[0]["scripts"].as_object().unwrap().keys().collect();
    assert_eq!(names, ["walk"]);
    // A folder that is not there is an error naming it.
    let out =
        mann().args(["eval", "--scripts", "gone", "--model"]).arg(&model).current_dir(tmp.path()).output().unwrap();
    assert!(!out.status.success());
    assert!(stderr(&out).contains("gone"), "{}", stderr(&out));
}
