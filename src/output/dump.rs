//! LAMMPS's text dump format (`dump custom`, the `.lammpstrj` OVITO opens) for what peribridge
//! itself moves: a coupled run's atoms of A ∪ T at x^n (LAMMPS holds T's at x^{n+1} inside a
//! step) and M's points, one file per frame (`dump_atoms.<step>.lammpstrj`,
//! `dump_macro.<step>.lammpstrj`: OVITO loads each wildcard as a sequence, and a resumed run
//! rewrites only the frames after its checkpoint). The reader is the tests' check of the format.
//! A scene with `material.elements` gets LAMMPS's `element` column after `type` (a coupled run
//! is of one species, so every atom has the one element).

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
    /// Every row's element, written as the column after `type`.
    pub element: Option<String>,
}

/// Where the `element` column goes: after `id` and `type`.
const ELEMENT_COLUMN: usize = 2;

/// One frame read back: the element column, if any, apart from the numbers.
pub struct Dump {
    pub timestep: u64,
    /// The numeric columns' names (the element column left out).
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
    pub elements: Option<Vec<String>>,
}

impl Frame {
    pub fn text(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "ITEM: TIMESTEP\n{}\nITEM: NUMBER OF ATOMS\n{}", self.timestep, self.rows.len());
        let _ = writeln!(s, "ITEM: BOX BOUNDS {}", self.boundary.join(" "));
        for [lo, hi] in self.bounds {
            let _ = writeln!(s, "{lo:.10e} {hi:.10e}");
        }
        let mut columns = self.columns.clone();
        if self.element.is_some() {
            columns.insert(ELEMENT_COLUMN, "element");
        }
        let _ = writeln!(s, "ITEM: ATOMS {}", columns.join(" "));
        for row in &self.rows {
            let mut cells: Vec<String> = row
                .iter()
                .enumerate()
                .map(|(k, v)| if k < self.integers { format!("{}", *v as i64) } else { format!("{v:.10e}") })
                .collect();
            if let Some(e) = &self.element {
                cells.insert(ELEMENT_COLUMN, e.clone());
            }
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

/// Reads one frame back. Refuses a file that is not one whole frame of the format.
pub fn read(path: &Path) -> Result<Dump> {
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
    let mut columns: Vec<String> = header.split_whitespace().map(String::from).collect();
    let at = columns.iter().position(|c| c == "element");
    let (mut rows, mut elements) = (Vec::new(), Vec::new());
    for line in lines {
        let mut cells: Vec<&str> = line.split_whitespace().collect();
        if cells.len() != columns.len() {
            bail!("{}: a row of {} columns, not {}", path.display(), cells.len(), columns.len());
        }
        if let Some(k) = at {
            elements.push(cells.remove(k).to_string());
        }
        rows.push(cells.iter().map(|c| c.parse()).collect::<Result<Vec<f64>, _>>()?);
    }
    if rows.len() != n {
        bail!("{}: {} rows against {n} atoms", path.display(), rows.len());
    }
    if let Some(k) = at {
        columns.remove(k);
    }
    Ok(Dump { timestep, columns, rows, elements: at.map(|_| elements) })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_element_column_reads_back() {
        let frame = Frame {
            timestep: 7,
            bounds: [[0.0, 1.0]; 3],
            boundary: ["ss", "ss", "pp"],
            columns: vec!["id", "type", "region", "x", "y", "z"],
            integers: 3,
            rows: vec![vec![1.0, 1.0, 2.0, 0.5, 0.25, 0.0], vec![2.0, 2.0, 1.0, 0.125, 0.0, 0.0]],
            element: Some("Al".into()),
        };
        let text = frame.text();
        assert!(text.contains("ITEM: ATOMS id type element region x y z\n1 1 Al 2 "), "{text}");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.lammpstrj");
        std::fs::write(&path, text).unwrap();
        let d = read(&path).unwrap();
        assert_eq!((d.timestep, d.columns.join(" ")), (7, "id type region x y z".to_string()));
        assert_eq!(d.rows, frame.rows);
        assert_eq!(d.elements, Some(vec!["Al".to_string(), "Al".to_string()]));
    }
}
