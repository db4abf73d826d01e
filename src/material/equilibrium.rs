//! Whether a scene's lattice spacing is the potential's own: a perfect lattice off its
//! equilibrium starts with a stress that swamps a small pulse, and a lattice constant written in
//! another convention (fcc's cube edge 4.05 Å given as the nearest-neighbour distance `a0`) is a
//! lattice 41 % off, whose "elastic constants" are those of a lattice falling apart. Measured in
//! LAMMPS on the periodic cell of the scene's lattice ([`LammpsCell`]), for any potential.

use super::lammps_cell::LammpsCell;
use super::Crystal;
use crate::error::InputError;
use crate::lammps::Result;
use crate::tensor::IDENTITY;

/// Residual strain |p(1)/K| above which a run is warned: 1e-3, where the lattice's own relaxation
/// carries a tenth of a wave1d pulse's strain (0.01 Å over σ = 200 Å is ~5e-5, its modulation 1e-3).
pub const WARN_STRAIN: f64 = 1e-3;
/// Residual strain above which a scene is refused: 5 %, beyond any deliberate pre-strain a
/// harmonic analysis would accept and well short of the 41 % of a cube edge taken for a0.
pub const REFUSE_STRAIN: f64 = 0.05;
/// Stretches searched for the equilibrium: LAMMPS's lattice conventions differ by √2 (fcc),
/// 4/√3 (diamond); a pair potential's minimum lies well inside.
pub const SEARCH: (f64, f64, usize) = (0.6, 1.6, 100);

/// Mean normal stress p(λ) = Σ_d P_dd(λ I)/dim (eV/Å^dim) of the cell dilated by λ: tension > 0.
fn mean_stress(cell: &mut LammpsCell, dim: usize, lambda: f64) -> Result<f64> {
    let mut f = IDENTITY;
    for (d, row) in f.iter_mut().enumerate().take(dim) {
        row[d] = lambda;
    }
    let (_, p) = cell.evaluate(&f)?;
    Ok((0..dim).map(|d| p[d][d]).sum::<f64>() / dim as f64)
}

/// The lattice at F = I: its mean normal stress p and dilation modulus K = dp/dλ (central
/// difference, λ = 1 ± 1e-4), so that p/K is the strain it would relax by.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Residual {
    pub stress: f64,
    pub modulus: f64,
}

impl Residual {
    pub fn strain(&self) -> f64 {
        self.stress / self.modulus
    }
}

pub fn residual(cell: &mut LammpsCell, dim: usize) -> Result<Residual> {
    let h = 1e-4;
    let stress = mean_stress(cell, dim, 1.0)?;
    let modulus = (mean_stress(cell, dim, 1.0 + h)? - mean_stress(cell, dim, 1.0 - h)?) / (2.0 * h);
    Ok(Residual { stress, modulus })
}

/// The stable equilibrium nearest λ = 1: the stretch in [0.6, 1.6] where p passes from
/// compression to tension (dp/dλ > 0), bisected to 1e-12; `None` if there is none. A bracket, not
/// Newton's method: Newton from a point past the inflection runs off to where no bond reaches.
pub fn equilibrium_stretch(cell: &mut LammpsCell, dim: usize) -> Result<Option<f64>> {
    let (lo, hi, n) = SEARCH;
    let grid: Vec<f64> = (0..=n).map(|k| lo + (hi - lo) * k as f64 / n as f64).collect();
    let p: Vec<f64> = grid.iter().map(|&l| mean_stress(cell, dim, l)).collect::<Result<_>>()?;
    let bracket = (0..n).filter(|&k| p[k] < 0.0 && p[k + 1] > 0.0).min_by(|&a, &b| (grid[a] - 1.0).abs().total_cmp(&(grid[b] - 1.0).abs()));
    let Some(k) = bracket else { return Ok(None) };
    let (mut a, mut b) = (grid[k], grid[k + 1]);
    while b - a > 1e-12 {
        let m = 0.5 * (a + b);
        if mean_stress(cell, dim, m)? < 0.0 {
            a = m;
        } else {
            b = m;
        }
    }
    Ok(Some(0.5 * (a + b)))
}

/// The potential's equilibrium nearest-neighbour distance for the crystal's lattice (Å),
/// measured in LAMMPS ([`equilibrium_stretch`]); `None` if the lattice has none near its
/// spacing.
pub fn equilibrium_a0(crystal: &Crystal) -> anyhow::Result<Option<f64>> {
    let dim = crate::lattice::Lattice::new(crystal.kind, crystal.a0).dim();
    let mut cell = LammpsCell::new(crystal, LammpsCell::reach(crystal)).map_err(InputError::from)?;
    Ok(equilibrium_stretch(&mut cell, dim).map_err(InputError::from)?.map(|l| l * crystal.a0))
}
