//! Interatomic pair potentials with an analytic Rust form, and the Cauchy–Born energy density
//! of a Bravais lattice made of them (Eqs. 21, 22). The LAMMPS `pair_style` of a scene stays the
//! reference: [`check`] compares the two on deformed periodic cells.

pub mod check;
pub mod equilibrium;
pub mod lammps_cell;
pub mod table;

use serde::{Deserialize, Serialize};

use crate::lattice::{LatticeKind, Ordering};

/// What the material layer needs of a scene, which makes it (`Scene::crystal`): the lattice and
/// its species, and the potential as LAMMPS is given it and, optionally, in analytic form.
#[derive(Debug, Clone)]
pub struct Crystal {
    pub kind: LatticeKind,
    /// Nearest-neighbour distance (Å).
    pub a0: f64,
    /// Which atom type each site holds, for several species.
    pub ordering: Option<Ordering>,
    /// LAMMPS atom types.
    pub types: usize,
    /// `pair_style`'s line, as the scene gives it (`morse 4.317`).
    pub pair_style: String,
    /// The LAMMPS lines after `create_box`: masses, `pair_style`, `pair_coeff` (potential files
    /// by their full path).
    pub potential: Vec<String>,
    /// Relax the motif inside every deformed cell (non-Bravais lattices).
    pub relax_basis: bool,
    /// The largest strain component the fitted table covers.
    pub table_range: f64,
    pub analytic: Option<AnalyticPotential>,
}

/// A pair potential φ(r) and its first two derivatives, zero beyond `cutoff` (no shift, as
/// LAMMPS's `morse` and `lj/cut` without `pair_modify shift`).
pub trait PairPotential: Send + Sync {
    fn energy(&self, r: f64) -> f64;
    /// φ'(r) (the pair force is −φ').
    fn d1(&self, r: f64) -> f64;
    /// φ''(r).
    fn d2(&self, r: f64) -> f64;
    fn cutoff(&self) -> f64;
    /// Replaces every r by φ'(r)/r: one dynamic call for a whole bond set (the Cauchy–Born
    /// stress's inner loop), with `d1` inlined for each potential.
    fn d1_over_r(&self, r: &mut [f64]) {
        for x in r {
            *x = self.d1(*x) / *x;
        }
    }
    /// φ(r + dr) − φ(r), for stretches small enough that the plain difference loses digits.
    fn energy_delta(&self, r: f64, dr: f64) -> f64 {
        self.energy(r + dr) - self.energy(r)
    }
}

/// Morse: φ(r) = D (e^{−2a(r−r0)} − 2 e^{−a(r−r0)}) (Eq. 30; the paper's α is `a`), evaluated as
/// D((1 − e^{−a(r−r0)})² − 1) so that small strains keep their digits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Morse {
    pub d: f64,
    pub a: f64,
    pub r0: f64,
    pub cutoff: f64,
}

impl PairPotential for Morse {
    fn energy(&self, r: f64) -> f64 {
        if r >= self.cutoff {
            return 0.0;
        }
        let om = -(-self.a * (r - self.r0)).exp_m1(); // 1 − e^{−a(r−r0)}, accurate near r0
        self.d * (om * om - 1.0)
    }
    fn d1(&self, r: f64) -> f64 {
        if r >= self.cutoff {
            return 0.0;
        }
        let e = (-self.a * (r - self.r0)).exp();
        2.0 * self.d * self.a * e * (1.0 - e)
    }
    fn d2(&self, r: f64) -> f64 {
        if r >= self.cutoff {
            return 0.0;
        }
        let e = (-self.a * (r - self.r0)).exp();
        2.0 * self.d * self.a * self.a * e * (2.0 * e - 1.0)
    }
    fn cutoff(&self) -> f64 {
        self.cutoff
    }
    /// D[(1 − e_1)² − (1 − e_0)²] = D (e_0 − e_1)(2 − e_0 − e_1), with e_0 − e_1 =
    /// e_0 (1 − e^{−a dr}) formed by `exp_m1`.
    fn energy_delta(&self, r: f64, dr: f64) -> f64 {
        if r + dr >= self.cutoff || r >= self.cutoff {
            return self.energy(r + dr) - self.energy(r);
        }
        let e0 = (-self.a * (r - self.r0)).exp();
        let diff = -e0 * (-self.a * dr).exp_m1();
        let e1 = e0 - diff;
        self.d * diff * (2.0 - e0 - e1)
    }
}

/// Lennard-Jones 12-6: φ(r) = 4ε((σ/r)¹² − (σ/r)⁶).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LennardJones {
    pub epsilon: f64,
    pub sigma: f64,
    pub cutoff: f64,
}

impl PairPotential for LennardJones {
    fn energy(&self, r: f64) -> f64 {
        if r >= self.cutoff {
            return 0.0;
        }
        let s6 = (self.sigma / r).powi(6);
        4.0 * self.epsilon * (s6 * s6 - s6)
    }
    fn d1(&self, r: f64) -> f64 {
        if r >= self.cutoff {
            return 0.0;
        }
        let s6 = (self.sigma / r).powi(6);
        4.0 * self.epsilon * (-12.0 * s6 * s6 + 6.0 * s6) / r
    }
    fn d2(&self, r: f64) -> f64 {
        if r >= self.cutoff {
            return 0.0;
        }
        let s6 = (self.sigma / r).powi(6);
        4.0 * self.epsilon * (156.0 * s6 * s6 - 42.0 * s6) / (r * r)
    }
    fn cutoff(&self) -> f64 {
        self.cutoff
    }
}

/// The analytic form of a scene's potential, as written in `[material.analytic]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum AnalyticPotential {
    Morse { d: f64, a: f64, r0: f64, cutoff: f64 },
    LennardJones { epsilon: f64, sigma: f64, cutoff: f64 },
}

impl AnalyticPotential {
    pub fn build(&self) -> Box<dyn PairPotential> {
        match *self {
            AnalyticPotential::Morse { d, a, r0, cutoff } => Box::new(Morse { d, a, r0, cutoff }),
            AnalyticPotential::LennardJones { epsilon, sigma, cutoff } => Box::new(LennardJones { epsilon, sigma, cutoff }),
        }
    }
}

/// Cauchy–Born energy per site of a Bravais lattice under the deformation `f` (row-major 3×3):
/// ½ Σ_k φ(|F R_k|) over the bonds `bonds` of one site (Eq. 21 times Ω₀).
pub fn cauchy_born_site_energy(pot: &dyn PairPotential, bonds: &[[f64; 3]], f: &[[f64; 3]; 3]) -> f64 {
    0.5 * bonds.iter().map(|r| pot.energy(crate::lattice::norm(mat_vec(f, *r)))).sum::<f64>()
}

pub fn mat_vec(f: &[[f64; 3]; 3], r: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| f[i][0] * r[0] + f[i][1] * r[1] + f[i][2] * r[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_derivatives(p: &dyn PairPotential, rs: &[f64]) {
        for &r in rs {
            let h = 1e-5;
            let fd1 = (p.energy(r + h) - p.energy(r - h)) / (2.0 * h);
            let fd2 = (p.d1(r + h) - p.d1(r - h)) / (2.0 * h);
            // Central differences: error O(h²)·φ''' ≈ 1e-10 relative at these scales.
            assert!((fd1 - p.d1(r)).abs() <= 1e-7 * (1.0 + p.d1(r).abs()), "φ' at {r}: {fd1} vs {}", p.d1(r));
            assert!((fd2 - p.d2(r)).abs() <= 1e-6 * (1.0 + p.d2(r).abs()), "φ'' at {r}: {fd2} vs {}", p.d2(r));
        }
    }

    #[test]
    fn morse_derivatives_and_minimum() {
        let m = Morse { d: 0.0965, a: 2.71, r0: 2.878, cutoff: 10.0 };
        check_derivatives(&m, &[2.5, 2.878, 3.1, 4.0]);
        assert_eq!(m.d1(m.r0), 0.0);
        assert!((m.energy(m.r0) + m.d).abs() < 1e-16);
        // φ''(r0) = 2 D a².
        assert!((m.d2(m.r0) - 2.0 * 0.0965 * 2.71 * 2.71).abs() < 1e-14);
    }

    #[test]
    fn morse_energy_delta_keeps_its_digits() {
        let m = Morse { d: 0.0965, a: 2.71, r0: 2.878, cutoff: 10.0 };
        // Second-order expansion about r0: D a² dr² (1 − a dr) is exact to O(dr⁴) ≈ 1e-20 here.
        let dr = 1e-5;
        let expect = 0.0965 * 2.71f64.powi(2) * dr * dr * (1.0 - 2.71 * dr);
        assert!((m.energy_delta(2.878, dr) - expect).abs() < 1e-6 * expect);
        // Away from r0 it equals the plain difference.
        let (r, d) = (3.2, 0.05);
        assert!((m.energy_delta(r, d) - (m.energy(r + d) - m.energy(r))).abs() < 1e-15);
    }

    #[test]
    fn lj_derivatives_and_minimum() {
        let lj = LennardJones { epsilon: 0.0104, sigma: 3.4, cutoff: 20.0 };
        check_derivatives(&lj, &[3.3, 3.8, 5.0]);
        let rmin = 2f64.powf(1.0 / 6.0) * 3.4;
        assert!(lj.d1(rmin).abs() < 1e-15);
        assert!((lj.energy(rmin) + 0.0104).abs() < 1e-15);
    }
}
