//! The user's own LAMMPS commands (`[lammps] commands`): a thermostat on A, a compute, a dump,
//! issued after peribridge's own set-up in the baseline and in the coupled run alike. Each
//! entry is one command, read word by word here, so that what would fight the coupler is
//! refused before LAMMPS starts (docs/lammps.md, "Your own commands", says why for each):
//! a second time integrator or a constraint on the atoms LAMMPS and the transition zone move,
//! the time step, the run itself, the set-up (units, box, atoms, potential) and the initial
//! state, which are the scene's, and anything that reaches outside LAMMPS (`shell`, `python`,
//! `include`, files outside the run directory).

use serde::{Deserialize, Serialize};

use super::validate::one_command;
use super::SceneError;

/// Groups peribridge defines in both runs (and `all`): A's atoms, and T's atoms (in the
/// baseline, the sites the coupled run gives to T). They may be used, not redefined.
pub const RESERVED_GROUPS: [&str; 4] = ["all", "atomistic", "transition", "integrated"];

/// Ids and names peribridge itself gives fixes, computes, dumps, variables, regions and groups
/// in any of its LAMMPS instances (the runs', `export`'s, under `mpirun` too), besides every
/// one starting with [`RESERVED_PREFIXES`]. One list for every kind: a user's `variable pb_e`
/// would replace the 2-D energies' atom variable, a `compute pb_umax` the blow-up guard's.
/// The test `every_id_peribridge_issues_is_reserved` reads them off the sources.
const RESERVED_IDS: [&str; 26] = [
    "nve",
    "b",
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
    "xi",
    "mag",
    "env",
    "domain",
    "macro",
    "bulk",
    "boundary",
    "box",
    "cell",
];

/// Prefixes of ids peribridge makes (`pb_e0`, `peribridge_eval`, …): reserved whole.
const RESERVED_PREFIXES: [&str; 2] = ["pb_", "peribridge"];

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
/// `format` takes a printf string (refused with every other one, [`no_format`]).
const VARIABLE_STYLES: [&str; 7] = ["equal", "vector", "atom", "string", "internal", "index", "delete"];

/// `variable` styles whose argument is a formula, in which `%` is the modulo operator.
const FORMULA_STYLES: [&str; 3] = ["equal", "vector", "atom"];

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
    if RESERVED_IDS.contains(&id) || RESERVED_PREFIXES.iter().any(|p| id.starts_with(p)) {
        return Err(refuse(
            field,
            s,
            format!(
                "the id {id:?} is peribridge's own ({}, and every id starting with {}); choose another",
                RESERVED_IDS.join(", "),
                RESERVED_PREFIXES.join(" or ")
            ),
        ));
    }
    Ok(())
}

/// LAMMPS hands format strings to C's printf unchecked, where `%s` reads any memory and `%n`
/// writes it (a SIGSEGV at best): the `format` keyword of fix ave/time, ave/chunk, ave/histo,
/// ave/correlate, dump_modify and thermo_modify, the `format` style of `variable`. Refused
/// are the keyword `format` in any command and a `%` in any word, which also covers what
/// could become a format elsewhere (titles, string variables, a dump's `%` file name). The one
/// exception is the formula of an `equal`, `vector` or `atom` variable, where `%` is LAMMPS's
/// modulo operator: the formula is parsed and evaluated, never printed.
fn no_format(field: &str, s: &str, words: &[String]) -> Result<(), SceneError> {
    let formula = words[0] == "variable" && words.len() > 3 && FORMULA_STYLES.contains(&words[2].as_str());
    let checked = if formula { &words[..3] } else { words };
    if checked.iter().any(|w| w == "format" || w.contains('%')) {
        return Err(refuse(
            field,
            s,
            "format strings and '%' are not accepted (outside an equal, vector or atom variable's formula, where '%' is the modulo): LAMMPS hands them to printf unchecked, where a wrong conversion crashes the run or writes memory",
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
    no_format(field, s, &words)?;
    if words.len() > 1 && ["compute", "fix", "region", "variable", "dump"].contains(&first.as_str()) {
        check_id(field, s, &words[1])?;
    }
    let mut cmd = UserCommand { words: words.clone(), acts_on: None, files: Vec::new() };
    match first.as_str() {
        "compute" => {
            at_least(4, "compute ID group style args")?;
            check_compute_id(field, s, &words[1])?;
        }
        "fix" => {
            at_least(4, "fix ID group style args")?;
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
            check_id(field, s, &words[1])?;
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
            if first == "dump_modify" && words.iter().any(|w| ["file", "fileper", "nfile"].contains(&w.as_str())) {
                return Err(refuse(
                    field,
                    s,
                    "dump_modify may not change where a dump writes (file, fileper, nfile): name the file in the dump itself",
                ));
            }
        }
        "region" | "thermo" | "thermo_style" | "thermo_modify" => {}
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
            ("fix a all ave/time 1 1 1 c_thermo_temp format %s", "printf"),
            ("fix a all ave/chunk 1 1 1 c format %n", "printf"),
            ("fix a all ave/time 1 1 1 c_thermo_temp title1 %n", "printf"),
            ("variable f format v %n", "printf"),
            ("variable s string %s", "printf"),
            ("thermo_modify format line %s", "printf"),
            ("thermo_modify format float %n", "printf"),
            ("dump_modify mine format line %s", "printf"),
            ("variable pb_e atom 0.0", "peribridge's own"),
            ("variable pb_speed atom 0", "peribridge's own"),
            ("compute pb_umax all reduce max x", "peribridge's own"),
            ("region pb_x block 0 1 0 1 0 1", "peribridge's own"),
            ("region domain block 0 1 0 1 0 1", "peribridge's own"),
            ("group macro id 1", "peribridge's own"),
            ("fix_modify pb_pe_ref energy yes", "peribridge's own"),
            ("uncompute pb_du", "peribridge's own"),
            ("variable peribridge_eval delete", "peribridge's own"),
        ] {
            let e = read(3, s).unwrap_err().to_string();
            assert!(e.contains("lammps.commands[3]") && e.contains(says), "{s}: {e}");
        }
    }

    #[test]
    fn a_percent_is_accepted_as_a_formula_modulo_only() {
        read(0, "variable every equal step%100").unwrap();
        read(0, "variable odd atom id%2").unwrap();
        assert!(read(0, "variable s index a%b").is_err());
    }

    /// Every id a LAMMPS command in peribridge's sources defines (`"compute pb_du all …"`,
    /// `"group macro …"`) is refused as a user's: a new internal id cannot be forgotten.
    #[test]
    fn every_id_peribridge_issues_is_reserved() {
        fn sources(dir: &std::path::Path, out: &mut Vec<String>) {
            for e in std::fs::read_dir(dir).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    sources(&p, out);
                } else if p.extension().is_some_and(|x| x == "rs") && !p.ends_with("scene/commands.rs") {
                    out.push(std::fs::read_to_string(&p).unwrap());
                }
            }
        }
        let mut texts = Vec::new();
        sources(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src"), &mut texts);
        let mut found = 0;
        for text in &texts {
            for kind in ["compute", "fix", "variable", "dump", "group", "region"] {
                for (at, _) in text.match_indices(&format!("\"{kind} ")) {
                    let rest = &text[at + kind.len() + 2..];
                    let id: String = rest.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
                    // `{name}` and the like: ids from constants, which are listed by value.
                    if id.is_empty() || RESERVED_GROUPS.contains(&id.as_str()) {
                        continue;
                    }
                    found += 1;
                    let line = format!("{kind} {id} all {}", if kind == "variable" { "atom 0" } else { "x" });
                    assert!(check_id("f", &line, &id).is_err(), "{kind} {id}: peribridge defines it, and it is not reserved");
                }
            }
        }
        assert!(found > 30, "only {found} ids found in the sources");
        for id in [crate::md::PE_COMPUTE, crate::md::KE_COMPUTE, crate::coupling::ZONE_FIX] {
            assert!(check_id("f", id, id).is_err(), "{id}");
        }
    }
}
