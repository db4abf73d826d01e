//! The coupled step (docs/design.md section 1): LAMMPS integrates A with `fix nve` and computes the
//! forces on every atom; a `fix external … pf/callback` on T hands the total forces of T's atoms
//! to the [`zone::TransitionZone`], which advances the supercells and writes their atoms back.
//! Free single-rate cells are exactly MD, so LAMMPS's `fix nve` integrates them too; the zone
//! then only reads the cells the T ↔ M join touches and adds the join's force to their atoms'
//! LAMMPS forces in the callback, before `fix nve`'s second half kick.

pub mod body;
pub mod dispersion;
pub mod ghost;
pub mod interface;
pub mod macro_side;
pub mod network;
pub mod ranks;
pub mod seam;
pub mod stadium;
pub mod zone;

use std::cell::RefCell;
use std::rc::Rc;

pub use zone::TransitionZone;

use crate::lammps::{Lammps, Result, Tag};
use crate::md::id_ranges;

/// Id of the `fix external` that drives T.
pub const ZONE_FIX: &str = "transition";

/// Puts the zone's atoms in group `transition` and A's in `atomistic`, A's atoms and those of the
/// zone's free single-rate cells under `fix nve`, and the zone behind a `fix external
/// pf/callback`. Configure the zone (steps, filter, join) before: it decides which
/// cells LAMMPS integrates. The zone stays readable through the returned handle between runs.
/// On more than one rank, rank 0 steps the zone for all ([`ranks`]); the others' zone is
/// only the map of which atoms to hand over, and stays as it was made.
pub fn attach(lmp: &mut Lammps, zone: TransitionZone, atomistic: &[Tag]) -> Result<Rc<RefCell<TransitionZone>>> {
    let t_ids: Vec<Tag> = zone.tags.iter().flatten().copied().collect();
    crate::md::user::define_groups(lmp, atomistic, &t_ids)?;
    let mut integrated = atomistic.to_vec();
    for c in (0..zone.cells.len()).filter(|&c| zone.cartesian(c)) {
        integrated.extend(&zone.tags[c]);
    }
    if !integrated.is_empty() {
        lmp.command(&format!("group integrated id {}", id_ranges(&integrated)))?;
        lmp.command("fix integrate integrated nve")?;
    }
    let zone = Rc::new(RefCell::new(zone));
    let world = lmp.world()?;
    if world.size() == 1 {
        let shared = Rc::clone(&zone);
        lmp.callback_fix(ZONE_FIX, "transition", move |step| shared.borrow_mut().callback(step))?;
    } else {
        lmp.callback_fix(ZONE_FIX, "transition", ranks::callback(&zone, world))?;
    }
    Ok(zone)
}
