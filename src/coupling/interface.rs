//! The T ↔ M interface bond (DESIGN.md, "Coupling T ↔ M"): one bond from the last transition
//! atom to the first PD point whose energy is the Cauchy–Born energy of the gap,
//! E = (d/a0) φ(a0 ℓ/d) (d the reference distance, ℓ the current one): the chain of d/a0 bonds
//! the gap stands for, stretched uniformly. Under a uniform strain its tension is φ'(a0(1 + ε)),
//! the Cauchy–Born stress, so with the PD end point's energy at half weight (the other half of
//! its cell is the bond's) the interface has no ghost force; and being an energy, it conserves.

use crate::peridynamics::Material;
use crate::tensor::{dot, V3, ZERO};

/// One interface bond between atom `atom` of transition cell `cell` and PD point `point`.
#[derive(Debug, Clone, Copy)]
pub struct InterfaceBond {
    pub cell: usize,
    pub atom: usize,
    pub point: usize,
    /// Reference distance d = |X_point − X_atom| (Å).
    pub d: f64,
}

impl InterfaceBond {
    /// Energy above the perfect lattice (eV) and the force on the atom (eV/Å; the point feels
    /// its negative), for the bond vector `r` = x_point − x_atom = R + (u_point − u_atom).
    /// The gap is the 1-D material stretched uniformly by λ = ℓ/d: E = d W(λ) and the tension
    /// is P(λ) (for a nearest-neighbour pair potential, (d/a0) φ(a0 λ) and φ'(a0 λ)), so any
    /// Cauchy–Born material serves, the LAMMPS-backed one included.
    /// The energy is computed only `with_energy` (else 0): it is a diagnostic, and its
    /// evaluation costs as much as the force's.
    pub fn evaluate(&self, material: &dyn Material, big_r: V3, du: V3, with_energy: bool) -> (f64, V3) {
        let r = [big_r[0] + du[0], big_r[1] + du[1], big_r[2] + du[2]];
        let len = dot(r, r).sqrt();
        // λ − 1 = (ℓ − d)/d without cancellation: (|R + Δu|² − |R|²) / ((ℓ + d) d).
        let mut h = ZERO;
        h[0][0] = (2.0 * dot(big_r, du) + dot(du, du)) / ((len + self.d) * self.d);
        let energy = if with_energy { self.d * material.energy(&h) } else { 0.0 };
        let tension = material.stress_xx(h[0][0]);
        (energy, r.map(|c| tension * c / len))
    }
}
