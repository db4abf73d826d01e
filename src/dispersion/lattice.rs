//! The lattice's force constants: of an analytic pair potential from its bond stiffness, and of
//! any LAMMPS potential (EAM's many-body terms included) from LAMMPS's own forces when one atom
//! of a periodic block, built by LAMMPS's `lattice` and `create_atoms`, moves by ±ε.

use super::ForceConstants;
use crate::lammps::{Lammps, LammpsError, Result, Tag};
use crate::lattice::{Lattice, LatticeKind};
use crate::material::lammps_cell::LammpsCell;
use crate::material::{Crystal, PairPotential};
use crate::md::stability::bond_stiffness;
use crate::tensor::V3;

/// The Bravais lattice's Φ(R) = −K_R over its bonds within the potential's cutoff.
pub fn pair(lattice: &Lattice, pot: &dyn PairPotential, mass: f64) -> ForceConstants {
    let dim = lattice.dim();
    let terms = lattice.bonds(pot.cutoff()).into_iter().map(|r| (r, bond_stiffness(pot, r, dim).map(|row| row.map(|v| -v)))).collect();
    ForceConstants { terms, mass, volume: lattice.site_volume() }
}

/// The displacement of [`lammps`]'s one atom (Å): central differences of forces whose
/// second derivatives are a tabulated EAM's piecewise polynomials, so a step well inside one
/// knot interval (Cu_u3.eam's: 0.01 Å in r) and far above the forces' round-off
/// (1e-16 of ~1 eV/Å against a change of 1e-5 eV/Å).
pub const STEP: f64 = 1e-5;

/// Φ(R) of `crystal`'s cubic Bravais lattice (one species) from LAMMPS: a periodic block of
/// conventional cubes more than four reaches ([`LammpsCell::reach`]) across, so that every
/// R a many-body potential couples (two cutoffs: a neighbour's density) has one image in it;
/// the atom nearest the origin moved by ±[`STEP`] along each axis, `run 0`, and
/// Φ_ij(R) = −(f_i(R; +ε e_j) − f_i(R; −ε e_j))/2ε, R the minimum image; `mass` and `volume`
/// per site.
pub fn lammps(crystal: &Crystal, mass: f64, volume: f64) -> Result<ForceConstants> {
    let cubic = matches!(crystal.kind, LatticeKind::Sc | LatticeKind::Bcc | LatticeKind::Fcc);
    if !cubic || crystal.ordering.is_some() {
        return Err(LammpsError::Argument(format!(
            "the lattice's dispersion from LAMMPS takes one species on sc, bcc or fcc, not {}{}",
            crystal.kind,
            crystal.ordering.map_or(String::new(), |o| format!(" ordered {o}"))
        )));
    }
    let cube = crystal.kind.lammps_constant(crystal.a0);
    let cells = (4.0 * LammpsCell::reach(crystal) / cube).ceil() as usize + 1;
    let side = cells as f64 * cube;
    let mut lmp = Lammps::open_quiet()?;
    lmp.commands(crate::lammps_input::header_with(3, &[0, 1, 2]).iter().map(String::as_str))?;
    lmp.command(&format!("lattice {} {cube:?}", crystal.kind))?;
    lmp.command(&format!("region pb_block block 0 {cells} 0 {cells} 0 {cells}"))?;
    lmp.command(&format!("create_box {} pb_block", crystal.types))?;
    lmp.command("create_atoms 1 box")?;
    lmp.commands(crystal.potential.iter().map(String::as_str))?;
    let x: Vec<V3> = lmp.gather("x", 3)?.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
    let wrap = |d: f64| d - side * (d / side).round();
    let origin =
        (0..x.len()).min_by(|&a, &b| x[a].iter().map(|c| c * c).sum::<f64>().total_cmp(&x[b].iter().map(|c| c * c).sum())).expect("atoms");
    let id = [(origin + 1) as Tag];
    let mut forces = |j: usize, sign: f64| -> Result<Vec<f64>> {
        let mut moved = x[origin];
        moved[j] += sign * STEP;
        lmp.scatter_subset("x", 3, &id, &moved)?;
        lmp.command("run 0 post no")?;
        lmp.gather("f", 3)
    };
    let mut columns = Vec::new();
    for j in 0..3 {
        let (plus, minus) = (forces(j, 1.0)?, forces(j, -1.0)?);
        columns.push(plus.iter().zip(&minus).map(|(p, m)| -(p - m) / (2.0 * STEP)).collect::<Vec<f64>>());
    }
    let terms = (0..x.len())
        .filter(|&b| b != origin)
        .map(|b| {
            let r = std::array::from_fn(|d| wrap(x[b][d] - x[origin][d]));
            (r, std::array::from_fn(|i| std::array::from_fn(|j| columns[j][3 * b + i])))
        })
        .filter(|(_, phi): &(V3, crate::tensor::M3)| phi.iter().flatten().any(|v| *v != 0.0))
        .collect();
    Ok(ForceConstants { terms, mass, volume })
}
