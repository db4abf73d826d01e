//! The user's own LAMMPS commands (`[lammps] commands`): a thermostat on A, a compute, a dump,
//! issued after peribridge's own set-up in the baseline and in the coupled run alike. Each
//! entry is one command, read word by word here, so that what would fight the coupler is
//! refused before LAMMPS starts (docs/lammps.md, "Your own commands", says why for each):
//! a second time integrator or a constraint on the atoms LAMMPS and the transition zone move,
//! the time step, the run itself, the set-up (units, box, atoms, potential) and the initial
//! state, which are the scene's, and anything that reaches outside LAMMPS (`shell`, `python`,
//! `include`, files outside the run directory).

use serde::{Deserialize, Serialize};

use super::validate::{one_command, SceneError};

/// Groups peribridge defines in both runs (and `all`): A's atoms, and T's atoms (in the
/// baseline, the sites the coupled run gives to T). They may be used, not redefined.
pub const RESERVED_GROUPS: [&str; 4] = ["all", "atomistic", "transition", "integrated"];

/// Ids of peribridge's own fixes, computes, dumps and variables (the run's and `export`'s).
const RESERVED_IDS: [&str; 17] = [
    "integrate",
    "transition",
    "ovito",
    "pe_atom",
    "ke_atom",
    "hold",
    "chain1d",
    "perfect",
    "e_total",
    "e_atomistic",
    "e_atom",
    "dx",
    "dy",
    "vx",
    "r",
    "mag",
    "env",
];

/// LAMMPS's accelerated variants of a style (`langevin/omp`) are the style.
fn base_style(style: &str) -> &str {
    ["/omp", "/kk", "/gpu", "/intel", "/opt"].iter().fold(style, |s, suffix| s.strip_suffix(suffix).unwrap_or(s))
}

/// Fixes that only read the atoms (averages, stored values): allowed on any group.
const OBSERVING_FIXES: [&str; 9] =
    ["ave/time", "ave/atom", "ave/chunk", "ave/histo", "ave/histo/weight", "ave/correlate", "ave/correlate/long", "vector", "store/state"];

/// Fixes that change forces or velocities without integrating positions: thermostats and
/// external forces. Allowed on atoms of A only, which LAMMPS's own `fix nve` moves; on T they
/// would act behind the zone's back, on M's sites in the baseline they would change a region the
/// coupled run has no atoms in.
const ACTING_FIXES: [&str; 10] =
    ["langevin", "temp/berendsen", "temp/rescale", "temp/csvr", "temp/csld", "viscous", "addforce", "momentum", "spring/self", "heat"];

/// `variable` styles with no reach outside LAMMPS (`python`, `getenv`, `file` … are refused).
const VARIABLE_STYLES: [&str; 8] = ["equal", "vector", "atom", "string", "internal", "format", "index", "delete"];

/// Command words accepted, for the refusal's list.
const ACCEPTED: &str = "compute, fix, group, region, variable, dump, dump_modify, compute_modify, fix_modify, thermo, thermo_style, thermo_modify, unfix, uncompute, undump";

/// The `[lammps]` section of a scene.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LammpsSpec {
    /// LAMMPS commands, one per entry, issued in order after peribridge's set-up (groups
    /// `atomistic` and `transition` exist) and before the first step.
    #[serde(default)]
    pub commands: Vec<String>,
}

/// One accepted user command, read.
#[derive(Debug, Clone, PartialEq)]
pub struct UserCommand {
    pub words: Vec<String>,
    /// The group a force- or velocity-changing fix acts on: it must hold atoms of A only.
    pub acts_on: Option<String>,
    /// Indices of the words that name a file: written in the run directory.
    pub files: Vec<usize>,
}

impl UserCommand {
    /// Whether a run and its baseline must share the command: a fix that changes the dynamics,
    /// and the groups, regions, variables and computes such a fix may use, their `_modify`
    /// (a thermostat's temperature compute) and `unfix`. Output (dumps, thermo, averages) may
    /// differ.
    pub fn changes_physics(&self) -> bool {
        self.acts_on.is_some()
            || ["group", "region", "variable", "unfix", "compute", "fix_modify", "compute_modify"].contains(&self.words[0].as_str())
    }

    /// The id of a dump this command defines.
    pub fn dump_id(&self) -> Option<&str> {
        (self.words[0] == "dump").then(|| self.words[1].as_str())
    }
}

fn refuse(field: &str, s: &str, why: impl std::fmt::Display) -> SceneError {
    SceneError::new(field, format!("{s:?} is not accepted: {why}"))
}

/// Why a command word that is not accepted would fight the coupler.
fn refused_word(word: &str) -> Option<&'static str> {
    Some(match word {
        "run" | "rerun" | "minimize" | "min_style" | "min_modify" => "peribridge runs the steps (time.duration)",
        "timestep" | "reset_timestep" => "the time step is time.md_step, and peribridge counts the steps",
        "units" | "dimension" | "boundary" | "atom_style" | "atom_modify" | "lattice" | "create_box" | "create_atoms" | "read_data"
        | "read_restart" | "read_dump" | "delete_atoms" | "replicate" | "change_box" | "newton" | "processors" => {
            "the set-up (metal units, the box, the atoms) is the scene's"
        }
        "pair_style" | "pair_coeff" | "pair_modify" | "mass" | "bond_style" | "kspace_style" => {
            "the potential and masses are material.pair_style, material.pair_coeff and material.mass"
        }
        "velocity" | "displace_atoms" | "set" => "the initial state is the scene's [initial]",
        "shell" | "python" | "include" | "jump" | "label" | "next" | "clear" | "quit" | "log" | "print" | "echo" | "plugin" => {
            "it reaches outside the run or changes how LAMMPS reads its input"
        }
        "write_data" | "write_restart" | "write_dump" | "write_coeff" | "restart" => {
            "peribridge checkpoints the run itself; write outputs with dump"
        }
        _ => return None,
    })
}

/// Why a fix style other than those accepted is refused.
fn refused_fix(style: &str) -> &'static str {
    if ["nve", "nvt", "npt", "nph", "nvk", "rigid", "nve/", "nvt/", "npt/", "nph/", "rigid/"]
        .iter()
        .any(|p| style == *p || style.starts_with(p))
    {
        "it is a second time integrator: LAMMPS's fix nve moves A and the transition zone moves T"
    } else {
        "it moves or constrains atoms behind the coupler's back; thermostats and forces accepted on groups of A's atoms are langevin, temp/berendsen, temp/rescale, temp/csvr, temp/csld, viscous, addforce, momentum, spring/self, heat, and the averaging fixes ave/time, ave/atom, ave/chunk, ave/histo, ave/correlate, vector, store/state on any group"
    }
}

/// A file name a user command may write: a plain name in the run directory, not one of
/// peribridge's own outputs.
fn check_file(field: &str, s: &str, name: &str) -> Result<(), SceneError> {
    let plain = !name.is_empty() && !name.starts_with('.') && name.chars().all(|c| c.is_ascii_alphanumeric() || "-_.*".contains(c));
    if !plain {
        return Err(refuse(
            field,
            s,
            format!("the file {name:?} must be a plain name (letters, digits, '-', '_', '.', '*'), written in the run directory"),
        ));
    }
    let ours = ["log.lammps", "summary.json", "checkpoint.json", "scene.toml", "dump.lammpstrj"];
    let our_prefix = ["energy", "profile", "field", "dump_atoms", "dump_macro", "peribridge", "checkpoint"];
    if ours.contains(&name) || our_prefix.iter().any(|p| name.starts_with(p)) {
        return Err(refuse(
            field,
            s,
            format!("the file {name:?} is one of peribridge's own outputs (or starts like one); choose another name"),
        ));
    }
    Ok(())
}

/// The computes LAMMPS defines itself for thermo output: its every `run` needs them.
const LAMMPS_COMPUTES: [&str; 3] = ["thermo_temp", "thermo_press", "thermo_pe"];

/// Refuses a `compute` or `uncompute` of one of [`LAMMPS_COMPUTES`].
fn check_compute_id(field: &str, s: &str, id: &str) -> Result<(), SceneError> {
    if LAMMPS_COMPUTES.contains(&id) {
        return Err(refuse(
            field,
            s,
            format!(
                "the compute {id:?} is LAMMPS's own ({}), which its thermo output needs: it may be used (c_{id}), not redefined or removed",
                LAMMPS_COMPUTES.join(", ")
            ),
        ));
    }
    Ok(())
}

fn check_id(field: &str, s: &str, id: &str) -> Result<(), SceneError> {
    if RESERVED_IDS.contains(&id) {
        return Err(refuse(field, s, format!("the id {id:?} is peribridge's own ({}); choose another", RESERVED_IDS.join(", "))));
    }
    Ok(())
}

/// `format` strings go to C's printf unchecked (`%s` reads anything, `%n` writes): refused.
fn no_format(field: &str, s: &str, words: &[String]) -> Result<(), SceneError> {
    if words.iter().any(|w| w == "format") {
        return Err(refuse(
            field,
            s,
            "format strings are not accepted: LAMMPS hands them to printf unchecked, where a wrong conversion crashes or hangs the run",
        ));
    }
    Ok(())
}

/// Reads and checks entry `index` of `lammps.commands`.
pub fn read(index: usize, s: &str) -> Result<UserCommand, SceneError> {
    let field = format!("lammps.commands[{index}]");
    let field = field.as_str();
    one_command(field, s)?;
    if s.contains(['"', '\'']) {
        return Err(refuse(field, s, "quotes are not accepted: peribridge reads each word to check what the command does"));
    }
    let words: Vec<String> = s.split_whitespace().map(str::to_string).collect();
    let Some(first) = words.first() else {
        return Err(refuse(field, s, "an entry must hold one LAMMPS command"));
    };
    let at_least = |n: usize, form: &str| -> Result<(), SceneError> {
        if words.len() < n {
            return Err(refuse(field, s, format!("too few words for {form}")));
        }
        Ok(())
    };
    let mut cmd = UserCommand { words: words.clone(), acts_on: None, files: Vec::new() };
    match first.as_str() {
        "compute" => {
            at_least(4, "compute ID group style args")?;
            check_id(field, s, &words[1])?;
            check_compute_id(field, s, &words[1])?;
        }
        "fix" => {
            at_least(4, "fix ID group style args")?;
            check_id(field, s, &words[1])?;
            let style = base_style(&words[3]);
            if OBSERVING_FIXES.contains(&style) {
                for (k, w) in words.iter().enumerate().skip(4) {
                    if (w == "file" || w == "append") && k + 1 < words.len() {
                        check_file(field, s, &words[k + 1])?;
                        cmd.files.push(k + 1);
                    }
                }
            } else if ACTING_FIXES.contains(&style) {
                cmd.acts_on = Some(words[2].clone());
            } else {
                return Err(refuse(field, s, format!("fix style {style:?}: {}", refused_fix(style))));
            }
        }
        "group" => {
            at_least(3, "group ID style args")?;
            if RESERVED_GROUPS.contains(&words[1].as_str()) {
                return Err(refuse(
                    field,
                    s,
                    format!("the group {:?} is peribridge's own ({}): use it, define others", words[1], RESERVED_GROUPS.join(", ")),
                ));
            }
            if words[2] == "dynamic" {
                return Err(refuse(field, s, "dynamic groups are not accepted: a fix on one could reach T's atoms after the check"));
            }
        }
        "variable" => {
            at_least(3, "variable name style args")?;
            if !VARIABLE_STYLES.contains(&words[2].as_str()) {
                return Err(refuse(field, s, format!("variable style {:?}: accepted are {}", words[2], VARIABLE_STYLES.join(", "))));
            }
        }
        "dump" => {
            at_least(6, "dump ID group style N file args")?;
            check_id(field, s, &words[1])?;
            if ["image", "movie", "molfile", "h5md", "netcdf", "vtk"].contains(&base_style(&words[3])) {
                return Err(refuse(field, s, format!("dump style {:?}: text dumps only here (atom, custom, xyz, local, cfg and their gz forms); this one loads a plugin or runs a program", words[3])));
            }
            check_file(field, s, &words[5])?;
            cmd.files.push(5);
        }
        "dump_modify" | "compute_modify" | "fix_modify" | "unfix" | "uncompute" | "undump" => {
            at_least(2, &format!("{first} ID"))?;
            check_id(field, s, &words[1])?;
            if first == "uncompute" {
                check_compute_id(field, s, &words[1])?;
            }
            no_format(field, s, &words)?;
            if first == "dump_modify" && words.iter().any(|w| ["file", "fileper", "nfile"].contains(&w.as_str())) {
                return Err(refuse(
                    field,
                    s,
                    "dump_modify may not change where a dump writes (file, fileper, nfile): name the file in the dump itself",
                ));
            }
        }
        "thermo_modify" => no_format(field, s, &words)?,
        "region" | "thermo" | "thermo_style" => {}
        w => {
            return Err(refuse(
                field,
                s,
                match refused_word(w) {
                    Some(why) => format!("{w}: {why}"),
                    None => format!("{w} is not among the commands accepted here ({ACCEPTED})"),
                },
            ))
        }
    }
    Ok(cmd)
}

impl LammpsSpec {
    pub fn is_empty(&self) -> bool {
        self.commands.is_empty()
    }

    /// The entries a run and its baseline must share ([`UserCommand::changes_physics`]), words
    /// joined by one blank.
    pub fn physics(&self) -> Result<Vec<String>, SceneError> {
        Ok(self.read()?.into_iter().filter(UserCommand::changes_physics).map(|c| c.words.join(" ")).collect())
    }

    /// Every entry, read and checked.
    pub fn read(&self) -> Result<Vec<UserCommand>, SceneError> {
        self.commands.iter().enumerate().map(|(k, s)| read(k, s)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_thermostat_on_a_is_read_as_acting_on_its_group() {
        let c = read(0, "fix cool atomistic langevin 0.0 0.0 1.0 48279").unwrap();
        assert_eq!(c.acts_on.as_deref(), Some("atomistic"));
        assert!(c.changes_physics());
        let d = read(1, "dump mine atomistic custom 100 mine.*.lammpstrj id x").unwrap();
        assert_eq!((d.files.clone(), d.dump_id()), (vec![5], Some("mine")));
        let a = read(2, "fix avg all ave/time 10 10 100 c_thermo_temp file temp.txt").unwrap();
        assert_eq!((a.files, a.acts_on), (vec![9], None));
    }

    #[test]
    fn what_fights_the_coupler_is_refused_naming_the_entry() {
        for (s, says) in [
            ("fix again transition nve", "second time integrator"),
            ("fix t all nvt temp 300 300 0.1", "second time integrator"),
            ("fix m all setforce 0 0 0", "behind the coupler's back"),
            ("timestep 0.01", "time.md_step"),
            ("run 100", "runs the steps"),
            ("units real", "metal units"),
            ("shell rm -rf x", "outside the run"),
            ("variable v python f", "variable style"),
            ("dump d all atom 10 /tmp/x", "plain name"),
            ("dump d all atom 10 energy.csv", "peribridge's own outputs"),
            ("group atomistic id 1", "peribridge's own"),
            ("fix integrate all viscous 1", "peribridge's own"),
            ("velocity all create 300 1", "[initial]"),
            ("fix p all print 10 \"x\"", "quotes"),
            ("frobnicate", "not among the commands"),
        ] {
            let e = read(3, s).unwrap_err().to_string();
            assert!(e.contains("lammps.commands[3]") && e.contains(says), "{s}: {e}");
        }
    }
}
