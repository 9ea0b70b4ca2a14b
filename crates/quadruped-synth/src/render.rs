//! Pictures, as PNG: skeleton strips and pose overlays (side views with
//! axes in metres) and scatter plots with a legend, drawn with `mann-plot`.

use std::ops::Range;
use std::path::Path;

use glam::Vec3;
use mann_plot::plotters::prelude::*;
use mann_plot::{Segment, Segments, SideView};
use motion::{Kinematics, RootTrajectory};

use crate::corpus::SynthError;

const LEFT: RGBColor = RGBColor(200, 60, 40);
const RIGHT: RGBColor = RGBColor(40, 90, 200);
const BODY: RGBColor = RGBColor(30, 30, 30);
const REFERENCE: RGBColor = RGBColor(175, 175, 175);

/// Side of the body of a joint, from its name: drawing order (far side
/// first) and colour.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Side {
    Left,
    Body,
    Right,
}

fn side(name: &str) -> Side {
    if name.starts_with("Left") {
        Side::Left
    } else if name.starts_with("Right") {
        Side::Right
    } else {
        Side::Body
    }
}

/// The bones of one pose split by side, as (forward, height) segments.
fn bones_by_side(
    names: &[String],
    parents: &[Option<usize>],
    len: usize,
    at: impl Fn(usize) -> (f64, f64),
) -> [Vec<Segment>; 3] {
    let mut out: [Vec<Segment>; 3] = Default::default();
    for (j, parent) in parents.iter().enumerate() {
        let Some(p) = *parent else { continue };
        if j < len && p < len {
            let k = match side(&names[j]) {
                Side::Left => 0,
                Side::Body => 1,
                Side::Right => 2,
            };
            out[k].push((at(p), at(j)));
        }
    }
    out
}

fn limb_groups(bones: &[Vec<Segment>; 3]) -> [Segments<'_>; 3] {
    [
        Segments { label: "left limbs", colour: LEFT, width: 2, segments: &bones[0] },
        Segments { label: "spine, head, tail", colour: BODY, width: 3, segments: &bones[1] },
        Segments { label: "right limbs", colour: RIGHT, width: 3, segments: &bones[2] },
    ]
}

fn write_png(path: &Path, bytes: Result<Vec<u8>, mann_plot::PlotError>) -> Result<(), SynthError> {
    let io = |source| SynthError::Io { path: path.to_path_buf(), source };
    let bytes = bytes.map_err(|e| io(std::io::Error::other(e)))?;
    std::fs::write(path, bytes).map_err(io)
}

/// Forward and height ranges of the side views (m): tall enough for the
/// rearing dog's head (about 0.95 m).
const FORWARD: Range<f64> = -0.5..0.65;
const HEIGHT: Range<f64> = -0.05..1.0;
/// Poses in root space reach further forward (a lying dog's head).
const OVERLAY_FORWARD: Range<f64> = -0.4..0.85;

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
    let (pw, ph) = (270u32, 320u32);
    let bytes = mann_plot::png((pw * frames.len().max(1) as u32, ph), |area| {
        for (k, (panel, &f)) in area.split_evenly((1, frames.len().max(1))).iter().zip(frames).enumerate() {
            let f = f.min(root.len().saturating_sub(1));
            let r = &root.frames[f];
            let bones = bones_by_side(names, parents, names.len(), |j| {
                let l = r.point_to_local(kin.position(f, j));
                (l.z as f64, l.y as f64)
            });
            let title = format!("frame {f} ({:.2} s)", f as f32 / motion::MANN_FPS);
            let view = SideView {
                title: &title,
                forward: FORWARD,
                height: HEIGHT,
                groups: &limb_groups(&bones),
                marks: None,
                legend: k == 0,
            };
            view.draw(panel)?;
        }
        Ok(())
    });
    write_png(path, bytes)
}

/// How a [`Series`] is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    /// One dot per point.
    Dots,
    /// The points joined in order (a curve).
    Line,
}

/// One series of a [`scatter`] plot: its legend label, points (x, y), colour.
pub struct Series<'a> {
    pub label: &'a str,
    pub points: &'a [(f32, f32)],
    pub colour: [u8; 3],
    pub mark: Mark,
}

/// Title, axis titles (with units) and ranges of a [`scatter`] plot.
pub struct Axes<'a> {
    pub title: &'a str,
    pub x: &'a str,
    pub y: &'a str,
    pub x_range: (f32, f32),
    pub y_range: (f32, f32),
}

/// A scatter plot of point series with a legend. Points outside the ranges
/// or not finite are left out (the plot says how many were not finite).
pub fn scatter(axes: &Axes<'_>, series: &[Series<'_>], path: &Path) -> Result<(), SynthError> {
    let inside = |&(x, y): &(f64, f64)| {
        x >= axes.x_range.0 as f64
            && x <= axes.x_range.1 as f64
            && y >= axes.y_range.0 as f64
            && y <= axes.y_range.1 as f64
    };
    let mut skipped = 0;
    let kept: Vec<Vec<(f64, f64)>> = series
        .iter()
        .map(|s| {
            let (points, bad) = mann_plot::finite_points(s.points.iter().map(|&(x, y)| (x as f64, y as f64)));
            skipped += bad;
            points.into_iter().filter(inside).collect()
        })
        .collect();
    let bytes = mann_plot::png((680, 460), |area| {
        let x = axes.x_range.0 as f64..axes.x_range.1 as f64;
        let y = axes.y_range.0 as f64..axes.y_range.1 as f64;
        let mut chart = ChartBuilder::on(area)
            .caption(axes.title, (mann_plot::FONT, 18))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(56)
            .build_cartesian_2d(x, y)?;
        chart
            .configure_mesh()
            .x_desc(axes.x)
            .y_desc(axes.y)
            .light_line_style(RGBColor(238, 238, 238))
            .label_style((mann_plot::FONT, 14))
            .axis_desc_style((mann_plot::FONT, 15))
            .draw()?;
        for (s, points) in series.iter().zip(&kept) {
            let colour = RGBColor(s.colour[0], s.colour[1], s.colour[2]);
            match s.mark {
                Mark::Line => chart
                    .draw_series(LineSeries::new(points.iter().copied(), colour.stroke_width(2)))?
                    .label(s.label)
                    .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], colour.stroke_width(2))),
                Mark::Dots => chart
                    .draw_series(points.iter().map(|&p| Circle::new(p, 2, colour.filled())))?
                    .label(s.label)
                    .legend(move |(x, y)| Circle::new((x + 9, y), 4, colour.filled())),
            };
        }
        if skipped > 0 {
            mann_plot::legend_note(&mut chart, format!("{skipped} non-finite points not shown"))?;
        }
        mann_plot::draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        Ok(())
    });
    write_png(path, bytes)
}

/// Side views (forward to the right, up) of labelled pose pairs in root
/// space, one panel each: `reference` in grey under `pose` in colour (left
/// limbs red, right blue). For comparing key poses with real ones.
pub fn pose_overlay(
    pairs: &[(&str, &[Vec3], &[Vec3])],
    names: &[String],
    parents: &[Option<usize>],
    path: &Path,
) -> Result<(), SynthError> {
    let (pw, ph) = (300u32, 330u32);
    let bytes = mann_plot::png((pw * pairs.len().max(1) as u32, ph), |area| {
        for (k, (panel, (label, reference, pose))) in
            area.split_evenly((1, pairs.len().max(1))).iter().zip(pairs).enumerate()
        {
            let side_view = |p: Vec3| (p.z as f64, p.y as f64);
            let reference: Vec<Segment> = bones_by_side(names, parents, reference.len(), |j| side_view(reference[j]))
                .into_iter()
                .flatten()
                .collect();
            let bones = bones_by_side(names, parents, pose.len(), |j| side_view(pose[j]));
            let [l, b, r] = limb_groups(&bones);
            let groups = [Segments { label: "reference", colour: REFERENCE, width: 5, segments: &reference }, l, b, r];
            let view = SideView {
                title: label,
                forward: OVERLAY_FORWARD,
                height: HEIGHT,
                groups: &groups,
                marks: None,
                legend: k == 0,
            };
            view.draw(panel)?;
        }
        Ok(())
    });
    write_png(path, bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(path: &Path) -> image::RgbImage {
        image::open(path).unwrap().to_rgb8()
    }

    fn count(img: &image::RgbImage, c: [u8; 3]) -> usize {
        img.pixels().filter(|p| p.0 == c).count()
    }

    #[test]
    fn scatter_draws_every_series_and_survives_non_finite_points() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.png");
        let line = [(0.0, 0.0), (1.0, 1.0), (2.0, f32::NAN), (3.0, 3.0)];
        let dots = [(0.5, 2.0), (f32::INFINITY, 1.0), (9.0, 9.0)];
        let axes = Axes { title: "t", x: "x (m)", y: "y (m)", x_range: (0.0, 4.0), y_range: (0.0, 4.0) };
        let series = [
            Series { label: "line", points: &line, colour: [10, 200, 10], mark: Mark::Line },
            Series { label: "dots", points: &dots, colour: [200, 10, 200], mark: Mark::Dots },
        ];
        scatter(&axes, &series, &path).unwrap();
        let img = read(&path);
        assert!(count(&img, [10, 200, 10]) > 100, "the line is drawn");
        assert!(count(&img, [200, 10, 200]) > 10, "the dot inside the ranges is drawn");
        let red = img.pixels().filter(|p| p.0[0] > 200 && p.0[1] < 90 && p.0[2] < 90).count();
        assert!(red > 10, "the note on the 2 non-finite points is drawn");
    }

    #[test]
    fn pose_overlays_draw_reference_and_pose() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.png");
        let names: Vec<String> = ["Hips", "Spine", "LeftLeg", "RightLeg"].iter().map(|s| s.to_string()).collect();
        let parents = [None, Some(0), Some(0), Some(0)];
        let pose = [Vec3::new(0.0, 0.4, 0.0), Vec3::new(0.0, 0.4, 0.4), Vec3::new(0.0, 0.0, 0.0), Vec3::ZERO];
        let reference = pose.map(|p| p + Vec3::new(0.0, 0.05, 0.05));
        pose_overlay(&[("idle", &reference, &pose), ("idle again", &reference, &pose)], &names, &parents, &path)
            .unwrap();
        let img = read(&path);
        assert_eq!(img.dimensions(), (600, 330));
        assert!(count(&img, [REFERENCE.0, REFERENCE.1, REFERENCE.2]) > 100);
        assert!(count(&img, [LEFT.0, LEFT.1, LEFT.2]) > 50);
        assert!(count(&img, [BODY.0, BODY.1, BODY.2]) > 50);
    }
}
