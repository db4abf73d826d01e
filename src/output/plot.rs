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
    /// Vertical lines marking region boundaries: x positions and their labels ("A | T").
    pub marks: &'a [(f64, String)],
}

/// How the i-th curve is drawn besides its colour, so that coinciding curves stay apart and the
/// plot reads in grey print: a dash pattern (none: solid) and a marker shape.
#[derive(Clone, Copy)]
struct Look {
    dash: Option<(u32, u32)>,
    marker: usize,
}

const LOOKS: [Look; 6] = [
    Look { dash: None, marker: 0 },
    Look { dash: Some((10, 6)), marker: 1 },
    Look { dash: Some((3, 4)), marker: 2 },
    Look { dash: Some((14, 4)), marker: 3 },
    Look { dash: None, marker: 1 },
    Look { dash: Some((6, 6)), marker: 2 },
];

/// Markers drawn along each curve (evenly over its points): enough to tell curves apart,
/// few enough not to hide them.
const MARKERS_PER_CURVE: usize = 12;

/// A marker of shape `k` (circle, triangle, cross, square) at a pixel offset, for the chart
/// and the legend alike.
fn marker<DB: DrawingBackend>(k: usize, colour: RGBColor) -> DynElement<'static, DB, (i32, i32)> {
    let style = colour.stroke_width(2);
    match k % 4 {
        0 => Circle::new((0, 0), 4, style).into_dyn(),
        1 => TriangleMarker::new((0, 0), 5, style).into_dyn(),
        2 => Cross::new((0, 0), 4, style).into_dyn(),
        _ => plotters::element::Rectangle::new([(-4, -4), (4, 4)], style).into_dyn(),
    }
}

/// The series' colours in order; past black, four more for figures with many series (the
/// stability map's steps).
const COLOURS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(0, 0, 0),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// The index of the colour black in `COLOURS` (a reference line's).
pub const BLACK_INDEX: usize = 5;

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = if hi > lo { 0.05 * (hi - lo) } else { 0.5 * lo.abs().max(1e-12) };
    (lo - pad, hi + pad)
}

/// A tick label on an axis spanning `span`: plain decimals in the ordinary range, with digits
/// enough to tell ticks a tenth of the span apart; scientific otherwise. A tick within 1e-9 of
/// the span of zero is zero (the axis's arithmetic leaves it at −2.2e-16).
fn tick(v: f64, span: f64) -> String {
    let v = if v.abs() <= 1e-9 * span.abs() { 0.0 } else { v };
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
        .x_label_formatter(&|v| tick(*v, x1 - x0))
        .y_label_formatter(&|v| tick(*v, y1 - y0))
        .draw()?;
    for (m, label) in axes.marks {
        chart.draw_series(LineSeries::new([(*m, y0), (*m, y1)], BLACK.mix(0.4)))?;
        chart.draw_series([EmptyElement::at((*m, y1)) + Text::new(label.clone(), (4, 4), ("sans-serif", 15))])?;
    }
    Ok(chart)
}

/// [`line_plot`] drawn at `path`.
fn draw_line_plot(path: &Path, axes: &Axes, series: &[Series]) -> Result<()> {
    register_font();
    let err = |e: &dyn std::fmt::Display| anyhow!("plot {}: {e}", path.display());
    let series: Vec<&Series> = series.iter().filter(|s| s.points.iter().any(|p| p.0.is_finite() && p.1.is_finite())).collect();
    let root = BitMapBackend::new(path, (1200, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (plot, legend) = root.split_horizontally(960);
    let (x0, x1) = range(series.iter().flat_map(|s| s.points.iter().map(|p| p.0)).chain(axes.marks.iter().map(|m| m.0)));
    let (y0, y1) = range(series.iter().flat_map(|s| s.points.iter().map(|p| p.1)));
    let mut chart = chart(&plot, axes, (x0, x1), (y0, y1)).map_err(|e| err(&e))?;
    for (i, s) in series.iter().enumerate() {
        let (colour, look) = (COLOURS[i % COLOURS.len()], LOOKS[i % LOOKS.len()]);
        let points: Vec<(f64, f64)> = s.points.iter().copied().filter(|p| p.0.is_finite() && p.1.is_finite()).collect();
        match look.dash {
            None => chart.draw_series(LineSeries::new(points.iter().copied(), colour.stroke_width(2))).map(|_| ()),
            Some((on, off)) => {
                chart.draw_series(DashedLineSeries::new(points.iter().copied(), on, off, colour.stroke_width(2))).map(|_| ())
            }
        }
        .map_err(|e| err(&e))?;
        let every = points.len().div_ceil(MARKERS_PER_CURVE).max(1);
        // Staggered by the curve's index, so that the markers of coinciding curves do not overlap.
        let start = (i * every / LOOKS.len()).min(points.len().saturating_sub(1));
        chart
            .draw_series(points.iter().skip(start).step_by(every).map(|&p| EmptyElement::at(p) + marker(look.marker, colour)))
            .map_err(|e| err(&e))?;
        let y = 60 + 28 * i as i32;
        let sample: Vec<(i32, i32)> = match look.dash {
            None => vec![(10, y), (50, y)],
            Some(_) => vec![(10, y), (22, y)],
        };
        legend.draw(&PathElement::new(sample, colour.stroke_width(2))).map_err(|e| err(&e))?;
        if look.dash.is_some() {
            legend.draw(&PathElement::new([(34, y), (50, y)], colour.stroke_width(2))).map_err(|e| err(&e))?;
        }
        legend.draw(&(EmptyElement::at((30, y)) + marker(look.marker, colour))).map_err(|e| err(&e))?;
        legend.draw(&Text::new(s.label.clone(), (58, y - 8), ("sans-serif", 15))).map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// [`scatter_plot`] drawn at `path`.
fn draw_scatter_plot(path: &Path, axes: &Axes, points: &[(String, (f64, f64))]) -> Result<()> {
    register_font();
    let err = |e: &dyn std::fmt::Display| anyhow!("plot {}: {e}", path.display());
    let (chart_height, line) = (560, 22);
    let root = BitMapBackend::new(path, (1000, chart_height + 20 + line * points.len() as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (upper, lower) = root.split_vertically(chart_height);
    let (x0, x1) = range(points.iter().map(|p| p.1 .0).chain(axes.marks.iter().map(|m| m.0)));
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

/// One panel of a [`panels`] figure: curves (lines) and measured points (circles), each with
/// the index of its colour, so that a measurement and its theory share one.
pub struct Panel<'a> {
    pub axes: Axes<'a>,
    pub lines: Vec<(usize, Series)>,
    pub points: Vec<(usize, Series)>,
}

/// [`panels`] drawn at `path`.
fn draw_panels(path: &Path, panels: &[Panel], columns: usize) -> Result<()> {
    register_font();
    let err = |e: &dyn std::fmt::Display| anyhow!("plot {}: {e}", path.display());
    let rows = panels.len().div_ceil(columns.max(1));
    let root = BitMapBackend::new(path, (800 * columns as u32, 560 * rows as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    for (area, panel) in root.split_evenly((rows, columns)).iter().zip(panels) {
        let all = || panel.lines.iter().chain(&panel.points).flat_map(|(_, s)| s.points.iter().copied());
        let (x0, x1) = range(all().map(|p| p.0).chain(panel.axes.marks.iter().map(|m| m.0)));
        let (y0, y1) = range(all().map(|p| p.1));
        let mut chart = chart(area, &panel.axes, (x0, x1), (y0, y1)).map_err(|e| err(&e))?;
        for (c, s) in &panel.lines {
            let colour = COLOURS[c % COLOURS.len()];
            chart
                .draw_series(LineSeries::new(s.points.iter().copied(), colour.stroke_width(2)))
                .map_err(|e| err(&e))?
                .label(s.label.clone())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour.stroke_width(2)));
        }
        for (c, s) in &panel.points {
            let colour = COLOURS[c % COLOURS.len()];
            chart
                .draw_series(s.points.iter().map(|&p| Circle::new(p, 5, colour.filled())))
                .map_err(|e| err(&e))?
                .label(s.label.clone())
                .legend(move |(x, y)| Circle::new((x + 10, y), 5, colour.filled()));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// One colour map of a 2-D field: a title and (X, Y, value) at each coarse point.
pub struct FieldMap {
    pub title: String,
    pub points: Vec<(f64, f64, f64)>,
    /// Coloured on a scale of its own (0 to its own largest value, named in its title) rather
    /// than the maps' common one: for a difference, which would be dark on the fields' scale.
    pub own_scale: bool,
}

/// A perceptually ordered colour scale (dark blue → green → yellow) at t ∈ [0, 1].
fn colour_scale(t: f64) -> RGBColor {
    const STOPS: [(f64, [f64; 3]); 5] = [
        (0.0, [68.0, 1.0, 84.0]),
        (0.25, [59.0, 82.0, 139.0]),
        (0.5, [33.0, 145.0, 140.0]),
        (0.75, [94.0, 201.0, 98.0]),
        (1.0, [253.0, 231.0, 37.0]),
    ];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let k = STOPS.iter().position(|s| s.0 >= t).unwrap_or(STOPS.len() - 1).max(1);
    let ((t0, c0), (t1, c1)) = (STOPS[k - 1], STOPS[k]);
    let w = (t - t0) / (t1 - t0);
    let c: [u8; 3] = std::array::from_fn(|i| (c0[i] + w * (c1[i] - c0[i])).round() as u8);
    RGBColor(c[0], c[1], c[2])
}

/// [`field_maps`] drawn at `path`.
fn draw_field_maps(path: &Path, title: &str, maps: &[FieldMap], cell: f64, frames: &[[f64; 4]]) -> Result<()> {
    register_font();
    let err = |e: &dyn std::fmt::Display| anyhow!("plot {}: {e}", path.display());
    let (panel, bar) = (540u32, 56u32);
    let root = BitMapBackend::new(path, (panel * maps.len() as u32, 40 + panel + bar)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let (head, body) = root.split_vertically(40);
    head.draw(&Text::new(title.to_string(), (10, 10), ("sans-serif", 20))).map_err(|e| err(&e))?;
    let largest = |m: &FieldMap| m.points.iter().map(|p| p.2).filter(|v| v.is_finite()).fold(0.0f64, f64::max).max(1e-300);
    let top = maps.iter().filter(|m| !m.own_scale).map(largest).fold(1e-300, f64::max);
    // One span for both axes, so that the square panels keep the domain's proportions.
    let (x0, x1) = range(maps.iter().flat_map(|m| m.points.iter().map(|p| p.0)));
    let (y0, y1) = range(maps.iter().flat_map(|m| m.points.iter().map(|p| p.1)));
    let span = 0.5 * (x1 - x0).max(y1 - y0);
    let (xm, ym) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let ((x0, x1), (y0, y1)) = ((xm - span, xm + span), (ym - span, ym + span));
    for (column, map) in body.split_evenly((1, maps.len())).iter().zip(maps) {
        let (area, legend) = column.split_vertically(panel);
        let scale = if map.own_scale { largest(map) } else { top };
        let caption = if map.own_scale { format!("{} (own scale)", map.title) } else { map.title.clone() };
        let mut chart = ChartBuilder::on(&area)
            .caption(caption, ("sans-serif", 17))
            .margin(8)
            .x_label_area_size(42)
            .y_label_area_size(62)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("X (Å)")
            .y_desc("Y (Å)")
            .label_style(("sans-serif", 13))
            .x_label_formatter(&|v| tick(*v, x1 - x0))
            .y_label_formatter(&|v| tick(*v, y1 - y0))
            .draw()
            .map_err(|e| err(&e))?;
        let half = 0.5 * cell;
        chart
            .draw_series(map.points.iter().map(|&(x, y, v)| {
                plotters::element::Rectangle::new([(x - half, y - half), (x + half, y + half)], colour_scale(v / scale).filled())
            }))
            .map_err(|e| err(&e))?;
        for f in frames {
            let corners = [(f[0], f[1]), (f[2], f[1]), (f[2], f[3]), (f[0], f[3]), (f[0], f[1])];
            chart.draw_series([PathElement::new(corners, WHITE.stroke_width(1))]).map_err(|e| err(&e))?;
        }
        // This panel's colour scale, 0 to `scale`.
        let (left, width) = (70, panel as i32 - 140);
        for i in 0..width {
            let c = colour_scale(i as f64 / width as f64);
            legend.draw(&plotters::element::Rectangle::new([(left + i, 6), (left + i + 1, 24)], c.filled())).map_err(|e| err(&e))?;
        }
        legend.draw(&Text::new("0".to_string(), (left - 4, 28), ("sans-serif", 14))).map_err(|e| err(&e))?;
        legend.draw(&Text::new(format!("{scale:.3e} Å"), (left + width - 40, 28), ("sans-serif", 14))).map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// Draws `series` into a 1200×600 PNG at `path`: each curve in its colour, dash pattern and
/// marker, the legend in a panel of its own right of the chart (never over the data); a series
/// with no finite point is left out of both.
/// Written beside `path` and renamed into place ([`crate::files::written_into_place`]).
pub fn line_plot(path: &Path, axes: &Axes, series: &[Series]) -> Result<()> {
    crate::files::written_into_place(path, |tmp| draw_line_plot(tmp, axes, series))
}

/// Draws labelled points into a PNG at `path`: each point numbered by its label's text up to
/// the first colon, the labels listed in full below the chart; `axes.marks` are vertical lines.
/// Written beside `path` and renamed into place ([`crate::files::written_into_place`]).
pub fn scatter_plot(path: &Path, axes: &Axes, points: &[(String, (f64, f64))]) -> Result<()> {
    crate::files::written_into_place(path, |tmp| draw_scatter_plot(tmp, axes, points))
}

/// Draws `panels` on a grid of `columns` (each 800×560) into a PNG at `path`; `axes.marks` are
/// vertical lines.
/// Written beside `path` and renamed into place ([`crate::files::written_into_place`]).
pub fn panels(path: &Path, panels: &[Panel], columns: usize) -> Result<()> {
    crate::files::written_into_place(path, |tmp| draw_panels(tmp, panels, columns))
}

/// Draws `maps` side by side into a PNG at `path`, each point a square of side `cell` (Å),
/// coloured on one scale from 0 to the largest value of the maps (so they compare at a glance;
/// a map with `own_scale` on its own), each panel with its colour bar below it, and `frames`
/// (rectangles x0, y0, x1, y1: the region boundaries) drawn over each.
/// Written beside `path` and renamed into place ([`crate::files::written_into_place`]).
pub fn field_maps(path: &Path, title: &str, maps: &[FieldMap], cell: f64, frames: &[[f64; 4]]) -> Result<()> {
    crate::files::written_into_place(path, |tmp| draw_field_maps(tmp, title, maps, cell, frames))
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
        // A zero tick computed as the sum of ticks.
        assert_eq!(tick(-2.220446049250313e-16, 6e-3), "0");
        assert_eq!(tick(1e-12, 1e-9), "1.00e-12");
    }
}
