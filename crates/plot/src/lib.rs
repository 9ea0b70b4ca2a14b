//! PNG charts for the project's reports (loss curves, calibration plots,
//! skeleton strips), drawn by [`plotters`] into an RGB buffer.
//!
//! Text uses a font compiled into the binary (Ubuntu Light, from egui's
//! `epaint_default_fonts`), registered with plotters' `ab_glyph` backend:
//! no system font is looked up, so plots render the same on a machine
//! without fonts.
//!
//! ```
//! use mann_plot::plotters::prelude::*;
//!
//! let png = mann_plot::png((320, 200), |area| {
//!     let mut chart = ChartBuilder::on(area)
//!         .margin(8)
//!         .x_label_area_size(30)
//!         .y_label_area_size(40)
//!         .build_cartesian_2d(0.0..1.0, 0.0..1.0)?;
//!     chart.configure_mesh().x_desc("time (s)").y_desc("height (m)").draw()?;
//!     chart.draw_series(LineSeries::new([(0.0, 0.0), (1.0, 1.0)], &BLUE))?;
//!     Ok(())
//! })?;
//! assert_eq!(&png[1..4], b"PNG");
//! # Ok::<(), mann_plot::PlotError>(())
//! ```

use std::sync::Once;

pub use plotters;
use plotters::prelude::*;

/// The family name under which the embedded font is registered; plotters'
/// text styles default to it.
pub const FONT: &str = "sans-serif";

/// The drawing area a plot is drawn on.
pub type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("drawing the plot: {0}")]
    Draw(String),
    #[error("encoding the plot as PNG: {0}")]
    Encode(String),
}

/// Registers the embedded font with plotters (once per process).
pub fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // Only fails on a malformed font file, which a test rules out.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, epaint_default_fonts::HACK_REGULAR);
    });
}

/// Draws a `width × height` picture on a white background with `draw` and
/// returns it PNG-encoded.
pub fn png<F>(size: (u32, u32), draw: F) -> Result<Vec<u8>, PlotError>
where
    F: FnOnce(&Area<'_>) -> Result<(), Box<dyn std::error::Error>>,
{
    register_font();
    let (w, h) = size;
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    {
        let area = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        area.fill(&WHITE).map_err(|e| PlotError::Draw(e.to_string()))?;
        draw(&area).map_err(|e| PlotError::Draw(e.to_string()))?;
        area.present().map_err(|e| PlotError::Draw(e.to_string()))?;
    }
    let img = image::RgbImage::from_raw(w, h, rgb).ok_or_else(|| PlotError::Encode("buffer size".into()))?;
    let mut bytes = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
        .map_err(|e| PlotError::Encode(e.to_string()))?;
    Ok(bytes)
}

/// The points whose coordinates are both finite, and how many were not.
/// Plots skip the others (an infinite loss has no place on an axis) and say
/// how many they skipped.
pub fn finite_points(points: impl IntoIterator<Item = (f64, f64)>) -> (Vec<(f64, f64)>, usize) {
    let mut skipped = 0;
    let kept = points
        .into_iter()
        .filter(|(x, y)| {
            let ok = x.is_finite() && y.is_finite();
            skipped += usize::from(!ok);
            ok
        })
        .collect();
    (kept, skipped)
}

/// `lo..hi` widened to a usable axis range: a margin of `pad` of the span on
/// each side, and a span of at least `min_span` (a single value or an
/// empty set still gets an axis).
pub fn axis_range(values: impl IntoIterator<Item = f64>, pad: f64, min_span: f64) -> std::ops::Range<f64> {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if lo > hi {
        return 0.0..min_span.max(1e-9);
    }
    let span = (hi - lo).max(min_span);
    let mid = 0.5 * (lo + hi);
    let half = 0.5 * span * (1.0 + 2.0 * pad);
    mid - half..mid + half
}

/// A chart with Cartesian axes.
pub type Chart<'a, DB, X, Y> = ChartContext<'a, DB, plotters::coord::cartesian::Cartesian2d<X, Y>>;

/// Adds `note` to the legend with a red cross: what a reader should know
/// about the data, e.g. how many points could not be drawn.
pub fn legend_note<'a, DB, X, Y>(chart: &mut Chart<'a, DB, X, Y>, note: String) -> DrawResult<(), DB>
where
    DB: DrawingBackend + 'a,
    X: Ranged,
    Y: Ranged,
{
    chart
        .draw_series(std::iter::empty::<PathElement<(X::ValueType, Y::ValueType)>>())?
        .label(note)
        .legend(|(x, y)| Cross::new((x + 10, y), 5, RED.stroke_width(2)));
    Ok(())
}

/// Draws the legend of the labelled series in the project's style.
pub fn draw_legend<'a, DB, X, Y>(chart: &mut Chart<'a, DB, X, Y>, position: SeriesLabelPosition) -> DrawResult<(), DB>
where
    DB: DrawingBackend + 'a,
    X: Ranged,
    Y: Ranged,
{
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .label_font((FONT, 14))
        .draw()
}

/// A line segment from one (x, y) point to another.
pub type Segment = ((f64, f64), (f64, f64));

/// A group of line segments (bones) drawn in one colour and width, with a
/// legend entry.
pub struct Segments<'a> {
    pub label: &'a str,
    pub colour: RGBColor,
    pub width: u32,
    pub segments: &'a [Segment],
}

/// Points marked with small filled squares, with a legend entry.
pub struct Marks<'a> {
    pub label: &'a str,
    pub colour: RGBColor,
    pub points: &'a [(f64, f64)],
}

/// A side-view panel: horizontal forward (m), vertical height (m), with a
/// ground line at height 0 and equal scales on both axes (the ranges grow to
/// fit the panel's shape). Groups are drawn in order, so later ones lie on
/// top; `marks` are small filled squares (e.g. paws in contact). The legend
/// is drawn only when `legend` is set (once per figure is enough).
pub struct SideView<'a> {
    pub title: &'a str,
    pub forward: std::ops::Range<f64>,
    pub height: std::ops::Range<f64>,
    pub groups: &'a [Segments<'a>],
    pub marks: Option<Marks<'a>>,
    pub legend: bool,
}

impl SideView<'_> {
    pub fn draw(&self, area: &Area<'_>) -> Result<(), Box<dyn std::error::Error>> {
        const MARGIN: u32 = 6;
        const X_LABELS: u32 = 34;
        const Y_LABELS: u32 = 44;
        let titled = area.titled(self.title, (FONT, 15))?;
        let (w, h) = titled.dim_in_pixel();
        let plot = (w.saturating_sub(2 * MARGIN + Y_LABELS).max(1), h.saturating_sub(2 * MARGIN + X_LABELS).max(1));
        let (x, y) = equal_aspect(self.forward.clone(), self.height.clone(), plot);
        let mut chart = ChartBuilder::on(&titled)
            .margin(MARGIN)
            .x_label_area_size(X_LABELS)
            .y_label_area_size(Y_LABELS)
            .build_cartesian_2d(x.clone(), y)?;
        chart
            .configure_mesh()
            .x_desc("forward (m)")
            .y_desc("height (m)")
            .x_labels(5)
            .y_labels(6)
            .light_line_style(RGBColor(240, 240, 240))
            .label_style((FONT, 12))
            .axis_desc_style((FONT, 13))
            .draw()?;
        chart
            .draw_series(std::iter::once(PathElement::new([(x.start, 0.0), (x.end, 0.0)], RGBColor(150, 140, 120))))?;
        for g in self.groups {
            let style = g.colour.stroke_width(g.width);
            chart
                .draw_series(g.segments.iter().map(|&(a, b)| PathElement::new([a, b], style)))?
                .label(g.label)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], style));
        }
        if let Some(Marks { label, colour, points: marks }) = self.marks {
            chart
                .draw_series(
                    marks.iter().map(|&p| EmptyElement::at(p) + Rectangle::new([(-4, -4), (4, 4)], colour.filled())),
                )?
                .label(label)
                .legend(move |(x, y)| Rectangle::new([(x + 5, y - 4), (x + 13, y + 4)], colour.filled()));
        }
        if self.legend {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(200, 200, 200))
                .label_font((FONT, 12))
                .draw()?;
        }
        Ok(())
    }
}

/// Grows `x` or `y` about its middle so that one unit spans as many pixels
/// on both axes of a plot of `pixels` (width, height).
pub fn equal_aspect(
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    pixels: (u32, u32),
) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let (sx, sy) = ((x.end - x.start).max(1e-9), (y.end - y.start).max(1e-9));
    let (pw, ph) = (pixels.0.max(1) as f64, pixels.1.max(1) as f64);
    let grow = |r: std::ops::Range<f64>, span: f64| {
        let mid = 0.5 * (r.start + r.end);
        mid - 0.5 * span..mid + 0.5 * span
    };
    if sx / pw > sy / ph { (x, grow(y, sx / pw * ph)) } else { (grow(x, sy / ph * pw), y) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_font_draws_text() {
        // A blank picture and one with a caption differ only by the text's pixels.
        let blank = png((200, 60), |_| Ok(())).unwrap();
        let text = png((200, 60), |a| {
            a.draw_text("loss 0.25", &(FONT, 24).into_text_style(a), (10, 10))?;
            Ok(())
        })
        .unwrap();
        let decode = |b: &[u8]| image::load_from_memory(b).unwrap().to_rgb8();
        let (blank, text) = (decode(&blank), decode(&text));
        let inked = text.pixels().filter(|p| p.0[0] < 128).count();
        assert!(blank.pixels().all(|p| p.0 == [255, 255, 255]));
        assert!(inked > 50, "only {inked} dark pixels: the font drew nothing");
    }

    #[test]
    fn non_finite_points_are_counted_not_kept() {
        let (kept, skipped) = finite_points([(1.0, 2.0), (2.0, f64::INFINITY), (f64::NAN, 1.0), (3.0, 1e38)]);
        assert_eq!(kept, vec![(1.0, 2.0), (3.0, 1e38)]);
        assert_eq!(skipped, 2);
    }

    #[test]
    fn equal_aspect_grows_the_short_axis() {
        let (x, y) = equal_aspect(0.0..1.0, 0.0..1.0, (200, 100));
        assert_eq!(y, 0.0..1.0);
        assert!((x.start + 0.5).abs() < 1e-12 && (x.end - 1.5).abs() < 1e-12, "{x:?}");
    }

    #[test]
    fn axis_ranges_are_never_empty() {
        assert_eq!(axis_range([], 0.0, 1.0), 0.0..1.0);
        let r = axis_range([2.0, 2.0, f64::NAN], 0.0, 1.0);
        assert_eq!(r, 1.5..2.5);
        let r = axis_range([0.0, 10.0], 0.1, 1.0);
        assert!((r.start + 1.0).abs() < 1e-12 && (r.end - 11.0).abs() < 1e-12);
    }
}
