//! The transition zone T as LAMMPS sees it: supercells whose atoms LAMMPS holds for their
//! forces. Free single-rate cells are exactly MD, and LAMMPS's `fix nve` integrates them; the
//! zone integrates the others ("own" cells: multi-rate, frozen, Gear) in the cell variables.
//! At every `post_force` it reads the total forces of its own atoms, finishes their
//! velocity-Verlet step, starts the next one and writes the new positions back (docs/design.md
//! section 1): at step n the forces are f(x^n); the zone sets
//! v^n = v^{n−½} + ½Δt a^n, v^{n+½} = v^n + ½Δt a^n, x^{n+1} = x^n + Δt v^{n+½}, all in the
//! cell variables r, φ, S, and LAMMPS computes f(x^{n+1}) at step n+1 with A moved by `fix nve`.
//! The cell the T ↔ M join touches is read every step whoever integrates it.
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
use crate::mmmd::{Damper, Supercell};
use crate::tensor::V3;
use crate::units::FTM2V;

/// MD steps between projections onto the constraints. Integration breaks them by O(Δt³) per
/// step (relative 1e-12 here), so projecting every step buys nothing measurable: the free-block
/// test gives the same 7e-9 either way, at a third less cost.
const PROJECT_EVERY: i64 = 8;

/// MD steps between applications of the absorber (each with e^{−γ k Δt}): its damping is a
/// first-order splitting, and the fastest wave it must take out turns by ω k Δt ≈ 0.2 rad
/// between applications (ω ≤ 13 rad/ps for kh ≤ 3), well short of the aliasing at π. Every 4,
/// 8 and 16 steps gave the same R(k) to two digits (R(0.9) = 3.70e-3, 5.2e-4 of a kh = 0.9
/// packet taken, 96.5 % at kh = 2.0; docs/coupling.md), each halving the absorber's cost
/// (0.36 µs per MD step at 8). In 2-D the zone-edge waves turn by ω k Δt ≈ 1.9 rad at 32
/// (ω ≤ 58 rad/ps), still short of π: 16 and 32 gave wave2d the same E_A(10 ps) to 1.4e-3 of
/// itself and e_M to 3 digits, and 32 halves the fit's cost (docs/coupling.md).
pub const ABSORB_EVERY: i64 = 16;
pub const ABSORB_EVERY_2D: i64 = 32;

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
    /// x^n and v^n of the own and joined cells' atoms at the last step handled (LAMMPS
    /// already holds the own cells' x^{n+1}); see [`positions`](Self::positions).
    x_now: Vec<Vec<V3>>,
    v_now: Vec<Vec<V3>>,
    /// x^{n+1} as written to LAMMPS at the last step.
    x_next: Vec<Vec<V3>>,
    /// After [`restore`](Self::restore): the next call (the set-up of LAMMPS's first run, at
    /// the checkpoint's step) writes x^{n+1} and v^n again instead of stepping.
    rewrite: bool,
    /// Total forces f^n of the same atoms, the join's included (eV/Å); see
    /// [`forces`](Self::forces).
    f_now: Vec<Vec<V3>>,
    /// MD steps per step of r, φ and S.
    steps: [i64; 3],
    /// Leave free single-rate cells to LAMMPS's `fix nve`, atom by atom (the default; false
    /// forces the cell variables' own integration, for tests).
    atomwise: bool,
    /// Wall seconds spent in the callback (the coupler's share of a run).
    pub seconds: f64,
    /// What crossed between ranks under MPI ([`super::ranks`]).
    pub traffic: Traffic,
    /// Accelerations a^n of each cell (from the step's finishing kick, reused to start the next).
    acc: Vec<Accelerations>,
    /// Cells frozen as the paper's filter (Eq. 26), with their reference S⁰.
    frozen: Vec<Option<Vec<V3>>>,
    /// The stadium absorber over the zone's atoms (cells in order, atoms in order).
    absorber: Option<Box<dyn Damper>>,
    /// MD steps between applications of the absorber.
    absorb_every: i64,
    /// The velocities of the absorber's extra data points (2-D: M's points near T), read when
    /// it is applied and written back damped.
    absorber_points: Option<Box<dyn PointVelocities>>,
    /// Extra forces on the zone's atoms (eV/Å) added to LAMMPS's before each step's update: the
    /// T ↔ M interface. Called with the cells and their current atom positions x^n.
    extra_force: Option<Box<ExtraForce>>,
    /// Virtual atoms beyond T (the displacement join): LAMMPS ids, local indices, and their
    /// positions x^{n+1} as `place_pads` gives them from T's x^{n+1} after every step.
    pads: Vec<Tag>,
    pad_local: Vec<usize>,
    pad_x: Vec<V3>,
    /// The pads' x^n, where LAMMPS's forces of step n saw them (a resumed run's set-up puts
    /// them back there before recomputing the forces).
    pad_x_now: Vec<V3>,
    place_pads: Option<Box<PlacePads>>,
    /// Integrate φ and S with Gear's predictor–corrector, and each cell's Nordsieck vectors.
    gear: bool,
    gears: Vec<Option<CellGear>>,
    /// ½ Δt FTM2V / m of every atom.
    half_kick: Vec<Vec<f64>>,
    /// Cells the join reads and loads (T's last): for those LAMMPS integrates, their x^n and
    /// f^n are read and the join's force is added to LAMMPS's.
    joined: Vec<usize>,
    /// The join's forces on LAMMPS-integrated atoms at this step (cell, atom, eV/Å), added
    /// again when a run's set-up recomputes LAMMPS's forces.
    external: Vec<(usize, usize, V3)>,
    /// Scratch of the absorber's velocities (atoms, and its data points).
    absorb_v: Vec<V3>,
    /// Scratch: a cell's Ṡ before the trial half kick ([`finish_cells`](Self::finish_cells)).
    s_dot_before: Vec<V3>,
    absorb_points: Vec<V3>,
    /// The cells sorted once the zone is configured: the zone's own (`own`), those LAMMPS
    /// integrates, and of these the ones the join touches (`joined_lammps`); `read` are the
    /// cells whose atoms each step reads.
    by_lammps: Vec<bool>,
    own: Vec<usize>,
    joined_lammps: Vec<usize>,
    read: Vec<usize>,
}

/// Which cells' local indices a call checks.
#[derive(Clone, Copy)]
enum Cells {
    All,
    Read,
}

/// The velocities of an absorber's extra data points (2-D: M's points near T): read into the
/// vector before the absorber is applied, and written back damped after.
pub trait PointVelocities {
    fn read(&mut self, out: &mut Vec<V3>);
    fn write(&mut self, v: &[V3]);
}

/// Writes the virtual atoms' positions (the slice) from T's new atom positions (by cell).
pub type PlacePads = dyn FnMut(&[Vec<V3>], &mut [V3]);

/// What the exchange between ranks (`coupling::ranks`) moved, for the run's summary: per step
/// on average, the doubles that crossed between ranks and the messages.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct Traffic {
    pub ranks: usize,
    pub calls: u64,
    /// Doubles sent to rank 0 and back, all ranks together.
    pub doubles: u64,
    pub messages: u64,
    /// Wall seconds this rank spent in the exchange, rank 0's zone step excluded.
    pub seconds: f64,
}

/// The part of a zone that changes during a run: what a checkpoint stores to continue it bit
/// for bit.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct ZoneState {
    pub cells: Vec<Supercell>,
    pub x_now: Vec<Vec<V3>>,
    pub v_now: Vec<Vec<V3>>,
    pub x_next: Vec<Vec<V3>>,
    pub f_now: Vec<Vec<V3>>,
    pub acc: Vec<Accelerations>,
    pub last_step: Option<i64>,
    pub seconds: f64,
    pub absorbed: f64,
    pub pad_x: Vec<V3>,
    pub pad_x_now: Vec<V3>,
    pub gears: Vec<Option<CellGear>>,
    pub external: Vec<(usize, usize, V3)>,
}

/// One cell as [`TransitionZone::builder`] takes it: its atoms' LAMMPS ids, reference positions,
/// masses, and initial positions and velocities.
pub type CellInit = (Vec<Tag>, Vec<V3>, Vec<f64>, Vec<V3>, Vec<V3>);

/// Adds forces (eV/Å) to `f` (by cell and atom) from the positions `x` at time step `step`.
pub type ExtraForce = dyn FnMut(i64, &[Vec<V3>], &mut [Vec<V3>]) -> CallbackResult;

/// The T ↔ M join as the zone sees it: the force it adds to T's atoms every step, and the cells
/// it reads and loads.
pub struct ZoneJoin {
    pub force: Box<ExtraForce>,
    pub cells: Vec<usize>,
}

/// The displacement join's virtual atoms: their LAMMPS ids, initial positions, and how their
/// positions follow T's.
pub struct Pads {
    pub tags: Vec<Tag>,
    pub x: Vec<V3>,
    pub place: Box<PlacePads>,
}

/// The absorber as configured: its damper, the MD steps between its applications, and what it
/// reads of M's points.
type Absorbing = (Box<dyn Damper>, i64, Option<Box<dyn PointVelocities>>);

/// A zone being configured ([`TransitionZone::builder`]): every setting is given before the
/// zone exists, so none depends on the order of the others, and [`build`](Self::build) checks
/// them together.
pub struct ZoneBuilder {
    cells: Vec<Supercell>,
    tags: Vec<Vec<Tag>>,
    x: Vec<Vec<V3>>,
    v: Vec<Vec<V3>>,
    dt: f64,
    steps: [i64; 3],
    gear: bool,
    atomwise: bool,
    frozen: Vec<(usize, Vec<V3>)>,
    absorber: Option<Absorbing>,
    join: Option<ZoneJoin>,
    pads: Option<Pads>,
}

/// A combination of settings [`ZoneBuilder::build`] refuses.
#[derive(Debug, Clone, PartialEq)]
pub enum ZoneError {
    /// A variable's step is not a positive number of MD steps.
    Steps([i64; 3]),
    /// The absorber would act every `0` (or fewer) MD steps.
    AbsorbEvery(i64),
    /// A cell index beyond the zone's `cells` cells (frozen or joined).
    Cell { what: &'static str, cell: usize, cells: usize },
    /// A frozen cell's reference S⁰ has another number of atoms than the cell.
    Frozen { cell: usize, atoms: usize, given: usize },
    /// The pads' ids and positions differ in number.
    Pads { tags: usize, positions: usize },
    /// Pads without a join: nothing would hold T's end.
    PadsWithoutJoin,
}

impl std::fmt::Display for ZoneError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ZoneError::Steps(s) => write!(f, "the steps of r, φ and S must be positive numbers of MD steps, not {s:?}"),
            ZoneError::AbsorbEvery(k) => write!(f, "the absorber must act every k ≥ 1 MD steps, not {k}"),
            ZoneError::Cell { what, cell, cells } => write!(f, "{what} cell {cell} is not one of the zone's {cells}"),
            ZoneError::Frozen { cell, atoms, given } => write!(f, "frozen cell {cell} has {atoms} atoms, its S⁰ {given}"),
            ZoneError::Pads { tags, positions } => write!(f, "{tags} virtual atoms but {positions} positions"),
            ZoneError::PadsWithoutJoin => write!(f, "virtual atoms need a join to follow"),
        }
    }
}

impl std::error::Error for ZoneError {}

impl ZoneBuilder {
    /// The cells as built from their atoms (for settings that depend on them).
    pub fn cells(&self) -> &[Supercell] {
        &self.cells
    }

    /// MD steps per step of r, φ and S (default one each).
    pub fn steps(mut self, steps: [i64; 3]) -> Self {
        self.steps = steps;
        self
    }

    /// Gear's predictor–corrector for φ and S (default off: impulse multiple time stepping).
    pub fn gear(mut self, gear: bool) -> Self {
        self.gear = gear;
        self
    }

    /// Leave free single-rate cells to LAMMPS's `fix nve` (the default; false forces the cell
    /// variables' own integration, for tests).
    pub fn atomwise(mut self, atomwise: bool) -> Self {
        self.atomwise = atomwise;
        self
    }

    /// Makes cell `c` a frozen filter cell (the paper's Eq. 26): S_i stays S_i⁰.
    pub fn freeze(mut self, c: usize, s0: Vec<V3>) -> Self {
        self.frozen.push((c, s0));
        self
    }

    /// The absorber over the zone's atoms (cells in order, atoms in order), applied every
    /// `every` MD steps, with the velocities of its extra data points if it has any.
    pub fn absorber(mut self, absorber: Box<dyn Damper>, every: i64, points: Option<Box<dyn PointVelocities>>) -> Self {
        self.absorber = Some((absorber, every, points));
        self
    }

    /// The T ↔ M join.
    pub fn join(mut self, join: ZoneJoin) -> Self {
        self.join = Some(join);
        self
    }

    /// The displacement join's virtual atoms.
    pub fn pads(mut self, pads: Pads) -> Self {
        self.pads = Some(pads);
        self
    }

    /// The zone, or the first setting that does not fit the others.
    pub fn build(self) -> Result<TransitionZone, ZoneError> {
        let n_cells = self.cells.len();
        if self.steps.iter().any(|&k| k < 1) {
            return Err(ZoneError::Steps(self.steps));
        }
        if let Some((_, every, _)) = &self.absorber {
            if *every < 1 {
                return Err(ZoneError::AbsorbEvery(*every));
            }
        }
        for (c, s0) in &self.frozen {
            match self.cells.get(*c) {
                None => return Err(ZoneError::Cell { what: "frozen", cell: *c, cells: n_cells }),
                Some(cell) if cell.len() != s0.len() => return Err(ZoneError::Frozen { cell: *c, atoms: cell.len(), given: s0.len() }),
                _ => {}
            }
        }
        if let Some(&cell) = self.join.iter().flat_map(|j| &j.cells).find(|&&c| c >= n_cells) {
            return Err(ZoneError::Cell { what: "joined", cell, cells: n_cells });
        }
        if let Some(p) = &self.pads {
            if p.tags.len() != p.x.len() {
                return Err(ZoneError::Pads { tags: p.tags.len(), positions: p.x.len() });
            }
            if self.join.is_none() {
                return Err(ZoneError::PadsWithoutJoin);
            }
        }
        let dt = self.dt;
        let mut cells = self.cells;
        let mut frozen = vec![None; n_cells];
        for (c, s0) in self.frozen {
            cells[c].freeze(&s0);
            frozen[c] = Some(s0);
        }
        let f = self.x.iter().map(|x| vec![[0.0; 3]; x.len()]).collect();
        let half_kick = cells.iter().map(|c| c.mass.iter().map(|m| 0.5 * dt * FTM2V / m).collect()).collect();
        let (absorber, absorb_every, absorber_points) = match self.absorber {
            Some((a, every, points)) => (Some(a), every, points),
            None => (None, ABSORB_EVERY, None),
        };
        let (extra_force, joined) = self.join.map_or((None, Vec::new()), |j| (Some(j.force), j.cells));
        let (pads, pad_x, place_pads) = self.pads.map_or((Vec::new(), Vec::new(), None), |p| (p.tags, p.x, Some(p.place)));
        let mut zone = TransitionZone {
            acc: (0..n_cells).map(|_| Accelerations { r: [0.0; 3], phi: crate::tensor::ZERO, s: Vec::new() }).collect(),
            gears: vec![None; n_cells],
            cells,
            tags: self.tags,
            dt,
            last_step: None,
            local: Vec::new(),
            x_now: self.x.clone(),
            x_next: self.x,
            rewrite: false,
            v_now: self.v,
            f_now: f,
            frozen,
            seconds: 0.0,
            steps: self.steps,
            atomwise: self.atomwise,
            absorber,
            absorb_every,
            absorber_points,
            extra_force,
            pads,
            pad_local: Vec::new(),
            pad_x,
            pad_x_now: Vec::new(),
            place_pads,
            gear: self.gear,
            half_kick,
            joined,
            external: Vec::new(),
            absorb_v: Vec::new(),
            s_dot_before: Vec::new(),
            absorb_points: Vec::new(),
            by_lammps: Vec::new(),
            own: Vec::new(),
            joined_lammps: Vec::new(),
            read: Vec::new(),
            traffic: Default::default(),
        };
        zone.plan();
        Ok(zone)
    }
}

impl TransitionZone {
    /// A zone of cells built from their atoms' ids, reference positions, masses and initial
    /// positions and velocities, `dt` the MD step; configured on the builder.
    pub fn builder(dim: usize, cells: Vec<CellInit>, dt: f64) -> ZoneBuilder {
        let (mut out, mut tags, mut x, mut v) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (t, x_ref, m, xc, vc) in cells {
            let mut c = Supercell::new(dim, &x_ref, &m);
            c.set_from_atoms(&xc, &vc);
            out.push(c);
            tags.push(t);
            x.push(xc);
            v.push(vc);
        }
        ZoneBuilder {
            cells: out,
            tags,
            x,
            v,
            dt,
            steps: [1; 3],
            gear: false,
            atomwise: true,
            frozen: Vec::new(),
            absorber: None,
            join: None,
            pads: None,
        }
    }

    /// The energy the absorber has taken out (eV), if the zone has one.
    pub fn absorbed(&self) -> Option<f64> {
        self.absorber.as_ref().map(|a| a.removed())
    }

    /// LAMMPS ids of the displacement join's virtual atoms.
    pub fn pads(&self) -> &[Tag] {
        &self.pads
    }

    /// The state a checkpoint needs.
    pub fn state(&self) -> ZoneState {
        ZoneState {
            cells: self.cells.clone(),
            x_now: self.x_now.clone(),
            v_now: self.v_now.clone(),
            x_next: self.x_next.clone(),
            f_now: self.f_now.clone(),
            acc: self.acc.clone(),
            last_step: self.last_step,
            seconds: self.seconds,
            absorbed: self.absorber.as_ref().map_or(0.0, |a| a.removed()),
            pad_x: self.pad_x.clone(),
            pad_x_now: self.pad_x_now.clone(),
            gears: self.gears.clone(),
            external: self.external.clone(),
        }
    }

    /// Puts a checkpoint's state back; LAMMPS's next call at that step rewrites the atoms.
    pub fn restore(&mut self, s: ZoneState) {
        (self.cells, self.x_now, self.v_now, self.x_next) = (s.cells, s.x_now, s.v_now, s.x_next);
        (self.f_now, self.acc, self.last_step, self.seconds) = (s.f_now, s.acc, s.last_step, s.seconds);
        if let Some(a) = self.absorber.as_mut() {
            a.set_removed(s.absorbed);
        }
        (self.pad_x, self.pad_x_now) = (s.pad_x, s.pad_x_now);
        if !s.gears.is_empty() {
            self.gears = s.gears;
        }
        self.external = s.external;
        self.rewrite = true;
    }

    /// Number of atoms in the zone.
    pub fn atoms(&self) -> usize {
        self.tags.iter().map(Vec::len).sum()
    }

    /// Local indices of the zone's atoms, checked against LAMMPS's ids for the cells `cells`
    /// (those a call touches) and the pads, and rebuilt from the ids if any moved.
    fn map_locals(&mut self, ids: &[Tag], cells: Cells) -> CallbackResult {
        let same = |t: &[Tag], l: &[usize]| t.len() == l.len() && t.iter().zip(l).all(|(t, &i)| ids.get(i) == Some(t));
        let ok = self.local.len() == self.tags.len()
            && match cells {
                Cells::All => (0..self.tags.len()).all(|c| same(&self.tags[c], &self.local[c])),
                Cells::Read => self.read.iter().all(|&c| same(&self.tags[c], &self.local[c])),
            }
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
                    _ => Err(format!("transition atom {tag} is not among the atoms LAMMPS handed to the zone (lost from the box, or held by no rank that sent it)")),
                })
                .collect()
        };
        self.local = self.tags.iter().map(|t| find(t)).collect::<Result<_, _>>()?;
        self.pad_local = find(&self.pads)?;
        Ok(())
    }

    /// The LAMMPS ids a call reads, for the ranks that hand the atoms over
    /// ([`super::ranks`]): those of every call (the cells read each step, and the pads), the
    /// rest of the zone's, and the period of the MD steps that read every atom (the
    /// absorber's); the first call of every `run` (its set-up, or the first step) reads all.
    pub fn reads(&self) -> (Vec<Tag>, Vec<Tag>, Option<i64>) {
        let every: Vec<Tag> = self.read.iter().flat_map(|&c| self.tags[c].iter().copied()).chain(self.pads.iter().copied()).collect();
        let rest = (0..self.cells.len()).filter(|c| !self.read.contains(c)).flat_map(|c| self.tags[c].iter().copied()).collect();
        (every, rest, self.absorber.is_some().then_some(self.absorb_every))
    }

    /// The `fix external` callback: one velocity-Verlet step of every cell (timed).
    pub fn callback(&mut self, s: &mut ExternalStep<'_>) -> CallbackResult {
        let t0 = std::time::Instant::now();
        let out = self.advance(s);
        self.seconds += t0.elapsed().as_secs_f64();
        out
    }

    /// Whether cell `c` is left to LAMMPS's `fix nve`: a free cell on one time step for all its
    /// variables. Its constrained MMMD equations are then exactly the atoms' own ẍ = f/m (module
    /// doc of [`crate::mmmd`]), so velocity Verlet on the atoms is the same dynamics — the
    /// free-block test gives 7e-9 through the cell variables and bit for bit this way — at no
    /// cost to the coupler. Such a cell's r, φ, S are not kept (the absorber, the outputs and
    /// checkpoints use the atoms); `Supercell::set_from_atoms` gives them.
    pub fn cartesian(&self, c: usize) -> bool {
        self.atomwise && !self.gear && self.steps == [1; 3] && self.frozen[c].is_none()
    }

    /// Positions of cell `c`'s atoms at the last step handled, given LAMMPS's positions by id
    /// (`lmp_x`, 3 per atom): LAMMPS's own for the cells it integrates (it holds x^n between
    /// runs), the zone's x^n for the others (LAMMPS holds their x^{n+1}).
    pub fn positions(&self, c: usize, lmp_x: &[f64]) -> Vec<V3> {
        self.by_id(c, lmp_x, &self.x_now[c])
    }

    /// Total forces on cell `c`'s atoms at the last step handled, the join's included, given
    /// LAMMPS's forces by id (which include the join's force the zone added).
    pub fn forces(&self, c: usize, lmp_f: &[f64]) -> Vec<V3> {
        self.by_id(c, lmp_f, &self.f_now[c])
    }

    fn by_id(&self, c: usize, lmp: &[f64], own: &[V3]) -> Vec<V3> {
        if self.cartesian(c) {
            self.tags[c].iter().map(|&t| std::array::from_fn(|k| lmp[3 * (t as usize - 1) + k])).collect()
        } else {
            own.to_vec()
        }
    }

    /// MD steps of φ and S, and the fractions of their current steps reached at MD step n
    /// (1 at the step's end, where the corrector acts).
    fn gear_fractions(&self, n: i64) -> [f64; 2] {
        [self.steps[1], self.steps[2]].map(|k| {
            let r = n.rem_euclid(k);
            if r == 0 {
                1.0
            } else {
                r as f64 / k as f64
            }
        })
    }

    /// Sorts the cells (see `by_lammps`), once the zone is configured.
    fn plan(&mut self) {
        self.by_lammps = (0..self.cells.len()).map(|c| self.cartesian(c)).collect();
        self.own = (0..self.cells.len()).filter(|&c| !self.by_lammps[c]).collect();
        self.joined_lammps = self.joined.iter().copied().filter(|&c| self.by_lammps[c]).collect();
        self.read = (0..self.cells.len()).filter(|&c| !self.by_lammps[c] || self.joined.contains(&c)).collect();
    }

    fn advance(&mut self, s: &mut ExternalStep<'_>) -> CallbackResult {
        if self.last_step == Some(s.timestep) {
            if std::mem::take(&mut self.rewrite) {
                self.map_locals(s.ids, Cells::All)?;
                for &c in &self.own {
                    for (k, &i) in self.local[c].iter().enumerate() {
                        (s.x[i], s.v[i]) = (self.x_next[c][k], self.v_now[c][k]);
                    }
                }
                self.write_pads(s);
            } else {
                // Under MPI the ranks' atoms may come in another order than at the last call.
                self.map_locals(s.ids, Cells::Read)?;
            }
            // A run's set-up (`pre yes`) recomputes the forces: the join's part goes in again.
            for &(c, k, f) in &self.external {
                add(&mut s.f[self.local[c][k]], f);
            }
            return Ok(());
        }
        let first = self.last_step.is_none();
        self.last_step = Some(s.timestep);
        let absorbing = self.absorber.is_some() && s.timestep % self.absorb_every == 0;
        self.map_locals(s.ids, if first || absorbing { Cells::All } else { Cells::Read })?;
        for j in 0..self.read.len() {
            let c = self.read[j];
            for (k, &i) in self.local[c].iter().enumerate() {
                self.f_now[c][k] = s.f[i];
                self.x_now[c][k] = s.x[i];
            }
        }
        if let Some(extra) = self.extra_force.as_mut() {
            extra(s.timestep, &self.x_now, &mut self.f_now)?;
        }
        // What the join adds to LAMMPS-integrated atoms acts in LAMMPS's second half kick.
        self.external.clear();
        for j in 0..self.joined_lammps.len() {
            let c = self.joined_lammps[j];
            for (k, &i) in self.local[c].iter().enumerate() {
                let (f, g) = (self.f_now[c][k], s.f[i]);
                let extra = [f[0] - g[0], f[1] - g[1], f[2] - g[2]];
                if extra != [0.0; 3] {
                    self.external.push((c, k, extra));
                    s.f[i] = f;
                }
            }
        }
        let n = s.timestep;
        let half: [f64; 3] = std::array::from_fn(|j| if n % self.steps[j] == 0 { 0.5 * self.steps[j] as f64 * self.dt } else { 0.0 });
        if first {
            self.start_cells();
        } else {
            self.finish_cells(n, half);
            self.absorb(n, s);
        }
        // x^{n+1} of the joined LAMMPS-integrated cells, as LAMMPS will compute it: v^{n+½} =
        // v^{n−½} + Δt f^n/m, or v^0 + ½Δt f^0/m at the first call (the set-up at step 0, where
        // `v` is v^0 rather than a half-step velocity).
        let dt = self.dt;
        for j in 0..self.joined_lammps.len() {
            let c = self.joined_lammps[j];
            let kicks = if first { 1.0 } else { 2.0 };
            for (k, &i) in self.local[c].iter().enumerate() {
                let (v, f, x, w) = (s.v[i], self.f_now[c][k], self.x_now[c][k], kicks * self.half_kick[c][k]);
                self.x_next[c][k] = std::array::from_fn(|q| x[q] + dt * (v[q] + w * f[q]));
            }
        }
        self.start_next_step(n, half, s);
        if let Some(place) = self.place_pads.as_mut() {
            self.pad_x_now.clone_from(&self.pad_x);
            place(&self.x_next, &mut self.pad_x);
        }
        self.write_pads(s);
        Ok(())
    }

    /// The first call of a run: accelerations of the zone's own cells (and their Gear vectors).
    fn start_cells(&mut self) {
        for j in 0..self.own.len() {
            let c = self.own[j];
            let cell = &self.cells[c];
            accelerations(cell, &self.f_now[c], self.frozen[c].is_some(), &mut self.acc[c]);
            if self.gear {
                let h = [self.steps[1], self.steps[2]].map(|k| k as f64 * self.dt);
                self.gears[c] = Some(CellGear::new(cell, &self.acc[c], h));
            }
            for k in 0..cell.len() {
                self.v_now[c][k] = cell.velocity(k);
            }
        }
    }

    /// v^n of the zone's own cells: the second half kick of step n (Gear: the correction).
    fn finish_cells(&mut self, n: i64, half: [f64; 3]) {
        for j in 0..self.own.len() {
            let c = self.own[j];
            let cell = &mut self.cells[c];
            // v^n = v^{n−½} + ½Δt a(x^n, v^n): a^n depends on the rates through the
            // φ Σ m Ṡ⊗Ṡ and φ̇ Ṡ terms, so the half kick is implicit; one fixed-point pass (a at
            // v^{n−½}, then at the v^n that gives) makes the step second order, and the same a^n
            // starts the next step. Gear: the cell sits at its predicted φ, S and rates, where
            // a^n is evaluated.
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
                None => {
                    let (r_dot, phi_dot) = (cell.r_dot, cell.phi_dot);
                    self.s_dot_before.clone_from(&cell.s_dot);
                    cell.kick(&self.acc[c], half);
                    accelerations(cell, &self.f_now[c], self.frozen[c].is_some(), &mut self.acc[c]);
                    (cell.r_dot, cell.phi_dot) = (r_dot, phi_dot);
                    cell.s_dot.clone_from(&self.s_dot_before);
                    cell.kick(&self.acc[c], half);
                }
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
    }

    /// The absorber every `absorb_every` steps, on the zone's v^n and on LAMMPS's v^{n−½} of
    /// the cells it integrates (a damping between the two half kicks of LAMMPS's step).
    fn absorb(&mut self, n: i64, s: &mut ExternalStep<'_>) {
        if self.absorber.is_none() || n % self.absorb_every != 0 {
            return;
        }
        self.absorb_v.clear();
        for c in 0..self.cells.len() {
            for (k, &i) in self.local[c].iter().enumerate() {
                self.absorb_v.push(if self.by_lammps[c] { s.v[i] } else { self.v_now[c][k] });
            }
        }
        self.absorb_points.clear();
        if let Some(points) = self.absorber_points.as_mut() {
            points.read(&mut self.absorb_points);
        }
        if let Some(absorber) = self.absorber.as_mut() {
            absorber.apply(&mut self.absorb_v, &mut self.absorb_points, self.absorb_every as f64 * self.dt);
        }
        if let Some(points) = self.absorber_points.as_mut() {
            points.write(&self.absorb_points);
        }
        let mut vs = self.absorb_v.iter();
        for c in 0..self.cells.len() {
            for (k, &i) in self.local[c].iter().enumerate() {
                let v = *vs.next().expect("one velocity per atom");
                if self.by_lammps[c] {
                    s.v[i] = v;
                } else {
                    self.v_now[c][k] = v;
                }
            }
            if !self.by_lammps[c] {
                self.cells[c].set_velocities(&self.v_now[c]);
                if let Some(g) = self.gears[c].as_mut() {
                    g.reset(&self.cells[c]);
                }
            }
        }
    }

    /// Writes v^n and starts step n + 1 of the zone's own cells: x^{n+1} to LAMMPS.
    fn start_next_step(&mut self, n: i64, half: [f64; 3], s: &mut ExternalStep<'_>) {
        let fractions = self.gear_fractions(n + 1);
        for j in 0..self.own.len() {
            let c = self.own[j];
            let cell = &mut self.cells[c];
            match self.gears[c].as_mut() {
                Some(g) => {
                    // r: velocity Verlet; φ and S: the predictor at step n + 1.
                    cell.kick(&self.acc[c], [half[0], 0.0, 0.0]);
                    cell.drift_r(self.dt);
                    g.place(cell, fractions);
                }
                None => {
                    cell.kick(&self.acc[c], half);
                    cell.drift(self.dt);
                }
            }
            for (k, &i) in self.local[c].iter().enumerate() {
                s.v[i] = self.v_now[c][k];
                self.x_next[c][k] = cell.position(k);
                s.x[i] = self.x_next[c][k];
            }
        }
    }

    /// The virtual atoms at x^{n+1}, at rest (LAMMPS does not integrate them).
    fn write_pads(&self, s: &mut ExternalStep<'_>) {
        for (&i, x) in self.pad_local.iter().zip(&self.pad_x) {
            (s.x[i], s.v[i]) = (*x, [0.0; 3]);
        }
    }
}

fn add(f: &mut V3, g: V3) {
    for k in 0..3 {
        f[k] += g[k];
    }
}

/// The cell's accelerations; a frozen cell has no internal ones (S̈ = 0, Eq. 26).
fn accelerations(cell: &Supercell, f: &[V3], frozen: bool, out: &mut Accelerations) {
    cell.accelerations_into(f, out);
    if frozen {
        out.s.iter_mut().for_each(|s| *s = [0.0; 3]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two cells of three atoms on the chain.
    fn builder() -> ZoneBuilder {
        let cell = |c: usize| {
            let x: Vec<V3> = (0..3).map(|i| [(3 * c + i) as f64 * 2.878, 0.0, 0.0]).collect();
            ((1..=3).map(|i| (3 * c + i) as Tag).collect(), x.clone(), vec![26.98; 3], x, vec![[0.0; 3]; 3])
        };
        TransitionZone::builder(1, vec![cell(0), cell(1)], 0.001)
    }

    #[test]
    fn the_builder_refuses_settings_that_do_not_fit_the_zone() {
        let err = |b: ZoneBuilder| b.build().err().expect("refused");
        assert_eq!(err(builder().steps([1, 0, 1])), ZoneError::Steps([1, 0, 1]));
        assert_eq!(err(builder().freeze(2, vec![[0.0; 3]; 3])), ZoneError::Cell { what: "frozen", cell: 2, cells: 2 });
        assert_eq!(err(builder().freeze(1, vec![[0.0; 3]; 2])), ZoneError::Frozen { cell: 1, atoms: 3, given: 2 });
        let join = |cells| ZoneJoin { force: Box::new(|_, _, _| Ok(())), cells };
        assert_eq!(err(builder().join(join(vec![1, 5]))), ZoneError::Cell { what: "joined", cell: 5, cells: 2 });
        let pads = |n| Pads { tags: vec![7], x: vec![[0.0; 3]; n], place: Box::new(|_, _| {}) };
        assert_eq!(err(builder().join(join(vec![1])).pads(pads(2))), ZoneError::Pads { tags: 1, positions: 2 });
        assert_eq!(err(builder().pads(pads(1))), ZoneError::PadsWithoutJoin);
        let zone = builder().steps([1, 2, 2]).join(join(vec![1])).pads(pads(1)).build().expect("fits");
        assert!(!zone.cartesian(0) && zone.pads() == [7]);
    }
}
