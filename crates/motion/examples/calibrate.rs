//! Print the retargeting twist table (`src/rest_laterals.in`) measured on the MANN dog clips.
use motion::retarget::{PelvisAim, calibrate_rest_laterals};
use motion::*;
use std::path::Path;
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::var("MANN_SHARED_DATA")?;
    let mut sum = [glam::Vec3::ZERO; 27];
    let mut pelvis = glam::Vec3::ZERO;
    for c in ["D1_001_KAN01_001", "D1_003_KAN01_001", "D1_004_KAN01_001", "D1_005_KAN01_001"] {
        let path = Path::new(&dir).join(format!("mocap/mann-dog/{c}.bvh"));
        let clip = read_bvh(&path, &BvhImport::mann_dog())?;
        let k = clip.kinematics();
        for f in 0..clip.frames() {
            let d = k.position(f, 2) - k.position(f, 0);
            pelvis += (k.rotation(f, 0).inverse() * d).normalize_or_zero();
        }
        for (s, v) in sum.iter_mut().zip(calibrate_rest_laterals(&clip, PelvisAim::Thighs)) {
            *s += v;
        }
    }
    let rows: Vec<String> = sum
        .iter()
        .map(|v| {
            let v = v.try_normalize().unwrap_or(glam::Vec3::Z);
            format!("[{:.4}, {:.4}, {:.4}]", v.x, v.y, v.z)
        })
        .collect();
    println!("[{}]", rows.join(", "));
    let p = pelvis.normalize_or_zero();
    eprintln!("pelvis spine aim in the Hips frame: [{:.4}, {:.4}, {:.4}]", p.x, p.y, p.z);
    Ok(())
}
