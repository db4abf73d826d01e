//! The dispersion report: `dispersion.csv` (ω of the lattice, PD and mesh along each direction,
//! branch and grid), `dispersion.png` (one panel per direction and grid), and the text tables
//! of the long-wave moduli against the elastic constants and of M's frequency errors.

use std::path::Path;

use anyhow::{Context, Result};

use super::{long_wave_moduli, Direction, ForceConstants, Measured, BRANCHES};
use crate::files::write_atomic;
use crate::output::plot::{panels, Axes, Panel, Series, BLACK_INDEX};

/// Wave numbers per direction, evenly from the zone centre to the grid's zone edge.
pub const SAMPLES: usize = 48;
/// The long wave of the moduli: k = 1e-3 / (the cube edge), where the lattice's and M's
/// dispersion corrections, O((kh)²) with kh ≤ 3e-3, are below 1e-6.
pub const LONG_WAVE_KA: f64 = 1e-3;
/// The wave numbers kh of the error table.
pub const KH: [f64; 2] = [0.5, 1.0];
/// GPa per eV/Å³.
const GPA: f64 = 160.217_66;

/// ω_M/ω_lattice − 1 of each branch of `model` (grid spacing `h`) at `kh` along `direction`.
pub fn relative_error(model: &ForceConstants, lattice: &ForceConstants, direction: Direction, kh: f64, h: f64) -> [f64; 3] {
    let k = direction.unit().map(|c| c * kh / h);
    let (m, l) = (model.branches(k), lattice.branches(k));
    std::array::from_fn(|b| m[b] / l[b] - 1.0)
}

/// M's models of `measured` by name: (model, cells, grid spacing, force constants).
fn models(m: &Measured) -> Vec<(&'static str, usize, f64, &ForceConstants)> {
    m.grids.iter().flat_map(|g| [("PD", g.cells, g.spacing, &g.pd), ("mesh", g.cells, g.spacing, &g.mesh)]).collect()
}

/// The CSV of every sampled wave number: the lattice's ω beside M's.
pub fn csv(m: &Measured) -> String {
    let mut out = String::from("model,cells,direction,branch,kh,k (1/Å),omega (rad/ps),omega lattice (rad/ps),relative error\n");
    for g in &m.grids {
        for d in Direction::ALL {
            for i in 1..=SAMPLES {
                let kh = d.zone_edge() * i as f64 / SAMPLES as f64;
                let k = d.unit().map(|c| c * kh / g.spacing);
                let lattice = m.lattice.branches(k);
                for (name, fc) in [("lattice", &m.lattice), ("PD", &g.pd), ("mesh", &g.mesh)] {
                    let w = fc.branches(k);
                    for b in 0..3 {
                        out.push_str(&format!(
                            "{name},{},{},{},{kh:.6},{:.6e},{:.6e},{:.6e},{:.6e}\n",
                            g.cells,
                            d.name(),
                            BRANCHES[b],
                            kh / g.spacing,
                            w[b],
                            lattice[b],
                            w[b] / lattice[b] - 1.0
                        ));
                    }
                }
            }
        }
    }
    out
}

/// The long-wave table: per direction and branch, ρc² (GPa) from LAMMPS's elastic constants,
/// the lattice's, the pair potential's (if any) and each of M's.
pub fn long_wave_table(m: &Measured) -> String {
    let k = LONG_WAVE_KA / m.cube;
    let models = models(m);
    let mut out = format!("long waves: ρc² (GPa) at k a = {LONG_WAVE_KA:e}; relative to the elastic constants' in parentheses\n");
    out += &format!("  {:<6} {:<3} {:>9} {:>20}", "dir", "br", "C_ij", "lattice (LAMMPS)");
    if m.analytic.is_some() {
        out += &format!(" {:>20}", "lattice (pair)");
    }
    for (name, n, _, _) in &models {
        out += &format!(" {:>20}", format!("{name} h = {n}a"));
    }
    out += "\n";
    let cell = |v: f64, e: f64| format!("{:>8.3} ({:+.1e})", v * GPA, v / e - 1.0);
    for d in Direction::ALL {
        let elastic = d.long_wave(m.constants, m.stress);
        let lattice = long_wave_moduli(&m.lattice, d, k);
        let analytic = m.analytic.as_ref().map(|a| long_wave_moduli(a, d, k));
        let ours: Vec<[f64; 3]> = models.iter().map(|(_, _, _, fc)| long_wave_moduli(fc, d, k)).collect();
        for b in 0..3 {
            out += &format!("  {:<6} {:<3} {:>9.3} {:>20}", d.name(), BRANCHES[b], elastic[b] * GPA, cell(lattice[b], elastic[b]));
            if let Some(a) = analytic {
                out += &format!(" {:>20}", cell(a[b], elastic[b]));
            }
            for o in &ours {
                out += &format!(" {:>20}", cell(o[b], elastic[b]));
            }
            out += "\n";
        }
    }
    out
}

/// The error table: ω_M/ω_lattice − 1 at each kh of [`KH`], per direction, branch and model.
pub fn error_table(m: &Measured) -> String {
    let models = models(m);
    let mut out = String::from("M's relative frequency error ω_M/ω_lattice − 1 at kh = 0.5 | 1.0\n");
    out += &format!("  {:<6} {:<3}", "dir", "br");
    for (name, n, _, _) in &models {
        out += &format!(" {:>21}", format!("{name} h = {n}a"));
    }
    out += "\n";
    for d in Direction::ALL {
        let errors: Vec<Vec<[f64; 3]>> =
            models.iter().map(|(_, _, h, fc)| KH.iter().map(|&kh| relative_error(fc, &m.lattice, d, kh, *h)).collect()).collect();
        for b in 0..3 {
            out += &format!("  {:<6} {:<3}", d.name(), BRANCHES[b]);
            for e in &errors {
                out += &format!(" {:>+10.4} {:>+10.4}", e[0][b], e[1][b]);
            }
            out += "\n";
        }
    }
    out
}

/// Writes `dispersion.csv` and `dispersion.png` into `out` (created if missing; each file
/// replaced whole).
pub fn write(out: &Path, m: &Measured) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    write_atomic(&out.join("dispersion.csv"), &csv(m))?;
    let titles: Vec<String> = m
        .grids
        .iter()
        .flat_map(|g| Direction::ALL.map(|d| format!("{}: {}, h = {} a ({:.3} Å)", m.scene, d.name(), g.cells, g.spacing)))
        .collect();
    let mut figure = Vec::new();
    for (g, row) in m.grids.iter().zip(titles.chunks(3)) {
        for (d, title) in Direction::ALL.into_iter().zip(row) {
            let curve = |fc: &ForceConstants, b: usize| {
                (1..=SAMPLES)
                    .map(|i| {
                        let kh = d.zone_edge() * i as f64 / SAMPLES as f64;
                        (kh, fc.branches(d.unit().map(|c| c * kh / g.spacing))[b])
                    })
                    .collect::<Vec<_>>()
            };
            let lines = [(BLACK_INDEX, "lattice", &m.lattice), (0, "PD", &g.pd), (1, "mesh", &g.mesh)]
                .into_iter()
                .flat_map(|(colour, name, fc)| (0..3).map(move |b| (colour, Series::new(format!("{name} {}", BRANCHES[b]), curve(fc, b)))))
                .collect();
            figure.push(Panel { axes: Axes { title, x: "|k| h", y: "ω (rad/ps)", marks: &[] }, lines, points: Vec::new() });
        }
    }
    panels(&out.join("dispersion.png"), &figure, 3)
}
