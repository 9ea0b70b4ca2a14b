//! Helpers shared by the workspace's tests (a dev-dependency only): the
//! shared real-data folder, the trained model, and a small network's shape.
//! A test that needs data it cannot find returns early after printing that
//! it was skipped (`cargo test -- --nocapture` shows it); in CI a missing
//! data folder fails instead, so real-data tests never silently skip there.

use std::path::PathBuf;

use mann_core::{MannConfig, ModelKind};

/// The shared real-data folder named by `MANN_SHARED_DATA`, or `None` after
/// printing that the calling test is skipped. In CI (`CI` set) a missing
/// folder is an error, so that real-data tests never silently skip there.
pub fn shared_data(test: &str) -> Option<PathBuf> {
    match std::env::var_os("MANN_SHARED_DATA") {
        Some(dir) => {
            let dir = PathBuf::from(dir);
            assert!(dir.is_dir(), "MANN_SHARED_DATA={} is not a folder", dir.display());
            Some(dir)
        }
        None => {
            assert!(
                std::env::var_os("CI").is_none(),
                "{test}: MANN_SHARED_DATA is not set, but CI must run the real-data tests"
            );
            eprintln!("{test}: skipped (set MANN_SHARED_DATA to the shared data folder to run it)");
            None
        }
    }
}

/// A trained model: the built-in one at `builtin` (pass
/// `controller::default_model_path()`) if it exists, else the one named by
/// `MANN_MODEL`, else `None` after printing that the test is skipped.
pub fn model_path(builtin: PathBuf) -> Option<PathBuf> {
    if builtin.exists() {
        return Some(builtin);
    }
    match std::env::var_os("MANN_MODEL") {
        Some(p) => Some(PathBuf::from(p)),
        None => {
            eprintln!("skipped: no trained model (assets/models/dog.safetensors missing, MANN_MODEL not set)");
            None
        }
    }
}

/// The built-in model at `path` (pass `controller::default_model_path()`)
/// if it exists, else `None` after printing that the test is skipped.
pub fn built_in_model(path: PathBuf) -> Option<PathBuf> {
    if path.exists() {
        Some(path)
    } else {
        eprintln!("skipped: no built-in model at {}", path.display());
        None
    }
}

/// A small MANN (8 → 5, 2 experts of 4 hidden units, gated by inputs 0 and
/// 3) for model files whose reading, not whose output, is tested.
pub fn small_mann_config() -> MannConfig {
    MannConfig {
        inputs: 8,
        outputs: 5,
        hidden: 4,
        experts: 2,
        gating_hidden: 3,
        gating_indices: vec![0, 3],
        kind: ModelKind::Mann,
    }
}
