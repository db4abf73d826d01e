//! M's mesh as the bonds it is (docs/join2d.md section 12): for a nearest-neighbour pair
//! potential on the triangular lattice, a super-lattice triangle's edges lie along the lattice's
//! bond directions, so F R_j = (a0/h) ℓ_j for its three edges ℓ_j and
//! A_e W(F_e) = (A_e/Ω₀) Σ_j φ((a0/h)|ℓ_j|) exactly: M's energy is Σ_edges c φ((a0/h)|ℓ|),
//! c = Σ_{e ∋ edge} A_e/Ω₀ (9 in the bulk for 3 × 3 cells). One potential evaluation per edge
//! instead of three per triangle. Exact as long as the Cauchy–Born material counts nothing
//! else: its candidate bonds must be first and second neighbours only, and no second neighbour,
//! F R = (a0/h)(ℓ_i − ℓ_k) inside a triangle, may come within the cutoff — checked at every
//! evaluation, which falls back to the triangles when one does (a strain of about 13 %).

use super::seam::CbTriangles;
use crate::peridynamics::CauchyBorn;
use crate::tensor::V3;

/// The bonds of M's mesh.
pub struct EdgeNetwork {
    /// (a, b, c, reference edge vector X_b − X_a).
    edges: Vec<(usize, usize, f64, [f64; 2])>,
    /// Each triangle's edges as (edge index, sign) in order around it.
    triangles: Vec<[(usize, f64); 3]>,
    /// a0 / h, a0 and the cutoff.
    scale: f64,
    a0: f64,
    cutoff: f64,
}

impl EdgeNetwork {
    /// The network of `mesh` for `material`, or None where it would not be exact: bonds
    /// beyond second neighbours among the material's candidates, or a triangle edge that is not
    /// a nearest-neighbour bond scaled by the same h/a0.
    pub fn new(mesh: &CbTriangles, material: &CauchyBorn) -> Option<Self> {
        let (pot, bonds, omega0) = material.parts();
        let length = |v: &[f64]| (v[0] * v[0] + v[1] * v[1]).sqrt();
        let a0 = bonds.iter().map(|b| length(b)).fold(f64::INFINITY, f64::min);
        let first: Vec<&V3> = bonds.iter().filter(|b| length(&b[..]) < a0 * (1.0 + 1e-9)).collect();
        let t0 = mesh.simplices.first()?;
        let h = {
            let (g, k) = (t0.grad[1], t0.grad[2]);
            let det = g[0] * k[1] - g[1] * k[0];
            (k[1] / det).hypot(k[0] / det)
        };
        let second = 3f64.sqrt() * a0;
        if bonds.iter().any(|b| (b[0] * b[0] + b[1] * b[1]).sqrt() > second * (1.0 + 1e-9)) {
            return None;
        }
        let mut index = std::collections::HashMap::new();
        let (mut edges, mut triangles) = (Vec::new(), Vec::new());
        for t in &mesh.simplices {
            // Edge vectors from the shape functions' gradients: ∇N_b · E_ab = 1, ∇N_c · E_ab = 0.
            let edge = |b: usize, c: usize| -> [f64; 2] {
                let (g, k) = (t.grad[b], t.grad[c]);
                let det = g[0] * k[1] - g[1] * k[0];
                [k[1] / det, -k[0] / det]
            };
            let mut tri = [(0, 0.0); 3];
            for (slot, (a, b, c)) in [(0, 1, 2), (1, 2, 0), (2, 0, 1)].into_iter().enumerate() {
                let e = edge(b, c);
                let along = |r: &&V3| {
                    (0..2).all(|d| (e[d] * a0 / h - r[d]).abs() < 1e-9 * a0) || (0..2).all(|d| (e[d] * a0 / h + r[d]).abs() < 1e-9 * a0)
                };
                if !first.iter().any(along) {
                    return None;
                }
                let (na, nb) = (t.nodes[a], t.nodes[b]);
                let (key, sign, e) = if na < nb { ((na, nb), 1.0, e) } else { ((nb, na), -1.0, [-e[0], -e[1]]) };
                let k = *index.entry(key).or_insert_with(|| {
                    edges.push((key.0, key.1, 0.0, e));
                    edges.len() - 1
                });
                edges[k].2 += t.volume / omega0;
                tri[slot] = (k, sign);
            }
            triangles.push(tri);
        }
        Some(EdgeNetwork { edges, triangles, scale: a0 / h, a0, cutoff: pot.cutoff() })
    }

    /// The rim's bonds (`docs/join2d.md` section 15): the edges of `mesh` on its free boundary
    /// (in one triangle, both nodes `free`), each with the weight of the missing triangle beyond
    /// it, which for the uniform super-lattice is the one triangle's own. The half cell beyond a
    /// free edge, whose mass the rim already carries (`body::free_edge_masses`), holds atoms
    /// bonded along the edge: these bonds are its stiffness along the edge. None as for
    /// [`new`](Self::new).
    pub fn rim(mesh: &CbTriangles, material: &CauchyBorn, free: &[bool]) -> Option<Self> {
        let mut net = Self::new(mesh, material)?;
        let edges = mesh.edges();
        net.edges.retain(|&(a, b, _, _)| edges.get(&(a, b)).is_some_and(|e| e.0 == 1) && free[a] && free[b]);
        net.triangles.clear();
        Some(net)
    }

    /// Adds a bound on each node's row sums of |stiffness| (per component, eV/Å²) about the
    /// reference to `row`: 2 c (a0/h)² (|φ''(a0)| + |φ'(a0)|/a0) per bond at both of its nodes.
    pub fn add_row_bounds(&self, material: &CauchyBorn, row: &mut [[f64; 2]]) {
        let pot = material.parts().0;
        let k = self.scale * self.scale * (pot.d2(self.a0).abs() + pot.d1(self.a0).abs() / self.a0);
        for &(a, b, c, _) in &self.edges {
            for n in [a, b] {
                row[n][0] += 2.0 * c * k;
                row[n][1] += 2.0 * c * k;
            }
        }
    }

    /// The bonds' node pairs.
    pub fn pairs(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.edges.iter().map(|e| (e.0, e.1))
    }

    /// Deformed edge vectors ℓ = E + u_b − u_a.
    fn deformed(&self, u: &[V3]) -> Vec<[f64; 2]> {
        self.edges.iter().map(|&(a, b, _, e)| [e[0] + u[b][0] - u[a][0], e[1] + u[b][1] - u[a][1]]).collect()
    }

    /// Whether a second neighbour is within the cutoff anywhere (the network then is not the
    /// triangles' energy).
    fn second_neighbour_inside(&self, l: &[[f64; 2]]) -> bool {
        let c2 = (self.cutoff / self.scale).powi(2);
        self.triangles.iter().any(|t| {
            let e: [[f64; 2]; 3] = t.map(|(k, s)| [s * l[k][0], s * l[k][1]]);
            (0..3).any(|i| {
                let (p, q) = (e[i], e[(i + 1) % 3]);
                (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) < c2
            })
        })
    }

    /// Adds the forces to `force` (when given) and returns the energy above the undeformed
    /// mesh (computed when `with_energy`), or None (nothing added) where the network is not
    /// exact.
    pub fn accumulate(&self, material: &CauchyBorn, u: &[V3], mut force: Option<&mut [V3]>, with_energy: bool) -> Option<f64> {
        let l = self.deformed(u);
        if self.second_neighbour_inside(&l) {
            return None;
        }
        let pot = material.parts().0;
        let mut e = 0.0;
        for (&(a, b, c, e0), l) in self.edges.iter().zip(&l) {
            let len = (l[0] * l[0] + l[1] * l[1]).sqrt();
            let r = self.scale * len;
            if with_energy {
                e += c * if r >= self.cutoff {
                    // A broken bond: the energy φ(a0) it no longer holds.
                    pot.energy(r) - pot.energy(self.a0)
                } else {
                    // r − a0 without the cancellation: (|ℓ|² − h²)/(|ℓ| + h).
                    let (d0, d1) = (l[0] - e0[0], l[1] - e0[1]);
                    let h = (e0[0] * e0[0] + e0[1] * e0[1]).sqrt();
                    pot.energy_delta(self.a0, self.scale * (2.0 * (e0[0] * d0 + e0[1] * d1) + d0 * d0 + d1 * d1) / (len + h))
                };
            }
            if let Some(force) = force.as_deref_mut().filter(|_| r < self.cutoff) {
                let f = c * pot.d1(r) * self.scale / len;
                for k in 0..2 {
                    force[a][k] += f * l[k];
                    force[b][k] -= f * l[k];
                }
            }
        }
        Some(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coupling::seam::macro_mesh;
    use crate::lattice::{Lattice, LatticeKind};
    use crate::material::AnalyticPotential;

    /// The network against the triangles' Cauchy–Born sums on a 12 × 12 patch of the
    /// super-lattice (h = 3 a0), at a random state of up to 0.05 Å: forces and energy to 1e-12
    /// of their scale; under a 20 % compression, where second neighbours enter the cutoff, the
    /// network declines (and the triangles compute).
    #[test]
    fn the_network_is_the_triangles() {
        let (a0, h) = (2.878, 3.0 * 2.878);
        let points: Vec<V3> = (0..12)
            .flat_map(|j| (0..12).map(move |i| [h * (i as f64 + 0.5 * (j % 2) as f64), h * 3f64.sqrt() / 2.0 * j as f64, 0.0]))
            .collect();
        let mesh = macro_mesh(&points, h, [0.0; 2]).unwrap();
        let lattice = Lattice::new(LatticeKind::Triangular, a0);
        let material = CauchyBorn::new(AnalyticPotential::Morse { d: 0.0965, a: 2.71, r0: a0, cutoff: 1.5 * a0 }.build(), &lattice);
        let net = EdgeNetwork::new(&mesh, &material).expect("the super-lattice mesh is a bond network");
        let mut seed = 7u64;
        let mut rand = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let u: Vec<V3> = points.iter().map(|_| [0.1 * rand(), 0.1 * rand(), 0.0]).collect();
        let (mut f_net, mut f_tri) = (vec![[0.0; 3]; u.len()], vec![[0.0; 3]; u.len()]);
        let e_net = net.accumulate(&material, &u, Some(&mut f_net), true).expect("small strains");
        let e_tri = mesh.energy_forces(&material, &u, &mut f_tri);
        let scale = f_tri.iter().fold(0.0f64, |m, f| m.max(f[0].abs()).max(f[1].abs()));
        let worst = f_net.iter().zip(&f_tri).fold(0.0f64, |m, (a, b)| m.max((a[0] - b[0]).abs()).max((a[1] - b[1]).abs()));
        assert!(worst < 1e-12 * scale, "forces differ by {worst} (scale {scale})");
        assert!((e_net - e_tri).abs() < 1e-12 * e_tri.abs(), "energy {e_net} against {e_tri}");
        assert_eq!(net.accumulate(&material, &u, None, true), Some(e_net), "the energy alone");
        let squeezed: Vec<V3> = points.iter().map(|p| [-0.2 * p[0], -0.2 * p[1], 0.0]).collect();
        assert!(net.accumulate(&material, &squeezed, Some(&mut f_net), false).is_none(), "second neighbours inside the cutoff");
    }
}
