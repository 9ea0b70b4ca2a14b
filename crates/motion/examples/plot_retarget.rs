//! Plot a few frames of a Labrador clip (grey) and its retargeted MANN dog
//! (red) side by side, seen from the dog's left, with paws in contact
//! marked. `MANN_SHARED_DATA=… cargo run -p motion --example plot_retarget -- OUT.png`
use std::error::Error;
use std::path::Path;

use glam::Vec3;
use mann_plot::plotters::prelude::*;
use mann_plot::{Marks, Segment, Segments, SideView};
use motion::{ContactThresholds, FootContacts, Kinematics, RigMap, RootTrajectory, read_bvh, retarget};

const PANEL: u32 = 380;

/// Bones of frame `f` as (forward, height) segments: forward along the root's
/// forward from `origin`.
fn bones(
    kin: &Kinematics,
    parents: &[Option<usize>],
    keep: &dyn Fn(usize) -> bool,
    f: usize,
    origin: Vec3,
    forward: Vec3,
) -> Vec<Segment> {
    let at = |j: usize| {
        let p = kin.position(f, j);
        ((p - origin).dot(forward) as f64, p.y as f64)
    };
    parents.iter().enumerate().filter_map(|(j, p)| p.filter(|&p| keep(j) && keep(p)).map(|p| (at(p), at(j)))).collect()
}

fn main() -> Result<(), Box<dyn Error>> {
    let out = std::env::args().nth(1).unwrap_or_else(|| "docs/img/motion-retarget-labrador.png".into());
    let data = std::env::var("MANN_SHARED_DATA")?;
    let map = RigMap::read(Path::new("assets/rigs/labrador.toml"))?;
    let rows = [("dog_quad_walkrun_001", [300usize, 310, 320, 330]), ("dog_jump_002", [200, 215, 230, 245])];
    let mut panels = Vec::new();
    for (name, frames) in rows {
        let source = read_bvh(&Path::new(&data).join(format!("mocap/labrador/{name}.bvh")), &map.bvh_import())?;
        let target = retarget(&source, &map)?;
        let ks = source.kinematics().scaled(map.scale);
        let kt = target.kinematics();
        let root = RootTrajectory::from_kinematics(&kt);
        let contacts = FootContacts::detect(&kt, &ContactThresholds::default());
        let ignore: Vec<bool> = source.skeleton.names.iter().map(|n| map.is_ignored(n)).collect();
        for f in frames {
            let f = f.min(kt.frames() - 1);
            let rf = root.frames[f];
            let (o, fw) = (rf.position, rf.forward);
            let paws: Vec<(f64, f64)> = motion::skeleton::mann::PAWS
                .iter()
                .enumerate()
                .filter(|&(i, _)| contacts.frames[f][i])
                .map(|(_, &paw)| {
                    let p = kt.position(f, paw);
                    ((p - o).dot(fw) as f64, p.y as f64)
                })
                .collect();
            panels.push((
                format!("{name}, frame {f}"),
                bones(&ks, &source.skeleton.parents, &|j| !ignore[j], f, o, fw),
                bones(&kt, &target.skeleton.parents, &|_| true, f, o, fw),
                paws,
            ));
        }
    }
    let png = mann_plot::png((PANEL * 4, PANEL * rows.len() as u32), |area| {
        for (k, (cell, (title, source, target, paws))) in
            area.split_evenly((rows.len(), 4)).iter().zip(&panels).enumerate()
        {
            let groups = [
                Segments { label: "Labrador (scaled)", colour: RGBColor(170, 170, 170), width: 4, segments: source },
                Segments { label: "MANN dog (retargeted)", colour: RGBColor(210, 30, 30), width: 2, segments: target },
            ];
            SideView {
                title,
                forward: -0.75..0.9,
                height: -0.05..1.3,
                groups: &groups,
                marks: Some(Marks { label: "paw in contact", colour: RGBColor(20, 60, 220), points: paws }),
                legend: k == 0,
            }
            .draw(cell)?;
        }
        Ok(())
    })?;
    std::fs::write(&out, png)?;
    eprintln!("wrote {out}");
    Ok(())
}
