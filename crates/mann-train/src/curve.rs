//! The loss curve as a PNG: training and validation loss per epoch on a log
//! scale, with a legend, axis titles and labelled ticks. Values that a log
//! axis cannot show (non-finite or not positive, e.g. after a divergence)
//! are left out, and the plot says how many.

use std::path::Path;

use mann_plot::plotters::prelude::*;

use crate::{EpochRecord, TrainError};

const SIZE: (u32, u32) = (720, 440);
const TRAIN: RGBColor = RGBColor(31, 119, 180);
const VALIDATION: RGBColor = RGBColor(255, 127, 14);

/// A loss as a tick label: plain decimals in the usual range, else 1e-5
/// style; only 1, 2 and 5 times a power of ten are labelled.
fn loss_label(v: f64) -> String {
    let mantissa = v / 10f64.powf(v.log10().floor());
    if ![1.0, 2.0, 5.0].iter().any(|m| (mantissa - m).abs() < 1e-6 * m) {
        return String::new();
    }
    if (1e-3..1e4).contains(&v.abs()) {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.0e}")
    }
}

/// The points of one series that fit on the log axis, and how many did not.
fn plottable(history: &[EpochRecord], get: fn(&EpochRecord) -> Option<f64>) -> (Vec<(u32, f64)>, usize) {
    let (points, skipped) = mann_plot::finite_points(
        history.iter().filter_map(|r| get(r).map(|v| (r.epoch as f64, if v > 0.0 { v } else { f64::NAN }))),
    );
    (points.into_iter().map(|(e, v)| (e as u32, v)).collect(), skipped)
}

/// Draws the curve of `history` as PNG bytes.
pub fn loss_png(history: &[EpochRecord]) -> Result<Vec<u8>, TrainError> {
    let (train, train_skipped) = plottable(history, |r| Some(r.train_loss));
    let (validation, validation_skipped) = plottable(history, |r| r.validation_loss);
    let skipped = train_skipped + validation_skipped;
    if skipped > 0 {
        tracing::warn!("loss plot: {skipped} non-finite or non-positive losses left out");
    }
    let values = train.iter().chain(&validation).map(|p| p.1);
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    // Whole decades around the data (one decade when there is no data).
    let (lo, hi) = if lo > hi { (0.1, 1.0) } else { (10f64.powf(lo.log10().floor()), 10f64.powf(hi.log10().ceil())) };
    let hi = if hi <= lo { lo * 10.0 } else { hi };
    // A hair wider, so that the end decades keep their tick labels.
    let (lo, hi) = (lo * 0.99, hi * 1.01);
    let last = history.iter().map(|r| r.epoch as u32).max().unwrap_or(1).max(2);
    let bytes = mann_plot::png(SIZE, |area| {
        let mut chart = ChartBuilder::on(area)
            .caption("Loss per epoch", (mann_plot::FONT, 20))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d(1u32..last, (lo..hi).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("epoch")
            .y_desc("loss (mean squared error of normalised outputs, σ²)")
            .y_label_formatter(&|v| loss_label(*v))
            .x_labels(10)
            // Every 1–9 × 10ⁿ gets a grid line and a tick, 1, 2 and 5 a label.
            .y_labels(30)
            .bold_line_style(RGBColor(225, 225, 225))
            .light_line_style(TRANSPARENT)
            .label_style((mann_plot::FONT, 14))
            .axis_desc_style((mann_plot::FONT, 15))
            .draw()?;
        for (points, colour, name) in [(&train, TRAIN, "training"), (&validation, VALIDATION, "validation")] {
            let style = colour.stroke_width(2);
            chart
                .draw_series(LineSeries::new(points.iter().copied(), style))?
                .label(name)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], style));
            // Markers too, so that a single epoch (no line) still shows.
            chart.draw_series(points.iter().map(|&p| Circle::new(p, 3, colour.filled())))?;
        }
        if skipped > 0 {
            // Said in the legend, where a reader looks for what is drawn.
            mann_plot::legend_note(&mut chart, format!("{skipped} losses not shown (not finite, or ≤ 0)"))?;
        }
        mann_plot::draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        Ok(())
    })
    .map_err(|e| TrainError::Plot(e.to_string()))?;
    Ok(bytes)
}

/// Writes the curve of `history` to `path` (atomically).
pub fn write_loss_png(history: &[EpochRecord], path: &Path) -> Result<(), TrainError> {
    let bytes = loss_png(history).map_err(|e| TrainError::File { path: path.to_path_buf(), message: e.to_string() })?;
    mann_core::io::write_atomically(path, &bytes)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(epoch: usize, train: f64, validation: Option<f64>) -> EpochRecord {
        EpochRecord {
            epoch,
            train_loss: train,
            validation_loss: validation,
            lr_multiplier: 1.0,
            seconds: 1.0,
            samples_per_s: 1.0,
        }
    }

    fn decode(bytes: &[u8]) -> image::RgbImage {
        image::load_from_memory(bytes).unwrap().to_rgb8()
    }

    fn has_colour(img: &image::RgbImage, c: RGBColor) -> bool {
        img.pixels().any(|p| p.0 == [c.0, c.1, c.2])
    }

    #[test]
    fn both_series_are_drawn() {
        let h: Vec<_> = (1..=20).map(|e| record(e, 1.0 / e as f64, Some(1.2 / e as f64))).collect();
        let img = decode(&loss_png(&h).unwrap());
        assert_eq!(img.dimensions(), SIZE);
        assert!(has_colour(&img, TRAIN) && has_colour(&img, VALIDATION));
    }

    #[test]
    fn non_finite_losses_are_left_out_and_the_plot_still_renders() {
        // Validation loss infinite (rows of 1e38 overflow the squared error), a NaN, a zero, and one epoch.
        let h = vec![record(1, 0.5, Some(f64::INFINITY)), record(2, f64::NAN, Some(0.0)), record(3, 0.2, Some(0.3))];
        let img = decode(&loss_png(&h).unwrap());
        assert!(has_colour(&img, TRAIN) && has_colour(&img, VALIDATION));
        let reddish = img.pixels().filter(|p| p.0[0] > 200 && p.0[1] < 90 && p.0[2] < 90).count();
        assert!(reddish > 10, "the note on skipped losses is drawn ({reddish} red pixels)");
        let only_bad = vec![record(1, f64::INFINITY, Some(f64::NAN))];
        decode(&loss_png(&only_bad).unwrap());
        decode(&loss_png(&[]).unwrap());
        decode(&loss_png(&[record(1, 0.3, None)]).unwrap());
    }

    #[test]
    fn tick_labels_are_readable() {
        assert_eq!(loss_label(0.1), "0.1");
        assert_eq!(loss_label(2.0), "2");
        assert_eq!(loss_label(0.0001), "1e-4");
        assert_eq!(loss_label(0.05), "0.05");
        assert_eq!(loss_label(0.03), "");
    }
}
