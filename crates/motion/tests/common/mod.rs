//! Helpers for the motion crate's tests.
#![allow(dead_code)]

use std::path::Path;

use motion::{BvhImport, Clip, RigMap, read_bvh, retarget};

pub use test_support::shared_data;

pub const MANN_CLIPS: [&str; 4] = ["D1_001_KAN01_001", "D1_003_KAN01_001", "D1_004_KAN01_001", "D1_005_KAN01_001"];
pub const LABRADOR_CLIPS: [&str; 7] = [
    "dog_quad_walkrun_001",
    "dog_quad_walkrun_005",
    "dog_quad_walkrun_006",
    "dog_jump_002",
    "dog_idle_002",
    "dog_idle_004",
    "dog_back_001",
];

pub fn mann_clip(data: &Path, name: &str) -> Clip {
    let path = data.join(format!("mocap/mann-dog/{name}.bvh"));
    read_bvh(&path, &BvhImport::mann_dog()).unwrap_or_else(|e| panic!("{e}"))
}

pub fn labrador_map() -> RigMap {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/rigs/labrador.toml");
    RigMap::read(&path).unwrap_or_else(|e| panic!("{e}"))
}

pub fn labrador_source(data: &Path, name: &str, map: &RigMap) -> Clip {
    let path = data.join(format!("mocap/labrador/{name}.bvh"));
    read_bvh(&path, &map.bvh_import()).unwrap_or_else(|e| panic!("{e}"))
}

pub fn labrador_clip(data: &Path, name: &str) -> Clip {
    let map = labrador_map();
    let source = labrador_source(data, name, &map);
    retarget(&source, &map).unwrap_or_else(|e| panic!("{e}"))
}

pub fn percentile(mut v: Vec<f32>, p: f32) -> f32 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[((v.len() - 1) as f32 * p).round() as usize]
}
