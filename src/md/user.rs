//! The scene's own LAMMPS commands in a run (read and checked word by word in
//! [`crate::scene::UserCommand`]): their files go to the run directory, and a fix that changes
//! forces or velocities is checked to hold atoms of A only, once LAMMPS knows its group.

use crate::error::InputError;
use crate::lammps::{Lammps, Tag};
use crate::lattice::LatticeKind;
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

/// Issues `lammps.commands` in order, after the set-up and before the first step. Then, once
/// no later `group` command can add to them, every force- or velocity-changing fix's group is
/// checked to hold atoms of A only. In 1-D such a fix's kicks across the chain (a Langevin
/// bath's random force has y and z parts) are zeroed by a `setforce NULL 0 0` after it, as the
/// chain's own forces are. On a resumed run, averages written to a file append to it
/// (`append` for `file`), and a dump of one file appends (frames after the checkpoint repeat).
pub fn issue(lmp: &mut Lammps, scene: &Scene, dir: &RunDir, resumed: bool) -> anyhow::Result<()> {
    let commands = scene.lammps.read().map_err(InputError::from)?;
    for (k, c) in commands.iter().enumerate() {
        let field = format!("lammps.commands[{k}]");
        let mut words = c.words.clone();
        for &w in &c.files {
            words[w] = lammps_file_arg(&dir.path(&c.words[w]))?;
            if resumed && words[w - 1] == "file" {
                words[w - 1] = "append".into();
            }
        }
        let line = words.join(" ");
        lmp.command(&line).map_err(|e| InputError(format!("{field}: LAMMPS refused {:?}: {e}", scene.lammps.commands[k])))?;
        if resumed && c.dump_id().is_some() && !c.words[5].contains('*') {
            lmp.command(&format!("dump_modify {} append yes", c.words[1]))?;
        }
    }
    for (k, c) in commands.iter().enumerate() {
        let Some(group) = &c.acts_on else { continue };
        let outside = outside_a(lmp, group)?;
        if outside > 0 {
            return Err(InputError(format!(
                "lammps.commands[{k}]: {:?} acts on {outside} atoms outside A (group atomistic) once every command is issued: a thermostat or force on T's atoms acts behind the transition zone's back, and on M's sites the coupled run has no atoms; keep the group within atomistic",
                scene.lammps.commands[k]
            ))
            .into());
        }
    }
    if scene.lattice.kind == LatticeKind::Chain && commands.iter().any(|c| c.acts_on.is_some()) {
        lmp.command("fix chain1d all setforce NULL 0.0 0.0")?;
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
