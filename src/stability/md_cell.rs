//! A periodic cell of the lattice in LAMMPS, held at a homogeneous stretch (the box and the
//! atoms scaled), moved by LAMMPS's own `fix nve` (velocity Verlet): the reference of the map.

use anyhow::Result;

use super::probe::Probe;
use super::theory::{stretched, Axis};
use crate::diagnostics::{runaway_among, MAX_DISPLACEMENT};
use crate::lammps::{Lammps, Tag};
use crate::lammps_input::header_with;
use crate::lattice::Lattice;
use crate::md::run_diagnosed;
use crate::scene::Scene;
use crate::tensor::V3;

/// LAMMPS with a periodic cell of `counts` = (n₀, n₁) sites of the lattice: n₀ along the chain,
/// or an n₀ × n₁ rectangle of the triangular lattice (n₁ rows, even, so that the rows' offsets
/// repeat), stretched by ε along `axis`. The chain's cell is periodic across too, wider than
/// twice the cutoff so that no atom meets an image.
pub struct LammpsCell {
    lmp: Lammps,
    reference: Vec<V3>,
    lengths: V3,
    dim: usize,
    bound: f64,
    ids: Vec<Tag>,
    /// The cell's wave vectors k = 2π(p/L_x, q/L_y) ([`mode_indices`]).
    modes: Vec<V3>,
    step: u64,
    fresh: bool,
}

/// The (p, q) of a cell's Fourier modes k = 2π(p/L_x, q/L_y), one of each ±k pair: the chain's
/// p = 1..=N/2, the rectangle's p < n₀, q ≤ n₁/2 (q = 0 with p ≤ n₀/2), k ≠ 0.
fn mode_indices(dim: usize, counts: [usize; 2]) -> Vec<[usize; 2]> {
    if dim == 1 {
        return (1..=counts[0] / 2).map(|p| [p, 0]).collect();
    }
    let mut out: Vec<[usize; 2]> = (1..=counts[0] / 2).map(|p| [p, 0]).collect();
    out.extend((1..=counts[1] / 2).flat_map(|q| (0..counts[0]).map(move |p| [p, q])));
    out
}

/// The phases θ_d = k·a_d/2π of a cell's modes on the lattice's basis (the same under any
/// stretch of cell and lattice together): the wave vectors of the theory's
/// [`crate::md::stability::spectrum_on`] for this cell.
pub fn phases(lattice: &Lattice, counts: [usize; 2]) -> Vec<[f64; 3]> {
    let dim = lattice.dim();
    let l = [counts[0] as f64 * lattice.basis[0][0], if dim == 2 { counts[1] as f64 * lattice.basis[1][1] } else { 1.0 }];
    mode_indices(dim, counts)
        .iter()
        .map(|[p, q]| {
            std::array::from_fn(
                |d| if d < dim { *p as f64 * lattice.basis[d][0] / l[0] + *q as f64 * lattice.basis[d][1] / l[1] } else { 0.0 },
            )
        })
        .collect()
}

impl LammpsCell {
    pub fn new(scene: &Scene, lattice: &Lattice, counts: [usize; 2], axis: Axis, eps: f64) -> Result<Self> {
        let dim = lattice.dim();
        anyhow::ensure!(
            dim <= 2 && (dim == 1 || counts[1].is_multiple_of(2)),
            "a periodic cell of a chain, or of the triangular lattice with an even number of rows"
        );
        let deformed = stretched(lattice, axis, eps);
        let mut lengths = [0.0; 3];
        let width = 2.0 * (2.0 * scene.lattice.a0 + 10.0);
        lengths[0] = counts[0] as f64 * deformed.basis[0][0];
        lengths[1] = if dim == 2 { counts[1] as f64 * deformed.basis[1][1] } else { width };
        lengths[2] = if dim == 2 { 1.0 } else { width };
        let mut reference = Vec::new();
        for j in 0..counts[1].max(1) as i64 {
            for i in 0..counts[0] as i64 {
                let mut x = deformed.position([i, j, 0]);
                x[0] = x[0].rem_euclid(lengths[0]);
                reference.push(x);
            }
        }
        let mut lmp = Lammps::open_quiet()?;
        lmp.commands(header_with(dim, &[0, 1, 2]).iter().map(String::as_str))?;
        let zlo = if dim == 2 { -0.5 } else { -0.5 * width };
        lmp.command(&format!(
            "region cell block 0 {} {} {} {zlo} {} units box",
            lengths[0],
            if dim == 2 { 0.0 } else { -0.5 * width },
            if dim == 2 { lengths[1] } else { 0.5 * width },
            zlo + lengths[2]
        ))?;
        lmp.command("create_box 1 cell")?;
        lmp.commands(scene.lammps_potential().iter().map(String::as_str))?;
        lmp.command("neigh_modify every 1 delay 0 check yes")?;
        let ids: Vec<Tag> = (1..=reference.len() as Tag).collect();
        lmp.create_atoms(&ids, &vec![1; ids.len()], &reference, None)?;
        lmp.command("fix nve all nve")?;
        let bound = MAX_DISPLACEMENT * lattice.a0;
        let modes = mode_indices(dim, counts)
            .iter()
            .map(|[p, q]| {
                [
                    std::f64::consts::TAU * *p as f64 / lengths[0],
                    if dim == 2 { std::f64::consts::TAU * *q as f64 / lengths[1] } else { 0.0 },
                    0.0,
                ]
            })
            .collect();
        Ok(LammpsCell { lmp, reference, lengths, dim, bound, ids, modes, step: 0, fresh: true })
    }
}

/// The blow-up guard ([`runaway_among`]) on LAMMPS's wrapped positions `x`, unwrapped to the
/// nearest image of each atom's strained reference.
fn runaway(reference: &[V3], l: &V3, bound: f64, x: &[f64], v: &[f64]) -> Option<String> {
    let u = displacements(reference, l, x);
    let unwrapped: Vec<f64> = reference.iter().zip(&u).flat_map(|(r, u)| [0, 1, 2].map(|k| r[k] + u[k])).collect();
    runaway_among(reference.len(), |k| (reference[k], String::new(), bound), &unwrapped, v)
}

/// x − X by nearest image on every periodic axis of lengths `l`.
fn displacements(reference: &[V3], l: &V3, x: &[f64]) -> Vec<V3> {
    reference
        .iter()
        .enumerate()
        .map(|(k, r)| {
            std::array::from_fn(|d| {
                let u = x[3 * k + d] - r[d];
                u - l[d] * (u / l[d]).round()
            })
        })
        .collect()
}

impl Probe for LammpsCell {
    fn reset(&mut self, dt: f64, seed: &[V3]) -> Result<()> {
        let x: Vec<f64> = self.reference.iter().zip(seed).flat_map(|(r, s)| [0, 1, 2].map(|k| r[k] + s[k])).collect();
        self.lmp.scatter_subset("x", 3, &self.ids, &x)?;
        self.lmp.scatter_subset("v", 3, &self.ids, &vec![0.0; x.len()])?;
        self.lmp.command(&format!("timestep {dt}"))?;
        self.lmp.command("reset_timestep 0")?;
        (self.step, self.fresh) = (0, true);
        Ok(())
    }

    fn size(&self) -> (usize, usize) {
        (self.reference.len(), self.dim)
    }

    fn advance(&mut self, steps: u64) -> Result<()> {
        // The first run after a reset sets up again (neighbour lists of the new positions).
        let cmd = if self.fresh { format!("run {steps} post no") } else { format!("run {steps} pre no post no") };
        let (reference, lengths, bound) = (self.reference.clone(), self.lengths, self.bound);
        let diagnose = |x: &[f64], v: &[f64]| runaway(&reference, &lengths, bound, x, v);
        run_diagnosed(&mut self.lmp, &cmd, self.step, steps, self.reference.len(), diagnose)?;
        self.step += steps;
        self.fresh = false;
        Ok(())
    }

    fn kinetic_energy(&mut self) -> Result<f64> {
        Ok(self.lmp.thermo("ke")?)
    }

    fn displacements(&mut self) -> Result<Vec<V3>> {
        let x = self.lmp.gather("x", 3)?;
        Ok(displacements(&self.reference, &self.lengths, &x))
    }

    fn modes(&self) -> (&[V3], &[V3]) {
        (&self.modes, &self.reference)
    }

    fn guard(&mut self) -> Result<Option<String>> {
        let (x, v) = (self.lmp.gather("x", 3)?, self.lmp.gather("v", 3)?);
        Ok(runaway(&self.reference, &self.lengths, self.bound, &x, &v).map(|d| format!("MD step {}: {d}", self.step)))
    }
}
