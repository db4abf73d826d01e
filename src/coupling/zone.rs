//! The transition zone T as LAMMPS sees it: supercells whose atoms LAMMPS holds (for their
//! forces) but does not integrate. At every `post_force` the zone reads the total forces of its
//! atoms, finishes their velocity-Verlet step, starts the next one and writes the new positions
//! back (DESIGN.md section 1, "The step"): at step n the forces are f(x^n); the zone sets
//! v^n = v^{n−½} + ½Δt a^n, v^{n+½} = v^n + ½Δt a^n, x^{n+1} = x^n + Δt v^{n+½}, all in the
//! cell variables r, φ, S, and LAMMPS computes f(x^{n+1}) at step n+1 with A moved by `fix nve`.

use crate::lammps::{CallbackResult, ExternalStep, Tag};
use crate::mmmd::cell::Accelerations;
use crate::mmmd::Supercell;
use crate::tensor::V3;

/// The supercells of T, their atoms' LAMMPS ids, and the step state.
pub struct TransitionZone {
    pub cells: Vec<Supercell>,
    /// LAMMPS ids of each cell's atoms, in the cell's order.
    pub tags: Vec<Vec<Tag>>,
    dt: f64,
    /// The last time step handled (a run's set-up calls again with the same step).
    last_step: Option<i64>,
    /// Local index of each atom (by cell), checked against the ids on every call.
    local: Vec<Vec<usize>>,
    /// x^n and v^n of every atom at the last step handled (LAMMPS already holds x^{n+1}).
    pub x_now: Vec<Vec<V3>>,
    pub v_now: Vec<Vec<V3>>,
    /// Total forces f^n of every atom at the last step handled (eV/Å).
    pub f_now: Vec<Vec<V3>>,
    /// Extra forces on the zone's atoms (eV/Å) added to LAMMPS's before each step's update: the
    /// T ↔ M interface. Called with the cells and their current atom positions x^n.
    pub extra_force: Option<Box<ExtraForce>>,
}

/// Adds forces (eV/Å) to `f` (by cell and atom) from the positions `x` at time step `step`.
pub type ExtraForce = dyn FnMut(i64, &[Vec<V3>], &mut [Vec<V3>]) -> CallbackResult;

impl TransitionZone {
    /// Cells built from their atoms' ids, reference positions, masses and initial positions and
    /// velocities; `dt` is the MD step.
    pub fn new(dim: usize, cells: Vec<(Vec<Tag>, Vec<V3>, Vec<f64>, Vec<V3>, Vec<V3>)>, dt: f64) -> Self {
        let mut out = Vec::new();
        let mut tags = Vec::new();
        let (mut xs, mut vs) = (Vec::new(), Vec::new());
        for (t, x_ref, m, x, v) in cells {
            let mut c = Supercell::new(dim, &x_ref, &m);
            c.set_from_atoms(&x, &v);
            out.push(c);
            tags.push(t);
            xs.push(x);
            vs.push(v);
        }
        let f = xs.iter().map(|x: &Vec<V3>| vec![[0.0; 3]; x.len()]).collect();
        TransitionZone { cells: out, tags, dt, last_step: None, local: Vec::new(), x_now: xs, v_now: vs, f_now: f, extra_force: None }
    }

    /// Number of atoms in the zone.
    pub fn atoms(&self) -> usize {
        self.tags.iter().map(Vec::len).sum()
    }

    fn map_locals(&mut self, ids: &[Tag]) -> CallbackResult {
        let ok =
            !self.local.is_empty() && self.tags.iter().zip(&self.local).all(|(t, l)| t.iter().zip(l).all(|(t, &i)| ids.get(i) == Some(t)));
        if ok {
            return Ok(());
        }
        // Rebuild from the ids (LAMMPS may have re-ordered its local atoms).
        let max = ids.iter().copied().max().unwrap_or(0).max(0) as usize;
        let mut index = vec![usize::MAX; max + 1];
        for (i, &t) in ids.iter().enumerate() {
            index[t as usize] = i;
        }
        self.local = Vec::with_capacity(self.tags.len());
        for t in &self.tags {
            let mut l = Vec::with_capacity(t.len());
            for &tag in t {
                match index.get(tag as usize) {
                    Some(&i) if i != usize::MAX => l.push(i),
                    _ => return Err(format!("transition atom {tag} is not a local atom of this LAMMPS process").into()),
                }
            }
            self.local.push(l);
        }
        Ok(())
    }

    /// The `fix external` callback: one velocity-Verlet step of every cell.
    pub fn callback(&mut self, s: &mut ExternalStep<'_>) -> CallbackResult {
        if self.last_step == Some(s.timestep) {
            return Ok(());
        }
        let first = self.last_step.is_none();
        self.last_step = Some(s.timestep);
        self.map_locals(s.ids)?;
        for (c, l) in self.local.iter().enumerate() {
            for (k, &i) in l.iter().enumerate() {
                self.f_now[c][k] = s.f[i];
                self.x_now[c][k] = s.x[i];
            }
        }
        if let Some(extra) = self.extra_force.as_mut() {
            extra(s.timestep, &self.x_now, &mut self.f_now)?;
        }
        let half = 0.5 * self.dt;
        for (c, cell) in self.cells.iter_mut().enumerate() {
            let f = &self.f_now[c];
            if !first {
                // v^n = v^{n−½} + ½Δt a^n; a^n depends on the rates through φ Σ m Ṡ⊗Ṡ and
                // φ̇ Ṡ, so the kick is iterated once with the estimate of v^n.
                let before = (cell.r_dot, cell.phi_dot, cell.s_dot.clone());
                let a = cell.accelerations(f);
                cell.kick(&a, half);
                let a = cell.accelerations(f);
                (cell.r_dot, cell.phi_dot, cell.s_dot) = before;
                cell.kick(&a, half);
                cell.project();
            }
            let a: Accelerations = cell.accelerations(f);
            for (k, &i) in self.local[c].iter().enumerate() {
                let v = cell.velocity(k);
                self.v_now[c][k] = v;
                s.v[i] = v;
            }
            cell.kick(&a, half);
            cell.drift(self.dt);
            for (k, &i) in self.local[c].iter().enumerate() {
                s.x[i] = cell.position(k);
            }
        }
        Ok(())
    }
}
