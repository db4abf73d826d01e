//! Checks the analytic potential of a scene against its LAMMPS `pair_style` lines: the energy
//! per site of a periodic cell of the scene's lattice under several homogeneous deformations,
//! from LAMMPS (a [`super::lammps_cell::LammpsCell`]) and from [`cauchy_born_site_energy`]. A
//! different cutoff, parameter or form shows up as a mismatch.

use super::cauchy_born_site_energy;
use super::Crystal;
use crate::lattice::Lattice;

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

/// Compares the crystal's analytic potential with LAMMPS; `Ok(None)` when it has none.
pub fn check_against_lammps(crystal: &Crystal) -> Result<Option<Vec<CheckRow>>, CheckError> {
    let Some(spec) = crystal.analytic else { return Ok(None) };
    let pot = spec.build();
    let lattice = Lattice::new(crystal.kind, crystal.a0);
    let cutoff = pot.cutoff();
    let mut cell = super::lammps_cell::LammpsCell::new(crystal, cutoff * 1.1)?;
    let candidates = lattice.bonds(cutoff * 1.3);
    let mut rows = Vec::new();
    let mut scale = 0.0f64;
    for f in deformations(lattice.dim()) {
        let lammps = cell.site_energy(&f)?;
        let analytic = cauchy_born_site_energy(pot.as_ref(), &candidates, &f);
        scale = scale.max(analytic.abs()).max(1e-300);
        // Written so that a NaN on either side is a mismatch, never an agreement.
        let agrees = lammps.is_finite() && analytic.is_finite() && (lammps - analytic).abs() <= TOLERANCE * scale.max(lammps.abs());
        if !agrees {
            return Err(CheckError::Mismatch { f, lammps, analytic });
        }
        rows.push(CheckRow { f, lammps, analytic });
    }
    Ok(Some(rows))
}
