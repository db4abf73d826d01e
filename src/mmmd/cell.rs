//! One supercell: its state (r, φ, S_i and their rates), its kinematics, its accelerations
//! from the total atom forces, and the projection back onto the constraints.

use crate::tensor::{inverse, mat_mul, mat_vec, IDENTITY, M3, V3, ZERO};
use crate::units::FTM2V;

/// Generalised accelerations of a cell.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Accelerations {
    pub r: V3,
    pub phi: M3,
    pub s: Vec<V3>,
}

/// A supercell α of the transition zone (serialisable whole: checkpoints store it bit for bit).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Supercell {
    pub dim: usize,
    /// Masses of its atoms (g/mol) and their sum M_α.
    pub mass: Vec<f64>,
    pub total_mass: f64,
    /// J⁰ = Σ m_i S_i⁰ ⊗ S_i⁰ and its inverse.
    pub j0: M3,
    j0_inv: M3,
    pub r: V3,
    pub r_dot: V3,
    pub phi: M3,
    pub phi_dot: M3,
    pub s: Vec<V3>,
    pub s_dot: Vec<V3>,
    /// φ⁻¹, kept current by every change of φ.
    phi_inv: M3,
}

/// a b on the leading d × d block (the rest of a cell's tensors is the identity or zero).
#[inline]
fn mm(a: &M3, b: &M3, d: usize) -> M3 {
    if d == 3 {
        return mat_mul(a, b);
    }
    let mut c = if d == 1 { [[0.0, 0.0, 0.0], [0.0, a[1][1] * b[1][1], 0.0], [0.0, 0.0, a[2][2] * b[2][2]]] } else { ZERO };
    for i in 0..d {
        for j in 0..d {
            c[i][j] = (0..d).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    if d == 2 {
        c[2][2] = a[2][2] * b[2][2];
    }
    c
}

/// a v on the leading d components (the others are zero).
#[inline]
fn mv(a: &M3, v: V3, d: usize) -> V3 {
    match d {
        1 => [a[0][0] * v[0], 0.0, 0.0],
        2 => [a[0][0] * v[0] + a[0][1] * v[1], a[1][0] * v[0] + a[1][1] * v[1], 0.0],
        _ => mat_vec(a, v),
    }
}

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn axpy(y: &mut V3, a: f64, x: V3) {
    for k in 0..3 {
        y[k] += a * x[k];
    }
}

fn mat_axpy(y: &mut M3, a: f64, x: &M3) {
    for i in 0..3 {
        for j in 0..3 {
            y[i][j] += a * x[i][j];
        }
    }
}

/// Σ w_i a_i ⊗ b_i.
fn outer_sum(w: &[f64], a: &[V3], b: &[V3]) -> M3 {
    let mut m = ZERO;
    for ((w, a), b) in w.iter().zip(a).zip(b) {
        crate::tensor::add_outer(&mut m, *w, *a, *b);
    }
    m
}

/// Σ w_i a_i ⊗ b_i on the leading d × d block.
#[inline]
fn outer_sum_d(w: &[f64], a: &[V3], b: &[V3], d: usize) -> M3 {
    if d == 1 {
        let mut m = ZERO;
        m[0][0] = w.iter().zip(a).zip(b).map(|((w, a), b)| w * a[0] * b[0]).sum();
        return m;
    }
    outer_sum(w, a, b)
}

/// Lower Cholesky factor of the leading `dim` block of a symmetric positive-definite matrix
/// (identity beyond it).
fn cholesky(a: &M3, dim: usize) -> M3 {
    let mut l = IDENTITY;
    for i in 0..dim {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            l[i][j] = if i == j { (a[i][i] - s).sqrt() } else { (a[i][j] - s) / l[j][j] };
        }
        for j in i + 1..3 {
            l[i][j] = 0.0;
        }
    }
    l
}

impl Supercell {
    /// A cell at rest in its reference configuration: atoms at `x0` with masses `mass`;
    /// r = centre of mass, φ = I, S_i⁰ = X_i − R.
    pub fn new(dim: usize, x0: &[V3], mass: &[f64]) -> Self {
        let total_mass: f64 = mass.iter().sum();
        let mut r = [0.0; 3];
        for (x, m) in x0.iter().zip(mass) {
            axpy(&mut r, m / total_mass, *x);
        }
        let s: Vec<V3> = x0.iter().map(|x| sub(*x, r)).collect();
        let j0 = outer_sum(mass, &s, &s);
        let j0_inv = inverse(&j0, dim).expect("a supercell needs atoms spanning every axis");
        Supercell {
            dim,
            mass: mass.to_vec(),
            total_mass,
            j0,
            j0_inv,
            r,
            r_dot: [0.0; 3],
            phi: IDENTITY,
            phi_dot: ZERO,
            s_dot: vec![[0.0; 3]; s.len()],
            s,
            phi_inv: IDENTITY,
        }
    }

    pub fn len(&self) -> usize {
        self.s.len()
    }

    pub fn is_empty(&self) -> bool {
        self.s.is_empty()
    }

    /// x_i = r + φ S_i (Eq. 1).
    #[inline]
    pub fn position(&self, i: usize) -> V3 {
        let p = mv(&self.phi, self.s[i], self.dim);
        [self.r[0] + p[0], self.r[1] + p[1], self.r[2] + p[2]]
    }

    /// v_i = ṙ + φ̇ S_i + φ Ṡ_i.
    #[inline]
    pub fn velocity(&self, i: usize) -> V3 {
        let (a, b) = (mv(&self.phi_dot, self.s[i], self.dim), mv(&self.phi, self.s_dot[i], self.dim));
        [self.r_dot[0] + a[0] + b[0], self.r_dot[1] + a[1] + b[1], self.r_dot[2] + a[2] + b[2]]
    }

    /// Sets the state from atom positions and velocities (the inverse of the kinematics on the
    /// constraint manifold, taking φ as the Cholesky-gauge solution of φ J⁰ φᵀ = Σ m u u).
    pub fn set_from_atoms(&mut self, x: &[V3], v: &[V3]) {
        let m = &self.mass;
        let mut r = [0.0; 3];
        for i in 0..self.len() {
            axpy(&mut r, m[i] / self.total_mass, x[i]);
        }
        let d: Vec<V3> = x.iter().map(|x| sub(*x, r)).collect();
        // φ = chol(G) chol(J⁰)⁻¹ solves φ J⁰ φᵀ = G; then S_i = φ⁻¹ (x_i − r).
        let g = outer_sum(m, &d, &d);
        let phi = mat_mul(&cholesky(&g, self.dim), &inverse(&cholesky(&self.j0, self.dim), self.dim).expect("J⁰ is invertible"));
        let phi_inv = inverse(&phi, self.dim).expect("cell collapsed");
        (self.r, self.phi, self.phi_inv) = (r, phi, phi_inv);
        self.s = d.iter().map(|d| mat_vec(&phi_inv, *d)).collect();
        self.set_velocities(v);
    }

    /// Accelerations from the total forces `f` (eV/Å) on the cell's atoms and the current rates.
    pub fn accelerations(&self, f: &[V3]) -> Accelerations {
        let mut out = Accelerations { r: [0.0; 3], phi: ZERO, s: vec![[0.0; 3]; self.len()] };
        self.accelerations_into(f, &mut out);
        out
    }

    /// [`accelerations`](Self::accelerations) into a buffer (the per-step path: no allocation).
    pub fn accelerations_into(&self, f: &[V3], out: &mut Accelerations) {
        let d = self.dim;
        let mut force = [0.0; 3];
        for fi in f {
            axpy(&mut force, 1.0, *fi);
        }
        let c = FTM2V / self.total_mass;
        out.r = [force[0] * c, force[1] * c, force[2] * c];
        // φ̈ = (Σ f ⊗ S · FTM2V + φ Σ m Ṡ ⊗ Ṡ) J⁰⁻¹.
        let (mut fs, mut ss) = (ZERO, ZERO);
        for i in 0..self.len() {
            let (fi, si, sd) = (f[i], self.s[i], self.s_dot[i]);
            for a in 0..d {
                for b in 0..d {
                    fs[a][b] += FTM2V * fi[a] * si[b];
                    ss[a][b] += self.mass[i] * sd[a] * sd[b];
                }
            }
        }
        let spin = mm(&self.phi, &ss, self.dim);
        mat_axpy(&mut fs, 1.0, &spin);
        out.phi = mm(&fs, &self.j0_inv, self.dim);
        out.s.resize(self.len(), [0.0; 3]);
        for i in 0..self.len() {
            let (a, b) = (mv(&out.phi, self.s[i], self.dim), mv(&self.phi_dot, self.s_dot[i], self.dim));
            let c = FTM2V / self.mass[i];
            let mut w = [0.0; 3];
            for k in 0..3 {
                w[k] = f[i][k] * c - out.r[k] - a[k] - 2.0 * b[k];
            }
            out.s[i] = mv(&self.phi_inv, w, self.dim);
        }
    }

    /// Adds `dt` × the accelerations to the rates, with its own `dt` for ṙ, φ̇ and Ṡ (multiple
    /// time stepping: 0 for a variable that is not due).
    pub fn kick(&mut self, acc: &Accelerations, dt: [f64; 3]) {
        axpy(&mut self.r_dot, dt[0], acc.r);
        mat_axpy(&mut self.phi_dot, dt[1], &acc.phi);
        for (sd, a) in self.s_dot.iter_mut().zip(&acc.s) {
            axpy(sd, dt[2], *a);
        }
    }

    /// Moves r, φ and S by `dt` × their rates.
    pub fn drift(&mut self, dt: f64) {
        axpy(&mut self.r, dt, self.r_dot);
        let pd = self.phi_dot;
        mat_axpy(&mut self.phi, dt, &pd);
        self.phi_inv = inverse(&self.phi, self.dim).expect("cell collapsed");
        for (s, sd) in self.s.iter_mut().zip(&self.s_dot) {
            axpy(s, dt, *sd);
        }
    }

    /// Moves r alone by `dt` × ṙ (the Gear option integrates φ and S itself).
    pub fn drift_r(&mut self, dt: f64) {
        axpy(&mut self.r, dt, self.r_dot);
    }

    /// Sets φ and φ̇ (φ⁻¹ follows).
    pub fn set_phi(&mut self, phi: &M3, phi_dot: &M3) {
        (self.phi, self.phi_dot) = (*phi, *phi_dot);
        self.phi_inv = inverse(&self.phi, self.dim).expect("cell collapsed");
    }

    /// Restores the constraints (Σ m S = 0, J = J⁰, Σ m Ṡ = 0, Σ m Ṡ ⊗ S = 0) without moving
    /// any atom or changing any atom velocity: integration keeps them only to O(Δt³) per step.
    /// The correction is the one closest to the identity, so φ keeps its gauge: S ← L S,
    /// φ ← φ L⁻¹ with L J Lᵀ = J⁰ solved by two first-order steps L = I + ½ (J⁰ − J) J⁰⁻¹.
    pub fn project(&mut self) {
        let v: Vec<V3> = (0..self.len()).map(|i| self.velocity(i)).collect();
        let mut c = [0.0; 3];
        for (m, s) in self.mass.iter().zip(&self.s) {
            axpy(&mut c, m / self.total_mass, *s);
        }
        let pc = mv(&self.phi, c, self.dim);
        axpy(&mut self.r, 1.0, pc);
        self.s.iter_mut().for_each(|s| axpy(s, -1.0, c));
        for _ in 0..2 {
            let j = outer_sum_d(&self.mass, &self.s, &self.s, self.dim);
            let mut l = IDENTITY;
            let e = mm(&[0, 1, 2].map(|a| [0, 1, 2].map(|b| 0.5 * (self.j0[a][b] - j[a][b]))), &self.j0_inv, self.dim);
            mat_axpy(&mut l, 1.0, &e);
            self.s.iter_mut().for_each(|s| *s = mv(&l, *s, self.dim));
            self.phi = mm(&self.phi, &inverse(&l, self.dim).expect("L is near the identity"), self.dim);
        }
        self.phi_inv = inverse(&self.phi, self.dim).expect("cell collapsed");
        self.set_velocities(&v);
    }

    /// Rates from atom velocities at the current r, φ, S: ṙ the mean velocity and, with
    /// w_i = v_i − ṙ = φ̇ S_i + φ Ṡ_i and the gauge Σ m Ṡ ⊗ S = 0, φ̇ = Σ m w ⊗ S J⁰⁻¹.
    pub fn set_velocities(&mut self, v: &[V3]) {
        let mut r_dot = [0.0; 3];
        for (m, vi) in self.mass.iter().zip(v) {
            axpy(&mut r_dot, m / self.total_mass, *vi);
        }
        let w: Vec<V3> = v.iter().map(|v| sub(*v, r_dot)).collect();
        self.r_dot = r_dot;
        self.phi_dot = mm(&outer_sum_d(&self.mass, &w, &self.s, self.dim), &self.j0_inv, self.dim);
        for i in 0..self.len() {
            self.s_dot[i] = mv(&self.phi_inv, sub(w[i], mv(&self.phi_dot, self.s[i], self.dim)), self.dim);
        }
    }

    /// Freezes S at its reference S⁰ and Ṡ at 0: the paper's filter cell (Eq. 26), an affine
    /// cell x_i = r + φ S_i⁰ whose Eq. (16) is dropped.
    pub fn freeze(&mut self, s0: &[V3]) {
        let v: Vec<V3> = (0..self.len()).map(|i| self.velocity(i)).collect();
        self.s.copy_from_slice(s0);
        self.set_velocities(&v);
        self.s_dot.iter_mut().for_each(|s| *s = [0.0; 3]);
    }

    /// Kinetic energy ½ M ṙ² + ½ φ̇ J⁰ : φ̇ + ½ Σ m |φ Ṡ|² (eV): Eq. (12) as corrected.
    pub fn kinetic_energy(&self) -> f64 {
        let ke = |m: f64, v: V3| crate::units::kinetic_energy(m, v.iter().map(|c| c * c).sum());
        let mut e = ke(self.total_mass, self.r_dot);
        let pj = mat_mul(&self.phi_dot, &self.j0);
        e += 0.5 * (0..3).map(|i| (0..3).map(|j| pj[i][j] * self.phi_dot[i][j]).sum::<f64>()).sum::<f64>() / FTM2V;
        for (m, sd) in self.mass.iter().zip(&self.s_dot) {
            e += ke(*m, mat_vec(&self.phi, *sd));
        }
        e
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cell2d() -> (Supercell, Vec<V3>, Vec<V3>) {
        // A 3 × 3 patch of a triangular lattice, moved, sheared, rotated and jiggled.
        let mut x0 = Vec::new();
        for j in 0..3 {
            for i in 0..3 {
                x0.push([2.878 * (i as f64 + 0.5 * j as f64), 2.878 * 0.866 * j as f64, 0.0]);
            }
        }
        let c = Supercell::new(2, &x0, &[26.98; 9]);
        let x: Vec<V3> = x0
            .iter()
            .enumerate()
            .map(|(i, p)| [1.01 * p[0] + 0.02 * p[1] + 0.3 + 1e-3 * i as f64, 0.99 * p[1] - 0.01 * p[0], 0.0])
            .collect();
        let v: Vec<V3> = (0..9).map(|i| [0.1 * (i as f64 - 4.0), 0.05 * ((i * 7) % 5) as f64, 0.0]).collect();
        (c, x, v)
    }

    #[test]
    fn decomposition_reproduces_the_atoms_and_keeps_the_constraints() {
        let (mut c, x, v) = cell2d();
        c.set_from_atoms(&x, &v);
        for i in 0..9 {
            let (p, w) = (c.position(i), c.velocity(i));
            assert!((0..3).all(|k| (p[k] - x[i][k]).abs() < 1e-12 && (w[k] - v[i][k]).abs() < 1e-12));
        }
        let ms = c.s.iter().fold([0.0; 3], |a, s| [a[0] + 26.98 * s[0], a[1] + 26.98 * s[1], 0.0]);
        assert!(ms.iter().all(|v| v.abs() < 1e-10));
        let j = outer_sum(&c.mass, &c.s, &c.s);
        let gauge = outer_sum(&c.mass, &c.s_dot, &c.s);
        for a in 0..2 {
            for b in 0..2 {
                assert!((j[a][b] - c.j0[a][b]).abs() < 1e-9 * c.j0[0][0], "J {j:?} vs {:?}", c.j0);
                assert!(gauge[a][b].abs() < 1e-10 * c.j0[0][0]);
            }
        }
        // The corrected Eq. (12) is the atoms' own kinetic energy.
        let ke: f64 = v.iter().map(|w| crate::units::kinetic_energy(26.98, w.iter().map(|c| c * c).sum())).sum();
        assert!((c.kinetic_energy() - ke).abs() < 1e-12 * ke);
    }

    #[test]
    fn projection_restores_the_constraints_without_moving_atoms() {
        let (mut c, x, v) = cell2d();
        c.set_from_atoms(&x, &v);
        // Break the constraints by a drift, as integration does.
        c.s.iter_mut().enumerate().for_each(|(i, s)| s[0] += 1e-4 * i as f64);
        let xs: Vec<V3> = (0..9).map(|i| c.position(i)).collect();
        let vs: Vec<V3> = (0..9).map(|i| c.velocity(i)).collect();
        c.project();
        let j = outer_sum(&c.mass, &c.s, &c.s);
        for i in 0..9 {
            let (p, w) = (c.position(i), c.velocity(i));
            assert!((0..3).all(|k| (p[k] - xs[i][k]).abs() < 1e-12 && (w[k] - vs[i][k]).abs() < 1e-11), "atom {i}");
        }
        for a in 0..2 {
            for b in 0..2 {
                assert!((j[a][b] - c.j0[a][b]).abs() < 1e-9 * c.j0[0][0], "J {j:?} vs {:?}", c.j0);
            }
        }
    }

    #[test]
    fn accelerations_give_each_atom_f_over_m() {
        // ẍ_i = r̈ + φ̈ S_i + 2 φ̇ Ṡ_i + φ S̈_i must be f_i / m_i for arbitrary forces.
        let (mut c, x, v) = cell2d();
        c.set_from_atoms(&x, &v);
        let f: Vec<V3> = (0..9).map(|i| [0.01 * ((i * 3) % 7) as f64 - 0.03, 0.02 * ((i * 5) % 4) as f64 - 0.03, 0.0]).collect();
        let a = c.accelerations(&f);
        for i in 0..9 {
            let (p, q, w) = (mat_vec(&a.phi, c.s[i]), mat_vec(&c.phi_dot, c.s_dot[i]), mat_vec(&c.phi, a.s[i]));
            for k in 0..2 {
                let xdd = a.r[k] + p[k] + 2.0 * q[k] + w[k];
                let expect = f[i][k] * FTM2V / 26.98;
                assert!((xdd - expect).abs() < 1e-9 * expect.abs().max(1.0), "atom {i} axis {k}: {xdd} vs {expect}");
            }
        }
    }
}
