//! What the coupled step needs of M's body ([`MacroBody`]): the 1-D correspondence PD body
//! ([`PdBody`]) or, in 2-D, the Cauchy–Born triangle mesh of the super-lattice with lumped
//! masses ([`MeshBody`], `docs/join2d.md` sections 2, 5 and 6).

use super::seam::CbTriangles;
use crate::peridynamics::integrate::{guard_state, BlowUp};
use crate::peridynamics::{guard, stable_step, CauchyBorn, Material, PdBody};
use crate::tensor::V3;
use crate::units::FTM2V;

/// M's body as [`super::macro_side::MacroSide`] steps it: state, masses, forces, energy, the
/// blow-up guard and the stable macro step.
pub trait MacroBody {
    fn len(&self) -> usize;
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Reference positions, displacements, velocities (Å, Å, Å/ps), masses (g/mol).
    fn x(&self) -> &[V3];
    fn u(&self) -> &[V3];
    fn v(&self) -> &[V3];
    fn mass(&self) -> &[f64];
    /// Forces from the last [`compute_forces`](Self::compute_forces) (eV/Å).
    fn force(&self) -> &[V3];
    /// Displacements, velocities and forces, writable (the integrator, checkpoints).
    fn state_mut(&mut self) -> (&mut Vec<V3>, &mut Vec<V3>, &mut Vec<V3>);
    fn compute_forces(&mut self);
    /// Acceleration of point `a` from the last forces (Å/ps²).
    fn acceleration(&self, a: usize) -> V3 {
        let (f, c) = (self.force()[a], FTM2V / self.mass()[a]);
        [f[0] * c, f[1] * c, f[2] * c]
    }
    /// Potential energy above the undeformed body at displacements `u` (eV).
    fn potential_energy_at(&self, u: &[V3]) -> f64;
    /// The body's Cauchy–Born material.
    fn material(&self) -> &dyn Material;
    /// Non-finite or out-of-bound state (`bound` on |u| in Å).
    fn guard(&self, step: u64, bound: f64) -> Result<(), BlowUp>;
    /// The stable macro step 2/ω_max (ps) about the current state, the body's name and how
    /// ω_max was found.
    fn stable_step(&mut self) -> (f64, &'static str, &'static str);
}

impl MacroBody for PdBody {
    fn len(&self) -> usize {
        PdBody::len(self)
    }
    fn x(&self) -> &[V3] {
        &self.x
    }
    fn u(&self) -> &[V3] {
        &self.u
    }
    fn v(&self) -> &[V3] {
        &self.v
    }
    fn mass(&self) -> &[f64] {
        &self.mass
    }
    fn force(&self) -> &[V3] {
        &self.force
    }
    fn state_mut(&mut self) -> (&mut Vec<V3>, &mut Vec<V3>, &mut Vec<V3>) {
        (&mut self.u, &mut self.v, &mut self.force)
    }
    fn compute_forces(&mut self) {
        PdBody::compute_forces(self)
    }
    fn acceleration(&self, a: usize) -> V3 {
        PdBody::acceleration(self, a)
    }
    fn potential_energy_at(&self, u: &[V3]) -> f64 {
        PdBody::potential_energy_at(self, u)
    }
    fn material(&self) -> &dyn Material {
        PdBody::material(self)
    }
    fn guard(&self, step: u64, bound: f64) -> Result<(), BlowUp> {
        guard(self, step, bound)
    }
    fn stable_step(&mut self) -> (f64, &'static str, &'static str) {
        (stable_step(self), "PD body", "largest eigenvalue of the linearised operator")
    }
}

/// M as linear Cauchy–Born triangles on the super-lattice's points (`docs/join2d.md`):
/// E = Σ_e A_e W(F_e), f_a = −Σ_e A_e P(F_e) ∇N_a (Eq. 22), lumped masses ρ Σ_e A_e / 3
/// (the seam's share included for M's first ring).
pub struct MeshBody {
    pub x: Vec<V3>,
    pub u: Vec<V3>,
    pub v: Vec<V3>,
    pub mass: Vec<f64>,
    pub force: Vec<V3>,
    pub mesh: CbTriangles,
    material: CauchyBorn,
}

impl MeshBody {
    /// The mesh `mesh` over the points `x` (at rest, undeformed) with masses `mass`.
    pub fn new(x: Vec<V3>, mesh: CbTriangles, material: CauchyBorn, mass: Vec<f64>) -> Self {
        let n = x.len();
        MeshBody { x, u: vec![[0.0; 3]; n], v: vec![[0.0; 3]; n], mass, force: vec![[0.0; 3]; n], mesh, material }
    }

    /// A bound on ω_max² (rad²/ps²) by Gershgorin's theorem on M⁻¹K: the largest row sum of
    /// |K| over the points' masses, K assembled from each triangle's stiffness (central
    /// differences of its forces at the current state, ε = 1e-6 Å) with |Σ_e K_e| ≤ Σ_e |K_e|.
    /// It is above the true ω_max² (the bulk lattice: about 8.5 against 6 bond stiffnesses).
    pub fn omega2_bound(&self) -> f64 {
        let eps = 1e-6;
        let mut row = vec![[0.0f64; 2]; self.len()];
        for tri in &self.mesh.triangles {
            let one = CbTriangles { triangles: vec![super::seam::Triangle { nodes: [0, 1, 2], ..tri.clone() }] };
            let u0: Vec<V3> = tri.nodes.iter().map(|&a| self.u[a]).collect();
            for b in 0..3 {
                for j in 0..2 {
                    let mut df = [[0.0; 3]; 3];
                    for sign in [1.0, -1.0] {
                        let mut u = u0.clone();
                        u[b][j] += sign * eps;
                        let mut f = [[0.0; 3]; 3];
                        one.energy_forces(&self.material, &u, &mut f);
                        for a in 0..3 {
                            for i in 0..2 {
                                df[a][i] += sign * f[a][i];
                            }
                        }
                    }
                    for a in 0..3 {
                        for i in 0..2 {
                            row[tri.nodes[a]][i] += (df[a][i] / (2.0 * eps)).abs();
                        }
                    }
                }
            }
        }
        row.iter().zip(&self.mass).map(|(r, m)| r[0].max(r[1]) * FTM2V / m).fold(0.0, f64::max)
    }
}

impl MacroBody for MeshBody {
    fn len(&self) -> usize {
        self.x.len()
    }
    fn x(&self) -> &[V3] {
        &self.x
    }
    fn u(&self) -> &[V3] {
        &self.u
    }
    fn v(&self) -> &[V3] {
        &self.v
    }
    fn mass(&self) -> &[f64] {
        &self.mass
    }
    fn force(&self) -> &[V3] {
        &self.force
    }
    fn state_mut(&mut self) -> (&mut Vec<V3>, &mut Vec<V3>, &mut Vec<V3>) {
        (&mut self.u, &mut self.v, &mut self.force)
    }
    fn compute_forces(&mut self) {
        self.force.iter_mut().for_each(|f| *f = [0.0; 3]);
        self.mesh.forces(&self.material, &self.u, &mut self.force);
    }
    fn potential_energy_at(&self, u: &[V3]) -> f64 {
        self.mesh.energy(&self.material, u)
    }
    fn material(&self) -> &dyn Material {
        &self.material
    }
    fn guard(&self, step: u64, bound: f64) -> Result<(), BlowUp> {
        guard_state(&self.x, &self.u, &self.v, step, bound)
    }
    fn stable_step(&mut self) -> (f64, &'static str, &'static str) {
        (2.0 / self.omega2_bound().sqrt(), "M mesh", "Gershgorin bound on the lumped-mass stiffness, below the true limit")
    }
}
