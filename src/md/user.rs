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
/// checked to hold atoms of A only; then [`hold_dimension`] keeps the atoms in the scene's
/// dimensions. On a run resumed at MD step `resumed_at`, averages written to a file
/// append to it (`append` for `file`; rows after the checkpoint repeat), and once every command
/// is accepted each dump gets `first no` (its first frame was written by the original run) and
/// a dump of one file `append yes`, after its text frames from that step on are cut
/// (`plan_cut`: LAMMPS writes that step's frame again). Last, a `run 0` sets the run up,
/// where LAMMPS first evaluates what the commands refer to (a variable's formula, a compute's
/// inputs): what it refuses there is bad input too.
pub fn issue(lmp: &mut Lammps, scene: &Scene, dir: &RunDir, resumed_at: Option<u64>) -> anyhow::Result<()> {
    let commands = scene.lammps.read().map_err(InputError::from)?;
    // The dumps defined once every command is issued: id, and the file of a one-file dump.
    let mut dumps: Vec<(String, Option<String>)> = Vec::new();
    for (k, c) in commands.iter().enumerate() {
        let field = format!("lammps.commands[{k}]");
        let mut words = c.words.clone();
        for &w in &c.files {
            words[w] = lammps_file_arg(&dir.path(&c.words[w]))?;
            if resumed_at.is_some() && words[w - 1] == "file" {
                words[w - 1] = "append".into();
            }
        }
        let line = words.join(" ");
        lmp.command(&line).map_err(|e| InputError(format!("{field}: LAMMPS refused {:?}: {e}", scene.lammps.commands[k])))?;
        if let Some(id) = c.dump_id() {
            dumps.retain(|(d, _)| d != id);
            dumps.push((id.to_string(), (!c.words[5].contains('*')).then(|| c.words[5].clone())));
        } else if c.words[0] == "undump" && c.words.len() > 1 {
            dumps.retain(|(d, _)| d != &c.words[1]);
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
    if let Some(hold) = hold_dimension(scene, &commands) {
        lmp.command(hold)?;
    }
    if let Some(step) = resumed_at {
        // Every file checked before any is cut: a refused resume changes none.
        let plans = dumps
            .iter()
            .filter_map(|(_, file)| file.as_ref())
            .map(|f| Ok((dir.path(f), plan_cut(&dir.path(f), step)?)))
            .collect::<anyhow::Result<Vec<_>>>()?;
        for (path, plan) in plans {
            if let Some(warning) = &plan.warning {
                eprintln!("warning: {warning}");
            }
            if let Some(at) = plan.at {
                let file = crate::output::open_nofollow(std::fs::OpenOptions::new().write(true), &path)?;
                file.set_len(at).map_err(|e| anyhow::anyhow!("cutting the dump {} at step {step} to resume: {e}", path.display()))?;
            }
        }
        for (id, file) in &dumps {
            lmp.command(&format!("dump_modify {id} first no{}", if file.is_some() { " append yes" } else { "" }))?;
        }
    }
    match lmp.command("run 0 post no") {
        Err(e) if !commands.is_empty() => {
            Err(InputError(format!("lammps.commands: LAMMPS refused them when it set the run up (`run 0`): {e}")).into())
        }
        done => Ok(done?),
    }
}

/// The fix that keeps the atoms in the scene's dimensions, issued after the user's commands so
/// that it acts after their fixes: in 2-D `fix enforce2d` on every atom (LAMMPS's `dimension 2`
/// alone integrates z, and a Langevin bath's random force heats it), in 1-D a `setforce NULL 0
/// 0` once a user's fix acts (the chain's own forces are along x). `export` writes the same.
pub fn hold_dimension(scene: &Scene, commands: &[crate::scene::UserCommand]) -> Option<&'static str> {
    match scene.lattice.kind {
        LatticeKind::Chain => commands.iter().any(|c| c.acts_on.is_some()).then_some("fix chain1d all setforce NULL 0.0 0.0"),
        LatticeKind::Triangular => Some("fix pb_2d all enforce2d"),
        _ => None,
    }
}

/// Where to cut a one-file dump to resume at MD step `step`, and what to tell the user.
struct Cut {
    at: Option<u64>,
    warning: Option<String>,
}

/// The cut of a LAMMPS text dump (frames of `ITEM:` lines, a frame's `ITEM: UNITS` and `ITEM:
/// TIME` heading its `ITEM: TIMESTEP`): before its first frame at `step` or later, or before an
/// incomplete frame (the run was killed while LAMMPS wrote it, or the file was truncated:
/// dropped, with a warning). A missing file gets a warning (its frames before `step` are not
/// written again); a file that is not a text dump (compressed, binary, xyz, yaml, `header no`)
/// is left as it is, and its frames after the checkpoint then repeat. A frame without a
/// readable MD step refuses the resume, naming the file.
fn plan_cut(path: &std::path::Path, step: u64) -> anyhow::Result<Cut> {
    use std::io::BufRead;
    let Ok(file) = std::fs::File::open(path) else {
        return Ok(Cut {
            at: None,
            warning: Some(format!("the dump {} is missing: its frames before step {step} are not written again", path.display())),
        });
    };
    let mut lines = std::io::BufReader::new(file);
    let mut line = Vec::new();
    // The next line and its length; None at the end of the file or for a last line cut short.
    let mut next = |line: &mut Vec<u8>| -> std::io::Result<Option<u64>> {
        line.clear();
        let n = lines.read_until(b'\n', line)? as u64;
        Ok((n > 0 && line.ends_with(b"\n")).then_some(n))
    };
    let value = |line: &[u8]| String::from_utf8_lossy(line).trim().to_string();
    let incomplete = |start: u64, at: Option<u64>| Cut {
        at: Some(start),
        warning: Some(format!(
            "the dump {}'s frame {} is incomplete (the run was killed while LAMMPS wrote it, or the file was cut): dropped",
            path.display(),
            at.map_or("whose step was cut".to_string(), |t| format!("at step {t}"))
        )),
    };
    let mut offset = 0u64;
    // The frame being read: its start and step, and what it still owes: body lines, or a body
    // announced by its `ITEM: NUMBER OF` line.
    let (mut start, mut at_step, mut owed, mut announced) = (None::<u64>, None::<u64>, 0u64, false);
    let (mut heading, mut count) = (None::<u64>, 0u64);
    let owes = |owed: u64, announced: bool| owed > 0 || announced;
    while let Some(n) = next(&mut line)? {
        let text = value(&line);
        if offset == 0 && !text.starts_with("ITEM: ") {
            return Ok(Cut { at: None, warning: None });
        }
        let here = offset;
        offset += n;
        if owed > 0 && !text.starts_with("ITEM: ") {
            owed -= 1;
            continue;
        }
        match text.as_str() {
            "ITEM: UNITS" | "ITEM: TIME" => {
                heading.get_or_insert(here);
                let Some(n) = next(&mut line)? else { break };
                offset += n;
            }
            "ITEM: TIMESTEP" => {
                let frame = heading.take().unwrap_or(here);
                if let Some(s) = start.filter(|_| owes(owed, announced)) {
                    return Ok(incomplete(s, at_step));
                }
                (start, at_step, owed, announced) = (Some(frame), None, 0, false);
                let Some(n) = next(&mut line)? else { break };
                offset += n;
                let v = value(&line);
                let t: u64 = v.parse().map_err(|_| {
                    InputError(format!(
                        "the dump {} has a frame at byte {frame} without an MD step ({v:?} after ITEM: TIMESTEP): repair or remove it to resume",
                        path.display()
                    ))
                })?;
                if t >= step {
                    return Ok(Cut { at: Some(frame), warning: None });
                }
                at_step = Some(t);
            }
            t if t.starts_with("ITEM: NUMBER OF") => {
                announced = true;
                let Some(n) = next(&mut line)? else { break };
                offset += n;
                (count, announced) = (value(&line).parse().unwrap_or(0), true);
            }
            t if t.starts_with("ITEM: ATOMS") || t.starts_with("ITEM: ENTRIES") => (owed, announced) = (count, false),
            _ => {}
        }
    }
    // The end of the file, or a line cut short: a heading without its frame, a frame whose
    // step is missing or which still owes lines, or one ending in a cut line, is incomplete.
    let torn = !line.is_empty();
    match (heading, start) {
        (Some(h), _) => Ok(incomplete(h, None)),
        (None, Some(s)) if torn || at_step.is_none() || owes(owed, announced) => Ok(incomplete(s, at_step)),
        (None, None) if torn && line.starts_with(b"ITEM: ") => Ok(incomplete(0, None)),
        _ => Ok(Cut { at: None, warning: None }),
    }
}

/// How many atoms of `group` are not in `atomistic`.
fn outside_a(lmp: &mut Lammps, group: &str) -> anyhow::Result<usize> {
    const SCRATCH: &str = "peribridge_outside";
    lmp.command(&format!("group {SCRATCH} subtract {group} atomistic"))?;
    let n = lmp.evaluate(&format!("count({SCRATCH})"))?;
    lmp.command(&format!("group {SCRATCH} delete"))?;
    Ok(n.round() as usize)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A text dump of `frames` (MD step, atom lines) with `time yes`'s heading, the last frame
    /// cut after `cut_last` of its atom lines when given.
    fn dump(frames: &[u64], cut_last: Option<usize>) -> String {
        let mut text = String::new();
        for (k, &t) in frames.iter().enumerate() {
            text += &format!("ITEM: TIME\n{:.3}\nITEM: TIMESTEP\n{t}\nITEM: NUMBER OF ATOMS\n3\nITEM: BOX BOUNDS ss pp pp\n0 1\n0 1\n0 1\nITEM: ATOMS id x\n", t as f64 * 1e-3);
            let rows = if k + 1 == frames.len() { cut_last.unwrap_or(3) } else { 3 };
            for i in 0..rows {
                text += &format!("{} 0.{i}\n", i + 1);
            }
        }
        text
    }

    fn cut(text: &str, step: u64) -> anyhow::Result<(Option<String>, bool)> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("d.lammpstrj");
        std::fs::write(&path, text).unwrap();
        let plan = plan_cut(&path, step)?;
        Ok((plan.at.map(|at| text[..at as usize].to_string()), plan.warning.is_some()))
    }

    /// The cut keeps every whole frame before the checkpoint's step with its `ITEM: TIME`
    /// heading, drops an incomplete last frame with a warning (cut in its atoms, in a line, or
    /// anywhere in its heading), refuses a frame without a step, and leaves a file that is not a
    /// text dump alone.
    #[test]
    fn a_resumed_dump_is_cut_before_the_checkpoints_step() {
        let whole = dump(&[0, 500, 1000, 1500], None);
        assert_eq!(cut(&whole, 1000).unwrap(), (Some(dump(&[0, 500], None)), false));
        assert_eq!(cut(&whole, 2000).unwrap(), (None, false), "nothing at or after the step");
        let torn = dump(&[0, 500, 1000], Some(1));
        assert_eq!(cut(&torn, 2000).unwrap(), (Some(dump(&[0, 500], None)), true), "the torn last frame");
        let torn_line = &torn[..torn.len() - 3];
        assert_eq!(cut(torn_line, 2000).unwrap(), (Some(dump(&[0, 500], None)), true), "a line cut short");
        // Cut in the third frame's heading: after ITEM: TIME's value, after ITEM: TIMESTEP, after
        // ITEM: NUMBER OF ATOMS's count, and in the first frame's first line.
        let third = dump(&[0, 500], None).len();
        let heading = &dump(&[0, 500, 1000], Some(0))[third..];
        for keep in [
            "ITEM: TIME\n1.000\n",
            "ITEM: TIME\n1.000\nITEM: TIMESTEP\n",
            "ITEM: TIME\n1.000\nITEM: TIMESTEP\n1000\nITEM: NUMBER OF ATOMS\n3\n",
        ] {
            assert!(heading.starts_with(keep));
            let text = format!("{}{keep}", dump(&[0, 500], None));
            assert_eq!(cut(&text, 2000).unwrap(), (Some(dump(&[0, 500], None)), true), "cut after {keep:?}");
        }
        assert_eq!(cut("ITEM: TIMES", 10).unwrap(), (Some(String::new()), true), "a first line cut short");
        let bad = whole.replacen("\n500\n", "\n5e2\n", 1);
        let err = cut(&bad, 1000).unwrap_err().to_string();
        assert!(err.contains("without an MD step") && err.contains("5e2"), "{err}");
        assert_eq!(cut("1 0.0 0.0\n2 0.1 0.0\n", 10).unwrap(), (None, false), "not a text dump");
    }
}
