//! LAMMPS's text dump format (`dump custom`, the `.lammpstrj` OVITO opens) for what peribridge
//! itself moves: a coupled run's atoms of A ∪ T at x^n (LAMMPS holds T's at x^{n+1} inside a
//! step) and M's points, one file per frame (`dump_atoms.<step>.lammpstrj`,
//! `dump_macro.<step>.lammpstrj`: OVITO loads each wildcard as a sequence, and a resumed run
//! rewrites only the frames after its checkpoint). The reader is the tests' check of the format.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{bail, Context, Result};

/// One frame: the time step, the box (lo, hi per axis; "ss" or "pp" per axis), the column
/// names after `ITEM: ATOMS`, and the rows (ids and types written as integers).
pub struct Frame {
    pub timestep: u64,
    pub bounds: [[f64; 2]; 3],
    pub boundary: [&'static str; 3],
    pub columns: Vec<&'static str>,
    /// Leading integer columns (id, type, …) and the rest.
    pub integers: usize,
    pub rows: Vec<Vec<f64>>,
}

impl Frame {
    pub fn text(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "ITEM: TIMESTEP\n{}\nITEM: NUMBER OF ATOMS\n{}", self.timestep, self.rows.len());
        let _ = writeln!(s, "ITEM: BOX BOUNDS {}", self.boundary.join(" "));
        for [lo, hi] in self.bounds {
            let _ = writeln!(s, "{lo:.10e} {hi:.10e}");
        }
        let _ = writeln!(s, "ITEM: ATOMS {}", self.columns.join(" "));
        for row in &self.rows {
            let cells: Vec<String> = row
                .iter()
                .enumerate()
                .map(|(k, v)| if k < self.integers { format!("{}", *v as i64) } else { format!("{v:.10e}") })
                .collect();
            let _ = writeln!(s, "{}", cells.join(" "));
        }
        s
    }
}

/// The box of `points` (per axis, 1 Å beyond them; a unit slab on unused axes).
pub fn bounds(points: &[[f64; 3]], dim: usize) -> [[f64; 2]; 3] {
    let (lo, hi) = crate::tensor::bounding_box(points);
    std::array::from_fn(|d| if d < dim { [lo[d] - 1.0, hi[d] + 1.0] } else { [-0.5, 0.5] })
}

/// Reads one frame back: (time step, columns, rows). Refuses a file that is not one whole frame
/// of the format.
pub fn read(path: &Path) -> Result<(u64, Vec<String>, Vec<Vec<f64>>)> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let mut value = |what: &str| lines.next().with_context(|| format!("{}: no {what}", path.display())).map(str::trim);
    (value("header")? == "ITEM: TIMESTEP").then_some(()).context("not a LAMMPS dump: no ITEM: TIMESTEP")?;
    let timestep: u64 = value("time step")?.parse()?;
    (value("atom count header")? == "ITEM: NUMBER OF ATOMS").then_some(()).context("no ITEM: NUMBER OF ATOMS")?;
    let n: usize = value("atom count")?.parse()?;
    value("box header")?.starts_with("ITEM: BOX BOUNDS").then_some(()).context("no ITEM: BOX BOUNDS")?;
    for _ in 0..3 {
        let b: Vec<f64> = value("box line")?.split_whitespace().map(str::parse).collect::<Result<_, _>>()?;
        (b.len() == 2 && b[0] <= b[1]).then_some(()).context("a box line is not lo ≤ hi")?;
    }
    let header = value("ATOMS header")?.strip_prefix("ITEM: ATOMS ").context("no ITEM: ATOMS")?.to_string();
    let columns: Vec<String> = header.split_whitespace().map(String::from).collect();
    let rows: Vec<Vec<f64>> =
        lines.map(|l| l.split_whitespace().map(str::parse).collect::<Result<Vec<f64>, _>>()).collect::<Result<_, _>>()?;
    if rows.len() != n || rows.iter().any(|r| r.len() != columns.len()) {
        bail!("{}: {} rows against {n} atoms, or not {} columns each", path.display(), rows.len(), columns.len());
    }
    Ok((timestep, columns, rows))
}
