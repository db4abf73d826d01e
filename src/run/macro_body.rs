//! A scene's macro region as a PD body (the PD cells of its super-lattice): the set-up layer's
//! adapter from a scene to [`crate::peridynamics`], which knows no scene.

use crate::lattice::Lattice;
use crate::peridynamics::{BuildError, CauchyBorn, Material, PdBody, PdOptions};
use crate::scene::{CauchyBornSource, Geometry, Region, Scene};
use crate::tensor::V3;

/// The PD body of a scene's macro region and, per point, the index of its cell in `geometry`.
/// A point sits at its cell's centre and carries the cell's mass and volume; its initial
/// displacement and velocity are the cell means of the atomistic initial state `u0`, `v0` (the
/// same averaging the baseline's coarse-grained profiles use). The cells `ghosts` of other
/// regions are points of the body too (the ghost points of the T ↔ M joins that have them).
///
/// With `peridynamics.grading` = [s₀, s₁, …] (a chain), M's first cells are replaced by points
/// s₀/2, s₀/2 + s₀, s₀/2 + s₀ + s₁, … a0 beyond M's lower edge, ending on the grid of h. Each
/// carries the mass and volume of its Voronoi length (s₀ for the first, whose cell begins at
/// the edge, half a spacing beyond T's last atom), takes δ = the larger of its two spacings
/// (nearest neighbours only, as δ = h gives the uniform chain), and the initial state
/// interpolated linearly between the two cell centres about it; its cell in the list returned
/// is the one it lies in.
pub fn macro_body(
    scene: &Scene,
    geometry: &Geometry,
    u0: &[V3],
    v0: &[V3],
    ghosts: &[usize],
) -> Result<(PdBody, Vec<usize>), MacroBodyError> {
    let dim = geometry.lattice.dim();
    let mut cells: Vec<usize> =
        (0..geometry.cell_centres.len()).filter(|&c| geometry.cell_regions[c] == Region::Macro || ghosts.contains(&c)).collect();
    let sites_per_cell = geometry.cell_size.iter().product::<usize>() as f64;
    let mut x: Vec<V3> = cells.iter().map(|&c| geometry.cell_centres[c]).collect();
    let p = &scene.peridynamics;
    let h = scene.pd_spacing();
    let mut length = vec![sites_per_cell; x.len()];
    let mut horizon = vec![p.horizon * h; x.len()];
    if let Some((&s0, _)) = p.grading.split_first() {
        let a0 = scene.lattice.a0;
        let edge = x[0][0] - h / 2.0;
        let mut at: Vec<f64> = vec![s0 / 2.0];
        for s in &p.grading {
            at.push(at[at.len() - 1] + s);
        }
        // The last position is the first grid point kept: M's cell `replaced`.
        let replaced = ((at[at.len() - 1] * a0 - h / 2.0) / h).round() as usize;
        let graded: Vec<V3> = at[..at.len() - 1].iter().map(|q| [edge + q * a0, 0.0, 0.0]).collect();
        let spacings: Vec<f64> = p.grading.iter().copied().chain([sites_per_cell]).collect();
        let g = graded.len();
        let mut len: Vec<f64> = (0..=g).map(|i| if i == 0 { s0 } else { (spacings[i - 1] + spacings[i]) / 2.0 }).collect();
        len.extend(&length[replaced + 1..]);
        let mut hor: Vec<f64> = (0..=g).map(|i| p.horizon * a0 * spacings[i].max(if i == 0 { 0.0 } else { spacings[i - 1] })).collect();
        hor.extend(&horizon[replaced + 1..]);
        let owner: Vec<usize> = graded.iter().map(|q| cells[(((q[0] - edge) / h).floor() as usize).min(replaced)]).collect();
        x = graded.into_iter().chain(x[replaced..].iter().copied()).collect();
        cells = owner.into_iter().chain(cells[replaced..].iter().copied()).collect();
        (length, horizon) = (len, hor);
    }
    let opts = PdOptions { horizon: p.horizon * h, influence: p.influence, stabilization: p.stabilization, periodic: [0.0; 3] };
    let material = macro_material(scene, &geometry.lattice)?;
    let mass = length.iter().map(|l| l * scene.mass()).collect();
    let volume = length.iter().map(|l| l * geometry.lattice.site_volume()).collect();
    let mut body = PdBody::with_horizons(dim, x, mass, volume, material, &opts, &horizon)?;
    let (uc, vc) = (crate::diagnostics::coarse_grain(geometry, u0), crate::diagnostics::coarse_grain(geometry, v0));
    let centre = |c: usize| geometry.cell_centres[c][0];
    for (a, &c) in cells.iter().enumerate() {
        let xa = body.x[a][0];
        // A graded point between two cell centres takes the linear interpolant of their means
        // (exact for a uniform strain); a grid point its own cell's.
        let (lo, hi) = if xa < centre(c) - 1e-9 { (c - 1, c) } else { (c, (c + 1).min(uc.len() - 1)) };
        let w = if hi == lo { 0.0 } else { (xa - centre(lo)) / (centre(hi) - centre(lo)) };
        body.u[a] = std::array::from_fn(|k| (1.0 - w) * uc[lo][k] + w * uc[hi][k]);
        body.v[a] = std::array::from_fn(|k| (1.0 - w) * vc[lo][k] + w * vc[hi][k]);
    }
    body.compute_forces();
    Ok((body, cells))
}

/// Why a scene's macro region cannot become a PD body.
/// The Cauchy–Born material of a scene's M on `lattice`: its analytic potential's, or the
/// table fitted to its LAMMPS potential (`material.cauchy_born`; cached on disk).
pub fn macro_material(scene: &Scene, lattice: &Lattice) -> Result<Box<dyn Material>, MacroBodyError> {
    Ok(match scene.cauchy_born_source() {
        CauchyBornSource::Analytic => {
            Box::new(CauchyBorn::new(scene.material.analytic.ok_or(MacroBodyError::NoAnalytic)?.build(), lattice))
        }
        CauchyBornSource::Lammps => {
            Box::new(crate::material::table::cached(&scene.crystal()).map_err(|e| MacroBodyError::Table(format!("{e:#}")))?.0)
        }
    })
}

#[derive(Debug, thiserror::Error)]
pub enum MacroBodyError {
    #[error("scene: `material.analytic`: missing; material.cauchy_born = \"analytic\" needs the potential in analytic form (morse or lennard_jones)")]
    NoAnalytic,
    #[error("scene: `peridynamics.horizon`: {0}")]
    Build(#[from] BuildError),
    #[error("the Cauchy–Born table of material.pair_style/pair_coeff could not be built: {0}")]
    Table(String),
}
