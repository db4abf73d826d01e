//! What the coupled step needs of M's body ([`MacroBody`]): the 1-D correspondence PD body
//! ([`PdBody`]) or, in 2-D, the Cauchy–Born triangle mesh of the super-lattice with lumped
//! masses ([`MeshBody`], `docs/join2d.md` sections 2, 5 and 6).

use super::dispersion::LineCorrection;
use super::network::EdgeNetwork;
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
    /// Acceleration of point `a` from the last forces (Å/ps²), with the lumped mass.
    fn acceleration(&self, a: usize) -> V3 {
        let (f, c) = (self.force()[a], FTM2V / self.mass()[a]);
        [f[0] * c, f[1] * c, f[2] * c]
    }
    /// Accelerations of every point from the last forces (Å/ps²): the inverse mass matrix on
    /// the forces (lumped unless the body says otherwise).
    fn accelerations(&mut self, out: &mut Vec<V3>) {
        out.clear();
        out.extend((0..self.len()).map(|a| self.acceleration(a)));
    }
    /// Kinetic energy of velocities `v` under the body's mass matrix (eV).
    fn kinetic_energy_at(&self, v: &[V3]) -> f64 {
        crate::peridynamics::body::kinetic_energy(self.mass(), v)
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
/// (the seam's share included for M's first ring, the half cell beyond a free edge for M's
/// outer ring: [`free_edge_masses`]), and optionally the dispersion-corrected inverse mass of
/// [`MassCorrection`].
pub struct MeshBody {
    pub x: Vec<V3>,
    pub u: Vec<V3>,
    pub v: Vec<V3>,
    pub mass: Vec<f64>,
    pub force: Vec<V3>,
    pub mesh: CbTriangles,
    material: CauchyBorn,
    correction: Option<MassCorrection>,
    /// The per-line dispersion correction (`coupling::dispersion`).
    lines: Option<LineCorrection>,
    /// The mesh as bonds, where that is exact (`coupling::network`).
    network: Option<EdgeNetwork>,
    /// The rim's bonds along M's free edges (`EdgeNetwork::rim`).
    rim: Option<EdgeNetwork>,
    /// Scratch of the corrected inverse mass.
    scratch: [Vec<V3>; 2],
}

/// The inverse mass matrix M̃⁻¹ = M_L⁻¹ Σ_{k ≤ 2} (−α C M_L⁻¹)^k, the mixed mass (M_L + α C)'s
/// inverse to its third term (`docs/join2d.md` section 12):
/// C = Σ_e (M_C^e − M_L^e), the consistent minus the lumped mass of each linear triangle,
/// (C w)_a = Σ_b W_ab (w_b − w_a) with W_ab = ρ Σ_{e ∋ ab} A_e / 12 over the triangles
/// with no node in `fixed` (M's first ring, whose join forces then still act through the
/// lumped mass alone). For a plane wave C M_L⁻¹ = −(1/12) Σ_j 2(1 − cos k·R_j), so
/// ω² = ω_L² (1 + α (kh)²/8 + …): α = (11/18)(1 − 1/n²) for cells of n × n atoms puts
/// back the lattice's own (k a0)² term of the longitudinal wave along the rows, which the
/// super-lattice, n times coarser, overstates n² times.
pub struct MassCorrection {
    pub alpha: f64,
    /// Edges (a, b, α W_ab).
    edges: Vec<(usize, usize, f64)>,
    /// 1 / m_a of the lumped masses.
    inv_mass: Vec<f64>,
}

impl MassCorrection {
    /// α for cells of `n` × `n` atoms on the triangular lattice.
    pub fn alpha(n: usize) -> f64 {
        11.0 / 18.0 * (1.0 - 1.0 / (n * n) as f64)
    }

    /// The correction on `mesh` of density `density` and lumped masses `mass`, on the
    /// triangles with no node in `fixed`.
    pub fn new(mesh: &CbTriangles, density: f64, mass: &[f64], fixed: &[bool], alpha: f64) -> Self {
        let mut w = std::collections::BTreeMap::new();
        for t in mesh.simplices.iter().filter(|t| t.nodes.iter().all(|&a| !fixed[a])) {
            for (p, q) in [(0, 1), (1, 2), (0, 2)] {
                let (a, b) = (t.nodes[p].min(t.nodes[q]), t.nodes[p].max(t.nodes[q]));
                *w.entry((a, b)).or_insert(0.0) += alpha * density * t.volume / 12.0;
            }
        }
        let edges = w.into_iter().map(|((a, b), w)| (a, b, w)).collect();
        MassCorrection { alpha, edges, inv_mass: mass.iter().map(|m| 1.0 / m).collect() }
    }

    /// M̃⁻¹ f × `scale` into `out`: w0 = M_L⁻¹ f, w1 = −M_L⁻¹ α C w0, w2 = −M_L⁻¹ α C w1,
    /// out = w0 + w1 + w2, the mixed mass's inverse (M_L + αC)⁻¹ to its third term (one pass
    /// along the edges per term; `scratch` holds w1 and w2).
    fn inverse_mass(&self, f: &[V3], scale: f64, out: &mut Vec<V3>, scratch: &mut [Vec<V3>; 2]) {
        let m = &self.inv_mass;
        out.clear();
        out.extend(f.iter().zip(m).map(|(f, m)| [f[0] * scale * m, f[1] * scale * m, 0.0]));
        let term = |w: &[V3], into: &mut Vec<V3>| {
            into.clear();
            into.resize(w.len(), [0.0; 3]);
            for &(a, b, wab) in &self.edges {
                for k in 0..2 {
                    let d = wab * (w[b][k] - w[a][k]);
                    into[a][k] -= d * m[a];
                    into[b][k] += d * m[b];
                }
            }
        };
        let [w1, w2] = scratch;
        term(out, w1);
        term(w1, w2);
        for ((o, a), b) in out.iter_mut().zip(w1.iter()).zip(w2.iter()) {
            o[0] += a[0] + b[0];
            o[1] += a[1] + b[1];
        }
    }

    /// ½ vᵀ M̃ v, with p = M̃ v from conjugate gradients on M̃⁻¹ p = v (M̃⁻¹ is symmetric and
    /// its spectrum lies within [1, 1 + α + α²] of the lumped one's: a handful of iterations),
    /// to a residual of 1e-7 of |v|: the energy to about that of M's (a diagnostic; the
    /// dynamics do not use it).
    fn kinetic_energy(&self, mass: &[f64], v: &[V3]) -> f64 {
        let n = v.len();
        let mut scratch = Default::default();
        let mut apply = |p: &[V3], out: &mut Vec<V3>| self.inverse_mass(p, 1.0, out, &mut scratch);
        let dot = |a: &[V3], b: &[V3]| a.iter().zip(b).map(|(a, b)| a[0] * b[0] + a[1] * b[1]).sum::<f64>();
        // Start from the mixed mass's p = (M_L + αC) v, which M̃ equals to O((αĉ)²).
        let mut p: Vec<V3> = v.iter().zip(mass).map(|(v, m)| [v[0] * m, v[1] * m, 0.0]).collect();
        for &(a, b, wab) in &self.edges {
            for k in 0..2 {
                let d = wab * (v[b][k] - v[a][k]);
                p[a][k] += d;
                p[b][k] -= d;
            }
        }
        let mut ap = Vec::new();
        apply(&p, &mut ap);
        let mut r: Vec<V3> = v.iter().zip(&ap).map(|(v, a)| [v[0] - a[0], v[1] - a[1], 0.0]).collect();
        let mut d = r.clone();
        let (mut rr, target) = (dot(&r, &r), 1e-14 * dot(v, v));
        for _ in 0..100 {
            if rr <= target {
                break;
            }
            apply(&d, &mut ap);
            let step = rr / dot(&d, &ap);
            for i in 0..n {
                for k in 0..2 {
                    p[i][k] += step * d[i][k];
                    r[i][k] -= step * ap[i][k];
                }
            }
            let next = dot(&r, &r);
            for i in 0..n {
                for k in 0..2 {
                    d[i][k] = r[i][k] + next / rr * d[i][k];
                }
            }
            rr = next;
        }
        crate::units::kinetic_energy(1.0, dot(&p, v))
    }
}

/// M's lumped masses with the half cell beyond its free edges put back (`docs/join2d.md`
/// section 13): ρ Σ_e A_e / 3 at every node the mesh surrounds (there it is the mass of the
/// node's cell, 9m), and `cell_mass[a]`, the mass of the atoms of node a's own cell, at a node
/// on the mesh's boundary. Plain lumping gives a boundary node only the mesh's share of its
/// cell (⅓–⅔ of it), which puts the mesh's free surface through the boundary nodes, half a cell
/// inside the atoms' (1.5 atom rows at a close-packed edge, h/2 at a zig-zag side): its
/// reflections come back 2 × that early. With the rim's mass on the boundary nodes the free
/// surface lies where the atoms' does (a layer that has mass but no stiffness reflects as the
/// whole layer to first order in k × its thickness). Nodes that face the atoms through a seam
/// take the seam's lumped masses afterwards.
pub fn free_edge_masses(mesh: &CbTriangles, density: f64, cell_mass: &[f64]) -> Vec<f64> {
    let n = cell_mass.len();
    let edge = mesh.boundary_nodes(n);
    mesh.lumped_volumes(n).iter().zip(&edge).zip(cell_mass).map(|((a, &e), &m)| if e { m } else { density * a }).collect()
}

impl MeshBody {
    /// The mesh `mesh` over the points `x` (at rest, undeformed) with masses `mass`.
    pub fn new(x: Vec<V3>, mesh: CbTriangles, material: CauchyBorn, mass: Vec<f64>) -> Self {
        let n = x.len();
        let network = EdgeNetwork::new(&mesh, &material);
        MeshBody {
            x,
            u: vec![[0.0; 3]; n],
            v: vec![[0.0; 3]; n],
            mass,
            force: vec![[0.0; 3]; n],
            mesh,
            material,
            correction: None,
            lines: None,
            network,
            rim: None,
            scratch: Default::default(),
        }
    }

    /// The same body with the dispersion-corrected inverse mass.
    pub fn with_correction(mut self, c: MassCorrection) -> Self {
        self.correction = Some(c);
        self
    }

    /// The same body with the rim's bonds along its free edges, between the nodes `free`
    /// (`EdgeNetwork::rim`; none for a material the bond network is not exact for).
    pub fn with_rim(mut self, free: &[bool]) -> Self {
        self.rim = EdgeNetwork::rim(&self.mesh, &self.material, free);
        self
    }

    /// The same body with the per-line dispersion correction.
    pub fn with_lines(mut self, lines: LineCorrection) -> Self {
        self.lines = Some(lines);
        self
    }

    /// α of the body's mass correction (0: lumped).
    pub fn alpha(&self) -> f64 {
        self.correction.as_ref().map_or(0.0, |c| c.alpha)
    }

    /// A bound on ω_max² (rad²/ps²) by Gershgorin's theorem on M⁻¹K: the largest row sum of
    /// |K| over the points' masses, K assembled from each triangle's stiffness (central
    /// differences of its forces at the current state, ε = 1e-6 Å) with |Σ_e K_e| ≤ Σ_e |K_e|.
    /// It is above the true ω_max² (the bulk lattice: about 8.5 against 6 bond stiffnesses).
    pub fn omega2_bound(&self) -> f64 {
        let eps = 1e-6;
        let mut row = vec![[0.0f64; 2]; self.len()];
        for tri in &self.mesh.simplices {
            let one = CbTriangles { simplices: vec![super::seam::Triangle { nodes: [0, 1, 2], ..tri.clone() }] };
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
        // The corrected inverse mass raises each mode's ω² by at most 1 + α + α² (the spectrum of
        // −M_L⁻¹ C lies within [0, 1] by Gershgorin's theorem: its rows sum to at most 12/12).
        if let Some(rim) = &self.rim {
            rim.add_row_bounds(&self.material, &mut row);
        }
        // The line correction adds at most its norm over the smallest mass (the largest
        // eigenvalue of a sum is at most the sum of the largest).
        let lines = self.lines.as_ref().map_or(0.0, |l| l.norm_bound() * FTM2V / self.mass.iter().copied().fold(f64::INFINITY, f64::min));
        (1.0 + self.alpha() + self.alpha().powi(2))
            * row.iter().zip(&self.mass).map(|(r, m)| r[0].max(r[1]) * FTM2V / m).fold(0.0, f64::max)
            + lines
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
        let fast = self.network.as_ref().and_then(|n| n.accumulate(&self.material, &self.u, Some(&mut self.force), false));
        if fast.is_none() {
            self.mesh.forces(&self.material, &self.u, &mut self.force);
        }
        if let Some(lines) = &self.lines {
            lines.accumulate(&self.u, Some(&mut self.force));
        }
        if let Some(rim) = &self.rim {
            rim.accumulate(&self.material, &self.u, Some(&mut self.force), false);
        }
    }
    fn potential_energy_at(&self, u: &[V3]) -> f64 {
        let lines = self.lines.as_ref().map_or(0.0, |l| l.accumulate(u, None));
        let rim = self.rim.as_ref().and_then(|r| r.accumulate(&self.material, u, None, true)).unwrap_or(0.0);
        lines
            + rim
            + match self.network.as_ref().and_then(|n| n.accumulate(&self.material, u, None, true)) {
                Some(e) => e,
                None => self.mesh.energy(&self.material, u),
            }
    }
    fn accelerations(&mut self, out: &mut Vec<V3>) {
        match &self.correction {
            Some(c) => c.inverse_mass(&self.force, FTM2V, out, &mut self.scratch),
            None => {
                out.clear();
                out.extend((0..self.len()).map(|a| self.acceleration(a)));
            }
        }
    }
    fn kinetic_energy_at(&self, v: &[V3]) -> f64 {
        match &self.correction {
            Some(c) => c.kinetic_energy(&self.mass, v),
            None => crate::peridynamics::body::kinetic_energy(&self.mass, v),
        }
    }
    fn material(&self) -> &dyn Material {
        &self.material
    }
    fn guard(&self, step: u64, bound: f64) -> Result<(), BlowUp> {
        guard_state("M's Cauchy–Born mesh", &self.x, &self.u, &self.v, step, bound)
    }
    fn stable_step(&mut self) -> (f64, &'static str, &'static str) {
        let how = match (&self.correction, &self.lines) {
            (Some(_), _) => "Gershgorin bound on the stiffness over the lumped masses, × 1 + α + α² for the corrected inverse mass (coupling.dispersion = \"mass\"), below the true limit",
            (None, Some(_)) => "Gershgorin bound on the mesh's stiffness over the lumped masses plus the line correction's norm over the smallest mass (coupling.dispersion = \"lines\", which lowers it: \"none\" gives the lumped mesh's), below the true limit",
            (None, None) => "Gershgorin bound on the stiffness over the lumped masses, below the true limit",
        };
        (2.0 / self.omega2_bound().sqrt(), "M mesh", how)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An nx × ny patch of the triangular lattice of spacing `h`, rows along x.
    fn patch(nx: usize, ny: usize, h: f64) -> Vec<V3> {
        let dy = h * 3f64.sqrt() / 2.0;
        (0..ny).flat_map(|j| (0..nx).map(move |i| [h * (i as f64 + 0.5 * (j % 2) as f64), dy * j as f64, 0.0])).collect()
    }
    use crate::coupling::dispersion::LineCorrection;
    use crate::coupling::seam::macro_mesh;
    use crate::lattice::{Lattice, LatticeKind};
    use crate::material::AnalyticPotential;

    const A0: f64 = 2.878;

    /// ω² of the longitudinal wave along a row of the nearest-neighbour triangular lattice of
    /// spacing `a`, springs `k` (eV/Å²) and masses `m` (g/mol), at wavenumber `q` (1/Å):
    /// (k/m) Σ_j cos²θ_j · 2(1 − cos(q a cos θ_j)), θ_j = 0°, 60°, 120° (the x–y coupling of
    /// the ±60° bonds cancels for q along x).
    fn row_l_omega2(k: f64, m: f64, a: f64, q: f64) -> f64 {
        [0.0f64, 60.0, 120.0].iter().map(|t| t.to_radians().cos()).map(|c| c * c * 2.0 * (1.0 - (q * a * c).cos())).sum::<f64>() * k * FTM2V
            / m
    }

    /// The mesh's longitudinal ω² along a row, measured: a plane wave of 1e-6 Å on a periodic
    /// super-lattice of 24 × 24 points (h = 3 a0), ω² = −Σ a·u / Σ u·u.
    fn mesh_omega2(modes: usize, corrected: bool) -> (f64, f64) {
        let h = 3.0 * A0;
        let (nx, ny) = (24usize, 24usize);
        let (lx, ly) = (nx as f64 * h, ny as f64 * h * 3f64.sqrt() / 2.0);
        let points: Vec<V3> = (0..ny)
            .flat_map(|j| (0..nx).map(move |i| [h * (i as f64 + 0.5 * (j % 2) as f64), h * 3f64.sqrt() / 2.0 * j as f64, 0.0]))
            .collect();
        let mesh = macro_mesh(&points, h, [lx, ly]).unwrap();
        let lattice = Lattice::new(LatticeKind::Triangular, A0);
        let density = 26.98 / lattice.site_volume();
        let mass: Vec<f64> = mesh.lumped_volumes(points.len()).iter().map(|a| density * a).collect();
        let pot = AnalyticPotential::Morse { d: 0.0965, a: 2.71, r0: A0, cutoff: 1.5 * A0 };
        let q = 2.0 * std::f64::consts::PI * modes as f64 / lx;
        let alpha = MassCorrection::alpha(3);
        let correction = corrected.then(|| MassCorrection::new(&mesh, density, &mass, &vec![false; points.len()], alpha));
        let mut body = MeshBody::new(points.clone(), mesh, CauchyBorn::new(pot.build(), &lattice), mass);
        if let Some(c) = correction {
            body = body.with_correction(c);
        }
        body.u = points.iter().map(|p| [1e-6 * (q * p[0]).cos(), 0.0, 0.0]).collect();
        body.compute_forces();
        let mut acc = Vec::new();
        body.accelerations(&mut acc);
        let num: f64 = acc.iter().zip(&body.u).map(|(a, u)| a[0] * u[0] + a[1] * u[1]).sum();
        let den: f64 = body.u.iter().map(|u| u[0] * u[0]).sum();
        (-num / den, q)
    }

    /// The line correction (`coupling::dispersion`) against the atoms' own lattice: plane waves on
    /// a periodic 24 × 24 super-lattice mesh (h = 3 a0), along a row (x) and across (y),
    /// longitudinal and transverse, qh from 0.26 to 2.36; ω² as the Rayleigh quotient of the
    /// body's forces (an eigenvector on these mirror lines) against the atoms' m ω² =
    /// Σ_j φ''(a0) (e_j·p)² 2(1 − cos q·a0 e_j) over the three bond lines (p the polarisation).
    /// Every line phase stays within X = 2.5, where the fit is within 1.22e-3 in ω², which then
    /// bounds each 2-D eigenvalue (Courant–Fischer; asserted: 1.3e-3); the lumped mesh errs by up
    /// to 32 % here (asserted: above 5 % at the largest qh).
    #[test]
    fn line_correction_follows_the_lattice_dispersion() {
        let h = 3.0 * A0;
        let (nx, ny) = (24usize, 24usize);
        let dy = h * 3f64.sqrt() / 2.0;
        let (lx, ly) = (nx as f64 * h, ny as f64 * dy);
        let points = patch(nx, ny, h);
        let mesh = macro_mesh(&points, h, [lx, ly]).unwrap();
        let lattice = Lattice::new(LatticeKind::Triangular, A0);
        let (m, density) = (26.98, 26.98 / lattice.site_volume());
        let pot = AnalyticPotential::Morse { d: 0.0965, a: 2.71, r0: A0, cutoff: 1.5 * A0 };
        let k = pot.build().d2(A0);
        let mass: Vec<f64> = mesh.lumped_volumes(points.len()).iter().map(|a| density * a).collect();
        let material = || CauchyBorn::new(pot.build(), &lattice);
        let lines = LineCorrection::new(&points, &mesh, h, [lx, ly], 3, &material(), &vec![false; points.len()])
            .unwrap()
            .expect("a fit for 3 × 3 cells");
        let mut corrected = MeshBody::new(points.clone(), mesh.clone(), material(), mass.clone()).with_lines(lines);
        let mut lumped = MeshBody::new(points.clone(), mesh, material(), mass);
        let omega2 = |body: &mut MeshBody, q: [f64; 2], p: [f64; 2]| {
            body.u = points.iter().map(|x| 1e-6 * (q[0] * x[0] + q[1] * x[1]).cos()).map(|c| [c * p[0], c * p[1], 0.0]).collect();
            body.compute_forces();
            let mut acc = Vec::new();
            body.accelerations(&mut acc);
            -acc.iter().zip(&body.u).map(|(a, u)| a[0] * u[0] + a[1] * u[1]).sum::<f64>()
                / body.u.iter().map(|u| u[0] * u[0] + u[1] * u[1]).sum::<f64>()
        };
        let mut worst: (f64, f64) = (0.0, 0.0);
        for (along, length, steps) in [([1.0, 0.0], lx, [1usize, 2, 4, 6, 8, 9]), ([0.0, 1.0], ly, [1, 2, 4, 6, 7, 8])] {
            for modes in steps {
                let q = along.map(|c| c * 2.0 * std::f64::consts::PI * modes as f64 / length);
                for p in [along, [-along[1], along[0]]] {
                    let atoms: f64 = [0.0f64, 60.0, 120.0]
                        .iter()
                        .map(|t| [t.to_radians().cos(), t.to_radians().sin()])
                        .map(|e| k * (e[0] * p[0] + e[1] * p[1]).powi(2) * 2.0 * (1.0 - (A0 * (q[0] * e[0] + q[1] * e[1])).cos()))
                        .sum::<f64>()
                        * FTM2V
                        / m;
                    let (c, l) = (omega2(&mut corrected, q, p) / atoms - 1.0, omega2(&mut lumped, q, p) / atoms - 1.0);
                    let qh = h * (q[0] * q[0] + q[1] * q[1]).sqrt();
                    eprintln!("q ∥ {along:?}, p {p:?}, qh = {qh:.2}: ω²/ω²_atoms − 1 = {c:+.2e} corrected, {l:+.2e} lumped");
                    worst = (worst.0.max(c.abs()), worst.1.max(l.abs()));
                }
            }
        }
        assert!(worst.0 < 1.3e-3, "corrected: {:e}", worst.0);
        assert!(worst.1 > 0.05, "lumped: {:e}", worst.1);
    }

    /// The line correction with free edges (docs/join2d.md section 16) on a free 14 × 12 patch of
    /// the super-lattice, its whole boundary a rim: the energy is a positive semi-definite
    /// quadratic form whose forces are its gradient (central differences at a random state, exact
    /// for a quadratic but for rounding: 2e-12 of the largest force; bound 1e-9), and every affine field u = c + H x,
    /// H random, has no force at any point, the boundary included, to 1e-12 of the bond-force
    /// scale φ''(a0) a0 |H| — the affine fit at each free end takes the mirror's kink out.
    #[test]
    fn free_line_ends_are_variational_and_affine_exact() {
        let h = 3.0 * A0;
        let (nx, ny) = (14usize, 12usize);
        let points = patch(nx, ny, h);
        let mesh = macro_mesh(&points, h, [0.0; 2]).unwrap();
        let lattice = Lattice::new(LatticeKind::Triangular, A0);
        let pot = AnalyticPotential::Morse { d: 0.0965, a: 2.71, r0: A0, cutoff: 1.5 * A0 };
        let rim = mesh.boundary_nodes(points.len());
        let lines = LineCorrection::new(&points, &mesh, h, [0.0; 2], 3, &CauchyBorn::new(pot.build(), &lattice), &rim)
            .unwrap()
            .expect("a fit for 3 × 3 cells");
        let mut seed = 7u64;
        let mut rand = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let forces = |u: &[V3]| {
            let mut f = vec![[0.0; 3]; u.len()];
            let e = lines.accumulate(u, Some(&mut f));
            (e, f)
        };
        let u: Vec<V3> = points.iter().map(|_| [1e-3 * rand(), 1e-3 * rand(), 0.0]).collect();
        let (e, f) = forces(&u);
        let fmax = f.iter().flat_map(|v| [v[0].abs(), v[1].abs()]).fold(0.0, f64::max);
        assert!(e > 0.0 && fmax > 0.0);
        let mut worst = 0.0f64;
        for a in (0..points.len()).step_by(7) {
            for k in 0..2 {
                let step = 1e-6;
                let (mut up, mut down) = (u.clone(), u.clone());
                up[a][k] += step;
                down[a][k] -= step;
                let numeric = -(forces(&up).0 - forces(&down).0) / (2.0 * step);
                worst = worst.max((numeric - f[a][k]).abs() / fmax);
            }
        }
        eprintln!("free line ends: −∂E/∂u against the forces, worst {worst:.1e} of the largest force");
        assert!(worst < 1e-9, "{worst:e}");
        let scale_of = |hm: [[f64; 2]; 2]| pot.build().d2(A0) * A0 * hm.iter().flatten().map(|v| v * v).sum::<f64>().sqrt();
        for _ in 0..3 {
            let hm = [[1e-3 * rand(), 1e-3 * rand()], [1e-3 * rand(), 1e-3 * rand()]];
            let c = [rand(), rand()];
            let affine: Vec<V3> =
                points.iter().map(|x| [c[0] + hm[0][0] * x[0] + hm[0][1] * x[1], c[1] + hm[1][0] * x[0] + hm[1][1] * x[1], 0.0]).collect();
            let (_, f) = forces(&affine);
            let worst = f.iter().flat_map(|v| [v[0].abs(), v[1].abs()]).fold(0.0, f64::max) / scale_of(hm);
            eprintln!("free line ends, affine field: largest force {worst:.1e} of the bond-force scale");
            assert!(worst < 1e-12, "{worst:e}");
        }
    }

    /// The rim's bonds complete M's free edges: with cells of one atom (h = a0) the mesh is the
    /// atoms' lattice itself, so with the rim's bonds (and its masses) a free patch of 12 × 10
    /// sites, close-packed rows above and below and zig-zag sides, must have the energy of the
    /// atoms' own nearest-neighbour bond sum Σ φ(|x_j − x_i|) − φ(a0), computed here from the
    /// sites: equal to 1e-12 of it at a random state of up to 0.1 Å. Without the rim, each
    /// boundary bond counts half (10 % off here; asserted: more than 5 %).
    #[test]
    fn rim_bonds_make_the_one_atom_mesh_the_lattice() {
        let (nx, ny) = (12usize, 10usize);
        let points = patch(nx, ny, A0);
        let mesh = macro_mesh(&points, A0, [0.0; 2]).unwrap();
        let lattice = Lattice::new(LatticeKind::Triangular, A0);
        let pot = AnalyticPotential::Morse { d: 0.0965, a: 2.71, r0: A0, cutoff: 1.5 * A0 };
        let material = || CauchyBorn::new(pot.build(), &lattice);
        let edge = mesh.boundary_nodes(points.len());
        let mass = vec![26.98; points.len()];
        let with = MeshBody::new(points.clone(), mesh.clone(), material(), mass.clone()).with_rim(&edge);
        let without = MeshBody::new(points.clone(), mesh, material(), mass);
        let mut seed = 3u64;
        let mut rand = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            0.2 * ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5)
        };
        let u: Vec<V3> = points.iter().map(|_| [rand(), rand(), 0.0]).collect();
        let phi = pot.build();
        let mut bonds = 0.0;
        for i in 0..points.len() {
            for j in i + 1..points.len() {
                let r0 = ((points[j][0] - points[i][0]).powi(2) + (points[j][1] - points[i][1]).powi(2)).sqrt();
                if (r0 - A0).abs() < 1e-9 {
                    let r = ((points[j][0] + u[j][0] - points[i][0] - u[i][0]).powi(2)
                        + (points[j][1] + u[j][1] - points[i][1] - u[i][1]).powi(2))
                    .sqrt();
                    bonds += phi.energy(r) - phi.energy(A0);
                }
            }
        }
        let (e_rim, e_plain) = (with.potential_energy_at(&u), without.potential_energy_at(&u));
        eprintln!("bond sum {bonds:.6e} eV; mesh with the rim {e_rim:.6e}, without {e_plain:.6e}");
        assert!((e_rim - bonds).abs() < 1e-12 * bonds.abs().max(1e-30) + 1e-15, "{e_rim} against {bonds}");
        assert!((e_plain - bonds).abs() > 0.05 * bonds.abs(), "{e_plain} against {bonds}");
    }

    /// A slab of M between two free close-packed edges, periodic along the rows: its lowest
    /// thickness mode (u_y uniform along x) against the atoms' own slab of 3N rows, whose rows
    /// form the free–free chain ω = 2 √(1.5 k/m) sin(π/(6N)) (an atom meets the next row by
    /// two bonds at 60°: 2k sin²60° = 1.5k). With the free-edge masses the mesh's chain of N
    /// point rows (1.5k and 9m per point) has the same form with its ends half a row spacing
    /// beyond the outer points, where the atoms' surface is; its mode cos(π(j + ½)/N) is exact
    /// and ω is the atoms' to 0.37 % (N = 10: the mesh's dispersion, sin(π/20)/(3 sin(π/60))).
    /// Plain lumping ends the slab at the outer points, one cell thinner: ω ≥ 10.6 % high
    /// (asserted: above 5 %; the same trial mode bounds it from above).
    #[test]
    fn free_edge_masses_put_the_free_surface_where_the_atoms_have_it() {
        let h = 3.0 * A0;
        let (nx, ny) = (12usize, 10usize);
        let dy = h * 3f64.sqrt() / 2.0;
        let points = patch(nx, ny, h);
        let mesh = macro_mesh(&points, h, [nx as f64 * h, 0.0]).unwrap();
        let lattice = Lattice::new(LatticeKind::Triangular, A0);
        let (m, density) = (26.98, 26.98 / lattice.site_volume());
        let pot = AnalyticPotential::Morse { d: 0.0965, a: 2.71, r0: A0, cutoff: 1.5 * A0 };
        let k = pot.build().d2(A0);
        let pi = std::f64::consts::PI;
        let atoms = 2.0 * (1.5 * k * FTM2V / m).sqrt() * (pi / (6.0 * ny as f64)).sin();
        // ω² = uᵀKu / uᵀMu of the trial mode (exact where it is the eigenvector).
        let omega = |mass: Vec<f64>| {
            let mut body = MeshBody::new(points.clone(), mesh.clone(), CauchyBorn::new(pot.build(), &lattice), mass);
            body.u = points.iter().map(|p| [0.0, 1e-6 * (pi * (p[1] / dy + 0.5) / ny as f64).cos(), 0.0]).collect();
            body.compute_forces();
            let ku: f64 = -body.force.iter().zip(&body.u).map(|(f, u)| f[1] * u[1]).sum::<f64>();
            let mu: f64 = body.mass.iter().zip(&body.u).map(|(m, u)| m * u[1] * u[1]).sum();
            (ku / mu * FTM2V).sqrt()
        };
        let masses = free_edge_masses(&mesh, density, &vec![9.0 * m; points.len()]);
        let lumped: Vec<f64> = mesh.lumped_volumes(points.len()).iter().map(|a| density * a).collect();
        // Inside, the two agree (9m); on the two free rows the lumped mass is half a cell.
        for (a, p) in points.iter().enumerate() {
            let outer = p[1] < 1e-9 || p[1] > dy * (ny - 1) as f64 - 1e-9;
            assert!((lumped[a] / (9.0 * m) - if outer { 0.5 } else { 1.0 }).abs() < 1e-12, "lumped mass at {p:?}: {}", lumped[a]);
            assert!((masses[a] / (9.0 * m) - 1.0).abs() < 1e-12);
        }
        let (edge, plain) = (omega(masses) / atoms - 1.0, omega(lumped) / atoms - 1.0);
        eprintln!("slab of {ny} point rows: ω/ω_atoms − 1 = {edge:.3e} with the free-edge masses, {plain:.3e} lumped");
        let expected = (pi / 20.0).sin() / (3.0 * (pi / 60.0).sin()) - 1.0;
        assert!((edge - expected).abs() < 1e-6, "free-edge masses: {edge:e}, the mesh's own dispersion {expected:e}");
        assert!(edge.abs() < 0.01 && plain > 0.05, "free-edge masses {edge:e}, lumped {plain:e}");
    }

    /// The lumped mesh is the lattice of spacing h = 3 a0 with springs φ''(a0) and masses 9m
    /// (docs/join2d.md section 12): its ω² matches that formula to 1e-6. The corrected inverse
    /// mass multiplies it by 1 + (α/12) Σ_j 2(1 − cos(q h cos θ_j)) (the same, to 1e-6), and
    /// so follows the atoms' own lattice (spacing a0, mass m) to O((qh)⁴) where the lumped mesh
    /// errs at O((qh)²): at qh = 0.52 the corrected ω errs by 9.2e-5 against the lumped 9.3e-3
    /// (asserted: below a twentieth), and doubling qh multiplies the corrected error by 17.6
    /// (asserted: 10 to 22, fourth order being 16) and the lumped one by 4.0.
    #[test]
    fn corrected_mass_follows_the_lattice_dispersion() {
        let k = 2.0 * 0.0965 * 2.71 * 2.71;
        let (m, h) = (26.98, 3.0 * A0);
        let mut errors = Vec::new();
        for modes in [2usize, 4] {
            let (lumped, q) = mesh_omega2(modes, false);
            let (corrected, _) = mesh_omega2(modes, true);
            let coarse = row_l_omega2(k, 9.0 * m, h, q);
            assert!((lumped / coarse - 1.0).abs() < 1e-6, "lumped {lumped} vs the coarse lattice's {coarse}");
            let c: f64 = [0.0f64, 60.0, 120.0].iter().map(|t| 2.0 * (1.0 - (q * h * t.to_radians().cos()).cos())).sum();
            let y = MassCorrection::alpha(3) / 12.0 * c;
            let expected = coarse * (1.0 + y + y * y);
            assert!((corrected / expected - 1.0).abs() < 1e-6, "corrected {corrected} vs {expected}");
            let md = row_l_omega2(k, m, A0, q);
            let (el, ec) = ((lumped / md).sqrt() - 1.0, (corrected / md).sqrt() - 1.0);
            eprintln!("qh = {:.3}: ω/ω_MD − 1 = {el:.3e} lumped, {ec:.3e} corrected", q * h);
            errors.push((el, ec));
        }
        let [(l1, c1), (_, c2)] = errors[..] else { unreachable!() };
        assert!(c1.abs() < l1.abs() / 20.0, "qh = 0.52: corrected {c1:e} against lumped {l1:e}");
        let order = c2 / c1;
        assert!((10.0..22.0).contains(&order), "doubling qh multiplied the corrected error by {order}");
    }
}
