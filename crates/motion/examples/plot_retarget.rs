//! Plot a few frames of a Labrador clip (grey) and its retargeted MANN dog
//! (red) side by side, seen from the dog's left, with paws in contact
//! marked. `MANN_SHARED_DATA=… cargo run -p motion --example plot_retarget -- OUT.png`
use std::error::Error;
use std::path::Path;

use glam::Vec3;
use image::{Rgb, RgbImage};
use motion::{ContactThresholds, FootContacts, Kinematics, RigMap, RootTrajectory, read_bvh, retarget};

const PANEL: u32 = 380;
const PX_PER_M: f32 = 230.0;

fn line(img: &mut RgbImage, a: (f32, f32), b: (f32, f32), c: Rgb<u8>, width: i32) {
    let steps = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as i32).max(1);
    for i in 0..=steps {
        let t = i as f32 / steps as f32;
        let (x, y) = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
        for dx in -width / 2..=width / 2 {
            for dy in -width / 2..=width / 2 {
                let (px, py) = (x as i32 + dx, y as i32 + dy);
                if px >= 0 && py >= 0 && (px as u32) < img.width() && (py as u32) < img.height() {
                    img.put_pixel(px as u32, py as u32, c);
                }
            }
        }
    }
}

/// Side view: horizontal = along the root's forward, vertical = height.
fn project(p: Vec3, origin: Vec3, forward: Vec3, panel: (u32, u32)) -> (f32, f32) {
    let x = (p - origin).dot(forward);
    (panel.0 as f32 + PANEL as f32 * 0.45 + x * PX_PER_M, panel.1 as f32 + PANEL as f32 * 0.85 - p.y * PX_PER_M)
}

#[allow(clippy::too_many_arguments)]
fn draw(
    img: &mut RgbImage,
    kin: &Kinematics,
    parents: &[Option<usize>],
    keep: &dyn Fn(usize) -> bool,
    f: usize,
    origin: Vec3,
    forward: Vec3,
    panel: (u32, u32),
    color: Rgb<u8>,
    width: i32,
) {
    for (j, p) in parents.iter().enumerate() {
        if let Some(p) = *p
            && keep(j)
            && keep(p)
        {
            let a = project(kin.position(f, p), origin, forward, panel);
            let b = project(kin.position(f, j), origin, forward, panel);
            line(img, a, b, color, width);
        }
    }
}

fn main() -> Result<(), Box<dyn Error>> {
    let out = std::env::args().nth(1).unwrap_or_else(|| "docs/img/motion-retarget-labrador.png".into());
    let data = std::env::var("MANN_SHARED_DATA")?;
    let map = RigMap::read(Path::new("assets/rigs/labrador.toml"))?;
    let rows = [("dog_quad_walkrun_001", [300usize, 310, 320, 330]), ("dog_jump_002", [200, 215, 230, 245])];
    let mut img = RgbImage::from_pixel(PANEL * 4, PANEL * rows.len() as u32, Rgb([255, 255, 255]));
    for (r, (name, frames)) in rows.iter().enumerate() {
        let source = read_bvh(&Path::new(&data).join(format!("mocap/labrador/{name}.bvh")), &map.bvh_import())?;
        let target = retarget(&source, &map)?;
        let ks = source.kinematics().scaled(map.scale);
        let kt = target.kinematics();
        let root = RootTrajectory::from_kinematics(&kt);
        let contacts = FootContacts::detect(&kt, &ContactThresholds::default());
        let ignore: Vec<bool> = source.skeleton.names.iter().map(|n| map.is_ignored(n)).collect();
        for (c, &f) in frames.iter().enumerate() {
            let f = f.min(kt.frames() - 1);
            let panel = (c as u32 * PANEL, r as u32 * PANEL);
            let rf = root.frames[f];
            let ground = project(rf.position, rf.position, rf.forward, panel).1;
            line(
                &mut img,
                (panel.0 as f32 + 10.0, ground),
                (panel.0 as f32 + PANEL as f32 - 10.0, ground),
                Rgb([90, 90, 90]),
                1,
            );
            draw(
                &mut img,
                &ks,
                &source.skeleton.parents,
                &|j| !ignore[j],
                f,
                rf.position,
                rf.forward,
                panel,
                Rgb([170, 170, 170]),
                4,
            );
            draw(
                &mut img,
                &kt,
                &target.skeleton.parents,
                &|_| true,
                f,
                rf.position,
                rf.forward,
                panel,
                Rgb([210, 30, 30]),
                2,
            );
            for (i, &paw) in motion::skeleton::mann::PAWS.iter().enumerate() {
                if contacts.frames[f][i] {
                    let p = project(kt.position(f, paw), rf.position, rf.forward, panel);
                    line(&mut img, (p.0 - 4.0, p.1 + 4.0), (p.0 + 4.0, p.1 + 4.0), Rgb([20, 60, 220]), 3);
                }
            }
        }
    }
    img.save(&out)?;
    eprintln!("wrote {out}");
    Ok(())
}
