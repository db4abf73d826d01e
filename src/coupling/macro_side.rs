//! The macro region M in the coupled step: M's body ([`MacroBody`]: the PD body, or the 2-D
//! Cauchy–Born mesh), its [`Join`] to T, and the multiple time stepping between them —
//! r-RESPA: the PD forces are the slow force (one evaluation per macro step Δt_m, half kicks at
//! its ends), the join's (the interface bonds, the seam) the fast one (every MD step Δt_a, on
//! their PD points), and every point drifts each MD step. The scheme is symplectic and
//! time-reversible for any Δt_m = k Δt_a, and is plain velocity Verlet for k = 1.
//!
//! The paper's two joins (Sec. 2.4, [`super::ghost`]) have no fast force: they hold a ghost
//! point of the body, never integrated, and the traction join's force on T is a slow impulse.

use super::body::MacroBody;
use super::handles::PointIx;
use super::interface::Join;
use super::zone::PointVelocities;
use crate::diagnostics::MAX_DISPLACEMENT;
use crate::lammps::CallbackResult;
use crate::scene::LoadSpec;
use crate::tensor::V3;
use crate::units::FTM2V;

/// The part of the macro side that changes during a run (checkpoints).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct MacroState {
    pub u: Vec<V3>,
    pub v: Vec<V3>,
    pub force: Vec<V3>,
    pub fast: Vec<V3>,
    pub started: bool,
    pub u_now: Vec<V3>,
    pub v_now: Vec<V3>,
    pub interface_energy: f64,
    pub lag: u64,
    /// The work the boundary load's forces have done on M's points (eV, their kinetic energy
    /// aside; [`MacroSide::load_work`]).
    #[serde(default)]
    pub load_work: f64,
}

/// The PD side of the coupled step.
pub struct MacroSide {
    /// The PD body (1-D) or the Cauchy–Born mesh (2-D).
    pub body: Box<dyn MacroBody>,
    /// The join to T.
    join: Box<dyn Join>,
    /// Δt_a, and MD steps per macro step.
    dt: f64,
    per_macro: u64,
    /// Fast force on each of the join's points at the current step (eV/Å).
    fast: Vec<V3>,
    started: bool,
    /// Displacements, velocities and energies at the last macro step boundary.
    pub u_now: Vec<V3>,
    pub v_now: Vec<V3>,
    /// Interface bond energy at the last step (eV), split half to T and half to M.
    pub interface_energy: f64,
    /// Displacement bound of the blow-up guard (Å).
    pub bound: f64,
    /// MD steps between evaluations of `interface_energy` (a multiple of the macro step).
    pub energy_every: u64,
    /// Points drifted every MD step (the join's [`drifting`](Join::drifting): the bond's PD
    /// point, the pads' nodes) and the others but the held ones, whose velocity changes at
    /// macro steps only and which drift there in one go by `lag` MD steps — the same positions
    /// wherever they are read (macro steps), at a fraction of the cost.
    eager: Vec<usize>,
    lazy: Vec<usize>,
    lag: u64,
    /// Points held on a path rather than integrated: the join's (the ghost) and the load's.
    held: Vec<bool>,
    /// The displacement prescribed on M's outer points, and the work its forces have done.
    load: Option<BoundaryLoad>,
    load_work: f64,
    /// Scratch: the slow accelerations.
    acc: Vec<V3>,
}

/// A displacement prescribed on M's outer points ([`LoadSpec`]): each point held on its path
/// u = s(t) H (X − C), its velocity ṡ(t) H (X − C).
pub struct BoundaryLoad {
    /// The load, its damping of M's free points included (v ← v e^{−γ Δt_m} at macro steps).
    pub spec: LoadSpec,
    pub points: Vec<usize>,
    /// X − C of each point.
    pub x: Vec<V3>,
}

impl MacroSide {
    /// The macro side of `body` joined to T by `join` (a ghost's point the body must already
    /// weigh at ½).
    pub fn new(mut body: Box<dyn MacroBody>, join: Box<dyn Join>, a0: f64, dt: f64, per_macro: u64) -> Self {
        let held = join.held();
        for &a in held {
            body.state_mut().1[a] = [0.0; 3];
        }
        let (u, v) = (body.u().to_vec(), body.v().to_vec());
        let mut eager: Vec<usize> = join.drifting().into_iter().filter(|a| !held.contains(a)).collect();
        eager.sort_unstable();
        eager.dedup();
        let lazy = (0..body.len()).filter(|a| !eager.contains(a) && !held.contains(a)).collect();
        let mut held_mask = vec![false; body.len()];
        held.iter().for_each(|&a| held_mask[a] = true);
        let n = join.points().len();
        MacroSide {
            body,
            join,
            dt,
            per_macro,
            fast: vec![[0.0; 3]; n],
            started: false,
            u_now: u,
            v_now: v,
            interface_energy: 0.0,
            bound: MAX_DISPLACEMENT * a0,
            energy_every: per_macro,
            eager,
            lazy,
            lag: 0,
            held: held_mask,
            load: None,
            load_work: 0.0,
            acc: Vec::new(),
        }
    }

    /// M's outer points held on the load's path from here on (at rest at t = 0, where s = 0).
    pub fn with_load(mut self, load: BoundaryLoad) -> Self {
        for &a in &load.points {
            self.held[a] = true;
            self.body.state_mut().1[a] = [0.0; 3];
            self.v_now[a] = [0.0; 3];
        }
        let held = &self.held;
        self.eager.retain(|&a| !held[a]);
        self.lazy.retain(|&a| !held[a]);
        self.load = Some(load);
        self
    }

    /// The work the load has done on M (eV): that of its forces, −Σ ∫ f_b · du_b with f_b the
    /// body's force on a held point (trapezoidal over macro steps), plus the kinetic energy it
    /// gave the held points; 0 without a load.
    pub fn load_work(&self) -> f64 {
        let Some(l) = &self.load else { return 0.0 };
        let m = self.body.mass();
        self.load_work
            + l.points.iter().map(|&a| crate::units::kinetic_energy(m[a], crate::tensor::dot(self.v_now[a], self.v_now[a]))).sum::<f64>()
    }

    /// The load's points at their place at time `t`, and the work of M's forces on them since
    /// the last macro step, once `finish` has computed the forces at `t`.
    fn place_load(&mut self, t: f64, finish: impl FnOnce(&mut Self)) {
        let Some(l) = self.load.take() else {
            finish(self);
            return;
        };
        let before: Vec<(V3, V3)> = l.points.iter().map(|&a| (self.body.u()[a], self.body.force()[a])).collect();
        {
            let (u, v, _) = self.body.state_mut();
            for (&a, x) in l.points.iter().zip(&l.x) {
                (u[a], v[a]) = l.spec.at(t, *x);
            }
        }
        finish(self);
        for (&a, (u0, f0)) in l.points.iter().zip(&before) {
            let (u1, f1) = (self.body.u()[a], self.body.force()[a]);
            self.load_work -= (0..3).map(|k| 0.5 * (f0[k] + f1[k]) * (u1[k] - u0[k])).sum::<f64>();
        }
        self.load = Some(l);
    }

    pub fn state(&self) -> MacroState {
        MacroState {
            u: self.body.u().to_vec(),
            v: self.body.v().to_vec(),
            force: self.body.force().to_vec(),
            fast: self.fast.clone(),
            started: self.started,
            u_now: self.u_now.clone(),
            v_now: self.v_now.clone(),
            interface_energy: self.interface_energy,
            lag: self.lag,
            load_work: self.load_work,
        }
    }

    pub fn restore(&mut self, s: MacroState) {
        let (u, v, force) = self.body.state_mut();
        (*u, *v, *force, self.fast, self.started) = (s.u, s.v, s.force, s.fast, s.started);
        (self.u_now, self.v_now, self.interface_energy) = (s.u_now, s.v_now, s.interface_energy);
        self.lag = s.lag;
        self.load_work = s.load_work;
    }

    /// M's energy at the last macro step (eV): Σ V W + stabilisation + ½ M v², from its
    /// displacements and velocities then. Evaluated when asked, between LAMMPS's runs (the
    /// step does not pay for the diagnostic, as LAMMPS's own per-atom energies are computed
    /// only when gathered).
    pub fn energy(&self) -> f64 {
        self.body.potential_energy_at(&self.u_now) + self.body.kinetic_energy_at(&self.v_now)
    }

    /// The PD points the join's fast force loads (none for a ghost).
    pub fn join_points(&self) -> &[usize] {
        self.join.points()
    }

    /// The join's force on PD point `a` at the last step (eV/Å; zero off the join).
    pub fn interface_force(&self, a: usize) -> V3 {
        self.join_points().iter().zip(&self.fast).filter(|(&p, _)| p == a).fold([0.0; 3], |s, (_, f)| std::array::from_fn(|k| s[k] + f[k]))
    }

    fn fast_kick(&mut self, dt: f64) {
        for (&a, f) in self.join.points().iter().zip(&self.fast) {
            let c = dt * FTM2V / self.body.mass()[a];
            let v = &mut self.body.state_mut().1[a];
            for k in 0..3 {
                v[k] += c * f[k];
            }
        }
    }

    /// Whether point `a` is integrated (every point but those held: the join's ghost, the
    /// load's).
    pub fn free(&self, a: usize) -> bool {
        !self.held[a]
    }

    /// Whether point `a` is one of M's own (every point but the join's ghost, which stands for
    /// T's cell).
    pub fn own(&self, a: usize) -> bool {
        !self.join.held().contains(&a)
    }

    fn slow_kick(&mut self, dt: f64) {
        let mut acc = std::mem::take(&mut self.acc);
        self.body.accelerations(&mut acc);
        for (a, acc) in acc.iter().enumerate() {
            if !self.free(a) {
                continue;
            }
            let v = &mut self.body.state_mut().1[a];
            for k in 0..3 {
                v[k] += dt * acc[k];
            }
        }
        self.acc = acc;
    }

    /// One MD step `step` of M, given the transition atoms' positions x^n (by cell): adds the
    /// interface forces to the atoms' forces `f` and advances the body to x^{n+1}.
    pub fn step(&mut self, step: i64, x_t: &[Vec<V3>], f_t: &mut [Vec<V3>], x_ref_t: &[Vec<V3>]) -> CallbackResult {
        self.join.hold(self.body.as_mut(), x_t, x_ref_t);
        let with_energy = (step as u64).is_multiple_of(self.energy_every);
        let energy = self.join.forces(self.body.as_ref(), x_t, x_ref_t, f_t, &mut self.fast, with_energy);
        if with_energy {
            self.interface_energy = energy;
        }
        let half = 0.5 * self.dt;
        let dt_m = self.dt * self.per_macro as f64;
        if self.started {
            self.fast_kick(half);
        }
        if (step as u64).is_multiple_of(self.per_macro) {
            self.catch_up();
            if self.started {
                self.place_load(step as f64 * self.dt, |s| s.body.compute_forces());
                self.slow_kick(0.5 * dt_m);
                self.body.guard(step as u64, self.bound)?;
            }
            self.damp(dt_m);
            self.u_now.clear();
            self.u_now.extend_from_slice(self.body.u());
            self.v_now.clear();
            self.v_now.extend_from_slice(self.body.v());
            self.slow_kick(0.5 * dt_m);
            // The join's slow force on T (the traction on r_α) as its impulse: k f, k = Δt_m / Δt_a.
            self.join.slow_impulse(self.body.as_ref(), self.per_macro as f64, f_t);
        }
        self.started = true;
        self.fast_kick(half);
        let (u, v, _) = self.body.state_mut();
        for &a in &self.eager {
            for k in 0..3 {
                u[a][k] += self.dt * v[a][k];
            }
        }
        self.lag += 1;
        Ok(())
    }

    /// A load's damping of the free points over `dt` (between the macro step's two slow half
    /// kicks).
    fn damp(&mut self, dt: f64) {
        let Some(g) = self.load.as_ref().and_then(|l| l.spec.damping) else { return };
        let decay = (-g * dt).exp();
        let held = &self.held;
        let (_, v, _) = self.body.state_mut();
        for (_, v) in v.iter_mut().enumerate().filter(|(a, _)| !held[*a]) {
            *v = v.map(|c| c * decay);
        }
    }

    /// The drift the lazy points owe: `lag` MD steps at their constant velocity.
    fn catch_up(&mut self) {
        let t = self.lag as f64 * self.dt;
        let (u, v, _) = self.body.state_mut();
        for &a in &self.lazy {
            for k in 0..3 {
                u[a][k] += t * v[a][k];
            }
        }
        self.lag = 0;
    }

    /// Positions of the join's virtual atoms after a step (the displacement join's), given T's
    /// new atom positions `x_t` (by cell) and references.
    pub fn pad_positions(&self, x_t: &[Vec<V3>], x_ref_t: &[Vec<V3>], out: &mut [V3]) {
        self.join.pad_positions(self.body.as_ref(), x_t, x_ref_t, out)
    }
}

/// M's points near T as the 2-D absorber reads and damps them: their v^n at a macro step
/// (`v_now`), the damping's change added to the body's velocities too, which r-RESPA's slow
/// kick has already moved half a macro step on.
impl PointVelocities for MacroSide {
    fn read(&self, points: &[PointIx], out: &mut Vec<V3>) {
        out.extend(points.iter().map(|&a| self.v_now[a.0]));
    }

    fn write(&mut self, points: &[PointIx], v: &[V3]) {
        for (&PointIx(a), new) in points.iter().zip(v) {
            let change: V3 = std::array::from_fn(|k| new[k] - self.v_now[a][k]);
            self.v_now[a] = *new;
            let body_v = &mut self.body.state_mut().1[a];
            for k in 0..3 {
                body_v[k] += change[k];
            }
        }
    }
}
