//! M's force constants, from its own forces: the Cauchy–Born PD body on a periodic simple-cubic
//! grid of spacing h (`src/peridynamics/body.rs`, its stabilisation included) and the Cauchy–Born
//! Kuhn tetrahedra over the same grid (`coupling::simplex`, lumped masses ρ V/4), each point
//! carrying ρ h³. The grid's point at the origin moves by ±[`STEP`] along each axis and
//! Φ_ij(R) = −(f_i(R; +ε e_j) − f_i(R; −ε e_j))/2ε over every point R (minimum image): exact
//! for the linearised equations up to the central difference's O(ε²) and round-off.
//! The grid is wider than twice the reach of a point's force (two horizons in PD, one cube in
//! the mesh), so every R that couples has one image in it.

use super::ForceConstants;
use crate::coupling::simplex::CbTetrahedra;
use crate::peridynamics::grid::simple_cubic;
use crate::peridynamics::{BuildError, Material, PdBody, PdOptions};
use crate::scene::PeridynamicsSpec;
use crate::tensor::V3;

/// The displacement of the moved point (Å): strains of ~1e-6 on grids of 5–15 Å, where the
/// material's nonlinearity (central differences cancel its first order) is 1e-12 and the
/// stress's round-off ~1e-10 of the change.
pub const STEP: f64 = 1e-5;

/// Φ(R) of the PD body of `spec` (horizon and influence function, stabilisation G) on a grid of
/// spacing `h` and density `density` (g/mol/Å³).
pub fn pd(material: Box<dyn Material>, spec: &PeridynamicsSpec, h: f64, density: f64) -> Result<ForceConstants, BuildError> {
    let reach = (2.0 * spec.horizon - 1e-9).ceil() as usize;
    let n = 2 * reach + 2;
    let side = n as f64 * h;
    let x = simple_cubic([n; 3], h);
    let opts = PdOptions { horizon: spec.horizon * h, influence: spec.influence, stabilization: spec.stabilization, periodic: [side; 3] };
    let points = x.len();
    let mass = density * h.powi(3);
    let mut body = PdBody::new(3, x.clone(), vec![mass; points], vec![h.powi(3); points], material, &opts)?;
    Ok(by_differences(&x, side, mass, h.powi(3), |u| {
        body.u.copy_from_slice(u);
        body.compute_forces();
        body.force.clone()
    }))
}

/// Φ(R) of the Cauchy–Born Kuhn mesh of `material` on a grid of spacing `h` and density
/// `density` (g/mol/Å³): six tetrahedra per cube, each node's lumped mass ρ h³.
pub fn mesh(material: &dyn Material, h: f64, density: f64) -> ForceConstants {
    let n = 4;
    let (x, tets) = CbTetrahedra::kuhn([n; 3], h, true);
    let mass = density * tets.lumped_volumes(x.len())[0];
    by_differences(&x, n as f64 * h, mass, h.powi(3), |u| {
        let mut f = vec![[0.0; 3]; u.len()];
        tets.forces(material, u, &mut f);
        f
    })
}

/// Φ(R) of the periodic model of points `x` in a cube of `side`, point 0 at the origin moved
/// by ±[`STEP`], `forces` the model's forces at displacements u; `mass` and `volume` per point.
fn by_differences(x: &[V3], side: f64, mass: f64, volume: f64, mut forces: impl FnMut(&[V3]) -> Vec<V3>) -> ForceConstants {
    let mut u = vec![[0.0; 3]; x.len()];
    let mut columns = Vec::new();
    for j in 0..3 {
        let mut at = |sign: f64| {
            u[0][j] = sign * STEP;
            let f = forces(&u);
            u[0][j] = 0.0;
            f
        };
        let (plus, minus) = (at(1.0), at(-1.0));
        columns.push(plus.iter().zip(&minus).map(|(p, m)| std::array::from_fn(|i| -(p[i] - m[i]) / (2.0 * STEP))).collect::<Vec<V3>>());
    }
    let wrap = |d: f64| d - side * (d / side).round();
    let terms = (1..x.len())
        .map(|b| (x[b].map(wrap), std::array::from_fn(|i| std::array::from_fn(|j| columns[j][b][i]))))
        .filter(|(_, phi): &(V3, crate::tensor::M3)| phi.iter().flatten().any(|v| *v != 0.0))
        .collect();
    ForceConstants { terms, mass, volume }
}
