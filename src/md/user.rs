//! The scene's own LAMMPS commands in a run (read and checked word by word in
//! [`crate::scene::UserCommand`]): their files go to the run directory, and a fix that changes
//! forces or velocities is checked to hold atoms of A only, once LAMMPS knows its group.

use crate::error::InputError;
use crate::lammps::{Lammps, Tag};
use crate::output::{lammps_file_arg, RunDir};
use crate::scene::Scene;

/// Defines the groups the user's commands may name: `atomistic` (A) and `transition` (T; in the
/// baseline, the sites the coupled run gives to T).
pub fn define_groups(lmp: &mut Lammps, atomistic: &[Tag], transition: &[Tag]) -> crate::lammps::Result<()> {
    for (name, ids) in [("atomistic", atomistic), ("transition", transition)] {
        if ids.is_empty() {
            lmp.command(&format!("group {name} empty"))?;
        } else {
            lmp.command(&format!("group {name} id {}", super::id_ranges(ids)))?;
        }
    }
    Ok(())
}

/// Issues `lammps.commands` in order, after the set-up and before the first step; on a resumed
/// run the user's dumps of one file append to it.
pub fn issue(lmp: &mut Lammps, scene: &Scene, dir: &RunDir, resumed: bool) -> anyhow::Result<()> {
    let commands = scene.lammps.read().map_err(InputError::from)?;
    for (k, c) in commands.iter().enumerate() {
        let field = format!("lammps.commands[{k}]");
        let mut words = c.words.clone();
        for &w in &c.files {
            words[w] = lammps_file_arg(&dir.path(&c.words[w]))?;
        }
        let line = words.join(" ");
        lmp.command(&line).map_err(|e| InputError(format!("{field}: LAMMPS refused {:?}: {e}", scene.lammps.commands[k])))?;
        if let Some(group) = &c.acts_on {
            let outside = outside_a(lmp, group)?;
            if outside > 0 {
                return Err(InputError(format!(
                    "{field}: {:?} acts on {outside} atoms outside A (group atomistic): a thermostat or force on T's atoms acts behind the transition zone's back, and on M's sites the coupled run has no atoms; define the group within atomistic",
                    scene.lammps.commands[k]
                ))
                .into());
            }
        }
        if resumed && c.dump_id().is_some() && !c.words[5].contains('*') {
            lmp.command(&format!("dump_modify {} append yes", c.words[1]))?;
        }
    }
    Ok(())
}

/// How many atoms of `group` are not in `atomistic`.
fn outside_a(lmp: &mut Lammps, group: &str) -> anyhow::Result<usize> {
    const SCRATCH: &str = "peribridge_outside";
    lmp.command(&format!("group {SCRATCH} subtract {group} atomistic"))?;
    let n = lmp.evaluate(&format!("count({SCRATCH})"))?;
    lmp.command(&format!("group {SCRATCH} delete"))?;
    Ok(n.round() as usize)
}
