//! `peribridge export SCENE`: a scene's pure-MD baseline as a plain LAMMPS input, so that a
//! LAMMPS user can run it with `lmp -in in.lammps` and cross-check a coupled run with no
//! peribridge at all. Two files: `reference.data` holds the reference lattice (the sites of
//! [`crate::md::reference_geometry`], relaxed where the scene says so) in LAMMPS's data format,
//! and `in.lammps` sets up the baseline's LAMMPS exactly as [`crate::baseline`] does (header,
//! potential lines verbatim, time step, neighbour settings), takes the perfect lattice's energy
//! with `run 0`, applies the initial condition of Eqs. (32)/(33) (or the wavepacket) with
//! atom-style variables, and prints E − E_perfect of the whole domain and of A as thermo output
//! at the baseline's energy interval. E(0) and ε_res = E_A(t)/E(0) read from its log agree
//! with `peribridge baseline` (tests/export.rs).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use crate::md::{self, id_ranges};
use crate::output::{Claim, RunDir};
use crate::scene::{Geometry, InitialCondition, Region, Scene};

/// Thermo columns of the exported input, in order.
pub const THERMO_COLUMNS: [&str; 4] = ["step", "time", "c_e_total", "c_e_atomistic"];

/// Where an export of `scene` goes without `--out`: `lammps_inputs/<name>`.
pub fn default_out(scene: &Scene) -> PathBuf {
    PathBuf::from(format!("lammps_inputs/{}", scene.name))
}

/// Writes the scene's LAMMPS input into `target` (default `lammps_inputs/<name>`), replaced
/// only with `force`; returns the directory.
pub fn export(scene: &Scene, target: Option<PathBuf>, force: bool) -> Result<PathBuf> {
    scene.check_runnable().map_err(crate::error::InputError::from)?;
    scene.check_one_species("export", "its data file is written for one atom type").map_err(crate::error::InputError::from)?;
    if scene.layout() == crate::scene::Layout::Strip {
        return Err(crate::error::InputError(
            "scene: `regions.layout`: \"strip\" is not exported yet (its periodic box and packet along the strip's normal are written by `peribridge baseline` only)".into(),
        )
        .into());
    }
    let target = target.unwrap_or_else(|| default_out(scene));
    let claim = Claim::new(&target, force).map_err(crate::error::InputError::from)?;
    // The checks a baseline makes before it starts: the MD step's stability, the analytic form
    // against LAMMPS, a pulse that moves something.
    md::check_md_step(scene, force)?;
    crate::material::check::check_against_lammps(&scene.crystal()).map_err(crate::error::InputError::from)?;
    let geometry = md::reference_geometry(scene)?;
    crate::initial::checked_initial_state(scene, &geometry)?;
    let dir = RunDir::create(claim, "export").map_err(crate::error::InputError::from)?;
    std::fs::write(dir.path("reference.data"), data_file(scene, &geometry)).context("writing reference.data")?;
    std::fs::write(dir.path("in.lammps"), input_script(scene, &geometry)).context("writing in.lammps")?;
    dir.finish()
}

/// The reference lattice as a LAMMPS data file (atom style atomic), ids = site index + 1.
fn data_file(scene: &Scene, g: &Geometry) -> String {
    let sites: Vec<[f64; 3]> = g.sites.iter().map(|s| s.x).collect();
    let (lo, hi) = md::scene_box(scene, &sites, g.lattice.dim());
    let mut s = format!("# {}: reference lattice for in.lammps (peribridge export)\n\n{} atoms\n1 atom types\n\n", scene.name, sites.len());
    for (d, axis) in ["x", "y", "z"].iter().enumerate() {
        let _ = writeln!(s, "{:?} {:?} {axis}lo {axis}hi", lo[d], hi[d]);
    }
    s.push_str("\nAtoms # atomic\n\n");
    for (i, x) in sites.iter().enumerate() {
        // Rust's shortest round-trip form: LAMMPS reads back the same doubles.
        let _ = writeln!(s, "{} 1 {:?} {:?} {:?}", i + 1, x[0], x[1], x[2]);
    }
    s
}

/// The reference positions as the script keeps them (`fix perfect`; z in 3-D only).
const X: &str = "f_perfect[2]";
const Y: &str = "f_perfect[3]";
const Z: &str = "f_perfect[4]";

/// The atom-style variables `dx`, `dy` (`dz` in 3-D), `vx` of the scene's initial condition,
/// functions of the reference positions, with every constant written in full.
fn initial_condition(scene: &Scene, g: &Geometry) -> Vec<String> {
    let dim = g.lattice.dim();
    match &scene.initial {
        InitialCondition::GaussianPulse { amplitude, sigma, modulation, wavelength, cutoff, center } => {
            let c = crate::initial::pulse_centre(scene, g, center.as_deref());
            // Products, not ^: in LAMMPS's formulas unary minus binds tighter than ^.
            let axes = [X, Y, Z];
            let r = if dim == 1 {
                format!("abs({X}-({:?}))", c[0])
            } else {
                let squares: Vec<String> = (0..dim).map(|d| format!("({a}-({c:?}))*({a}-({c:?}))", a = axes[d], c = c[d])).collect();
                format!("sqrt({})", squares.join("+"))
            };
            let mut v = vec![
                format!("variable r atom {r}"),
                format!(
                    "variable mag atom {amplitude:?}*exp(-(v_r*v_r)/(2*{sigma:?}*{sigma:?}))*(1+{modulation:?}*cos(2*PI*v_r/{wavelength:?}))*(v_r<={cutoff:?})"
                ),
            ];
            if dim == 1 {
                v.extend(["variable dx atom v_mag".to_string(), "variable dy atom 0".into()]);
            } else {
                // Radial: u = |u| r̂, and 0 at the centre itself.
                for (d, u) in ["dx", "dy", "dz"].iter().enumerate().take(dim) {
                    v.push(format!("variable {u} atom v_mag*({}-({:?}))/(v_r+(v_r==0))", axes[d], c[d]));
                }
            }
            v.push("variable vx atom 0".into());
            v
        }
        InitialCondition::Wavepacket { amplitude, width, center, wavenumber } => {
            let (k, (omega, vg)) = (*wavenumber, crate::initial::packet_frequency(scene, *wavenumber));
            vec![
                format!("variable xi atom {X}-({center:?})"),
                format!("variable env atom {amplitude:?}*exp(-(v_xi*v_xi)/(2*{width:?}*{width:?}))"),
                format!("variable dx atom v_env*cos({k:?}*v_xi)"),
                "variable dy atom 0".into(),
                // ∂u/∂t at t = 0 of A e(x − x₀ − v_g t) cos(k(x − x₀) − ω t) (src/initial.rs).
                format!("variable vx atom v_env*({omega:?}*sin({k:?}*v_xi)+{vg:?}*v_xi/({width:?}*{width:?})*cos({k:?}*v_xi))"),
            ]
        }
    }
}

/// The baseline as a LAMMPS input script.
fn input_script(scene: &Scene, g: &Geometry) -> String {
    let dim = g.lattice.dim();
    let a_ids: Vec<crate::lammps::Tag> =
        g.sites.iter().enumerate().filter(|(_, s)| s.region == Region::Atomistic).map(|(i, _)| i as crate::lammps::Tag + 1).collect();
    let mut lines = vec![
        format!("# {}: the pure-MD baseline of this peribridge scene as a plain LAMMPS input.", scene.name),
        "# Written by `peribridge export`; run it here with `lmp -in in.lammps`. Thermo columns:".into(),
        "# c_e_total = E - E_perfect of the whole domain, c_e_atomistic = the same of A (eV); their".into(),
        "# ratio at a time t against v_e_total at step 0 is peribridge's residual energy.".into(),
    ];
    lines.extend(crate::lammps_input::header(dim));
    lines.push("read_data reference.data".into());
    lines.push("# The potential as the scene gives it; LAMMPS looks for potential files here and in $LAMMPS_POTENTIALS.".into());
    lines.extend(scene.lammps_potential_verbatim());
    lines.push(format!("timestep {:?}", scene.time.md_step));
    lines.push("neigh_modify every 1 delay 0 check yes".into());
    if a_ids.is_empty() {
        lines.push("group atomistic empty".into());
    } else {
        lines.push(format!("group atomistic id {}", id_ranges(&a_ids)));
    }
    lines.extend([
        format!("compute {} all pe/atom", md::PE_COMPUTE),
        format!("compute {} all ke/atom", md::KE_COMPUTE),
        "thermo_style custom step pe".into(),
        "run 0 post no".into(),
        "# Each atom's energy and position in the perfect lattice, kept (fix store/state 0,".into(),
        "# archived at the set-up of the run that follows it). The initial condition is a".into(),
        "# function of the reference positions (displace_atoms moves x before it evaluates dy),".into(),
        "# and energies are".into(),
        "# summed as differences atom by atom, as the baseline's are, since E - E_perfect is".into(),
        "# 1e-8 of E itself and a difference of sums would lose digits to the cancellation.".into(),
        format!("fix perfect all store/state 0 c_{} {}", md::PE_COMPUTE, ["x y", "x y", "x y z"][dim - 1]),
        "run 0 post no".into(),
        format!("variable e_atom atom c_{}-f_perfect[1]+c_{}", md::PE_COMPUTE, md::KE_COMPUTE),
        "compute e_total all reduce sum v_e_atom".into(),
        "compute e_atomistic atomistic reduce sum v_e_atom".into(),
        "# The initial condition (peribridge's src/initial.rs).".into(),
    ]);
    lines.extend(initial_condition(scene, g));
    let moved = ["v_dx 0 0", "v_dx v_dy 0", "v_dx v_dy v_dz"][dim - 1];
    lines.extend([format!("displace_atoms all move {moved} units box"), "velocity all set v_vx NULL NULL units box".into()]);
    lines.extend(md::load::integration(scene, g));
    if !scene.lammps.is_empty() {
        // The scene's own commands, as peribridge issues them (their files land here); the
        // group `transition` holds the sites a coupled run gives to T. The thermo columns
        // below replace a `thermo_style` of theirs, so that this log reads as peribridge's.
        let t_ids: Vec<crate::lammps::Tag> =
            g.sites.iter().enumerate().filter(|(_, s)| s.region == Region::Transition).map(|(i, _)| i as crate::lammps::Tag + 1).collect();
        lines.push(format!("group transition id {}", id_ranges(&t_ids)));
        lines.push("# The scene's [lammps] commands.".into());
        lines.extend(scene.lammps.commands.iter().map(|c| c.split_whitespace().collect::<Vec<_>>().join(" ")));
    }
    let commands = scene.lammps.read().expect("a loaded scene's commands are valid");
    if let Some(hold) = md::user::hold_dimension(scene, &commands) {
        lines.push("# Atoms kept in the scene's dimensions, after every other fix.".into());
        lines.push(hold.into());
    }
    lines.extend([
        format!("thermo_style custom {}", THERMO_COLUMNS.join(" ")),
        "thermo_modify format float %.16g".into(),
        format!("thermo {}", scene.energy_every()),
        format!("run {}", scene.md_steps()),
    ]);
    lines.join("\n") + "\n"
}

/// The thermo rows (step, time, E − E_perfect, E_A − E_A,perfect) of a LAMMPS log written by
/// an exported input.
pub fn read_log(path: &Path) -> Result<Vec<[f64; 4]>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let header = THERMO_COLUMNS.map(|c| {
        if c == "step" {
            "Step"
        } else if c == "time" {
            "Time"
        } else {
            c
        }
    });
    let mut rows = Vec::new();
    let mut inside = false;
    for line in text.lines() {
        let words: Vec<&str> = line.split_whitespace().collect();
        if words == header {
            inside = true;
            rows.clear();
            continue;
        }
        if inside {
            match words.iter().map(|w| w.parse::<f64>()).collect::<Result<Vec<_>, _>>() {
                Ok(v) if v.len() == 4 => rows.push([v[0], v[1], v[2], v[3]]),
                _ => inside = false,
            }
        }
    }
    anyhow::ensure!(!rows.is_empty(), "{} has no thermo table with columns {header:?}", path.display());
    Ok(rows)
}
