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

use super::handles::{CellId, LocalIx, PointIx};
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

/// The transition zone: its state (what a checkpoint saves), its plan (which atoms are where),
/// how its cells are integrated, its absorber, and scratch. The T ↔ M join and M itself are
/// not in it: [`super::Coupler`] steps them between the zone's stages.
pub struct TransitionZone {
    state: ZoneState,
    plan: ZonePlan,
    scheme: Scheme,
    absorber: Option<Absorbing>,
    /// After [`restore`](Self::restore): the next call (the set-up of LAMMPS's first run, at
    /// the checkpoint's step) writes x^{n+1} and v^n again instead of stepping.
    rewrite: bool,
    scratch: Scratch,
}

/// Which of LAMMPS's atoms the zone's cells and pads are, and the cells' roles.
struct ZonePlan {
    /// LAMMPS ids of each cell's atoms, in the cell's order.
    tags: Vec<Vec<Tag>>,
    /// Reference positions of each cell's atoms.
    x_ref: Vec<Vec<V3>>,
    /// Local index of each atom (by cell), checked against the ids on every call.
    local: Vec<Vec<LocalIx>>,
    /// Virtual atoms beyond T (the displacement join's): LAMMPS ids and local indices.
    pads: Vec<Tag>,
    pad_local: Vec<LocalIx>,
    /// Whether LAMMPS's `fix nve` integrates each cell ([`TransitionZone::cartesian`]).
    by_lammps: Vec<bool>,
    /// The zone's own cells (the others); the cells the join reads and loads (T's last) that
    /// LAMMPS integrates, whose x^n and f^n are read and whose LAMMPS force gets the join's;
    /// and the cells whose atoms each step reads (own or joined).
    own: Vec<CellId>,
    joined_lammps: Vec<CellId>,
    read: Vec<CellId>,
}

/// How the zone's own cells are integrated.
struct Scheme {
    dt: f64,
    /// MD steps per step of r, φ and S.
    steps: [i64; 3],
    /// Integrate φ and S with Gear's predictor–corrector.
    gear: bool,
    /// Leave free single-rate cells to LAMMPS's `fix nve`, atom by atom (the default; false
    /// forces the cell variables' own integration, for tests).
    atomwise: bool,
    /// Cells frozen as the paper's filter (Eq. 26), with their reference S⁰.
    frozen: Vec<Option<Vec<V3>>>,
    /// ½ Δt FTM2V / m of every atom.
    half_kick: Vec<Vec<f64>>,
}

/// The stadium absorber over the zone's atoms (cells in order, atoms in order), applied every
/// `every` MD steps, and the M points whose velocities it also reads and damps (2-D).
struct Absorbing {
    damper: Box<dyn Damper>,
    every: i64,
    points: Vec<PointIx>,
}

/// Buffers reused from step to step.
#[derive(Default)]
struct Scratch {
    /// The absorber's velocities (atoms, and its data points).
    absorb_v: Vec<V3>,
    absorb_points: Vec<V3>,
    /// A cell's Ṡ before the trial half kick ([`TransitionZone::finish_cells`]).
    s_dot_before: Vec<V3>,
}

/// Which cells' local indices a call checks.
#[derive(Clone, Copy)]
enum Cells {
    All,
    Read,
}

/// What a call of the step found ([`TransitionZone::begin`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Begin {
    /// A repeated call at the step last handled (a run's set-up): the atoms were put back,
    /// nothing is stepped.
    Repeat,
    /// A new MD step, the run's first if `first`: x^n and f^n of the cells read are in
    /// [`ZoneState::x_now`] and [`ZoneState::f_now`].
    Step { first: bool },
}

/// T's atoms as the join sees them at a step ([`TransitionZone::join_view`]), by cell: x^n and
/// the reference positions to read, f^n to add the join's forces to.
pub struct JoinView<'a> {
    pub x: &'a [Vec<V3>],
    pub x_ref: &'a [Vec<V3>],
    pub f: &'a mut [Vec<V3>],
}

/// The velocities of M's points that the absorber reads and damps (2-D: the points near T),
/// given as [`PointIx`]: read before the absorber acts, written back damped after.
pub trait PointVelocities {
    fn read(&self, points: &[PointIx], out: &mut Vec<V3>);
    fn write(&mut self, points: &[PointIx], v: &[V3]);
}

/// The part of a zone that changes during a run: what a checkpoint stores to continue it bit
/// for bit.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct ZoneState {
    pub cells: Vec<Supercell>,
    /// x^n and v^n of the own and joined cells' atoms at the last step handled (LAMMPS
    /// already holds the own cells' x^{n+1}); see [`TransitionZone::positions`].
    pub x_now: Vec<Vec<V3>>,
    pub v_now: Vec<Vec<V3>>,
    /// x^{n+1} as written to LAMMPS at the last step.
    pub x_next: Vec<Vec<V3>>,
    /// Total forces f^n of the same atoms, the join's included (eV/Å).
    pub f_now: Vec<Vec<V3>>,
    /// Accelerations a^n of each cell (from the step's finishing kick, reused to start the next).
    pub acc: Vec<Accelerations>,
    /// The last time step handled (a run's set-up calls again with the same step).
    pub last_step: Option<i64>,
    /// Wall seconds spent in the zone's step, M's included (the coupler's share of a run).
    pub seconds: f64,
    /// Energy the absorber has taken out (eV).
    pub absorbed: f64,
    /// The virtual atoms' x^{n+1}, and their x^n where LAMMPS's forces of step n saw them (a
    /// resumed run's set-up puts them back there before recomputing the forces).
    pub pad_x: Vec<V3>,
    pub pad_x_now: Vec<V3>,
    /// Each cell's Nordsieck vectors (Gear).
    pub gears: Vec<Option<CellGear>>,
    /// The join's forces on LAMMPS-integrated atoms at this step (cell, atom, eV/Å), added
    /// again when a run's set-up recomputes LAMMPS's forces.
    pub external: Vec<(CellId, usize, V3)>,
}

/// One cell as [`TransitionZone::builder`] takes it: its atoms' LAMMPS ids, reference positions,
/// masses, and initial positions and velocities.
pub type CellInit = (Vec<Tag>, Vec<V3>, Vec<f64>, Vec<V3>, Vec<V3>);

/// The displacement join's virtual atoms: their LAMMPS ids and initial positions.
pub struct Pads {
    pub tags: Vec<Tag>,
    pub x: Vec<V3>,
}

/// A zone being configured ([`TransitionZone::builder`]): every setting is given before the
/// zone exists, so none depends on the order of the others, and [`build`](Self::build) checks
/// them together.
pub struct ZoneBuilder {
    cells: Vec<Supercell>,
    tags: Vec<Vec<Tag>>,
    x_ref: Vec<Vec<V3>>,
    x: Vec<Vec<V3>>,
    v: Vec<Vec<V3>>,
    dt: f64,
    steps: [i64; 3],
    gear: bool,
    atomwise: bool,
    frozen: Vec<(usize, Vec<V3>)>,
    absorber: Option<Absorbing>,
    joined: Option<Vec<usize>>,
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

    /// Reference positions of each cell's atoms.
    pub fn x_ref(&self) -> &[Vec<V3>] {
        &self.x_ref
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
    /// `every` MD steps, with the M points whose velocities it also damps (none in 1-D).
    pub fn absorber(mut self, damper: Box<dyn Damper>, every: i64, points: Vec<PointIx>) -> Self {
        self.absorber = Some(Absorbing { damper, every, points });
        self
    }

    /// The cells the T ↔ M join reads and loads.
    pub fn join(mut self, cells: Vec<usize>) -> Self {
        self.joined = Some(cells);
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
        if let Some(a) = &self.absorber {
            if a.every < 1 {
                return Err(ZoneError::AbsorbEvery(a.every));
            }
        }
        for (c, s0) in &self.frozen {
            match self.cells.get(*c) {
                None => return Err(ZoneError::Cell { what: "frozen", cell: *c, cells: n_cells }),
                Some(cell) if cell.len() != s0.len() => return Err(ZoneError::Frozen { cell: *c, atoms: cell.len(), given: s0.len() }),
                _ => {}
            }
        }
        if let Some(&cell) = self.joined.iter().flatten().find(|&&c| c >= n_cells) {
            return Err(ZoneError::Cell { what: "joined", cell, cells: n_cells });
        }
        if let Some(p) = &self.pads {
            if p.tags.len() != p.x.len() {
                return Err(ZoneError::Pads { tags: p.tags.len(), positions: p.x.len() });
            }
            if self.joined.is_none() {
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
        let (pads, pad_x) = self.pads.map_or((Vec::new(), Vec::new()), |p| (p.tags, p.x));
        let state = ZoneState {
            acc: (0..n_cells).map(|_| Accelerations { r: [0.0; 3], phi: crate::tensor::ZERO, s: Vec::new() }).collect(),
            gears: vec![None; n_cells],
            cells,
            last_step: None,
            x_now: self.x.clone(),
            x_next: self.x,
            v_now: self.v,
            f_now: f,
            seconds: 0.0,
            absorbed: 0.0,
            pad_x,
            pad_x_now: Vec::new(),
            external: Vec::new(),
        };
        let scheme = Scheme { dt, steps: self.steps, gear: self.gear, atomwise: self.atomwise, frozen, half_kick };
        let joined: Vec<CellId> = self.joined.unwrap_or_default().into_iter().map(CellId).collect();
        let by_lammps: Vec<bool> = (0..n_cells).map(|c| scheme.cartesian(c)).collect();
        let cells = || (0..n_cells).map(CellId);
        let plan = ZonePlan {
            own: cells().filter(|&c| !by_lammps[c.0]).collect(),
            joined_lammps: joined.iter().copied().filter(|&c| by_lammps[c.0]).collect(),
            read: cells().filter(|&c| !by_lammps[c.0] || joined.contains(&c)).collect(),
            tags: self.tags,
            x_ref: self.x_ref,
            local: Vec::new(),
            pads,
            pad_local: Vec::new(),
            by_lammps,
        };
        Ok(TransitionZone { state, plan, scheme, absorber: self.absorber, rewrite: false, scratch: Scratch::default() })
    }
}

impl Scheme {
    /// See [`TransitionZone::cartesian`].
    fn cartesian(&self, c: usize) -> bool {
        self.atomwise && !self.gear && self.steps == [1; 3] && self.frozen[c].is_none()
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
}

impl TransitionZone {
    /// A zone of cells built from their atoms' ids, reference positions, masses and initial
    /// positions and velocities, `dt` the MD step; configured on the builder.
    pub fn builder(dim: usize, cells: Vec<CellInit>, dt: f64) -> ZoneBuilder {
        let (mut out, mut tags, mut x_ref, mut x, mut v) = (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (t, xr, m, xc, vc) in cells {
            let mut c = Supercell::new(dim, &xr, &m);
            c.set_from_atoms(&xc, &vc);
            out.push(c);
            tags.push(t);
            x_ref.push(xr);
            x.push(xc);
            v.push(vc);
        }
        ZoneBuilder {
            cells: out,
            tags,
            x_ref,
            x,
            v,
            dt,
            steps: [1; 3],
            gear: false,
            atomwise: true,
            frozen: Vec::new(),
            absorber: None,
            joined: None,
            pads: None,
        }
    }

    /// The cells' variables and the step's state.
    pub fn state(&self) -> &ZoneState {
        &self.state
    }

    /// The cells (their variables r, φ, S and their rates).
    pub fn cells(&self) -> &[Supercell] {
        &self.state.cells
    }

    /// LAMMPS ids of each cell's atoms, in the cell's order.
    pub fn tags(&self) -> &[Vec<Tag>] {
        &self.plan.tags
    }

    /// Reference positions of each cell's atoms.
    pub fn x_ref(&self) -> &[Vec<V3>] {
        &self.plan.x_ref
    }

    /// x^n of the cells read at the last step (by cell).
    pub fn x_now(&self) -> &[Vec<V3>] {
        &self.state.x_now
    }

    /// x^{n+1} of the cells read at the last step (by cell).
    pub fn x_next(&self) -> &[Vec<V3>] {
        &self.state.x_next
    }

    /// What M needs of the step just begun.
    pub fn join_view(&mut self) -> JoinView<'_> {
        JoinView { x: &self.state.x_now, x_ref: &self.plan.x_ref, f: &mut self.state.f_now }
    }

    /// Whether the zone has the displacement join's virtual atoms.
    pub fn has_pads(&self) -> bool {
        !self.plan.pads.is_empty()
    }

    /// Places the virtual atoms for step n + 1: `place` gets T's x^{n+1} and references and
    /// writes the pads' positions (the last ones become x^n).
    pub fn place_pads(&mut self, place: impl FnOnce(&[Vec<V3>], &[Vec<V3>], &mut [V3])) {
        self.state.pad_x_now.clone_from(&self.state.pad_x);
        place(&self.state.x_next, &self.plan.x_ref, &mut self.state.pad_x);
    }

    /// The energy the absorber has taken out (eV), if the zone has one.
    pub fn absorbed(&self) -> Option<f64> {
        self.absorber.as_ref().map(|_| self.state.absorbed)
    }

    /// LAMMPS ids of the displacement join's virtual atoms.
    pub fn pads(&self) -> &[Tag] {
        &self.plan.pads
    }

    /// Adds wall seconds to the zone's share of the run.
    pub fn add_seconds(&mut self, s: f64) {
        self.state.seconds += s;
    }

    /// Puts a checkpoint's state back; LAMMPS's next call at that step rewrites the atoms.
    pub fn restore(&mut self, s: ZoneState) {
        self.state = s;
        self.rewrite = true;
    }

    /// Number of atoms in the zone.
    pub fn atoms(&self) -> usize {
        self.plan.tags.iter().map(Vec::len).sum()
    }

    /// Local indices of the zone's atoms, checked against LAMMPS's ids for the cells `cells`
    /// (those a call touches) and the pads, and rebuilt from the ids if any moved.
    fn map_locals(&mut self, ids: &[Tag], cells: Cells) -> CallbackResult {
        let p = &mut self.plan;
        let same = |t: &[Tag], l: &[LocalIx]| t.len() == l.len() && t.iter().zip(l).all(|(t, &i)| ids.get(i.0) == Some(t));
        let ok = p.local.len() == p.tags.len()
            && match cells {
                Cells::All => (0..p.tags.len()).all(|c| same(&p.tags[c], &p.local[c])),
                Cells::Read => p.read.iter().all(|&c| same(&p.tags[c.0], &p.local[c.0])),
            }
            && same(&p.pads, &p.pad_local);
        if ok {
            return Ok(());
        }
        // Rebuild from the ids (LAMMPS may have re-ordered its local atoms).
        let max = ids.iter().copied().max().unwrap_or(0).max(0) as usize;
        let mut index = vec![None; max + 1];
        for (i, &t) in ids.iter().enumerate() {
            index[t as usize] = Some(LocalIx(i));
        }
        let find = |t: &[Tag]| -> Result<Vec<LocalIx>, String> {
            t.iter()
                .map(|&tag| {
                    index.get(tag as usize).copied().flatten().ok_or_else(|| {
                        format!("transition atom {tag} is not among the atoms LAMMPS handed to the zone (lost from the box, or held by no rank that sent it)")
                    })
                })
                .collect()
        };
        p.local = p.tags.iter().map(|t| find(t)).collect::<Result<_, _>>()?;
        p.pad_local = find(&p.pads)?;
        Ok(())
    }

    /// The LAMMPS ids a call reads, for the ranks that hand the atoms over
    /// ([`super::ranks`]): those of every call (the cells read each step, and the pads), the
    /// rest of the zone's, and the period of the MD steps that read every atom (the
    /// absorber's); the first call of every `run` (its set-up, or the first step) reads all.
    pub fn reads(&self) -> (Vec<Tag>, Vec<Tag>, Option<i64>) {
        let p = &self.plan;
        let every: Vec<Tag> = p.read.iter().flat_map(|&c| p.tags[c.0].iter().copied()).chain(p.pads.iter().copied()).collect();
        let rest = (0..p.tags.len()).filter(|&c| !p.read.contains(&CellId(c))).flat_map(|c| p.tags[c].iter().copied()).collect();
        (every, rest, self.absorber.as_ref().map(|a| a.every))
    }

    /// Whether cell `c` is left to LAMMPS's `fix nve`: a free cell on one time step for all its
    /// variables. Its constrained MMMD equations are then exactly the atoms' own ẍ = f/m (module
    /// doc of [`crate::mmmd`]), so velocity Verlet on the atoms is the same dynamics — the
    /// free-block test gives 7e-9 through the cell variables and bit for bit this way — at no
    /// cost to the coupler. Such a cell's r, φ, S are not kept (the absorber, the outputs and
    /// checkpoints use the atoms); `Supercell::set_from_atoms` gives them.
    pub fn cartesian(&self, c: usize) -> bool {
        self.plan.by_lammps[c]
    }

    /// Positions of cell `c`'s atoms at the last step handled, given LAMMPS's positions by id
    /// (`lmp_x`, 3 per atom): LAMMPS's own for the cells it integrates (it holds x^n between
    /// runs), the zone's x^n for the others (LAMMPS holds their x^{n+1}).
    pub fn positions(&self, c: usize, lmp_x: &[f64]) -> Vec<V3> {
        self.by_id(c, lmp_x, &self.state.x_now[c])
    }

    /// Total forces on cell `c`'s atoms at the last step handled, the join's included, given
    /// LAMMPS's forces by id (which include the join's force the zone added).
    pub fn forces(&self, c: usize, lmp_f: &[f64]) -> Vec<V3> {
        self.by_id(c, lmp_f, &self.state.f_now[c])
    }

    fn by_id(&self, c: usize, lmp: &[f64], own: &[V3]) -> Vec<V3> {
        if self.cartesian(c) {
            self.plan.tags[c].iter().map(|&t| std::array::from_fn(|k| lmp[3 * (t as usize - 1) + k])).collect()
        } else {
            own.to_vec()
        }
    }

    /// The step's first stage: at a repeated call (a run's set-up) the atoms put back and the
    /// join's forces added again; at a new step, x^n and f^n of the cells read.
    pub fn begin(&mut self, s: &mut ExternalStep<'_>) -> Result<Begin, Box<dyn std::error::Error + Send + Sync>> {
        if self.state.last_step == Some(s.timestep) {
            if std::mem::take(&mut self.rewrite) {
                self.map_locals(s.ids, Cells::All)?;
                for &c in &self.plan.own {
                    for (k, &i) in self.plan.local[c.0].iter().enumerate() {
                        (s.x[i.0], s.v[i.0]) = (self.state.x_next[c.0][k], self.state.v_now[c.0][k]);
                    }
                }
                self.write_pads(s);
            } else {
                // Under MPI the ranks' atoms may come in another order than at the last call.
                self.map_locals(s.ids, Cells::Read)?;
            }
            // A run's set-up (`pre yes`) recomputes the forces: the join's part goes in again.
            for &(c, k, f) in &self.state.external {
                add(&mut s.f[self.plan.local[c.0][k].0], f);
            }
            return Ok(Begin::Repeat);
        }
        let first = self.state.last_step.is_none();
        self.state.last_step = Some(s.timestep);
        let absorbing = self.absorber.as_ref().is_some_and(|a| s.timestep % a.every == 0);
        self.map_locals(s.ids, if first || absorbing { Cells::All } else { Cells::Read })?;
        for &c in &self.plan.read {
            for (k, &i) in self.plan.local[c.0].iter().enumerate() {
                self.state.f_now[c.0][k] = s.f[i.0];
                self.state.x_now[c.0][k] = s.x[i.0];
            }
        }
        Ok(Begin::Step { first })
    }

    /// The step's last stage, once the join has added its forces to f^n: the join's force on
    /// LAMMPS-integrated atoms handed to LAMMPS, the own cells' velocity-Verlet step (the
    /// absorber between its half kicks, on `points` of M too), x^{n+1} written to LAMMPS.
    pub fn finish(&mut self, first: bool, s: &mut ExternalStep<'_>, points: Option<&mut dyn PointVelocities>) {
        // What the join adds to LAMMPS-integrated atoms acts in LAMMPS's second half kick.
        self.state.external.clear();
        for &c in &self.plan.joined_lammps {
            for (k, &i) in self.plan.local[c.0].iter().enumerate() {
                let (f, g) = (self.state.f_now[c.0][k], s.f[i.0]);
                let extra = [f[0] - g[0], f[1] - g[1], f[2] - g[2]];
                if extra != [0.0; 3] {
                    self.state.external.push((c, k, extra));
                    s.f[i.0] = f;
                }
            }
        }
        let n = s.timestep;
        let (steps, dt) = (self.scheme.steps, self.scheme.dt);
        let half: [f64; 3] = std::array::from_fn(|j| if n % steps[j] == 0 { 0.5 * steps[j] as f64 * dt } else { 0.0 });
        if first {
            self.start_cells();
        } else {
            self.finish_cells(n, half);
            self.absorb(n, s, points);
        }
        // x^{n+1} of the joined LAMMPS-integrated cells, as LAMMPS will compute it: v^{n+½} =
        // v^{n−½} + Δt f^n/m, or v^0 + ½Δt f^0/m at the first call (the set-up at step 0, where
        // `v` is v^0 rather than a half-step velocity).
        let kicks = if first { 1.0 } else { 2.0 };
        for &c in &self.plan.joined_lammps {
            for (k, &i) in self.plan.local[c.0].iter().enumerate() {
                let (v, f, x, w) = (s.v[i.0], self.state.f_now[c.0][k], self.state.x_now[c.0][k], kicks * self.scheme.half_kick[c.0][k]);
                self.state.x_next[c.0][k] = std::array::from_fn(|q| x[q] + dt * (v[q] + w * f[q]));
            }
        }
        self.start_next_step(n, half, s);
    }

    /// The first call of a run: accelerations of the zone's own cells (and their Gear vectors).
    fn start_cells(&mut self) {
        let (st, sc) = (&mut self.state, &self.scheme);
        for &CellId(c) in &self.plan.own {
            let cell = &st.cells[c];
            accelerations(cell, &st.f_now[c], sc.frozen[c].is_some(), &mut st.acc[c]);
            if sc.gear {
                let h = [sc.steps[1], sc.steps[2]].map(|k| k as f64 * sc.dt);
                st.gears[c] = Some(CellGear::new(cell, &st.acc[c], h));
            }
            for k in 0..cell.len() {
                st.v_now[c][k] = cell.velocity(k);
            }
        }
    }

    /// v^n of the zone's own cells: the second half kick of step n (Gear: the correction).
    fn finish_cells(&mut self, n: i64, half: [f64; 3]) {
        let (st, sc, scratch) = (&mut self.state, &self.scheme, &mut self.scratch);
        let steps = sc.steps;
        for &CellId(c) in &self.plan.own {
            let cell = &mut st.cells[c];
            let frozen = sc.frozen[c].is_some();
            // v^n = v^{n−½} + ½Δt a(x^n, v^n): a^n depends on the rates through the
            // φ Σ m Ṡ⊗Ṡ and φ̇ Ṡ terms, so the half kick is implicit; one fixed-point pass (a at
            // v^{n−½}, then at the v^n that gives) makes the step second order, and the same a^n
            // starts the next step. Gear: the cell sits at its predicted φ, S and rates, where
            // a^n is evaluated.
            accelerations(cell, &st.f_now[c], frozen, &mut st.acc[c]);
            match st.gears[c].as_mut() {
                Some(g) => {
                    cell.kick(&st.acc[c], [half[0], 0.0, 0.0]);
                    let due = [n % steps[1] == 0, n % steps[2] == 0];
                    g.correct(&st.acc[c], due);
                    // At a corrected point the fraction is 0; otherwise the cell stays where
                    // the last step's prediction put it.
                    if due[0] || due[1] {
                        g.place(cell, [1, 2].map(|j| (n % steps[j]) as f64 / steps[j] as f64));
                    }
                }
                None => {
                    let (r_dot, phi_dot) = (cell.r_dot, cell.phi_dot);
                    scratch.s_dot_before.clone_from(&cell.s_dot);
                    cell.kick(&st.acc[c], half);
                    accelerations(cell, &st.f_now[c], frozen, &mut st.acc[c]);
                    (cell.r_dot, cell.phi_dot) = (r_dot, phi_dot);
                    cell.s_dot.clone_from(&scratch.s_dot_before);
                    cell.kick(&st.acc[c], half);
                }
            }
            let at_corrected = st.gears[c].is_none() || (n % steps[1] == 0 && n % steps[2] == 0);
            match &sc.frozen[c] {
                Some(s0) if at_corrected => cell.freeze(s0),
                None if n % PROJECT_EVERY == 0 && at_corrected => cell.project(),
                _ => {}
            }
            if let (Some(g), true) = (st.gears[c].as_mut(), at_corrected && (frozen || n % PROJECT_EVERY == 0)) {
                g.reset(cell);
            }
            for k in 0..cell.len() {
                st.v_now[c][k] = cell.velocity(k);
            }
        }
    }

    /// The absorber every `every` steps, on the zone's v^n, on LAMMPS's v^{n−½} of the cells
    /// it integrates (a damping between the two half kicks of LAMMPS's step), and on M's points.
    fn absorb(&mut self, n: i64, s: &mut ExternalStep<'_>, mut points: Option<&mut dyn PointVelocities>) {
        let Some(a) = self.absorber.as_mut().filter(|a| n % a.every == 0) else { return };
        let (st, p, scratch) = (&mut self.state, &self.plan, &mut self.scratch);
        scratch.absorb_v.clear();
        for c in 0..p.tags.len() {
            for (k, &i) in p.local[c].iter().enumerate() {
                scratch.absorb_v.push(if p.by_lammps[c] { s.v[i.0] } else { st.v_now[c][k] });
            }
        }
        scratch.absorb_points.clear();
        if let Some(m) = points.as_deref_mut() {
            m.read(&a.points, &mut scratch.absorb_points);
        }
        st.absorbed += a.damper.apply(&mut scratch.absorb_v, &mut scratch.absorb_points, a.every as f64 * self.scheme.dt);
        if let Some(m) = points {
            m.write(&a.points, &scratch.absorb_points);
        }
        let mut vs = scratch.absorb_v.iter();
        for c in 0..p.tags.len() {
            for (k, &i) in p.local[c].iter().enumerate() {
                let v = *vs.next().expect("one velocity per atom");
                if p.by_lammps[c] {
                    s.v[i.0] = v;
                } else {
                    st.v_now[c][k] = v;
                }
            }
            if !p.by_lammps[c] {
                st.cells[c].set_velocities(&st.v_now[c]);
                if let Some(g) = st.gears[c].as_mut() {
                    g.reset(&st.cells[c]);
                }
            }
        }
    }

    /// Writes v^n and starts step n + 1 of the zone's own cells: x^{n+1} to LAMMPS.
    fn start_next_step(&mut self, n: i64, half: [f64; 3], s: &mut ExternalStep<'_>) {
        let fractions = self.scheme.gear_fractions(n + 1);
        let st = &mut self.state;
        for &CellId(c) in &self.plan.own {
            let cell = &mut st.cells[c];
            match st.gears[c].as_mut() {
                Some(g) => {
                    // r: velocity Verlet; φ and S: the predictor at step n + 1.
                    cell.kick(&st.acc[c], [half[0], 0.0, 0.0]);
                    cell.drift_r(self.scheme.dt);
                    g.place(cell, fractions);
                }
                None => {
                    cell.kick(&st.acc[c], half);
                    cell.drift(self.scheme.dt);
                }
            }
            for (k, &i) in self.plan.local[c].iter().enumerate() {
                s.v[i.0] = st.v_now[c][k];
                st.x_next[c][k] = cell.position(k);
                s.x[i.0] = st.x_next[c][k];
            }
        }
    }

    /// The virtual atoms at x^{n+1}, at rest (LAMMPS does not integrate them).
    pub fn write_pads(&self, s: &mut ExternalStep<'_>) {
        for (&i, x) in self.plan.pad_local.iter().zip(&self.state.pad_x) {
            (s.x[i.0], s.v[i.0]) = (*x, [0.0; 3]);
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
        assert_eq!(err(builder().join(vec![1, 5])), ZoneError::Cell { what: "joined", cell: 5, cells: 2 });
        let pads = |n| Pads { tags: vec![7], x: vec![[0.0; 3]; n] };
        assert_eq!(err(builder().join(vec![1]).pads(pads(2))), ZoneError::Pads { tags: 1, positions: 2 });
        assert_eq!(err(builder().pads(pads(1))), ZoneError::PadsWithoutJoin);
        let zone = builder().steps([1, 2, 2]).join(vec![1]).pads(pads(1)).build().expect("fits");
        assert!(!zone.cartesian(0) && zone.pads() == [7]);
    }
}
