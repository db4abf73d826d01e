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
/// chain's own forces are. On a run resumed at MD step `resumed_at`, averages written to a file
/// append to it (`append` for `file`; rows after the checkpoint repeat), and a dump of one file
/// appends after its text frames from that step on are cut ([`cut_frames`]: LAMMPS writes that
/// step's frame again).
pub fn issue(lmp: &mut Lammps, scene: &Scene, dir: &RunDir, resumed_at: Option<u64>) -> anyhow::Result<()> {
    let commands = scene.lammps.read().map_err(InputError::from)?;
    for (k, c) in commands.iter().enumerate() {
        let field = format!("lammps.commands[{k}]");
        let mut words = c.words.clone();
        for &w in &c.files {
            words[w] = lammps_file_arg(&dir.path(&c.words[w]))?;
            if resumed_at.is_some() && words[w - 1] == "file" {
                words[w - 1] = "append".into();
            }
        }
        let one_file = c.dump_id().is_some() && !c.words[5].contains('*');
        if let (Some(step), true) = (resumed_at, one_file) {
            cut_frames(&dir.path(&c.words[5]), step)?;
        }
        let line = words.join(" ");
        lmp.command(&line).map_err(|e| InputError(format!("{field}: LAMMPS refused {:?}: {e}", scene.lammps.commands[k])))?;
        if resumed_at.is_some() && one_file {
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

/// Cuts a LAMMPS text dump (frames headed `ITEM: TIMESTEP`) before its first frame at MD step
/// `step` or later. A file that is missing or not such a dump (compressed, binary, xyz, yaml) is
/// left as it is, and its frames after the checkpoint then repeat.
fn cut_frames(path: &std::path::Path, step: u64) -> anyhow::Result<()> {
    use std::io::BufRead;
    let Ok(file) = std::fs::File::open(path) else { return Ok(()) };
    let mut lines = std::io::BufReader::new(file);
    let (mut line, mut offset, mut cut) = (Vec::new(), 0u64, None);
    loop {
        line.clear();
        let n = lines.read_until(b'\n', &mut line)? as u64;
        if n == 0 {
            break;
        }
        let head = line == b"ITEM: TIMESTEP\n";
        if offset == 0 && !head {
            return Ok(());
        }
        if head {
            let at = offset;
            offset += n;
            line.clear();
            offset += lines.read_until(b'\n', &mut line)? as u64;
            let t: Option<u64> = std::str::from_utf8(&line).ok().and_then(|l| l.trim().parse().ok());
            if t.is_none_or(|t| t >= step) {
                cut = Some(at);
                break;
            }
        } else {
            offset += n;
        }
    }
    if let Some(at) = cut {
        let file = std::fs::OpenOptions::new().write(true).open(path)?;
        file.set_len(at).map_err(|e| anyhow::anyhow!("cutting the dump {} at step {step} to resume: {e}", path.display()))?;
    }
    Ok(())
}
