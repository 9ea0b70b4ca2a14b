//! Pictures: skeleton strips (side view, lines) and simple scatter plots, as PNG.

use std::path::Path;

use glam::Vec3;
use image::{Rgb, RgbImage};
use motion::{Kinematics, RootTrajectory};

use crate::corpus::SynthError;

const BACKGROUND: Rgb<u8> = Rgb([250, 250, 247]);
const GROUND: Rgb<u8> = Rgb([150, 140, 120]);
const LEFT: Rgb<u8> = Rgb([200, 60, 40]);
const RIGHT: Rgb<u8> = Rgb([40, 90, 200]);
const BODY: Rgb<u8> = Rgb([30, 30, 30]);

pub fn line(img: &mut RgbImage, a: (f32, f32), b: (f32, f32), c: Rgb<u8>, width: i32) {
    let steps = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as i32).max(1);
    for s in 0..=steps {
        let t = s as f32 / steps as f32;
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

fn joint_colour(name: &str) -> Rgb<u8> {
    if name.starts_with("Left") {
        LEFT
    } else if name.starts_with("Right") {
        RIGHT
    } else {
        BODY
    }
}

/// A strip of `frames` drawn side by side, each seen from the dog's right
/// in its own root frame (forward to the right of the panel), with the
/// ground line. Left limbs red, right limbs blue.
pub fn skeleton_strip(
    kin: &Kinematics,
    names: &[String],
    parents: &[Option<usize>],
    frames: &[usize],
    path: &Path,
) -> Result<(), SynthError> {
    let root = RootTrajectory::from_kinematics(kin);
    // Tall enough for the rearing dog's head (about 0.95 m).
    let (pw, ph) = (260u32, 270u32);
    let scale = 230.0; // pixels per metre
    let mut img = RgbImage::from_pixel(pw * frames.len().max(1) as u32, ph, BACKGROUND);
    for (k, &f) in frames.iter().enumerate() {
        let r = &root.frames[f.min(root.len().saturating_sub(1))];
        let ox = k as f32 * pw as f32 + pw as f32 * 0.42;
        let oy = ph as f32 - 28.0;
        let to_px = |p: Vec3| {
            let l = r.point_to_local(p);
            (ox + l.z * scale, oy - l.y * scale)
        };
        line(&mut img, (k as f32 * pw as f32 + 6.0, oy), ((k + 1) as f32 * pw as f32 - 6.0, oy), GROUND, 1);
        // Far side (left) first so the near side draws over it.
        let mut order: Vec<usize> = (1..names.len()).collect();
        order.sort_by_key(|&j| {
            if names[j].starts_with("Left") {
                0
            } else if names[j].starts_with("Right") {
                2
            } else {
                1
            }
        });
        for j in order {
            let Some(p) = parents[j] else { continue };
            let w = if names[j].starts_with("Left") { 2 } else { 3 };
            line(&mut img, to_px(kin.position(f, p)), to_px(kin.position(f, j)), joint_colour(&names[j]), w);
        }
        if k > 0 {
            line(&mut img, (k as f32 * pw as f32, 0.0), (k as f32 * pw as f32, ph as f32), Rgb([210, 210, 210]), 1);
        }
    }
    img.save(path).map_err(|e| SynthError::Io { path: path.to_path_buf(), source: std::io::Error::other(e) })
}

/// Points of one plotted series and its colour.
pub type Series<'a> = (&'a [(f32, f32)], [u8; 3]);

/// A scatter plot of point series (x, y) with axes from the given ranges
/// and grid lines every `grid` units; each series has its own colour.
pub fn scatter(
    series: &[Series<'_>],
    x_range: (f32, f32),
    y_range: (f32, f32),
    grid: (f32, f32),
    path: &Path,
) -> Result<(), SynthError> {
    let (w, h) = (640u32, 420u32);
    let (l, r, t, b) = (50.0, 20.0, 20.0, 40.0);
    let mut img = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
    let px = |x: f32| l + (x - x_range.0) / (x_range.1 - x_range.0) * (w as f32 - l - r);
    let py = |y: f32| h as f32 - b - (y - y_range.0) / (y_range.1 - y_range.0) * (h as f32 - t - b);
    let mut gx = (x_range.0 / grid.0).ceil() * grid.0;
    while gx <= x_range.1 + 1e-4 {
        line(&mut img, (px(gx), t), (px(gx), h as f32 - b), Rgb([225, 225, 225]), 1);
        gx += grid.0;
    }
    let mut gy = (y_range.0 / grid.1).ceil() * grid.1;
    while gy <= y_range.1 + 1e-4 {
        line(&mut img, (l, py(gy)), (w as f32 - r, py(gy)), Rgb([225, 225, 225]), 1);
        gy += grid.1;
    }
    line(&mut img, (l, h as f32 - b), (w as f32 - r, h as f32 - b), Rgb([0, 0, 0]), 1);
    line(&mut img, (l, t), (l, h as f32 - b), Rgb([0, 0, 0]), 1);
    for (points, c) in series {
        for &(x, y) in points.iter() {
            if x < x_range.0 || x > x_range.1 || y < y_range.0 || y > y_range.1 {
                continue;
            }
            let (cx, cy) = (px(x), py(y));
            line(&mut img, (cx, cy), (cx, cy), Rgb(*c), 4);
        }
    }
    img.save(path).map_err(|e| SynthError::Io { path: path.to_path_buf(), source: std::io::Error::other(e) })
}

/// Side views (forward to the right, up) of pose pairs in root space, one
/// panel each: `reference` in grey under `pose` in colour (left limbs red,
/// right blue). For comparing key poses with real ones.
pub fn pose_overlay(
    pairs: &[(&[Vec3], &[Vec3])],
    names: &[String],
    parents: &[Option<usize>],
    path: &Path,
) -> Result<(), SynthError> {
    let (pw, ph) = (300u32, 300u32);
    let scale = 250.0; // pixels per metre
    let mut img = RgbImage::from_pixel(pw * pairs.len().max(1) as u32, ph, BACKGROUND);
    for (k, (reference, pose)) in pairs.iter().enumerate() {
        let ox = k as f32 * pw as f32 + pw as f32 * 0.3;
        let oy = ph as f32 - 24.0;
        let to_px = |p: Vec3| (ox + p.z * scale, oy - p.y * scale);
        line(&mut img, (k as f32 * pw as f32 + 6.0, oy), ((k + 1) as f32 * pw as f32 - 6.0, oy), GROUND, 1);
        for (j, parent) in parents.iter().enumerate() {
            let Some(p) = *parent else { continue };
            if j < reference.len() && p < reference.len() {
                line(&mut img, to_px(reference[p]), to_px(reference[j]), Rgb([175, 175, 175]), 5);
            }
        }
        for (j, parent) in parents.iter().enumerate() {
            let Some(p) = *parent else { continue };
            if j < pose.len() && p < pose.len() {
                line(&mut img, to_px(pose[p]), to_px(pose[j]), joint_colour(&names[j]), 2);
            }
        }
        if k > 0 {
            line(&mut img, (k as f32 * pw as f32, 0.0), (k as f32 * pw as f32, ph as f32), Rgb([210, 210, 210]), 1);
        }
    }
    img.save(path).map_err(|e| SynthError::Io { path: path.to_path_buf(), source: std::io::Error::other(e) })
}
