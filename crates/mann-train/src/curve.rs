//! The loss curve as a small PNG: training (blue) and validation (orange)
//! loss per epoch on a log scale, with labelled axes. Drawn directly into an
//! RGB buffer with a 3×5 digit font, so no plotting or font stack is needed.

use std::path::Path;

use crate::{EpochRecord, TrainError};

const W: u32 = 640;
const H: u32 = 400;
const LEFT: i32 = 70;
const RIGHT: i32 = 20;
const TOP: i32 = 20;
const BOTTOM: i32 = 40;

/// 3×5 glyphs for digits, '.', '-', 'e'; bit 2 is the left column.
fn glyph(c: char) -> Option<[u8; 5]> {
    Some(match c {
        '0' => [7, 5, 5, 5, 7],
        '1' => [2, 6, 2, 2, 7],
        '2' => [7, 1, 7, 4, 7],
        '3' => [7, 1, 7, 1, 7],
        '4' => [5, 5, 7, 1, 1],
        '5' => [7, 4, 7, 1, 7],
        '6' => [7, 4, 7, 5, 7],
        '7' => [7, 1, 1, 1, 1],
        '8' => [7, 5, 7, 5, 7],
        '9' => [7, 5, 7, 1, 7],
        '.' => [0, 0, 0, 0, 2],
        '-' => [0, 0, 7, 0, 0],
        'e' => [0, 7, 7, 4, 7],
        _ => return None,
    })
}

struct Canvas {
    img: image::RgbImage,
}

impl Canvas {
    fn put(&mut self, x: i32, y: i32, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as u32) < W && (y as u32) < H {
            self.img.put_pixel(x as u32, y as u32, image::Rgb(c));
        }
    }
    fn line(&mut self, (x0, y0): (f32, f32), (x1, y1): (f32, f32), c: [u8; 3], width: i32) {
        let steps = ((x1 - x0).abs().max((y1 - y0).abs()).ceil() as i32).max(1);
        for i in 0..=steps {
            let t = i as f32 / steps as f32;
            let (x, y) = ((x0 + (x1 - x0) * t).round() as i32, (y0 + (y1 - y0) * t).round() as i32);
            for dx in 0..width {
                for dy in 0..width {
                    self.put(x + dx - width / 2, y + dy - width / 2, c);
                }
            }
        }
    }
    /// Text at 2× scale, right-aligned at `x` when `right` is set.
    fn text(&mut self, s: &str, x: i32, y: i32, right: bool) {
        let width = s.chars().count() as i32 * 8;
        let x0 = if right { x - width } else { x };
        for (i, ch) in s.chars().enumerate() {
            let Some(g) = glyph(ch) else { continue };
            for (row, bits) in g.iter().enumerate() {
                for col in 0..3 {
                    if bits & (4 >> col) != 0 {
                        for d in 0..4 {
                            self.put(x0 + i as i32 * 8 + col * 2 + d % 2, y + row as i32 * 2 + d / 2, [40, 40, 40]);
                        }
                    }
                }
            }
        }
    }
}

/// Writes the curve of `history` to `path` (atomically).
pub fn write_loss_png(history: &[EpochRecord], path: &Path) -> Result<(), TrainError> {
    let mut c = Canvas { img: image::RgbImage::from_pixel(W, H, image::Rgb([255, 255, 255])) };
    let values: Vec<f64> = history
        .iter()
        .flat_map(|r| std::iter::once(r.train_loss).chain(r.validation_loss))
        .filter(|v| *v > 0.0 && v.is_finite())
        .collect();
    let (lo, hi) = values.iter().fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    let (lo, hi) = if values.is_empty() {
        (0.1, 1.0)
    } else {
        (lo.log10().floor(), hi.log10().ceil().max(lo.log10().floor() + 1.0))
    };
    let epochs = history.len().max(2) as f32;
    let (pw, ph) = ((W as i32 - LEFT - RIGHT) as f32, (H as i32 - TOP - BOTTOM) as f32);
    let px = |e: f32| LEFT as f32 + (e - 1.0) / (epochs - 1.0) * pw;
    let py = |v: f64| TOP as f32 + ((hi - v.max(1e-30).log10()) / (hi - lo)) as f32 * ph;
    // Decade grid lines and labels.
    let mut d = lo;
    while d <= hi + 1e-9 {
        let y = py(10f64.powf(d));
        c.line((LEFT as f32, y), (W as f32 - RIGHT as f32, y), [225, 225, 225], 1);
        c.text(&format!("1e{}", d as i32), LEFT - 6, y as i32 - 5, true);
        d += 1.0;
    }
    // Axes and epoch ticks.
    c.line((LEFT as f32, TOP as f32), (LEFT as f32, TOP as f32 + ph), [60, 60, 60], 1);
    c.line((LEFT as f32, TOP as f32 + ph), (LEFT as f32 + pw, TOP as f32 + ph), [60, 60, 60], 1);
    let step = (history.len() / 8).max(1);
    for e in (1..=history.len()).step_by(step) {
        let x = px(e as f32);
        c.line((x, TOP as f32 + ph), (x, TOP as f32 + ph + 5.0), [60, 60, 60], 1);
        c.text(&e.to_string(), x as i32 - 4, TOP + ph as i32 + 10, false);
    }
    type Series = (fn(&EpochRecord) -> Option<f64>, [u8; 3]);
    let series: [Series; 2] = [(|r| Some(r.train_loss), [31, 119, 180]), (|r| r.validation_loss, [255, 127, 14])];
    for (get, colour) in &series {
        let pts: Vec<(f32, f32)> = history
            .iter()
            .filter_map(|r| get(r).filter(|v| v.is_finite()).map(|v| (px(r.epoch as f32), py(v))))
            .collect();
        for w in pts.windows(2) {
            c.line(w[0], w[1], *colour, 2);
        }
        if let [p] = pts.as_slice() {
            c.line(*p, (p.0 + 1.0, p.1), *colour, 4);
        }
    }
    let mut bytes = Vec::new();
    c.img
        .write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
        .map_err(|e| TrainError::File { path: path.to_path_buf(), message: e.to_string() })?;
    mann_core::io::write_atomically(path, &bytes)?;
    Ok(())
}
