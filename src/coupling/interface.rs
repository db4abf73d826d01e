//! The T ↔ M interface bond (docs/design.md section 2): one bond from the last transition
//! atom to the first PD point whose energy is the Cauchy–Born energy of the gap,
//! E = (d/a0) φ(a0 ℓ/d) (d the reference distance, ℓ the current one): the chain of d/a0 bonds
//! the gap stands for, stretched uniformly. Under a uniform strain its tension is φ'(a0(1 + ε)),
//! the Cauchy–Born stress, so with the PD end point's energy at half weight (the other half of
//! its cell is the bond's) the interface has no ghost force; and being an energy, it conserves.

use super::body::MacroBody;
use super::seam::{Node, Seam};
use crate::lattice::Chain;
use crate::peridynamics::Material;
use crate::tensor::{dot, V3};

/// A T ↔ M join, as the coupled step ([`super::macro_side`]) drives it. Each join does some
/// of the following, and the defaults do nothing:
/// - a fast force every MD step ([`forces`](Join::forces) on [`points`](Join::points)): an
///   energy of T's atom positions and M's point displacements, so that its forces are −∂E/∂x
///   and the coupled run conserves energy — the 1-D interface bond ([`Bonds`]), the 2-D seam
///   ([`SeamJoin`]);
/// - a held body point, never integrated, whose displacement comes from T's atoms: the ghost
///   of the paper's joins (Sec. 2.4, [`super::ghost`]);
/// - a slow impulse on T's atoms at macro steps: the traction join's (Eq. 14);
/// - virtual atoms that follow the PD field: the displacement join's.
pub trait Join {
    /// The PD points the fast force loads, in the order of [`forces`](Join::forces)'s
    /// `f_points`.
    fn points(&self) -> &[usize] {
        &[]
    }
    /// The fast force: the join's energy above the perfect lattice (eV; computed only
    /// `with_energy`, else 0) at T's atom positions `x_t` (by cell, references `x_ref_t`) and
    /// the body's displacements; adds its forces on T's atoms to `f_t` and writes those on
    /// `points()[j]` to `f_points[j]` (eV/Å).
    fn forces(
        &mut self,
        _body: &dyn MacroBody,
        _x_t: &[Vec<V3>],
        _x_ref_t: &[Vec<V3>],
        _f_t: &mut [Vec<V3>],
        _f_points: &mut [V3],
        _with_energy: bool,
    ) -> f64 {
        0.0
    }
    /// The body points the join holds: not integrated, at rest, placed by [`hold`](Join::hold).
    fn held(&self) -> &[usize] {
        &[]
    }
    /// Sets the held points' displacements from T's atoms at x^n (before the fast force).
    fn hold(&self, _body: &mut dyn MacroBody, _x_t: &[Vec<V3>], _x_ref_t: &[Vec<V3>]) {}
    /// The points that must drift every MD step (the held ones aside): those T reads between
    /// macro steps.
    fn drifting(&self) -> Vec<usize> {
        self.points().to_vec()
    }
    /// At each macro step, after the slow half kicks: adds the join's slow force on T's atoms,
    /// as the impulse of `k` = Δt_m / Δt_a MD steps, to `f_t`.
    fn slow_impulse(&self, _body: &dyn MacroBody, _k: f64, _f_t: &mut [Vec<V3>]) {}
    /// Positions of the join's virtual atoms after a step, given T's new atom positions `x_t`
    /// (by cell) and references.
    fn pad_positions(&self, _body: &dyn MacroBody, _x_t: &[Vec<V3>], _x_ref_t: &[Vec<V3>], _out: &mut [V3]) {}
}

/// Interface bonds of the chain, each between a T atom and a PD point.
pub struct Bonds {
    pub bonds: Vec<InterfaceBond>,
    points: Vec<usize>,
    chain: Chain,
}

impl Bonds {
    pub fn new(chain: Chain, bonds: Vec<InterfaceBond>) -> Self {
        let points = bonds.iter().map(|b| b.point).collect();
        Bonds { bonds, points, chain }
    }
}

impl Join for Bonds {
    fn points(&self) -> &[usize] {
        &self.points
    }

    fn forces(
        &mut self,
        body: &dyn MacroBody,
        x_t: &[Vec<V3>],
        x_ref_t: &[Vec<V3>],
        f_t: &mut [Vec<V3>],
        f_points: &mut [V3],
        with_energy: bool,
    ) -> f64 {
        let mut energy = 0.0;
        for (b, fp) in self.bonds.iter().zip(f_points) {
            let xp = body.x()[b.point];
            let (xt, xt0) = (x_t[b.cell][b.atom], x_ref_t[b.cell][b.atom]);
            let up = body.u()[b.point];
            let big_r = [xp[0] - xt0[0], xp[1] - xt0[1], xp[2] - xt0[2]];
            let du = [up[0] - (xt[0] - xt0[0]), up[1] - (xt[1] - xt0[1]), up[2] - (xt[2] - xt0[2])];
            let (e, f) = b.evaluate(self.chain, body.material(), big_r, du, with_energy);
            energy += e;
            for k in 0..3 {
                f_t[b.cell][b.atom][k] += f[k];
            }
            *fp = f.map(|c| -c);
        }
        energy
    }
}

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
    pub fn evaluate(&self, chain: Chain, material: &dyn Material, big_r: V3, du: V3, with_energy: bool) -> (f64, V3) {
        let r = [big_r[0] + du[0], big_r[1] + du[1], big_r[2] + du[2]];
        let len = dot(r, r).sqrt();
        // λ − 1 = (ℓ − d)/d without cancellation: (|R + Δu|² − |R|²) / ((ℓ + d) d).
        let stretch = (2.0 * dot(big_r, du) + dot(du, du)) / ((len + self.d) * self.d);
        let energy = if with_energy { self.d * material.energy(&chain.stretch(stretch)) } else { 0.0 };
        let tension = material.stress_xx(stretch);
        (energy, r.map(|c| tension * c / len))
    }
}

/// The 2-D seam ([`Seam`], `docs/join2d.md`) as a [`Join`]: its atoms are T's atoms by
/// (cell, atom), its points M's body points. LAMMPS counts every bond of T fully; the join
/// subtracts (1 − w_b) φ of the outer bonds and adds the seam triangles' forces.
pub struct SeamJoin {
    pub seam: Seam,
    /// (cell, atom) of each atom the seam uses (its nodes and bond ends), and its seam index.
    atoms: Vec<(usize, usize, usize)>,
    /// M's points that are seam nodes (body indices).
    points: Vec<usize>,
    /// Scratch of the seam's arrays (atoms over the whole array it was built on; points over
    /// M's body): only the seam's entries are read or written.
    scratch: (Vec<V3>, Vec<V3>, Vec<V3>),
}

impl SeamJoin {
    /// `seam` built on `n_atoms` atoms, of which `cell_atom[i]` is atom i's (cell, atom) in T
    /// (None for A's), and on M's body points (`n_points`). Errors if a seam atom is not T's.
    pub fn new(seam: Seam, cell_atom: &[Option<(usize, usize)>], n_points: usize) -> Result<Self, usize> {
        let mut used: Vec<usize> = seam.nodes.iter().filter_map(|n| if let Node::Atom(i) = n { Some(*i) } else { None }).collect();
        used.extend(seam.bonds.iter().flat_map(|b| [b.i, b.j]));
        used.sort_unstable();
        used.dedup();
        let atoms = used.iter().map(|&i| cell_atom[i].map(|(c, k)| (c, k, i)).ok_or(i)).collect::<Result<Vec<_>, _>>()?;
        let points = seam.nodes.iter().filter_map(|n| if let Node::Point(p) = n { Some(*p) } else { None }).collect();
        let scratch = (vec![[0.0; 3]; cell_atom.len()], vec![[0.0; 3]; cell_atom.len()], vec![[0.0; 3]; n_points]);
        Ok(SeamJoin { seam, atoms, points, scratch })
    }

    /// T's cells that hold seam atoms (the zone's `joined` cells).
    pub fn cells(&self) -> Vec<usize> {
        let mut c: Vec<usize> = self.atoms.iter().map(|a| a.0).collect();
        c.sort_unstable();
        c.dedup();
        c
    }
}

impl Join for SeamJoin {
    fn points(&self) -> &[usize] {
        &self.points
    }

    fn forces(
        &mut self,
        body: &dyn MacroBody,
        x_t: &[Vec<V3>],
        x_ref_t: &[Vec<V3>],
        f_t: &mut [Vec<V3>],
        f_points: &mut [V3],
        with_energy: bool,
    ) -> f64 {
        let (ua, fa, fp) = &mut self.scratch;
        for &(c, k, i) in &self.atoms {
            ua[i] = std::array::from_fn(|q| x_t[c][k][q] - x_ref_t[c][k][q]);
            fa[i] = [0.0; 3];
        }
        for &p in &self.points {
            fp[p] = [0.0; 3];
        }
        let e = self.seam.forces(ua, body.u(), fa, fp, with_energy);
        for &(c, k, i) in &self.atoms {
            for q in 0..3 {
                f_t[c][k][q] += fa[i][q];
            }
        }
        for (f, &p) in f_points.iter_mut().zip(&self.points) {
            *f = fp[p];
        }
        e
    }
}
