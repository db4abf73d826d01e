//! PNG line plots with plotters and an embedded font (no system fonts needed).

use std::path::Path;
use std::sync::Once;

use anyhow::{anyhow, Result};
use plotters::prelude::*;
use plotters::style::FontStyle;

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT);
    });
}

/// One curve: a label and its points.
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
}

impl Series {
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Series { label: label.into(), points }
    }
}

/// Axis labels and title of a plot.
pub struct Axes<'a> {
    pub title: &'a str,
    pub x: &'a str,
    pub y: &'a str,
    /// Vertical lines marking region boundaries (x positions).
    pub marks: &'a [f64],
}

const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(0, 0, 0),
];

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = if hi > lo { 0.05 * (hi - lo) } else { 0.5 * lo.abs().max(1e-12) };
    (lo - pad, hi + pad)
}

/// A tick label on an axis spanning `span`: plain decimals in the ordinary range, with digits
/// enough to tell ticks a tenth of the span apart; scientific otherwise.
fn tick(v: f64, span: f64) -> String {
    if v == 0.0 || (1e-2..1e5).contains(&v.abs()) {
        let digits = (1.0 - (span / 10.0).log10().floor()).clamp(3.0, 12.0) as usize;
        format!("{v:.digits$}").trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.2e}")
    }
}

type Chart<'a> =
    ChartContext<'a, BitMapBackend<'a>, Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>>;

/// The chart of `axes` on `area` over `x` × `y`: title, mesh with labels, and the marks.
fn chart<'a>(
    area: &DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>,
    axes: &Axes,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> Result<Chart<'a>, DrawingAreaErrorKind<<BitMapBackend<'a> as DrawingBackend>::ErrorType>> {
    let mut chart = ChartBuilder::on(area)
        .caption(axes.title, ("sans-serif", 26))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(85)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc(axes.x)
        .y_desc(axes.y)
        .label_style(("sans-serif", 16))
        .y_label_formatter(&|v| tick(*v, y1 - y0))
        .draw()?;
    for &m in axes.marks {
        chart.draw_series(LineSeries::new([(m, y0), (m, y1)], BLACK.mix(0.3)))?;
    }
    Ok(chart)
}

/// Draws `series` into a 1000×600 PNG at `path`.
pub fn line_plot(path: &Path, axes: &Axes, series: &[Series]) -> Result<()> {
    register_font();
    let err = |e: &dyn std::fmt::Display| anyhow!("plot {}: {e}", path.display());
    let root = BitMapBackend::new(path, (1000, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (x0, x1) = range(series.iter().flat_map(|s| s.points.iter().map(|p| p.0)));
    let (y0, y1) = range(series.iter().flat_map(|s| s.points.iter().map(|p| p.1)));
    let mut chart = chart(&root, axes, (x0, x1), (y0, y1)).map_err(|e| err(&e))?;
    for (i, s) in series.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        chart
            .draw_series(LineSeries::new(s.points.iter().copied(), colour.stroke_width(2)))
            .map_err(|e| err(&e))?
            .label(s.label.clone())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 16))
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// Draws labelled points into a PNG at `path`: each point numbered by its label's text up to
/// the first colon, the labels listed in full below the chart; `axes.marks` are vertical lines.
pub fn scatter_plot(path: &Path, axes: &Axes, points: &[(String, (f64, f64))]) -> Result<()> {
    register_font();
    let err = |e: &dyn std::fmt::Display| anyhow!("plot {}: {e}", path.display());
    let (chart_height, line) = (560, 22);
    let root = BitMapBackend::new(path, (1000, chart_height + 20 + line * points.len() as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (upper, lower) = root.split_vertically(chart_height);
    let (x0, x1) = range(points.iter().map(|p| p.1 .0).chain(axes.marks.iter().copied()));
    let (y0, y1) = range(points.iter().map(|p| p.1 .1));
    let mut chart = chart(&upper, axes, (x0, x1), (y0, y1)).map_err(|e| err(&e))?;
    for (i, (label, p)) in points.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        let number = label.split(':').next().unwrap_or("").to_string();
        chart
            .draw_series([EmptyElement::at(*p) + Circle::new((0, 0), 6, colour.filled()) + Text::new(number, (8, -18), ("sans-serif", 16))])
            .map_err(|e| err(&e))?;
        let y = 10 + line as i32 * i as i32;
        lower.draw(&Circle::new((110, y + 8), 5, colour.filled())).map_err(|e| err(&e))?;
        lower.draw(&Text::new(label.clone(), (125, y), ("sans-serif", 15))).map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::tick;

    #[test]
    fn tick_labels_tell_close_ticks_apart() {
        // A log10 e_M axis spanning 1.5e-3 (two variants 0.3 % apart) needs five decimals.
        assert_eq!(tick(-1.7722, 1.5e-3), "-1.7722");
        assert_ne!(tick(-1.7722, 1.5e-3), tick(-1.7724, 1.5e-3));
        assert_eq!(tick(1000.0, 3500.0), "1000");
        assert_eq!(tick(0.25, 1.0), "0.25");
        assert_eq!(tick(5e-3, 1e-2), "5.00e-3");
    }
}
