//! The transition zone T as LAMMPS sees it: supercells whose atoms LAMMPS holds (for their
//! forces) but does not integrate. At every `post_force` the zone reads the total forces of its
//! atoms, finishes their velocity-Verlet step, starts the next one and writes the new positions
//! back (DESIGN.md section 1, "The step"): at step n the forces are f(x^n); the zone sets
//! v^n = v^{n−½} + ½Δt a^n, v^{n+½} = v^n + ½Δt a^n, x^{n+1} = x^n + Δt v^{n+½}, all in the
//! cell variables r, φ, S, and LAMMPS computes f(x^{n+1}) at step n+1 with A moved by `fix nve`.
//!
//! Per-variable time steps (the paper's Δt_r, Δt_φ, Δt_s, each k Δt): every variable drifts
//! every MD step, and a variable whose step is k Δt gets its two half kicks of ½ k Δt a only at
//! MD steps n ≡ 0 (mod k) — impulse multiple time stepping, symplectic like the single-rate
//! scheme. The paper's Gear predictor–corrector for φ and S is the option `gear`
//! ([`crate::mmmd::gear`]): r keeps velocity Verlet, and φ and S are corrected with the
//! accelerations at their predicted values every k-th step; it is not symplectic (energy over
//! 300 ps against this scheme: docs/coupling.md). The kicks of the three
//! variables are consistent with each other on their own: S̈ is the residual after r̈ and φ̈
//! (Σ m S̈ = 0 and Σ m S̈ ⊗ S = −Σ m Ṡ ⊗ Ṡ hold for any one of them).

use crate::lammps::{CallbackResult, ExternalStep, Tag};
use crate::mmmd::cell::Accelerations;
use crate::mmmd::gear::CellGear;
use crate::mmmd::{Absorber, Supercell};
use crate::tensor::V3;
use crate::units::FTM2V;

/// MD steps between projections onto the constraints. Integration breaks them by O(Δt³) per
/// step (relative 1e-12 here), so projecting every step buys nothing measurable: the free-block
/// test gives the same 7e-9 either way, at a third less cost.
const PROJECT_EVERY: i64 = 8;

/// MD steps between applications of the absorber (each with e^{−γ k Δt}): its damping is a
/// first-order splitting, and the fastest wave it must take out turns by ω k Δt ≈ 0.05 rad
/// between applications (ω ≤ 13 rad/ps for kh ≤ 3).
const ABSORB_EVERY: i64 = 4;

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
    /// v^{n+½} of the atom-by-atom cells between steps.
    v_half: Vec<Vec<V3>>,
    /// x^{n+1} as written to LAMMPS at the last step.
    x_next: Vec<Vec<V3>>,
    /// After [`restore`](Self::restore): the next call (the set-up of LAMMPS's first run, at
    /// the checkpoint's step) writes x^{n+1} and v^n again instead of stepping.
    rewrite: bool,
    /// Total forces f^n of every atom at the last step handled (eV/Å).
    pub f_now: Vec<Vec<V3>>,
    /// MD steps per step of r, φ and S.
    pub steps: [i64; 3],
    /// Integrate free single-rate cells atom by atom (the default; false forces the cell
    /// variables' own integration, for tests).
    pub atomwise: bool,
    /// Wall seconds spent in the callback (the coupler's share of a run).
    pub seconds: f64,
    /// Accelerations a^n of each cell (from the step's finishing kick, reused to start the next).
    acc: Vec<Accelerations>,
    /// Cells frozen as the paper's filter (Eq. 26), with their reference S⁰.
    frozen: Vec<Option<Vec<V3>>>,
    /// The stadium absorber over the zone's atoms (cells in order, atoms in order).
    pub absorber: Option<Absorber>,
    /// Extra forces on the zone's atoms (eV/Å) added to LAMMPS's before each step's update: the
    /// T ↔ M interface. Called with the cells and their current atom positions x^n.
    pub extra_force: Option<Box<ExtraForce>>,
    /// Virtual atoms beyond T (the displacement join): LAMMPS ids, local indices, and their
    /// positions x^{n+1} as `place_pads` gives them from T's x^{n+1} after every step.
    pub pads: Vec<Tag>,
    pad_local: Vec<usize>,
    pub pad_x: Vec<V3>,
    pub place_pads: Option<Box<PlacePads>>,
    /// Integrate φ and S with Gear's predictor–corrector, and each cell's Nordsieck vectors.
    pub gear: bool,
    gears: Vec<Option<CellGear>>,
}

/// Writes the virtual atoms' positions (the slice) from T's new atom positions (by cell).
pub type PlacePads = dyn FnMut(&[Vec<V3>], &mut [V3]);

/// The part of a zone that changes during a run: what a checkpoint stores to continue it bit
/// for bit.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct ZoneState {
    pub cells: Vec<Supercell>,
    pub x_now: Vec<Vec<V3>>,
    pub v_now: Vec<Vec<V3>>,
    pub v_half: Vec<Vec<V3>>,
    pub x_next: Vec<Vec<V3>>,
    pub f_now: Vec<Vec<V3>>,
    pub acc: Vec<Accelerations>,
    pub last_step: Option<i64>,
    pub seconds: f64,
    pub absorbed: f64,
    #[serde(default)]
    pub pad_x: Vec<V3>,
    #[serde(default)]
    pub gears: Vec<Option<CellGear>>,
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
        let frozen = vec![None; out.len()];
        let n_cells = out.len();
        TransitionZone {
            cells: out,
            tags,
            dt,
            last_step: None,
            local: Vec::new(),
            x_now: xs.clone(),
            v_half: vs.clone(),
            x_next: xs.clone(),
            rewrite: false,
            v_now: vs,
            f_now: f,
            frozen,
            seconds: 0.0,
            steps: [1; 3],
            atomwise: true,
            acc: (0..n_cells).map(|_| Accelerations { r: [0.0; 3], phi: crate::tensor::ZERO, s: Vec::new() }).collect(),
            absorber: None,
            extra_force: None,
            pads: Vec::new(),
            pad_local: Vec::new(),
            pad_x: Vec::new(),
            place_pads: None,
            gear: false,
            gears: vec![None; n_cells],
        }
    }

    /// Makes cell `c` a frozen filter cell (the paper's Eq. 26): S_i stays S_i⁰ from now on.
    pub fn freeze(&mut self, c: usize, s0: Vec<V3>) {
        self.cells[c].freeze(&s0);
        self.frozen[c] = Some(s0);
    }

    /// The state a checkpoint needs.
    pub fn state(&self) -> ZoneState {
        ZoneState {
            cells: self.cells.clone(),
            x_now: self.x_now.clone(),
            v_now: self.v_now.clone(),
            v_half: self.v_half.clone(),
            x_next: self.x_next.clone(),
            f_now: self.f_now.clone(),
            acc: self.acc.clone(),
            last_step: self.last_step,
            seconds: self.seconds,
            absorbed: self.absorber.as_ref().map_or(0.0, |a| a.removed),
            pad_x: self.pad_x.clone(),
            gears: self.gears.clone(),
        }
    }

    /// Puts a checkpoint's state back; LAMMPS's next call at that step rewrites the atoms.
    pub fn restore(&mut self, s: ZoneState) {
        (self.cells, self.x_now, self.v_now, self.v_half, self.x_next) = (s.cells, s.x_now, s.v_now, s.v_half, s.x_next);
        (self.f_now, self.acc, self.last_step, self.seconds) = (s.f_now, s.acc, s.last_step, s.seconds);
        if let Some(a) = self.absorber.as_mut() {
            a.removed = s.absorbed;
        }
        self.pad_x = s.pad_x;
        if !s.gears.is_empty() {
            self.gears = s.gears;
        }
        self.rewrite = true;
    }

    /// Number of atoms in the zone.
    pub fn atoms(&self) -> usize {
        self.tags.iter().map(Vec::len).sum()
    }

    fn map_locals(&mut self, ids: &[Tag]) -> CallbackResult {
        let same = |t: &[Tag], l: &[usize]| t.len() == l.len() && t.iter().zip(l).all(|(t, &i)| ids.get(i) == Some(t));
        let ok = !self.local.is_empty()
            && self.tags.iter().zip(&self.local).all(|(t, l)| same(t, l))
            && same(&self.pads, &self.pad_local);
        if ok {
            return Ok(());
        }
        // Rebuild from the ids (LAMMPS may have re-ordered its local atoms).
        let max = ids.iter().copied().max().unwrap_or(0).max(0) as usize;
        let mut index = vec![usize::MAX; max + 1];
        for (i, &t) in ids.iter().enumerate() {
            index[t as usize] = i;
        }
        let find = |t: &[Tag]| -> Result<Vec<usize>, String> {
            t.iter()
                .map(|&tag| match index.get(tag as usize) {
                    Some(&i) if i != usize::MAX => Ok(i),
                    _ => Err(format!("transition atom {tag} is not a local atom of this LAMMPS process")),
                })
                .collect()
        };
        self.local = self.tags.iter().map(|t| find(t)).collect::<Result<_, _>>()?;
        self.pad_local = find(&self.pads)?;
        Ok(())
    }

    /// The `fix external` callback: one velocity-Verlet step of every cell (timed).
    pub fn callback(&mut self, s: &mut ExternalStep<'_>) -> CallbackResult {
        let t0 = std::time::Instant::now();
        let out = self.advance(s);
        self.seconds += t0.elapsed().as_secs_f64();
        out
    }

    /// Whether cell `c` is integrated atom by atom: a free cell on one time step for all its
    /// variables. Its constrained MMMD equations are then exactly the atoms' own ẍ = f/m (module
    /// doc of [`crate::mmmd`]), so velocity Verlet on the atoms is the same dynamics — the
    /// free-block test gives 7e-9 through the cell variables and bit for bit this way — at a
    /// fraction of the cost. Such a cell's r, φ, S are not kept up to date (the absorber, the
    /// outputs and checkpoints use the atoms); `Supercell::set_from_atoms` gives them.
    fn cartesian(&self, c: usize) -> bool {
        self.atomwise && !self.gear && self.steps == [1; 3] && self.frozen[c].is_none()
    }

    /// MD steps of φ and S, and the fractions of their current steps reached at MD step n
    /// (1 at the step's end, where the corrector acts).
    fn gear_fractions(&self, n: i64) -> [f64; 2] {
        [self.steps[1], self.steps[2]].map(|k| {
            let r = n.rem_euclid(k);
            if r == 0 { 1.0 } else { r as f64 / k as f64 }
        })
    }

    fn advance(&mut self, s: &mut ExternalStep<'_>) -> CallbackResult {
        if self.last_step == Some(s.timestep) {
            if std::mem::take(&mut self.rewrite) {
                self.map_locals(s.ids)?;
                for (c, l) in self.local.iter().enumerate() {
                    for (k, &i) in l.iter().enumerate() {
                        (s.x[i], s.v[i]) = (self.x_next[c][k], self.v_now[c][k]);
                    }
                }
                self.write_pads(s);
            }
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
        let n = s.timestep;
        let half: [f64; 3] = std::array::from_fn(|j| if n % self.steps[j] == 0 { 0.5 * self.steps[j] as f64 * self.dt } else { 0.0 });
        let dt = self.dt;
        if !first {
            for c in 0..self.cells.len() {
                if self.cartesian(c) {
                    // v^n = v^{n−½} + ½Δt f^n/m.
                    let cell = &self.cells[c];
                    for k in 0..cell.len() {
                        let w = 0.5 * dt * FTM2V / cell.mass[k];
                        let (vh, f) = (self.v_half[c][k], self.f_now[c][k]);
                        self.v_now[c][k] = [vh[0] + w * f[0], vh[1] + w * f[1], vh[2] + w * f[2]];
                    }
                    continue;
                }
                let cell = &mut self.cells[c];
                // v^n = v^{n−½} + ½Δt a^n. a^n depends on the rates only through the small
                // φ Σ m Ṡ⊗Ṡ and φ̇ Ṡ terms; they are taken at v^{n−½} for both half kicks
                // (the free-block test bounds the effect: 1e-8 of the pulse over 30 ps).
                // Gear: the cell sits at its predicted φ, S and rates, where a^n is evaluated.
                accelerations(cell, &self.f_now[c], self.frozen[c].is_some(), &mut self.acc[c]);
                match self.gears[c].as_mut() {
                    Some(g) => {
                        cell.kick(&self.acc[c], [half[0], 0.0, 0.0]);
                        let due = [n % self.steps[1] == 0, n % self.steps[2] == 0];
                        g.correct(&self.acc[c], due);
                        // At a corrected point the fraction is 0; otherwise the cell stays where
                        // the last step's prediction put it.
                        if due[0] || due[1] {
                            g.place(cell, [1, 2].map(|j| (n % self.steps[j]) as f64 / self.steps[j] as f64));
                        }
                    }
                    None => cell.kick(&self.acc[c], half),
                }
                let at_corrected = self.gears[c].is_none() || (n % self.steps[1] == 0 && n % self.steps[2] == 0);
                match &self.frozen[c] {
                    Some(s0) if at_corrected => cell.freeze(s0),
                    None if n % PROJECT_EVERY == 0 && at_corrected => cell.project(),
                    _ => {}
                }
                if let (Some(g), true) = (self.gears[c].as_mut(), at_corrected && (self.frozen[c].is_some() || n % PROJECT_EVERY == 0)) {
                    g.reset(cell);
                }
                for k in 0..cell.len() {
                    self.v_now[c][k] = cell.velocity(k);
                }
            }
            if let Some(absorber) = self.absorber.as_mut() {
                if n % ABSORB_EVERY == 0 {
                    let mut v: Vec<f64> = self.v_now.iter().flatten().map(|v| v[0]).collect();
                    absorber.apply(&mut v, ABSORB_EVERY as f64 * dt);
                    for (w, vx) in self.v_now.iter_mut().flatten().zip(v) {
                        w[0] = vx;
                    }
                    for c in 0..self.cells.len() {
                        if !self.cartesian(c) {
                            self.cells[c].set_velocities(&self.v_now[c]);
                            if let Some(g) = self.gears[c].as_mut() {
                                g.reset(&self.cells[c]);
                            }
                        }
                    }
                }
            }
        } else {
            for c in 0..self.cells.len() {
                if !self.cartesian(c) {
                    let cell = &self.cells[c];
                    accelerations(cell, &self.f_now[c], self.frozen[c].is_some(), &mut self.acc[c]);
                    if self.gear {
                        let h = [self.steps[1], self.steps[2]].map(|k| k as f64 * dt);
                        self.gears[c] = Some(CellGear::new(cell, &self.acc[c], h));
                    }
                    for k in 0..cell.len() {
                        self.v_now[c][k] = cell.velocity(k);
                    }
                }
            }
        }
        let fractions = self.gear_fractions(n + 1);
        for c in 0..self.cells.len() {
            for (k, &i) in self.local[c].iter().enumerate() {
                s.v[i] = self.v_now[c][k];
            }
            if self.cartesian(c) {
                // v^{n+½} = v^n + ½Δt f^n/m, x^{n+1} = x^n + Δt v^{n+½}.
                let cell = &self.cells[c];
                for (k, &i) in self.local[c].iter().enumerate() {
                    let w = 0.5 * dt * FTM2V / cell.mass[k];
                    let (v, f, x) = (self.v_now[c][k], self.f_now[c][k], self.x_now[c][k]);
                    let vh = [v[0] + w * f[0], v[1] + w * f[1], v[2] + w * f[2]];
                    self.v_half[c][k] = vh;
                    self.x_next[c][k] = [x[0] + dt * vh[0], x[1] + dt * vh[1], x[2] + dt * vh[2]];
                    s.x[i] = self.x_next[c][k];
                }
                continue;
            }
            let cell = &mut self.cells[c];
            match self.gears[c].as_mut() {
                Some(g) => {
                    // r: velocity Verlet; φ and S: the predictor at step n + 1.
                    cell.kick(&self.acc[c], [half[0], 0.0, 0.0]);
                    cell.drift_r(dt);
                    g.place(cell, fractions);
                }
                None => {
                    cell.kick(&self.acc[c], half);
                    cell.drift(dt);
                }
            }
            for (k, &i) in self.local[c].iter().enumerate() {
                self.x_next[c][k] = cell.position(k);
                s.x[i] = self.x_next[c][k];
            }
        }
        if let Some(place) = self.place_pads.as_mut() {
            place(&self.x_next, &mut self.pad_x);
        }
        self.write_pads(s);
        Ok(())
    }

    /// The virtual atoms at x^{n+1}, at rest (LAMMPS does not integrate them).
    fn write_pads(&self, s: &mut ExternalStep<'_>) {
        for (&i, x) in self.pad_local.iter().zip(&self.pad_x) {
            (s.x[i], s.v[i]) = (*x, [0.0; 3]);
        }
    }
}

/// The cell's accelerations; a frozen cell has no internal ones (S̈ = 0, Eq. 26).
fn accelerations(cell: &Supercell, f: &[V3], frozen: bool, out: &mut Accelerations) {
    cell.accelerations_into(f, out);
    if frozen {
        out.s.iter_mut().for_each(|s| *s = [0.0; 3]);
    }
}
