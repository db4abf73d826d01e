//! The coupled step (docs/design.md section 1): LAMMPS integrates A with `fix nve` and computes the
//! forces on every atom; a `fix external … pf/callback` on T hands the total forces of T's atoms
//! to the [`zone::TransitionZone`], which advances the supercells and writes their atoms back.
//! Free single-rate cells are exactly MD, so LAMMPS's `fix nve` integrates them too; the zone
//! then only reads the cells the T ↔ M join touches and adds the join's force to their atoms'
//! LAMMPS forces in the callback, before `fix nve`'s second half kick. The [`Coupler`] runs
//! the step as a pipeline over the zone's and M's state, which the caller owns and lends to
//! LAMMPS only while it runs.

pub mod body;
pub mod dispersion;
pub mod ghost;
pub mod handles;
pub mod interface;
pub mod macro_side;
pub mod network;
pub mod ranks;
pub mod seam;
pub mod simplex;
pub mod stadium;
pub mod zone;

pub use zone::TransitionZone;

use macro_side::MacroSide;
use ranks::{Exchange, Traffic};
use zone::Begin;

use crate::lammps::{CallbackResult, ExternalStep, Lammps, Result, Tag};
use crate::md::id_ranges;

/// Id of the `fix external` that drives T.
pub const ZONE_FIX: &str = "transition";

/// The coupled step as a pipeline over its state: handed the zone, M (if the zone is joined to
/// one) and LAMMPS's per-step view, it runs at every `post_force`
/// 1. [`TransitionZone::begin`]: x^n and f^n of T's cells read;
/// 2. [`MacroSide::step`]: the join's forces added to f^n, M advanced to its x^{n+1};
/// 3. [`TransitionZone::finish`]: the join's forces handed to LAMMPS, T's own cells stepped
///    (the absorber on them and M's points near T), their x^{n+1} written to LAMMPS;
/// 4. the displacement join's virtual atoms placed from T's x^{n+1} and M.
///
/// It owns only what is not state: on several ranks, the hand-over of T's atoms to rank 0
/// ([`ranks`]), which runs the pipeline for all.
pub struct Coupler {
    exchange: Option<Exchange>,
}

impl Coupler {
    /// Puts the zone's atoms in group `transition` and A's in `atomistic`, A's atoms and those
    /// of the zone's free single-rate cells under `fix nve`, and the zone behind a `fix external
    /// pf/callback` that [`lend`](Self::lend) drives. Configure the zone (steps, filter, join)
    /// before: it decides which cells LAMMPS integrates. On more than one rank, rank 0 steps the
    /// zone for all ([`ranks`]); the others' zone is only the map of which atoms to hand over,
    /// and stays as it was made.
    pub fn attach(lmp: &mut Lammps, zone: &TransitionZone, atomistic: &[Tag]) -> Result<Self> {
        let t_ids: Vec<Tag> = zone.tags().iter().flatten().copied().collect();
        crate::md::user::define_groups(lmp, atomistic, &t_ids)?;
        let mut integrated = atomistic.to_vec();
        for c in (0..zone.cells().len()).filter(|&c| zone.cartesian(c)) {
            integrated.extend(&zone.tags()[c]);
        }
        if !integrated.is_empty() {
            lmp.command(&format!("group integrated id {}", id_ranges(&integrated)))?;
            lmp.command("fix integrate integrated nve")?;
        }
        lmp.lent_callback_fix(ZONE_FIX, "transition")?;
        let world = lmp.world()?;
        Ok(Coupler { exchange: (world.size() > 1).then(|| Exchange::new(zone, world)) })
    }

    /// Runs `body` on LAMMPS with the coupled step lent to its callback: every step LAMMPS
    /// takes in it steps `zone` and `side`.
    pub fn lend<R>(
        &mut self,
        lmp: &mut Lammps,
        zone: &mut TransitionZone,
        mut side: Option<&mut MacroSide>,
        body: impl FnOnce(&mut Lammps) -> R,
    ) -> Result<R> {
        let exchange = &mut self.exchange;
        let mut step = |s: &mut ExternalStep<'_>| match exchange {
            None => timed(zone, side.as_deref_mut(), s),
            Some(x) => x.step(s, |g| timed(zone, side.as_deref_mut(), g)),
        };
        lmp.with_step(ZONE_FIX, &mut step, body)
    }

    /// What crossed between ranks (nothing on one rank).
    pub fn traffic(&self) -> Traffic {
        self.exchange.as_ref().map_or_else(Traffic::default, |x| x.traffic)
    }
}

/// [`step`], its wall time added to the zone's.
fn timed(zone: &mut TransitionZone, side: Option<&mut MacroSide>, s: &mut ExternalStep<'_>) -> CallbackResult {
    let t0 = std::time::Instant::now();
    let out = step(zone, side, s);
    zone.add_seconds(t0.elapsed().as_secs_f64());
    out
}

/// One coupled step at LAMMPS's view `s`, the pipeline of [`Coupler`]: the zone alone when
/// `side` is None (a free block of cells).
pub fn step(zone: &mut TransitionZone, mut side: Option<&mut MacroSide>, s: &mut ExternalStep<'_>) -> CallbackResult {
    let Begin::Step { first } = zone.begin(s)? else { return Ok(()) };
    if let Some(m) = side.as_deref_mut() {
        let t = zone.join_view();
        m.step(s.timestep, t.x, t.f, t.x_ref)?;
    }
    zone.finish(first, s, side.as_deref_mut().map(|m| m as &mut dyn zone::PointVelocities));
    if let (Some(m), true) = (side, zone.has_pads()) {
        zone.place_pads(|x, x_ref, out| m.pad_positions(x, x_ref, out));
    }
    zone.write_pads(s);
    Ok(())
}
