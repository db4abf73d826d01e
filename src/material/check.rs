//! Checks the analytic potential of a scene against its LAMMPS `pair_style` lines: the energy
//! per site of periodic cells of the scene's lattice under several homogeneous deformations,
//! from LAMMPS and from [`cauchy_born_site_energy`]. A different cutoff, parameter or form
//! shows up as a mismatch.

use super::{cauchy_born_site_energy, mat_vec, AnalyticPotential};
use crate::lammps::{Lammps, Tag};
use crate::lattice::Lattice;
use crate::scene::Scene;

/// Largest accepted |E_LAMMPS − E_analytic| per site, relative to |E| at the reference: both
/// sum the same ~10–100 bond energies in double precision, so agreement is ~1e-14; 1e-9
/// leaves room for LAMMPS's r² evaluation and still catches a 1e-6 change of any parameter.
pub const TOLERANCE: f64 = 1e-9;

/// Deformations tried: the reference, stretches, compression, and (2-D, 3-D) shear.
fn deformations(dim: usize) -> Vec<[[f64; 3]; 3]> {
    let id = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let mut fs = vec![id];
    for e in [0.02, -0.015, 0.05] {
        let mut f = id;
        f[0][0] += e;
        fs.push(f);
    }
    if dim >= 2 {
        let mut f = id;
        f[0][1] = 0.03;
        f[1][1] = 0.99;
        fs.push(f);
    }
    fs
}

/// Energy per site from LAMMPS of a periodic `reps`-fold cell of `lattice` deformed by `f`.
fn lammps_site_energy(scene: &Scene, lattice: &Lattice, f: &[[f64; 3]; 3], reps: i64) -> crate::lammps::Result<f64> {
    let dim = lattice.dim();
    // Deformed cell vectors, then rotated into LAMMPS's frame (A ∥ x, B in the xy plane) by a
    // QR decomposition; the energy is invariant under that rotation.
    let mut cell = [[0.0; 3]; 3];
    let pad = 2.0 * lattice.a0 + 4.0 * scene.material.analytic.map_or(10.0, cutoff_of);
    for d in 0..3 {
        cell[d] = if d < dim { mat_vec(f, lattice.basis[d].map(|v| v * reps as f64)) } else { [0.0; 3] };
        if d >= dim {
            cell[d][d] = pad;
        }
    }
    let (a, b, c) = (cell[0], cell[1], cell[2]);
    let dot = |u: [f64; 3], v: [f64; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
    let ax = dot(a, a).sqrt();
    let ahat = a.map(|v| v / ax);
    let bx = dot(b, ahat);
    let by = (dot(b, b) - bx * bx).sqrt();
    let cx = dot(c, ahat);
    let cross = |u: [f64; 3], v: [f64; 3]| [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
    let n = cross(a, b);
    let nn = dot(n, n).sqrt();
    let cz = dot(c, n) / nn;
    let cy = (dot(c, b) - bx * cx) / by;
    let (lx, ly, lz) = (ax, by, cz);
    let mut lmp = Lammps::open_quiet()?;
    let mut header = crate::md::header(dim);
    header[2] = "boundary p p p".into();
    lmp.commands(header.iter().map(String::as_str))?;
    let tilt = if dim >= 2 { format!(" {bx} {cx} {cy}") } else { String::new() };
    let style = if dim >= 2 { "prism" } else { "block" };
    let zlo = if dim == 2 { -0.5 * lz } else { 0.0 };
    lmp.command(&format!("region cell {style} 0 {lx} 0 {ly} {zlo} {}{tilt} units box", zlo + lz))?;
    lmp.command("create_box 1 cell")?;
    lmp.commands(crate::md::potential(scene).iter().map(String::as_str))?;
    // Site positions: fractional coordinates of the reps-fold cell times the rotated vectors.
    let (ra, rb, rc) = ([ax, 0.0, 0.0], [bx, by, 0.0], [cx, cy, cz]);
    let range = |d: usize| if d < dim { 0..reps } else { 0..1 };
    let mut x = Vec::new();
    for i in range(0) {
        for j in range(1) {
            for k in range(2) {
                let s = [i, j, k].map(|v| v as f64 / reps as f64);
                let s = [s[0], if dim >= 2 { s[1] } else { 0.0 }, if dim >= 3 { s[2] } else { 0.0 }];
                x.push([0, 1, 2].map(|q| s[0] * ra[q] + s[1] * rb[q] + s[2] * rc[q]));
            }
        }
    }
    let ids: Vec<Tag> = (1..=x.len() as Tag).collect();
    lmp.create_atoms(&ids, &vec![1; x.len()], &x, None)?;
    lmp.command("run 0 post no")?;
    Ok(lmp.thermo("pe")? / x.len() as f64)
}

fn cutoff_of(p: AnalyticPotential) -> f64 {
    match p {
        AnalyticPotential::Morse { cutoff, .. } | AnalyticPotential::LennardJones { cutoff, .. } => cutoff,
    }
}

/// One deformation of the check.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CheckRow {
    pub f: [[f64; 3]; 3],
    pub lammps: f64,
    pub analytic: f64,
}

/// Why the analytic potential of a scene cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum CheckError {
    #[error(transparent)]
    Lammps(#[from] crate::lammps::LammpsError),
    #[error("scene: `material.analytic` disagrees with the LAMMPS pair_style/pair_coeff: energy per site {analytic:.12e} eV (analytic) vs {lammps:.12e} eV (LAMMPS) under F = {f:?}; check the parameters and that both use the same cutoff")]
    Mismatch { f: [[f64; 3]; 3], lammps: f64, analytic: f64 },
}

/// Compares the scene's analytic potential with LAMMPS; `Ok(None)` when the scene has none.
pub fn check_against_lammps(scene: &Scene) -> Result<Option<Vec<CheckRow>>, CheckError> {
    let Some(spec) = scene.material.analytic else { return Ok(None) };
    let pot = spec.build();
    let lattice = Lattice::new(scene.lattice.kind, scene.lattice.a0);
    let cutoff = pot.cutoff();
    // Enough repeats that the periodic cell is more than twice the cutoff across.
    let reps = ((2.0 * cutoff * 1.2) / lattice.a0).ceil() as i64 + 2;
    let candidates = lattice.bonds(cutoff * 1.3);
    let mut rows = Vec::new();
    let mut scale = 0.0f64;
    for f in deformations(lattice.dim()) {
        let lammps = lammps_site_energy(scene, &lattice, &f, reps)?;
        let analytic = cauchy_born_site_energy(pot.as_ref(), &candidates, &f);
        scale = scale.max(analytic.abs()).max(1e-300);
        if (lammps - analytic).abs() > TOLERANCE * scale.max(lammps.abs()) {
            return Err(CheckError::Mismatch { f, lammps, analytic });
        }
        rows.push(CheckRow { f, lammps, analytic });
    }
    Ok(Some(rows))
}
