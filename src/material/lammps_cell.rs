//! The Cauchy–Born response of any LAMMPS potential: one periodic cell of the scene's
//! lattice in its own LAMMPS instance, with the scene's own `pair_style`/`pair_coeff` lines.
//! For a deformation F it gives W(F) − W(I) per reference volume (length in 1-D, area in 2-D)
//! from LAMMPS's energy, and the first Piola–Kirchhoff stress P = J σ F⁻ᵀ from LAMMPS's pressure
//! tensor (σ = −p). A lattice with a motif (diamond) has its atoms relaxed inside every deformed
//! cell when asked (`material.relax_basis`, the default there): they start from the affine
//! positions and LAMMPS `minimize`s at fixed box, so W is the relaxed-ion energy and, the
//! forces being zero, the virial stress is its derivative ∂W/∂F. An ordered alloy
//! (`lattice.ordering`) gives each site its atom type, in a cell of whole periods of the pattern.
//!
//! LAMMPS keeps a triclinic box as rows a = (lx, 0, 0), b = (xy, ly, 0), c = (xz, yz, lz). The
//! deformed cell vectors V = F A are brought to that form by a rotation R (from the Cholesky
//! factor of V Vᵀ); W is invariant, and the stress is rotated back: σ = Rᵀ σ_LAMMPS R.

use super::Crystal;
use crate::lammps::{Lammps, Result, Tag};
use crate::lattice::Lattice;
use crate::tensor::{inverse, mat_mul, M3, ZERO};

use crate::units::NKTV2P;

/// A periodic cell of a scene's lattice in LAMMPS.
pub struct LammpsCell {
    lmp: Lammps,
    dim: usize,
    /// Cell vectors (rows) of the undeformed periodic cell, padded on unused axes.
    cell0: M3,
    natoms: usize,
    /// Fractional coordinates of the atoms in the cell, and whether they relax at every F.
    frac: Vec<[f64; 3]>,
    relax: bool,
    /// Reference measure of the cell (length, area or volume) and its energy at F = I (eV).
    measure0: f64,
    pe0: f64,
}

fn transpose(m: &M3) -> M3 {
    std::array::from_fn(|i| std::array::from_fn(|j| m[j][i]))
}

/// Rows of V = (F A)ᵀ: the deformed cell vectors.
fn deformed_rows(f: &M3, cell: &M3) -> M3 {
    transpose(&mat_mul(f, &transpose(cell)))
}

/// Lower-triangular L (rows: LAMMPS's a, b, c) with L Lᵀ = V Vᵀ.
fn lammps_form(v: &M3) -> M3 {
    let g = mat_mul(v, &transpose(v));
    let mut l = ZERO;
    for i in 0..3 {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            l[i][j] = if i == j { (g[i][i] - s).sqrt() } else { (g[i][j] - s) / l[j][j] };
        }
    }
    l
}

/// Positions of atoms at fractional coordinates `frac` of LAMMPS's cell rows `l`, shifted by
/// `z0` along z (the 2-D box's centring).
fn affine(frac: &[[f64; 3]], l: &M3, z0: f64) -> Vec<[f64; 3]> {
    frac.iter().map(|s| std::array::from_fn(|q| s[0] * l[0][q] + s[1] * l[1][q] + s[2] * l[2][q] + if q == 2 { z0 } else { 0.0 })).collect()
}

impl LammpsCell {
    /// The reach a cell of `crystal` must cover: the cutoff of `pair_style` when it names one
    /// (`morse 4.317`), else 8 Å (EAM, SW, Tersoff read theirs from a file); at least 4 Å.
    pub fn reach(crystal: &Crystal) -> f64 {
        crystal.pair_style.split_whitespace().nth(1).and_then(|w| w.parse::<f64>().ok()).unwrap_or(8.0).max(4.0)
    }

    /// The cell of `crystal`'s lattice, repeated until it is more than twice `cutoff` across.
    pub fn new(crystal: &Crystal, cutoff: f64) -> Result<Self> {
        let lattice = Lattice::new(crystal.kind, crystal.a0);
        let dim = lattice.dim();
        // A relaxed motif minimises at every F, so its cell is kept small: 2 primitive cells a
        // side (LAMMPS's periodic images stand in for the rest; the relaxed state of a uniform
        // deformation repeats with the primitive cell). Unrelaxed cells cost one `run 0`.
        // An ordered alloy's cell holds whole periods of its pattern (L1₂: 2 primitive cells).
        let relax = crystal.relax_basis;
        let period = crystal.ordering.map_or(1, |o| o.period());
        let reps = if relax { 2 } else { ((2.0 * cutoff * 1.1) / lattice.a0).ceil() as i64 + 1 };
        let reps = (reps + period - 1) / period * period;
        let pad = 2.0 * cutoff + 4.0;
        let mut cell0 = ZERO;
        for d in 0..3 {
            if d < dim {
                cell0[d] = lattice.basis[d].map(|v| v * reps as f64);
            } else {
                cell0[d][d] = pad;
            }
        }
        let l = lammps_form(&cell0);
        let mut lmp = Lammps::open_quiet()?;
        let mut header = crate::lammps_input::header(dim);
        header[2] = "boundary p p p".into();
        lmp.commands(header.iter().map(String::as_str))?;
        let zlo = if dim == 2 { -0.5 * l[2][2] } else { 0.0 };
        lmp.command(&format!(
            "region cell prism 0 {} 0 {} {zlo} {} {} {} {} units box",
            l[0][0],
            l[1][1],
            zlo + l[2][2],
            l[1][0],
            l[2][0],
            l[2][1]
        ))?;
        lmp.command(&format!("create_box {} cell", crystal.types))?;
        lmp.commands(crystal.potential.iter().map(String::as_str))?;
        let range = |d: usize| if d < dim { 0..reps } else { 0..1 };
        let (mut frac, mut types) = (Vec::new(), Vec::new());
        for i in range(0) {
            for j in range(1) {
                for k in range(2) {
                    for m in lattice.motif() {
                        frac.push(std::array::from_fn(|d| if d < dim { ([i, j, k][d] as f64 + m[d]) / reps as f64 } else { 0.0 }));
                        types.push(crystal.ordering.map_or(1, |o| o.site_type([i, j, k])));
                    }
                }
            }
        }
        let natoms = frac.len();
        let ids: Vec<Tag> = (1..=natoms as Tag).collect();
        let z0 = zlo.max(0.0);
        lmp.create_atoms(&ids, &types, &affine(&frac, &l, z0), None)?;
        lmp.command("thermo_style custom step pe vol pxx pyy pzz pxy pxz pyz")?;
        lmp.command("run 0 post no")?;
        let pe0 = lmp.thermo("pe")?;
        let measure0 = natoms as f64 * lattice.site_volume();
        Ok(LammpsCell { lmp, dim, cell0, natoms, frac, relax, measure0, pe0 })
    }

    /// Atoms in the periodic cell.
    pub fn atoms(&self) -> usize {
        self.natoms
    }

    /// LAMMPS's energy per site (eV) of the cell deformed by `f`.
    pub fn site_energy(&mut self, f: &M3) -> Result<f64> {
        let (w, _) = self.evaluate(f)?;
        Ok((w * self.measure0 + self.pe0) / self.natoms as f64)
    }

    /// W(F) − W(I) per reference measure (eV/Å^dim) and P(F) (eV/Å^dim) for the deformation
    /// `f` of the lattice axes (identity on unused axes).
    pub fn evaluate(&mut self, f: &M3) -> Result<(f64, M3)> {
        let v = deformed_rows(f, &self.cell0);
        let l = lammps_form(&v);
        // A 2-D LAMMPS box has no z, xz or yz to change (they stay the padding).
        let cmd = if self.dim == 2 {
            format!("change_box all x final 0 {} y final 0 {} xy final {} remap units box", l[0][0], l[1][1], l[1][0])
        } else {
            format!(
                "change_box all x final 0 {} y final 0 {} z final 0 {} xy final {} xz final {} yz final {} remap units box",
                l[0][0], l[1][1], l[2][2], l[1][0], l[2][0], l[2][1]
            )
        };
        self.lmp.command(&cmd)?;
        if self.relax {
            // From the affine positions every time, so that W(F) does not depend on the order
            // of the evaluations.
            let ids: Vec<Tag> = (1..=self.natoms as Tag).collect();
            self.lmp.scatter_subset("x", 3, &ids, &affine(&self.frac, &l, 0.0).concat())?;
            self.lmp.command("minimize 0.0 1.0e-12 2000 20000")?;
        }
        self.lmp.command("run 0 post no")?;
        let pe = self.lmp.thermo("pe")?;
        let mut p = [0.0; 6];
        for (k, name) in ["pxx", "pyy", "pzz", "pxy", "pxz", "pyz"].iter().enumerate() {
            p[k] = self.lmp.thermo(name)?;
        }
        let [pxx, pyy, pzz, pxy, pxz, pyz] = p;
        // σ in LAMMPS's frame (eV/Å³; in 2-D LAMMPS divides by the area: eV/Å²).
        let sl = [[pxx, pxy, pxz], [pxy, pyy, pyz], [pxz, pyz, pzz]].map(|r| r.map(|x| -x / NKTV2P));
        // V = L R ⇒ R = L⁻¹ V (rows), σ = Rᵀ σ_L R.
        let r = mat_mul(&inverse(&l, 3).expect("cell is not degenerate"), &v);
        let sigma = mat_mul(&transpose(&r), &mat_mul(&sl, &r));
        // The measure of the padding axes stays fixed, so J and the stress are those of the
        // lattice's own dimension: per reference measure, P = J σ F⁻ᵀ (d-dimensional block),
        // and in 1-D σ_xx × (cross-section) is the force.
        let d = self.dim;
        let pad: f64 = (d..3).map(|k| self.cell0[k][k]).product();
        // F is the identity on unused axes, so its 3 × 3 determinant is the d-dimensional J.
        let det = f[0][0] * (f[1][1] * f[2][2] - f[1][2] * f[2][1]) - f[0][1] * (f[1][0] * f[2][2] - f[1][2] * f[2][0])
            + f[0][2] * (f[1][0] * f[2][1] - f[1][1] * f[2][0]);
        let f_inv_t = transpose(&inverse(f, d).expect("F is invertible"));
        let mut p = mat_mul(&sigma, &f_inv_t);
        let scale = det * if d == 1 { pad } else { 1.0 };
        for row in p.iter_mut() {
            for x in row.iter_mut() {
                *x *= scale;
            }
        }
        for i in 0..3 {
            for k in 0..3 {
                if i >= d || k >= d {
                    p[i][k] = 0.0;
                }
            }
        }
        Ok(((pe - self.pe0) / self.measure0, p))
    }
}
