//! Linear Cauchy–Born simplices of D + 1 nodes in D dimensions: triangles in the plane (M's mesh
//! and the 2-D seam), tetrahedra in a solid. An element's deformation is exactly affine,
//! F_e = I + Σ_a u_a ⊗ ∇N_a, its energy V_e W(F_e), and its nodal forces
//! f_a = −V_e P(F_e) ∇N_a with P = ∂W/∂F (Eq. 22): the local, δ = h limit of Cauchy–Born PD
//! (the force density L of Eqs. 24–25 becomes the divergence of P over the elements). Under any
//! uniform F every element has F_e = F, so the force on a node the mesh surrounds is
//! −P(F) Σ_e V_e ∇N_a^e = 0: no ghost forces.
//!
//! Vectors are `[f64; 3]`; a simplex reads and writes the first D components only.

use std::collections::HashMap;

use crate::peridynamics::Material;
use crate::tensor::{M3, V3, ZERO};

/// One linear simplex: its nodes, reference D-volume (area in 2-D) and shape-function
/// gradients ∇N_a.
#[derive(Debug, Clone)]
pub struct Simplex<const D: usize, const N: usize> {
    pub nodes: [usize; N],
    pub volume: f64,
    pub grad: [[f64; D]; N],
}

/// Linear Cauchy–Born simplices over one node array: E = Σ_e V_e W(F_e).
#[derive(Debug, Clone)]
pub struct Simplices<const D: usize, const N: usize> {
    pub simplices: Vec<Simplex<D, N>>,
}

/// The plane's elements: triangles.
pub type Triangle = Simplex<2, 3>;
pub type CbTriangles = Simplices<2, 3>;
/// A solid's elements: tetrahedra.
pub type Tetrahedron = Simplex<3, 4>;
pub type CbTetrahedra = Simplices<3, 4>;

/// A simplex whose edges do not span a positively oriented D-volume.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "simplex {nodes:?} is inverted or flat (reference volume {volume:e} Å^D): its nodes must be counter-clockwise (right-handed in 3-D)"
)]
pub struct Inverted {
    pub nodes: Vec<usize>,
    pub volume: f64,
}

/// The shape-function gradients of a simplex from its reference edges, for the dimensions that
/// have elements (the plane and the solid).
pub trait Shape<const D: usize, const N: usize> {
    /// det [e_1 … e_D] and the gradients ∇N_0 … ∇N_D: ∇N_1 … ∇N_D are the rows of the edge
    /// matrix's inverse and ∇N_0 = −Σ_k ∇N_k.
    fn gradients(edges: &[V3; D]) -> (f64, [[f64; D]; N]);
    /// The reference volume of a simplex of determinant `det`: det / D!.
    const VOLUME_PER_DET: f64;
}

/// The dimension D as a type, for [`Shape`].
pub struct Dim<const D: usize>;

impl Shape<2, 3> for Dim<2> {
    fn gradients([e1, e2]: &[V3; 2]) -> (f64, [[f64; 2]; 3]) {
        let det = e1[0] * e2[1] - e1[1] * e2[0];
        let g1 = [e2[1] / det, -e2[0] / det];
        let g2 = [-e1[1] / det, e1[0] / det];
        let g0 = [-g1[0] - g2[0], -g1[1] - g2[1]];
        (det, [g0, g1, g2])
    }
    const VOLUME_PER_DET: f64 = 0.5;
}

impl Shape<3, 4> for Dim<3> {
    fn gradients([a, b, c]: &[V3; 3]) -> (f64, [[f64; 3]; 4]) {
        // The rows of [a b c]⁻¹ (columns a, b, c) are (b × c, c × a, a × b) / det.
        let cross = |u: &V3, v: &V3| [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
        let (bc, ca, ab) = (cross(b, c), cross(c, a), cross(a, b));
        let det = a[0] * bc[0] + a[1] * bc[1] + a[2] * bc[2];
        let rows = [bc, ca, ab].map(|r| r.map(|x| x / det));
        let g0 = std::array::from_fn(|j| -rows[0][j] - rows[1][j] - rows[2][j]);
        (det, [g0, rows[0], rows[1], rows[2]])
    }
    const VOLUME_PER_DET: f64 = 1.0 / 6.0;
}

impl<const D: usize, const N: usize> Default for Simplices<D, N> {
    fn default() -> Self {
        Simplices { simplices: Vec::new() }
    }
}

impl<const D: usize, const N: usize> Simplices<D, N>
where
    Dim<D>: Shape<D, N>,
{
    /// Adds the simplex `nodes` with reference edges e_k = X_k − X_0 (given as vectors, so that
    /// periodic images need no positions); it must be positively oriented.
    pub fn push(&mut self, nodes: [usize; N], edges: [V3; D]) -> Result<(), Inverted> {
        let (det, grad) = <Dim<D> as Shape<D, N>>::gradients(&edges);
        let scale = edges.iter().map(|e| e[..D].iter().map(|x| x * x).sum::<f64>()).fold(0.0, f64::max).powf(0.5 * D as f64);
        let volume = <Dim<D> as Shape<D, N>>::VOLUME_PER_DET * det;
        if det.is_nan() || det <= 1e-9 * scale {
            return Err(Inverted { nodes: nodes.to_vec(), volume });
        }
        self.simplices.push(Simplex { nodes, volume, grad });
        Ok(())
    }
}

impl Simplices<3, 4> {
    /// Kuhn's subdivision of a block of n₀ × n₁ × n₂ cubes of edge `h`: each cube cut into the
    /// six tetrahedra around its main diagonal, one per path 0 → e_a → e_a + e_b → (1, 1, 1)
    /// along its edges (conforming across faces, and centrally symmetric about every node).
    /// The nodes are the grid's points [i, j, k] h, i slowest: n_d + 1 per axis, or n_d on a
    /// `periodic` block, whose opposite faces are one (the cubes at its far faces close onto the
    /// first nodes; the edges stay the unwrapped vectors).
    pub fn kuhn(n: [usize; 3], h: f64, periodic: bool) -> (Vec<V3>, Self) {
        let m = n.map(|c| if periodic { c } else { c + 1 });
        let id = |c: [usize; 3]| ((c[0] % m[0]) * m[1] + c[1] % m[1]) * m[2] + c[2] % m[2];
        let x: Vec<V3> =
            (0..m[0]).flat_map(|i| (0..m[1]).flat_map(move |j| (0..m[2]).map(move |k| [i, j, k].map(|c| c as f64 * h)))).collect();
        let mut mesh = Self::default();
        for corner in (0..n[0]).flat_map(|i| (0..n[1]).flat_map(move |j| (0..n[2]).map(move |k| [i, j, k]))) {
            for perm in [[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]] {
                let mut step = [0usize; 3];
                let (mut nodes, mut edges) = ([id(corner); 4], [[0.0; 3]; 3]);
                for (s, &axis) in perm.iter().enumerate() {
                    step[axis] = 1;
                    nodes[s + 1] = id(std::array::from_fn(|d| corner[d] + step[d]));
                    edges[s] = step.map(|c| c as f64 * h);
                }
                // The edges' determinant is the permutation's sign: an odd one is left-handed,
                // and two nodes swapped orient it.
                let inversions = (perm[0] > perm[1]) as usize + (perm[0] > perm[2]) as usize + (perm[1] > perm[2]) as usize;
                if inversions % 2 == 1 {
                    nodes.swap(2, 3);
                    edges.swap(1, 2);
                }
                mesh.push(nodes, edges).expect("a Kuhn tetrahedron, oriented");
            }
        }
        (x, mesh)
    }
}

impl<const D: usize, const N: usize> Simplices<D, N> {
    pub fn len(&self) -> usize {
        self.simplices.len()
    }

    pub fn is_empty(&self) -> bool {
        self.simplices.is_empty()
    }

    /// Displacement gradient H = F − I of simplex `t` (the D × D block of an M3).
    pub fn gradient(&self, t: usize, u: &[V3]) -> M3 {
        let s = &self.simplices[t];
        let mut h = ZERO;
        for (a, g) in s.nodes.iter().zip(&s.grad) {
            for i in 0..D {
                for j in 0..D {
                    h[i][j] += u[*a][i] * g[j];
                }
            }
        }
        h
    }

    /// Energy Σ V_e (W(F_e) − W(I)) (eV).
    pub fn energy(&self, material: &dyn Material, u: &[V3]) -> f64 {
        (0..self.len()).map(|t| self.simplices[t].volume * material.energy(&self.gradient(t, u))).sum()
    }

    /// Adds f_a = −Σ_e V_e P(F_e) ∇N_a to `force` and returns the energy.
    pub fn energy_forces(&self, material: &dyn Material, u: &[V3], force: &mut [V3]) -> f64 {
        self.accumulate(material, u, force, true)
    }

    /// The forces alone (the energy costs as much again, and the step needs it only at samples).
    pub fn forces(&self, material: &dyn Material, u: &[V3], force: &mut [V3]) {
        self.accumulate(material, u, force, false);
    }

    pub(crate) fn accumulate(&self, material: &dyn Material, u: &[V3], force: &mut [V3], with_energy: bool) -> f64 {
        let mut e = 0.0;
        for t in 0..self.len() {
            let h = self.gradient(t, u);
            let s = &self.simplices[t];
            if with_energy {
                e += s.volume * material.energy(&h);
            }
            let p = material.stress(&h);
            for (a, g) in s.nodes.iter().zip(&s.grad) {
                for i in 0..D {
                    let pg = (1..D).fold(p[i][0] * g[0], |sum, j| sum + p[i][j] * g[j]);
                    force[*a][i] -= s.volume * pg;
                }
            }
        }
        e
    }

    /// Every edge (a, b), a < b, with the number of simplices that have it and their summed
    /// volume.
    pub fn edges(&self) -> HashMap<(usize, usize), (usize, f64)> {
        let mut out: HashMap<(usize, usize), (usize, f64)> = HashMap::new();
        for s in &self.simplices {
            for k in 0..N {
                for l in k + 1..N {
                    let (a, b) = (s.nodes[k], s.nodes[l]);
                    let e = out.entry((a.min(b), a.max(b))).or_default();
                    e.0 += 1;
                    e.1 += s.volume;
                }
            }
        }
        out
    }

    /// Nodes on the mesh's boundary (n nodes): those of every facet (D nodes) that only one
    /// simplex has.
    pub fn boundary_nodes(&self, n: usize) -> Vec<bool> {
        let mut facets: HashMap<Vec<usize>, usize> = HashMap::new();
        for s in &self.simplices {
            for skip in 0..N {
                let mut f: Vec<usize> = (0..N).filter(|&k| k != skip).map(|k| s.nodes[k]).collect();
                f.sort_unstable();
                *facets.entry(f).or_default() += 1;
            }
        }
        let mut out = vec![false; n];
        for f in facets.iter().filter(|(_, &count)| count == 1).map(|(f, _)| f) {
            f.iter().for_each(|&a| out[a] = true);
        }
        out
    }

    /// Lumped volume per node, Σ_e V_e / (D + 1) over the simplices at the node (n nodes).
    pub fn lumped_volumes(&self, n: usize) -> Vec<f64> {
        let mut out = vec![0.0; n];
        for s in &self.simplices {
            for a in s.nodes {
                out[a] += s.volume / N as f64;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::{Lattice, LatticeKind};
    use crate::material::AnalyticPotential;
    use crate::peridynamics::CauchyBorn;

    /// fcc with wave1d's Morse, first shell only (a0 = 2.878 Å): a 3-D Cauchy–Born material the
    /// tetrahedra did not make.
    fn fcc() -> CauchyBorn {
        let a0 = 2.878;
        CauchyBorn::new(
            AnalyticPotential::Morse { d: 0.0965, a: 2.71, r0: a0, cutoff: 1.5 * a0 }.build(),
            &Lattice::new(LatticeKind::Fcc, a0),
        )
    }

    /// A free block of n³ cubes of edge h in Kuhn's subdivision.
    fn block(n: usize, h: f64) -> (Vec<V3>, CbTetrahedra) {
        CbTetrahedra::kuhn([n; 3], h, false)
    }

    /// The patch test in 3-D: under u = H X every tetrahedron's gradient is H (to 1e-14), the
    /// block's energy is V W(H) (to 1e-12 relative) and every node off the block's surface
    /// feels no force (to 1e-12 of |P| h², the force one element's stress makes); the volumes
    /// tile the block. The material is fcc Cauchy–Born, computed by the lattice sum, not here.
    #[test]
    fn tetrahedra_pass_the_patch_test_under_a_general_strain() {
        let (n, h) = (3, 5.0);
        let (x, mesh) = block(n, h);
        let total: f64 = mesh.simplices.iter().map(|s| s.volume).sum();
        assert!((total - (n as f64 * h).powi(3)).abs() < 1e-9, "volume {total}");
        let mut hm = ZERO;
        for (i, row) in [[2e-3, -1e-3, 5e-4], [7e-4, -1.5e-3, 1e-3], [-4e-4, 2e-4, 3e-3]].iter().enumerate() {
            hm[i] = *row;
        }
        let u: Vec<V3> = x.iter().map(|p| std::array::from_fn(|i| (0..3).map(|j| hm[i][j] * p[j]).sum())).collect();
        for t in 0..mesh.len() {
            let g = mesh.gradient(t, &u);
            assert!((0..3).all(|i| (0..3).all(|j| (g[i][j] - hm[i][j]).abs() < 1e-14)), "tetrahedron {t}: {g:?}");
        }
        let cb = fcc();
        let mut f = vec![[0.0; 3]; x.len()];
        let e = mesh.energy_forces(&cb, &u, &mut f);
        let want = total * cb.energy(&hm);
        assert!((e - want).abs() < 1e-12 * want.abs(), "{e} vs {want}");
        let p = cb.stress(&hm);
        let scale = p.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs())) * h * h;
        let surface = mesh.boundary_nodes(x.len());
        let inner = (0..x.len()).filter(|&a| !surface[a]);
        assert_eq!(inner.clone().count(), (n - 1).pow(3), "the boundary is the block's surface");
        let worst = inner.map(|a| f[a].iter().fold(0.0f64, |m, v| m.max(v.abs()))).fold(0.0, f64::max);
        assert!(worst < 1e-12 * scale, "ghost force {worst:e} against {scale:e}");
    }

    /// The forces are −∂E/∂u: central differences of the energy (ε = 1e-6 Å) at a random state
    /// of 1 % strains, to 1e-6 of the largest force (the differences' O(ε²) truncation).
    #[test]
    fn tetrahedra_forces_are_the_energy_gradient() {
        let (x, mesh) = block(2, 4.0);
        let mut seed = 5u64;
        let mut rand = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let u: Vec<V3> = x.iter().map(|_| [0.04 * rand(), 0.04 * rand(), 0.04 * rand()]).collect();
        let cb = fcc();
        let mut f = vec![[0.0; 3]; x.len()];
        mesh.forces(&cb, &u, &mut f);
        let largest = f.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        let eps = 1e-6;
        for a in [0, 7, 13, x.len() - 1] {
            for d in 0..3 {
                let mut up = u.clone();
                up[a][d] += eps;
                let mut down = u.clone();
                down[a][d] -= eps;
                let fd = -(mesh.energy(&cb, &up) - mesh.energy(&cb, &down)) / (2.0 * eps);
                assert!((fd - f[a][d]).abs() < 1e-6 * largest, "node {a}, {d}: {fd:e} vs {:e}", f[a][d]);
            }
        }
    }

    #[test]
    fn a_left_handed_tetrahedron_is_refused() {
        let mut mesh = CbTetrahedra::default();
        let err = mesh.push([0, 1, 2, 3], [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]).unwrap_err();
        assert!(err.volume < 0.0 && err.nodes == [0, 1, 2, 3], "{err}");
        assert!(mesh.push([0, 1, 2, 3], [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]).is_ok());
        assert!((mesh.simplices[0].volume - 1.0 / 6.0).abs() < 1e-15);
    }
}
