//! A peridynamic body of material points: reference neighbour lists (built once), the shape
//! tensor K (Eq. 4), the deformation gradient F = N K⁻¹ (Eqs. 5–7), the force state
//! T = ω P K⁻¹ ξ (Eq. 20 as corrected: P K⁻¹ ξ, ω of the bond |ξ|), the stabilisation, and the
//! force L (Eq. 25). State is kept as displacements u, structure of arrays.
//!
//! Forces are gathered per point (no scatter), so the loop over points runs in parallel:
//! with c_αβ = ω(|ξ|) V_α V_β and ξ = X_β − X_α, Δu = u_β − u_α,
//!   f_α = Σ_β c_αβ [ (Q_α + Q_β) ξ + G(s_α + s_β) Δu − G(s_α H_α + s_β H_β) ξ ],
//! Q = P K⁻¹, H = F − I, s = c_CB / tr K. The first term is −∂/∂u_α of Σ V W(F); the others
//! are −∂/∂u_α of the stabilisation energy Σ_α V_α (G s_α/2) Σ_β ω V_β |z_αβ|², z = η − F ξ
//! (Silling 2017's non-affine bond term, written as an energy): because Σ_β ω V_β z ⊗ ξ =
//! N − F K = 0 its F-derivative vanishes, so it is conservative, and z = 0 under any uniform
//! strain, so it leaves the Cauchy–Born stress (patch test) untouched.

use rayon::prelude::*;

use super::material::Material;
use crate::tensor::{add_outer, inverse, mat_mul, mat_vec, trace, M3, V3, ZERO};
use crate::units::FTM2V;

/// Points per rayon task, and the body size below which the force loops run serially.
const CHUNK: usize = 64;
pub(crate) const PARALLEL_MIN: usize = 2048;

/// Influence function ω(|ξ|/δ).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Influence {
    /// ω = 1.
    Constant,
    /// ω = δ/|ξ|.
    Inverse,
    /// ω = exp(−(2|ξ|/δ)²): a Gaussian of width δ/2.
    Gaussian,
}

impl Influence {
    fn weight(self, r: f64, delta: f64) -> f64 {
        match self {
            Influence::Constant => 1.0,
            Influence::Inverse => delta / r,
            Influence::Gaussian => (-(2.0 * r / delta).powi(2)).exp(),
        }
    }
}

/// Construction parameters of a body.
#[derive(Debug, Clone)]
pub struct PdOptions {
    /// Horizon δ (Å).
    pub horizon: f64,
    pub influence: Influence,
    /// Stabilisation coefficient G (0: none).
    pub stabilization: f64,
    /// Periodic lengths per axis (0: free), for tests on infinite lattices.
    pub periodic: V3,
}

/// The material points and their state.
pub struct PdBody {
    pub dim: usize,
    pub x: Vec<V3>,
    pub u: Vec<V3>,
    pub v: Vec<V3>,
    pub mass: Vec<f64>,
    pub volume: Vec<f64>,
    /// CSR neighbour lists: neighbours of α are `nbr[start[α]..start[α+1]]`.
    start: Vec<usize>,
    nbr: Vec<u32>,
    /// c_αβ = ω V_α V_β per bond (ξ_αβ = X_β − X_α is recomputed from `x`: half the memory
    /// traffic of storing it, and the force loop is bound by memory).
    c: Vec<f64>,
    /// Periodic lengths per axis (0: free), and whether any axis is periodic.
    periodic: V3,
    wrapped: bool,
    kinv: Vec<M3>,
    /// G · c_CB / tr K per point, times the point's energy weight.
    stab: Vec<f64>,
    /// Weight of each point's energy term (1; ½ at a coupled interface, see
    /// [`set_energy_weight`](Self::set_energy_weight)).
    weight: Vec<f64>,
    material: Box<dyn Material>,
    /// Scratch: H and Q = P K⁻¹ per point.
    h: Vec<M3>,
    q: Vec<M3>,
    pub force: Vec<V3>,
}

/// Why a body cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    #[error("material point {0} at {1:?} has a singular shape tensor: its horizon holds too few neighbours (increase the horizon)")]
    Singular(usize, V3),
}

impl PdBody {
    /// Builds a body of points at `x` with masses and volumes, neighbour lists within the
    /// horizon (an O(N) cell-list search), and the shape tensors.
    pub fn new(
        dim: usize,
        x: Vec<V3>,
        mass: Vec<f64>,
        volume: Vec<f64>,
        material: impl Material + 'static,
        opts: &PdOptions,
    ) -> Result<Self, BuildError> {
        let horizons = vec![opts.horizon; x.len()];
        Self::with_horizons(dim, x, mass, volume, material, opts, &horizons)
    }

    /// [`new`](Self::new) with a horizon δ_α per point (`opts.horizon` unused): α and β are
    /// neighbours when |ξ| ≤ min(δ_α, δ_β), so families stay symmetric, and the influence
    /// function takes that δ. A graded chain with δ_α the larger of α's two spacings keeps
    /// nearest-neighbour families (`peridynamics.grading`, docs/coupling.md).
    pub fn with_horizons(
        dim: usize,
        x: Vec<V3>,
        mass: Vec<f64>,
        volume: Vec<f64>,
        material: impl Material + 'static,
        opts: &PdOptions,
        horizons: &[f64],
    ) -> Result<Self, BuildError> {
        let n = x.len();
        let delta = horizons.iter().copied().fold(0.0, f64::max);
        let wrap = |mut d: V3| {
            for k in 0..3 {
                let l = opts.periodic[k];
                if l > 0.0 {
                    d[k] -= l * (d[k] / l).round();
                }
            }
            d
        };
        // Bin points into cells at least a hair wider than δ (so that points lying exactly on
        // multiples of δ cannot round two bins away from a neighbour at distance δ); periodic
        // axes get a whole number of equal bins.
        let lo = x.iter().fold([f64::INFINITY; 3], |m, p| [0, 1, 2].map(|k| m[k].min(p[k])));
        let wide = delta * (1.0 + 1e-6);
        let nbins = [0, 1, 2].map(|k| if opts.periodic[k] > 0.0 { ((opts.periodic[k] / wide).floor() as i64).max(1) } else { 0 });
        let width = [0, 1, 2].map(|k| if nbins[k] > 0 { opts.periodic[k] / nbins[k] as f64 } else { wide });
        let key = |p: &V3| {
            [0, 1, 2].map(|k| {
                let b = ((p[k] - lo[k]) / width[k]).floor() as i64;
                if nbins[k] > 0 {
                    b.rem_euclid(nbins[k])
                } else {
                    b
                }
            })
        };
        let mut bins: std::collections::HashMap<[i64; 3], Vec<u32>> = std::collections::HashMap::new();
        for (i, p) in x.iter().enumerate() {
            bins.entry(key(p)).or_default().push(i as u32);
        }
        let nb_range = |k: usize| if k < dim { -1..=1 } else { 0..=0 };
        let (mut start, mut nbr, mut c) = (vec![0usize], Vec::new(), Vec::new());
        for a in 0..n {
            let ka = key(&x[a]);
            let mut found: Vec<u32> = Vec::new();
            for i in nb_range(0) {
                for j in nb_range(1) {
                    for k in nb_range(2) {
                        let mut kb = [ka[0] + i, ka[1] + j, ka[2] + k];
                        for q in 0..3 {
                            if nbins[q] > 0 {
                                kb[q] = kb[q].rem_euclid(nbins[q]);
                            }
                        }
                        if let Some(list) = bins.get(&kb) {
                            found.extend(list);
                        }
                    }
                }
            }
            found.sort_unstable();
            found.dedup();
            for b in found {
                let b = b as usize;
                if b == a {
                    continue;
                }
                let d = wrap([0, 1, 2].map(|k| x[b][k] - x[a][k]));
                let r = d.iter().map(|v| v * v).sum::<f64>().sqrt();
                // A hair above δ so that points exactly on the horizon count.
                let delta = horizons[a].min(horizons[b]);
                if r <= delta * (1.0 + 1e-9) {
                    nbr.push(b as u32);
                    c.push(opts.influence.weight(r, delta) * volume[a] * volume[b]);
                }
            }
            start.push(nbr.len());
        }
        let modulus = material.modulus_xx();
        let mut kinv = Vec::with_capacity(n);
        let mut stab = Vec::with_capacity(n);
        for a in 0..n {
            let mut k = ZERO;
            for e in start[a]..start[a + 1] {
                let d = wrap([0, 1, 2].map(|q| x[nbr[e] as usize][q] - x[a][q]));
                add_outer(&mut k, c[e] / volume[a], d, d);
            }
            kinv.push(inverse(&k, dim).ok_or(BuildError::Singular(a, x[a]))?);
            stab.push(opts.stabilization * modulus / trace(&k));
        }
        Ok(PdBody {
            dim,
            u: vec![[0.0; 3]; n],
            v: vec![[0.0; 3]; n],
            force: vec![[0.0; 3]; n],
            h: vec![ZERO; n],
            q: vec![ZERO; n],
            x,
            mass,
            volume,
            start,
            nbr,
            c,
            periodic: opts.periodic,
            wrapped: opts.periodic.iter().any(|&l| l > 0.0),
            kinv,
            stab,
            weight: vec![1.0; n],
            material: Box::new(material),
        })
    }

    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Neighbour count of point `a`.
    pub fn neighbours(&self, a: usize) -> usize {
        self.start[a + 1] - self.start[a]
    }

    /// Number of bonds (each pair counted from both ends).
    pub fn bonds(&self) -> usize {
        self.nbr.len()
    }

    /// The body's Cauchy–Born material.
    pub fn material(&self) -> &dyn Material {
        self.material.as_ref()
    }

    /// Weights point `a`'s energy term w V_a W(F_a) (and its stabilisation): the coupled run puts
    /// ½ on the PD end point of the T ↔ M interface, whose other half the interface bond carries
    /// (docs/design.md section 2). F, K and the neighbours' weights are unchanged.
    pub fn set_energy_weight(&mut self, a: usize, w: f64) {
        self.stab[a] *= w / self.weight[a];
        self.weight[a] = w;
    }

    /// The energy weights that make a 1-D body of nearest-neighbour families, uniform from
    /// some point on, exact under uniform strain at its lower end (where the T ↔ M interface
    /// bond carries the gap): (point, weight) for the points before the uniform part.
    ///
    /// Point α's term (Eq. 22 with the stabilisation) is w_α V_α [W(H_α) + E_s,α], with
    /// H_α = Σ_β c_αβ ξ Δu K_α⁻¹ / V_α (Eq. 7): under a uniform strain ε every H is ε, and the
    /// force on point j is −P Σ_α w_α V_α ∂H_α/∂u_j. It vanishes for every j when each bond
    /// αβ of length s gets w_α c_αβ s² K_α⁻¹ + w_β c_βα s² K_β⁻¹ = A s, A s being the bond's
    /// share of the volume; a uniform chain has c s² K⁻¹ = V/2 at each end, and so w = 1.
    /// Solved from the uniform part down to the end point, whose lower side is the interface
    /// bond's: w = ½ there on a uniform chain (docs/design.md section 2). With G = 1 the
    /// weighted body is then the local Cauchy–Born chain, springs E A / s between neighbours
    /// (docs/coupling.md, "The junction floor").
    pub fn chain_end_weights(&self) -> Result<Vec<(usize, f64)>, String> {
        if self.dim != 1 {
            return Err("end weights are the 1-D chain's".into());
        }
        let mut order: Vec<usize> = (0..self.len()).collect();
        order.sort_by(|&a, &b| self.x[a][0].total_cmp(&self.x[b][0]));
        let n = order.len();
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs());
        let s = |j: usize| self.x[order[j + 1]][0] - self.x[order[j]][0];
        let v = |j: usize| self.volume[order[j]];
        let uniform = |j: usize| {
            j + 2 < n && close(s(j - 1), s(j)) && close(s(j), s(j + 1)) && [j, j + 1, j + 2].iter().all(|&i| close(v(j - 1), v(i)))
        };
        let start = (1..n).find(|&j| uniform(j)).ok_or("the chain has no uniform part of four points")?;
        // α's share of bond αβ at weight 1: c_αβ s² K_α⁻¹.
        let share = |j: usize, k: usize| {
            let (a, b) = (order[j], order[k]);
            let e = (self.start[a]..self.start[a + 1]).find(|&e| self.nbr[e] as usize == b).expect("neighbours");
            self.c[e] * s(j.min(k)).powi(2) * self.kinv[a][0][0]
        };
        for j in 0..=start {
            let want = [j.checked_sub(1), Some(j + 1)].into_iter().flatten().map(|k| order[k]).collect::<Vec<_>>();
            let mut got: Vec<usize> = self.nbr[self.start[order[j]]..self.start[order[j] + 1]].iter().map(|&b| b as usize).collect();
            got.sort_by(|&a, &b| self.x[a][0].total_cmp(&self.x[b][0]));
            if got != want {
                return Err(format!(
                    "point {} at x = {:.3} Å has {} neighbours, not its two nearest",
                    order[j],
                    self.x[order[j]][0],
                    got.len()
                ));
            }
        }
        let area = v(start) / s(start);
        let mut w = vec![1.0; start + 1];
        for j in (0..start).rev() {
            w[j] = (area * s(j) - w[j + 1] * share(j + 1, j)) / share(j, j + 1);
        }
        Ok((0..start).map(|j| (order[j], w[j])).collect())
    }

    /// Heap bytes of the neighbour lists and per-bond data (ξ, c, neighbour index).
    pub fn bond_bytes(&self) -> usize {
        use std::mem::size_of_val;
        size_of_val(&self.start[..]) + size_of_val(&self.nbr[..]) + size_of_val(&self.c[..])
    }

    /// Heap bytes of the whole body (bonds and per-point state).
    pub fn heap_bytes(&self) -> usize {
        use std::mem::size_of_val;
        let points = size_of_val(&self.x[..]) * 4 + size_of_val(&self.mass[..]) * 3 + size_of_val(&self.kinv[..]) * 3;
        self.bond_bytes() + points
    }

    /// Reference bond ξ = X_b − X_a (nearest image on periodic axes).
    #[inline(always)]
    fn xi(&self, a: usize, b: usize) -> V3 {
        let (xa, xb) = (&self.x[a], &self.x[b]);
        let mut d = [xb[0] - xa[0], xb[1] - xa[1], xb[2] - xa[2]];
        if self.wrapped {
            for (k, l) in self.periodic.iter().enumerate() {
                if *l > 0.0 {
                    d[k] -= l * (d[k] / l).round();
                }
            }
        }
        d
    }

    /// Displacement gradient H_α = F_α − I = Σ_β ω V_β Δu ⊗ ξ K_α⁻¹ (Eq. 7 in displacements).
    pub fn displacement_gradient(&self, a: usize) -> M3 {
        self.gradient_of(a, &self.u)
    }

    /// H_α of the displacements `u`.
    fn gradient_of(&self, a: usize, u: &[V3]) -> M3 {
        match self.dim {
            1 => self.gradient::<1>(a, u),
            2 => self.gradient::<2>(a, u),
            _ => self.gradient::<3>(a, u),
        }
    }

    /// [`displacement_gradient`](Self::displacement_gradient) in `D` dimensions (the hot
    /// loop: components beyond D are zero and skipped).
    #[inline(always)]
    fn gradient<const D: usize>(&self, a: usize, u: &[V3]) -> M3 {
        let mut n = ZERO;
        let ua = u[a];
        let range = self.start[a]..self.start[a + 1];
        for (&b, &c) in self.nbr[range.clone()].iter().zip(&self.c[range]) {
            let b = b as usize;
            let (xi, ub) = (self.xi(a, b), &u[b]);
            for i in 0..D {
                let du = c * (ub[i] - ua[i]);
                for j in 0..D {
                    n[i][j] += du * xi[j];
                }
            }
        }
        let inv_v = 1.0 / self.volume[a];
        let mut h = ZERO;
        let k = &self.kinv[a];
        for i in 0..D {
            for j in 0..D {
                h[i][j] = inv_v * (0..D).map(|m| n[i][m] * k[m][j]).sum::<f64>();
            }
        }
        h
    }

    /// f_α = Σ_β c_αβ [(A_α + A_β) ξ + G (s_α + s_β) Δu] in `D` dimensions.
    #[inline(always)]
    fn point_force<const D: usize>(&self, a: usize) -> V3 {
        let (qa, sa, ua) = (&self.q[a], self.stab[a], self.u[a]);
        let mut acc = [0.0; 3];
        let range = self.start[a]..self.start[a + 1];
        for (&b, &c) in self.nbr[range.clone()].iter().zip(&self.c[range]) {
            let b = b as usize;
            let (qb, ub, xi) = (&self.q[b], &self.u[b], self.xi(a, b));
            let s = sa + self.stab[b];
            for k in 0..D {
                let mut m = s * (ub[k] - ua[k]);
                for j in 0..D {
                    m += (qa[k][j] + qb[k][j]) * xi[j];
                }
                acc[k] += c * m;
            }
        }
        acc
    }

    /// Computes `force` (eV/Å per point) from the current displacements. Two parallel passes
    /// over the points: H_α and A_α = P(H_α) K_α⁻¹ − G s_α H_α, then
    /// f_α = Σ_β c_αβ [(A_α + A_β) ξ + G (s_α + s_β) Δu] (the module's formula, regrouped).
    pub fn compute_forces(&mut self) {
        if self.dim == 1 {
            return self.compute_forces_chain();
        }
        let (mut h, mut q) = (std::mem::take(&mut self.h), std::mem::take(&mut self.q));
        let mut force = std::mem::take(&mut self.force);
        let gradient = |a: usize, (h, q): (&mut M3, &mut M3)| {
            *h = self.displacement_gradient(a);
            let p = self.material.stress(h);
            let (k, s, w) = (&self.kinv[a], self.stab[a], self.weight[a]);
            let pk = mat_mul(&p, k);
            for i in 0..3 {
                for j in 0..3 {
                    q[i][j] = w * pk[i][j] - s * h[i][j];
                }
            }
        };
        // Small bodies (a 1-D macro region) stay on the calling thread: handing a few hundred
        // points to rayon's pool costs more than the work and, on a 2-core machine, its
        // spinning workers take CPU from LAMMPS.
        if self.len() < PARALLEL_MIN {
            h.iter_mut().zip(q.iter_mut()).enumerate().for_each(|(a, hq)| gradient(a, hq));
        } else {
            h.par_iter_mut().zip(q.par_iter_mut()).enumerate().with_min_len(CHUNK).for_each(|(a, hq)| gradient(a, hq));
        }
        (self.h, self.q) = (h, q);
        let point = |a: usize| match self.dim {
            1 => self.point_force::<1>(a),
            2 => self.point_force::<2>(a),
            _ => self.point_force::<3>(a),
        };
        if self.len() < PARALLEL_MIN {
            force.iter_mut().enumerate().for_each(|(a, f)| *f = point(a));
        } else {
            force.par_iter_mut().enumerate().with_min_len(CHUNK).for_each(|(a, f)| *f = point(a));
        }
        self.force = force;
    }

    /// [`compute_forces`](Self::compute_forces) of a 1-D body, in scalars: H, P and Q have
    /// one component (a 1-D body is a few hundred points, so this runs serially), and the
    /// stress is the material's uniaxial [`Material::stress_xx`]. A third of the 3 × 3 path's
    /// cost, which the coupled chain pays every macro step.
    fn compute_forces_chain(&mut self) {
        let wrap = |d: f64| if self.periodic[0] > 0.0 { d - self.periodic[0] * (d / self.periodic[0]).round() } else { d };
        for a in 0..self.len() {
            let ua = self.u[a][0];
            let range = self.start[a]..self.start[a + 1];
            let mut n = 0.0;
            for (&b, &c) in self.nbr[range.clone()].iter().zip(&self.c[range]) {
                let b = b as usize;
                n += c * (self.u[b][0] - ua) * wrap(self.x[b][0] - self.x[a][0]);
            }
            let h = n * self.kinv[a][0][0] / self.volume[a];
            let p = self.material.stress_xx(h);
            self.h[a][0][0] = h;
            self.q[a][0][0] = self.weight[a] * p * self.kinv[a][0][0] - self.stab[a] * h;
        }
        for a in 0..self.len() {
            let (qa, sa, ua) = (self.q[a][0][0], self.stab[a], self.u[a][0]);
            let range = self.start[a]..self.start[a + 1];
            let mut f = 0.0;
            for (&b, &c) in self.nbr[range.clone()].iter().zip(&self.c[range]) {
                let b = b as usize;
                let xi = wrap(self.x[b][0] - self.x[a][0]);
                f += c * ((qa + self.q[b][0][0]) * xi + (sa + self.stab[b]) * (self.u[b][0] - ua));
            }
            self.force[a] = [f, 0.0, 0.0];
        }
    }

    /// Potential energy above the undeformed body: Σ V (W(F) − W(I)) + stabilisation energy.
    /// Uses H from the last [`compute_forces`](Self::compute_forces).
    pub fn potential_energy(&self) -> f64 {
        self.energy_sum(&self.u, |a| self.h[a])
    }

    /// The potential energy at displacements `u` (H computed from them): a diagnostic that
    /// needs no force evaluation, for a state kept aside (a coupled run's last macro step).
    pub fn potential_energy_at(&self, u: &[V3]) -> f64 {
        self.energy_sum(u, |a| self.gradient_of(a, u))
    }

    fn energy_sum(&self, u: &[V3], h_of: impl Fn(usize) -> M3 + Sync) -> f64 {
        let point = |a: usize| {
            let h = h_of(a);
            let mut z2 = 0.0;
            for e in self.start[a]..self.start[a + 1] {
                let b = self.nbr[e] as usize;
                let hx = mat_vec(&h, self.xi(a, b));
                z2 += self.c[e] * (0..3).map(|k| (u[b][k] - u[a][k] - hx[k]).powi(2)).sum::<f64>();
            }
            self.weight[a] * self.volume[a] * self.material.energy(&h) + 0.5 * self.stab[a] * z2
        };
        if self.len() < PARALLEL_MIN {
            (0..self.len()).map(point).sum()
        } else {
            (0..self.len()).into_par_iter().map(point).sum()
        }
    }

    /// Kinetic energy Σ ½ M v² (eV).
    pub fn kinetic_energy(&self) -> f64 {
        kinetic_energy(&self.mass, &self.v)
    }

    /// Total momentum Σ M v (g/mol·Å/ps).
    pub fn momentum(&self) -> V3 {
        let mut p = [0.0; 3];
        for (m, v) in self.mass.iter().zip(&self.v) {
            for k in 0..3 {
                p[k] += m * v[k];
            }
        }
        p
    }

    /// Acceleration of point `a` from the last forces (Å/ps²).
    #[inline]
    pub fn acceleration(&self, a: usize) -> V3 {
        let (f, c) = (self.force[a], FTM2V / self.mass[a]);
        [f[0] * c, f[1] * c, f[2] * c]
    }
}

/// Σ ½ M v² (eV) of points with masses `mass` and velocities `v`.
pub fn kinetic_energy(mass: &[f64], v: &[V3]) -> f64 {
    mass.iter().zip(v).map(|(m, v)| crate::units::kinetic_energy(*m, v.iter().map(|c| c * c).sum())).sum()
}
