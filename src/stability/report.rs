//! The map's outputs: `stability.csv` (one row per measured or theoretical point, the theory
//! beside each measurement) and `stability.png` (measured against theoretical steps, and the
//! growth rates against strain with their theory curves).

use std::path::Path;

use anyhow::{Context, Result};

use super::Row;
use crate::files::write_atomic;
use crate::output::plot::{panels, Axes, Panel, Series, BLACK_INDEX};

/// The CSV's columns: units are in `unit` (per row: ps, 1/ps or strain) and in `strain`'s name.
pub const HEADER: &str = "method,quantity,strain (held; 1),unit,measured,theory,ratio (measured/theory),diagnosis";

/// Growth rates against strain: measured points and theory curves by method, and vertical
/// marks (the theory's critical strains).
#[derive(Debug, Clone)]
pub struct GrowthPanel {
    pub title: String,
    pub points: Vec<(String, Vec<(f64, f64)>)>,
    pub curves: Vec<(String, Vec<(f64, f64)>)>,
    pub marks: Vec<(f64, String)>,
}

impl GrowthPanel {
    pub fn new(title: &str, mark: Option<f64>) -> Self {
        GrowthPanel {
            title: title.into(),
            points: Vec::new(),
            curves: Vec::new(),
            marks: mark.map(|m| (m, "ε_c".to_string())).into_iter().collect(),
        }
    }

    /// A measured point of `method` (one series per method, in order of first appearance).
    pub fn add_point(&mut self, method: &str, strain: f64, rate: f64) {
        match self.points.iter_mut().find(|(m, _)| m == method) {
            Some((_, p)) => p.push((strain, rate)),
            None => self.points.push((method.into(), vec![(strain, rate)])),
        }
    }

    /// The theory curve of the next method (its colour is that of the method's points).
    pub fn add_curve(&mut self, label: &str, curve: Vec<(f64, f64)>) {
        self.curves.push((label.into(), curve));
    }
}

/// A CSV field: no commas (a diagnosis's vectors are written with semicolons) and no newlines.
fn field(text: &str) -> String {
    text.replace(',', ";").replace('\n', " ")
}

fn number(v: Option<f64>) -> String {
    v.map_or(String::new(), |v| format!("{v:.6e}"))
}

/// The CSV text of `rows`.
pub fn csv(rows: &[Row]) -> String {
    let mut out = format!("{HEADER}\n");
    for r in rows {
        let ratio = super::ratio(r.measured, r.theory);
        out.push_str(&format!(
            "{},{},{},{},{},{},{},{}\n",
            field(&r.method),
            field(r.quantity),
            r.strain,
            r.unit,
            number(r.measured),
            number(r.theory),
            ratio.map_or(String::new(), |v| format!("{v:.6}")),
            field(&r.diagnosis)
        ));
    }
    out
}

/// Writes `stability.csv` and `stability.png` into `out` (created if missing; each file
/// replaced whole).
pub fn write(out: &Path, scene: &str, rows: &[Row], growth: &[GrowthPanel]) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    write_atomic(&out.join("stability.csv"), &csv(rows))?;
    let steps: Vec<&Row> = rows.iter().filter(|r| r.unit == "ps" && r.measured.is_some()).collect();
    let top = steps.iter().filter_map(|r| r.theory).fold(0.0, f64::max);
    let step_title = format!("{scene}: largest stable step, measured against its theory");
    let mut figure = vec![Panel {
        axes: Axes {
            title: &step_title,
            x: "theory (ps): 2/ω_max; the multi-rate cells' amplification matrix",
            y: "measured (ps)",
            marks: &[],
        },
        lines: vec![(BLACK_INDEX, Series::new("measured = theory", vec![(0.0, 0.0), (1.05 * top, 1.05 * top)]))],
        points: steps
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let colour = if i < BLACK_INDEX { i } else { i + 1 };
                (colour, Series::new(r.method.clone(), vec![(r.theory.unwrap_or(f64::NAN), r.measured.unwrap_or(f64::NAN))]))
            })
            .collect(),
    }];
    let titles: Vec<String> = growth.iter().map(|g| format!("{scene}: {}", g.title)).collect();
    for (g, title) in growth.iter().zip(&titles) {
        figure.push(Panel {
            axes: Axes { title, x: "held uniaxial strain", y: "growth rate (1/ps)", marks: &g.marks },
            lines: g.curves.iter().enumerate().map(|(i, (l, c))| (i, Series::new(l.clone(), c.clone()))).collect(),
            points: g.points.iter().enumerate().map(|(i, (l, p))| (i, Series::new(format!("{l} (measured)"), p.clone()))).collect(),
        });
    }
    // Drawn beside the target and renamed into place, as the CSV.
    let png = out.join("stability.png");
    let tmp = out.join(format!(".stability-{}.png", std::process::id()));
    panels(&tmp, &figure, 2)
        .and_then(|()| std::fs::rename(&tmp, &png).with_context(|| format!("renaming to {}", png.display())))
        .inspect_err(|_| {
            let _ = std::fs::remove_file(&tmp);
        })
}
