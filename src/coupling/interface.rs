//! The T ↔ M interface bond (DESIGN.md, "Coupling T ↔ M"): one bond from the last transition
//! atom to the first PD point whose energy is the Cauchy–Born energy of the gap,
//! E = (d/a0) φ(a0 ℓ/d) (d the reference distance, ℓ the current one): the chain of d/a0 bonds
//! the gap stands for, stretched uniformly. Under a uniform strain its tension is φ'(a0(1 + ε)),
//! the Cauchy–Born stress, so with the PD end point's energy at half weight (the other half of
//! its cell is the bond's) the interface has no ghost force; and being an energy, it conserves.

use crate::material::PairPotential;
use crate::tensor::{dot, V3};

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
    pub fn evaluate(&self, pot: &dyn PairPotential, a0: f64, big_r: V3, du: V3) -> (f64, V3) {
        let r = [big_r[0] + du[0], big_r[1] + du[1], big_r[2] + du[2]];
        let len = dot(r, r).sqrt();
        // ℓ − d without cancellation: (|R + Δu|² − |R|²) / (ℓ + d).
        let stretch = (2.0 * dot(big_r, du) + dot(du, du)) / (len + self.d);
        let scale = a0 / self.d;
        let energy = pot.energy_delta(a0, scale * stretch) / scale;
        let tension = pot.d1(a0 + scale * stretch);
        (energy, r.map(|c| tension * c / len))
    }
}
