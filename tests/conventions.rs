//! The lattice spacing's conventions: `lattice.a0` is the nearest-neighbour distance,
//! `lattice.constant` LAMMPS's own `lattice` scale; a spacing far from the potential's
//! equilibrium is refused, naming the equilibrium (and the convention when that is the slip),
//! and the equilibrium finder stays on its bracket.

use std::process::{Command, Output};

use peribridge::material::equilibrium::{equilibrium_stretch, residual};
use peribridge::material::lammps_cell::LammpsCell;
use peribridge::scene::Scene;

const BIN: &str = env!("CARGO_BIN_EXE_peribridge");
const LMP: &str = env!("PERIBRIDGE_LAMMPS_LMP");

/// A 3-D fcc aluminium scene (Zhou's EAM) with the `[lattice]` spacing line `spacing`.
fn fcc_al(spacing: &str) -> String {
    format!(
        r#"version = 1
name = "al-fcc"
[lattice]
kind = "fcc"
{spacing}
[material]
mass = 26.9815
pair_style = "eam/alloy"
pair_coeff = ["* * Al_zhou.eam.alloy Al"]
[regions]
layout = "centered"
atomistic = [4, 4, 4]
cell = [2, 2, 2]
transition_cells = 1
filter_cells = 0
macro_points = [8, 8, 8]
[initial]
kind = "gaussian_pulse"
amplitude = 0.01
sigma = 10.0
modulation = 0.0
wavelength = 10.0
cutoff = 30.0
[time]
md_step = 0.001
macro_step = 0.001
duration = 0.01
"#
    )
}

fn peribridge(args: &[&str], scene: &str) -> Output {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("scene.toml");
    std::fs::write(&path, scene).unwrap();
    let out = Command::new(BIN).args(args).arg(&path).current_dir(tmp.path()).output().unwrap();
    let left: Vec<_> =
        std::fs::read_dir(tmp.path()).unwrap().map(|e| e.unwrap().file_name()).filter(|n| n != "scene.toml" && n != "runs").collect();
    assert!(left.is_empty(), "{args:?} left {left:?}");
    out
}

/// Runs `script` with the wheel's `lmp` (potentials from the wheel) and returns the number it
/// prints after `RESULT `: LAMMPS's own answer, independent of peribridge's code.
fn lammps_prints(script: &str) -> f64 {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("in.relax"), script).unwrap();
    let out = Command::new(LMP)
        .args(["-in", "in.relax", "-log", "none"])
        .current_dir(tmp.path())
        .env("LAMMPS_POTENTIALS", env!("PERIBRIDGE_LAMMPS_POTENTIALS"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().find(|l| l.starts_with("RESULT ")).unwrap_or_else(|| panic!("lmp printed no RESULT: {text}"));
    line[7..].trim().parse().unwrap()
}

/// Zhou's aluminium has its cube edge at 4.0817 Å; LAMMPS's `box/relax` on `lattice fcc`
/// finds it independently of peribridge's bracket, which must agree to 1e-7.
fn lammps_cube_edge() -> f64 {
    lammps_prints(
        "units metal\nboundary p p p\nlattice fcc 4.05\nregion b block 0 4 0 4 0 4\ncreate_box 1 b\ncreate_atoms 1 box\n\
        pair_style eam/alloy\npair_coeff * * Al_zhou.eam.alloy Al\nfix r all box/relax iso 0.0\nmin_modify line quadratic\n\
        minimize 0 1e-12 10000 100000\nvariable a equal lx/4\nprint \"RESULT ${a}\"\n",
    )
}

/// The Cu chain of AlCu.eam.alloy relaxed by LAMMPS itself: 16 atoms in a box periodic along
/// x, 30 Å across (beyond the 6.7 Å cutoff) on y and z (the lattice's other axes longer than the
/// box, so one row), `box/relax x 0` from the Al chain's
/// 2.587 Å spacing.
fn lammps_cu_chain_spacing() -> f64 {
    lammps_prints(
        "units metal\nboundary p p p\nregion b block 0 41.393215424 0 30 0 30 units box\ncreate_box 1 b\n\
        lattice custom 2.587075964 a1 1 0 0 a2 0 20 0 a3 0 0 20 basis 0 0 0\ncreate_atoms 1 region b\n\
        pair_style eam/alloy\npair_coeff * * AlCu.eam.alloy Cu\nfix r all box/relax x 0.0\nmin_modify line quadratic\n\
        minimize 0 1e-12 10000 100000\nvariable a equal lx/count(all)\nprint \"RESULT ${a}\"\n",
    )
}

/// fcc Al given its cube edge as a0 (the issue's C11 = −42.6 GPa "without a word"): refused by
/// `check` and `material` with exit 2, naming `lattice.constant = 4.05`; given as
/// `constant = 4.05` it runs, warns that it is 0.78 % off its equilibrium, and reports the equilibrium
/// LAMMPS's own `box/relax` finds.
#[test]
fn fcc_aluminium_given_its_cube_edge_as_a0_is_refused_naming_the_convention() {
    for cmd in ["check", "material"] {
        let o = peribridge(&[cmd], &fcc_al("a0 = 4.05"));
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{cmd}: {err}");
        assert!(err.contains("unstable under dilation") && err.contains("write lattice.constant = 4.05"), "{cmd}: {err}");
    }
    let o = peribridge(&["material"], &fcc_al("constant = 4.05"));
    let (out, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "{err}");
    assert!(err.contains("warning") && err.contains("0.78 %"), "{err}");
    let c11: f64 = out
        .lines()
        .find(|l| l.trim_start().starts_with("C11"))
        .and_then(|l| l.split('[').nth(1))
        .and_then(|s| s.split_whitespace().next())
        .unwrap()
        .parse()
        .unwrap();
    assert!(c11 > 100.0, "C11 = {c11} GPa");
    let reported: f64 = out.split("LAMMPS's lattice constant ").nth(1).and_then(|s| s.split_whitespace().next()).unwrap().parse().unwrap();
    let lammps = lammps_cube_edge();
    eprintln!("cube edge: peribridge {reported:.9} Å, LAMMPS box/relax {lammps:.9} Å; C11 = {c11} GPa");
    assert!((reported / lammps - 1.0).abs() < 1e-7, "{reported} against {lammps}");
}

/// A Morse chain whose cutoff takes second neighbours is in equilibrium where
/// φ'(a) + 2φ'(2a) = 0, not at r0: the finder's a0 against that root (bisected here on the
/// analytic derivative), to 1e-9 relative.
#[test]
fn the_chain_equilibrium_with_second_neighbours_is_the_analytic_root() {
    let (d, alpha, r0, cut) = (0.0965, 2.71, 2.878, 6.5);
    let text = std::fs::read_to_string("configs/wave1d.toml")
        .unwrap()
        .replace("pair_style = \"morse 4.317\"", &format!("pair_style = \"morse {cut}\""))
        .replace("cutoff = 4.317 }", &format!("cutoff = {cut} }}"));
    let scene = Scene::parse(&text).unwrap();
    let mut cell = LammpsCell::new(&scene.crystal(), LammpsCell::reach(&scene.crystal())).unwrap();
    let found = equilibrium_stretch(&mut cell, 1).unwrap().unwrap() * r0;
    let dphi = |r: f64| {
        let e = (-alpha * (r - r0)).exp();
        2.0 * d * alpha * e * (1.0 - e)
    };
    let (mut lo, mut hi) = (2.5, 2.878);
    for _ in 0..200 {
        let m = 0.5 * (lo + hi);
        if dphi(m) + 2.0 * dphi(2.0 * m) < 0.0 {
            lo = m;
        } else {
            hi = m;
        }
    }
    eprintln!("chain with second neighbours: a0 = {found:.12} Å (LAMMPS cell), root {lo:.12} Å");
    assert!((found / lo - 1.0).abs() < 1e-9, "{found} against {lo}");
}

/// The issue's wandering finder: the Cu chain of AlCu.eam.alloy started from the Al chain's
/// 2.587 Å was reported at 433.4 Å. What the bracket reports is LAMMPS's own `box/relax` of the
/// chain, to 1e-7 (its minimiser's force tolerance), and there the chain is free of stress
/// (|p|/K < 1e-9 of a0).
#[test]
fn the_equilibrium_finder_does_not_wander() {
    let text = std::fs::read_to_string("configs/wave1d-eam.toml").unwrap().replace("AlCu.eam.alloy Al", "AlCu.eam.alloy Cu");
    let scene = Scene::parse(&text).unwrap();
    let mut cell = LammpsCell::new(&scene.crystal(), LammpsCell::reach(&scene.crystal())).unwrap();
    let lambda = equilibrium_stretch(&mut cell, 1).unwrap().expect("an equilibrium");
    let a = lambda * scene.lattice.a0;
    let lammps = lammps_cu_chain_spacing();
    eprintln!("Cu chain: equilibrium a0 = {a:.9} Å (from {}), LAMMPS box/relax {lammps:.9} Å", scene.lattice.a0);
    assert!((a / lammps - 1.0).abs() < 1e-7, "{a} against {lammps}");
    let at = Scene::parse(&text.replace("a0 = 2.587075964", &format!("a0 = {a:?}"))).unwrap();
    let r = residual(&mut LammpsCell::new(&at.crystal(), LammpsCell::reach(&at.crystal())).unwrap(), 1).unwrap();
    assert!(r.modulus > 0.0 && r.strain().abs() < 1e-9, "{r:?}");
}
