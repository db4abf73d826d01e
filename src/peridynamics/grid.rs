//! Material-point grids: the macro region of a scene (the PD cells of its super-lattice) and the
//! simple-cubic grids of 3-D bodies.

use super::{BuildError, CauchyBorn, PdBody, PdOptions};
use crate::scene::{CauchyBornSource, Geometry, Region, Scene};
use crate::tensor::V3;

/// Points of an n₀ × n₁ × n₂ simple-cubic grid of spacing `h`.
pub fn simple_cubic(n: [usize; 3], h: f64) -> Vec<V3> {
    let mut x = Vec::with_capacity(n.iter().product());
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                x.push([i as f64 * h, j as f64 * h, k as f64 * h]);
            }
        }
    }
    x
}

/// PD spacing h of a scene: the super-lattice constant, cell × a0 (the largest over the axes).
pub fn spacing(scene: &Scene) -> f64 {
    scene.regions.cell.iter().copied().max().unwrap_or(1) as f64 * scene.lattice.a0
}

/// The PD body of a scene's macro region and, per point, the index of its cell in `geometry`.
/// A point sits at its cell's centre and carries the cell's mass and volume; its initial
/// displacement and velocity are the cell means of the atomistic initial state `u0`, `v0` (the
/// same averaging the baseline's coarse-grained profiles use). The cells `ghosts` of other
/// regions are points of the body too (the ghost points of the T ↔ M joins that have them).
pub fn macro_body(
    scene: &Scene,
    geometry: &Geometry,
    u0: &[V3],
    v0: &[V3],
    ghosts: &[usize],
) -> Result<(PdBody, Vec<usize>), MacroBodyError> {
    let dim = geometry.lattice.dim();
    let cells: Vec<usize> =
        (0..geometry.cell_centres.len()).filter(|&c| geometry.cell_regions[c] == Region::Macro || ghosts.contains(&c)).collect();
    let sites_per_cell = geometry.cell_size.iter().product::<usize>() as f64;
    let x: Vec<V3> = cells.iter().map(|&c| geometry.cell_centres[c]).collect();
    let n = x.len();
    let p = &scene.peridynamics;
    let opts =
        PdOptions { horizon: p.horizon * spacing(scene), influence: p.influence, stabilization: p.stabilization, periodic: [0.0; 3] };
    let material: Box<dyn super::Material> = match scene.cauchy_born_source() {
        CauchyBornSource::Analytic => {
            Box::new(CauchyBorn::new(scene.material.analytic.ok_or(MacroBodyError::NoAnalytic)?.build(), &geometry.lattice))
        }
        CauchyBornSource::Lammps => Box::new(crate::material::table::cached(scene).map_err(|e| MacroBodyError::Table(format!("{e:#}")))?.0),
    };
    let mut body = PdBody::new(
        dim,
        x,
        vec![sites_per_cell * scene.mass(); n],
        vec![sites_per_cell * geometry.lattice.site_volume(); n],
        material,
        &opts,
    )?;
    let (uc, vc) = (crate::diagnostics::coarse_grain(geometry, u0), crate::diagnostics::coarse_grain(geometry, v0));
    for (a, &c) in cells.iter().enumerate() {
        body.u[a] = uc[c];
        body.v[a] = vc[c];
    }
    body.compute_forces();
    Ok((body, cells))
}

/// Why a scene's macro region cannot become a PD body.
#[derive(Debug, thiserror::Error)]
pub enum MacroBodyError {
    #[error("scene: `material.analytic`: missing; material.cauchy_born = \"analytic\" needs the potential in analytic form (morse or lennard_jones)")]
    NoAnalytic,
    #[error("scene: `peridynamics.horizon`: {0}")]
    Build(#[from] BuildError),
    #[error("the Cauchy–Born table of material.pair_style/pair_coeff could not be built: {0}")]
    Table(String),
}
