//! What the crystal tests share: the wheel's own `lmp` run on a script, the elastic constants
//! LAMMPS computes on a cubic block that LAMMPS's own `lattice` and `create_atoms` build (not
//! peribridge), and the frames of a LAMMPS `dump custom` file.

#![allow(dead_code)] // each test binary uses its own part

use std::path::{Path, PathBuf};
use std::process::Command;

use peribridge::material::table::{Report, DIRECT_STEP};

pub const LMP: &str = env!("PERIBRIDGE_LAMMPS_LMP");
/// LAMMPS `metal`: bar per eV/Å³ (its `nktv2p`) and GPa per bar.
pub use peribridge::units::NKTV2P;
pub const GPA_PER_BAR: f64 = 1e-4;

/// `peribridge baseline` of the scene `text`, quietly, in a directory of its own: the directory
/// (kept while it lives) and the run's.
pub fn baseline(text: &str) -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    let scene = tmp.path().join("scene.toml");
    std::fs::write(&scene, text).unwrap();
    let out = tmp.path().join("base");
    let o = Command::new(env!("CARGO_BIN_EXE_peribridge")).args(["baseline", "--quiet", "--out"]).arg(&out).arg(&scene).output().unwrap();
    assert!(o.status.success(), "baseline: {}", String::from_utf8_lossy(&o.stderr));
    (tmp, out)
}

/// A potential file of the LAMMPS that peribridge links (`$LAMMPS_POTENTIALS` first).
pub fn potential(file: &str) -> PathBuf {
    let dir = std::env::var_os("LAMMPS_POTENTIALS").map(PathBuf::from).unwrap_or_else(|| env!("PERIBRIDGE_LAMMPS_POTENTIALS").into());
    dir.join(file)
}

/// Runs `script` in the wheel's `lmp` in a fresh directory and returns its `print`ed lines that
/// start with `KEY`, as (KEY, numbers).
pub fn lmp(script: &str) -> Vec<(String, Vec<f64>)> {
    let dir = tempfile::tempdir().unwrap();
    lmp_in(dir.path(), script)
}

/// [`lmp`] in the directory `dir`, where the files the script writes stay.
pub fn lmp_in(dir: &Path, script: &str) -> Vec<(String, Vec<f64>)> {
    assert!(!LMP.is_empty(), "no lmp executable next to the LAMMPS library");
    std::fs::write(dir.join("in.test"), script).unwrap();
    let out = Command::new(LMP).args(["-in", "in.test", "-log", "none", "-echo", "none"]).current_dir(dir).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "lmp failed:\n{text}");
    text.lines()
        .filter(|l| l.starts_with("KEY "))
        .map(|l| {
            let mut w = l.split_whitespace().skip(1);
            (w.next().unwrap().to_string(), w.map(|x| x.parse().unwrap()).collect())
        })
        .collect()
}

/// A cubic crystal as LAMMPS's own commands make it: `lattice` (its scale the cube edge),
/// `create_atoms` (with the `basis` keywords that type the sites), the atom types, and the
/// potential's lines.
pub struct LammpsCrystal<'a> {
    pub lattice: String,
    pub create_atoms: &'a str,
    pub types: usize,
    pub potential: Vec<String>,
}

/// The strain steps of LAMMPS's central differences: the 1e-4 of tests/elements.rs's first
/// version, and the two that show the derivative converged (`peribridge material`'s direct step
/// [`peribridge::material::table::DIRECT_STEP`] and a tenth of it).
pub const STEPS: [f64; 3] = [1e-4, DIRECT_STEP, DIRECT_STEP / 10.0];

/// What LAMMPS computes of a [`LammpsCrystal`].
#[derive(Debug)]
pub struct CubicConstants {
    /// C11, C12, C44 (GPa) by central differences at each of [`STEPS`].
    pub by_step: [[f64; 3]; 3],
    /// Energy per atom (eV) of the perfect crystal.
    pub energy_per_atom: f64,
    /// Atoms of each type in the block.
    pub counts: Vec<usize>,
    /// Pressure (bar) of the perfect crystal: ~0 at the potential's lattice constant.
    pub pressure: f64,
}

impl CubicConstants {
    /// C11, C12, C44 (GPa), the derivative at zero strain: the differences at ±1e-5, which
    /// must agree with those at ±1e-6 to 2e-4 (the step has converged: truncation and LAMMPS's
    /// round-off, ~1e-9 of the pressure difference at ±1e-6, are both below it).
    pub fn derivative(&self) -> [f64; 3] {
        let [_, c, fine] = self.by_step;
        for k in 0..3 {
            assert!((c[k] - fine[k]).abs() < 2e-4 * fine[k].abs(), "LAMMPS's C at ±1e-5 {c:?} and ±1e-6 {fine:?} differ");
        }
        c
    }
}

/// LAMMPS's own elastic constants of `crystal` with cube edge `a` (Å): a periodic 3 × 3 × 3
/// block of conventional cubes, central differences of its pressure tensor at strains ±h of
/// the box for each h of [`STEPS`] (a normal strain e along x gives σxx = C11 e and σyy = C12 e,
/// a shear γ of yz σyz = C44 γ; σ = −p).
pub fn lammps_cubic_constants(crystal: &LammpsCrystal, a: f64) -> CubicConstants {
    let l0 = 3.0 * a;
    let mut s = format!(
        "units metal\natom_style atomic\nboundary p p p\n{}\nregion b prism 0 3 0 3 0 3 0 0 0\ncreate_box {} b\n{}\n{}\n\
         thermo_style custom step pe press pxx pyy pyz\nrun 0\nprint \"KEY ref $(pe/atoms:%.15e) $(press:%.15e)\"\n",
        crystal.lattice,
        crystal.types,
        crystal.create_atoms,
        crystal.potential.join("\n"),
    );
    for t in 1..=crystal.types {
        s += &format!("group t{t} type {t}\nprint \"KEY count{t} $(count(t{t}):%.1f)\"\n");
    }
    for (k, e) in STEPS.iter().enumerate() {
        for (tag, sign) in [("p", 1.0), ("m", -1.0)] {
            let l = l0 * (1.0 + sign * e);
            s += &format!("change_box all x final 0 {l:?} remap units box\nrun 0\nprint \"KEY x{tag}{k} $(pxx:%.15e) $(pyy:%.15e)\"\n");
            s += &format!("change_box all x final 0 {l0:?} remap units box\n");
            s += &format!("change_box all yz final {:?} remap units box\nrun 0\nprint \"KEY s{tag}{k} $(pyz:%.15e)\"\n", sign * e * l0);
            s += "change_box all yz final 0 remap units box\n";
        }
    }
    let rows = lmp(&s);
    let get = |k: &str| rows.iter().find(|r| r.0 == k).unwrap_or_else(|| panic!("lmp printed no {k}")).1.clone();
    let by_step = std::array::from_fn(|k| {
        let (xp, xm, sp, sm) = (get(&format!("xp{k}")), get(&format!("xm{k}")), get(&format!("sp{k}")), get(&format!("sm{k}")));
        let d = |p: f64, m: f64| -(p - m) / (2.0 * STEPS[k]) * GPA_PER_BAR;
        [d(xp[0], xm[0]), d(xp[1], xm[1]), d(sp[0], sm[0])]
    });
    let counts = (1..=crystal.types).map(|t| get(&format!("count{t}"))[0] as usize).collect();
    CubicConstants { by_step, energy_per_atom: get("ref")[0], counts, pressure: get("ref")[1] }
}

/// C11, C12 and C44 (GPa) of `peribridge material`'s report: the table's and peribridge's own
/// central differences on its LAMMPS cell (the cube axes are x, y, z).
pub fn report_constants(r: &Report) -> ([f64; 3], [f64; 3]) {
    let gpa = NKTV2P * GPA_PER_BAR;
    let pick = |c: &Vec<Vec<f64>>| [c[0][0] * gpa, c[0][1] * gpa, c[3][3] * gpa];
    (pick(&r.table), pick(&r.direct))
}

/// The rows of the frame at `step` of a LAMMPS `dump custom` file: (columns, rows of words).
pub fn dump_frame(path: &Path, step: u64) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let start = (0..lines.len()).find(|&i| lines[i] == "ITEM: TIMESTEP" && lines[i + 1].trim() == step.to_string()).unwrap();
    let n: usize = lines[start + 3].trim().parse().unwrap();
    let columns = lines[start + 8].strip_prefix("ITEM: ATOMS ").unwrap().split_whitespace().map(String::from).collect();
    let rows = lines[start + 9..start + 9 + n].iter().map(|l| l.split_whitespace().map(String::from).collect()).collect();
    (columns, rows)
}

/// `peribridge material`'s constants against LAMMPS's own (`lammps`), named `name` in the
/// messages: the table within 0.5 % of each of LAMMPS's derivatives (the bound; the
/// quartic's truncation at E = 0 is well below it where the potential's stiffness is constant
/// over the table's range, docs/material.md); peribridge's own central differences on its triclinic
/// primitive cell (its "LAMMPS directly" column, the same step) within 1e-4 of LAMMPS's (the
/// same potential and step on another cell: S(E) and σ(ε) differ at second order in the
/// strain, which central differences cancel); and the fit cubic (its three normal and three
/// shear constants alike to 0.5 %).
pub fn assert_table_matches_lammps(name: &str, r: &Report, lammps: &CubicConstants) {
    let (table, direct) = report_constants(r);
    let derivative = lammps.derivative();
    for (k, constant) in ["C11", "C12", "C44"].iter().enumerate() {
        let rel = (table[k] - derivative[k]) / derivative[k];
        eprintln!(
            "{name} {constant}: table {:.3} GPa, LAMMPS {:.3} GPa ({:+.4} %); LAMMPS at ±1e-4 {:.3}, at ±1e-6 {:.3}; peribridge direct {:.4}",
            table[k],
            derivative[k],
            100.0 * rel,
            lammps.by_step[0][k],
            lammps.by_step[2][k],
            direct[k]
        );
        assert!(rel.abs() < 5e-3, "{name} {constant}: table {} against LAMMPS {} GPa", table[k], derivative[k]);
        let off = (direct[k] - derivative[k]) / derivative[k];
        assert!(off.abs() < 1e-4, "{name} {constant}: direct {} against LAMMPS {} GPa", direct[k], derivative[k]);
    }
    for (a, b) in [(0, 1), (0, 2), (3, 4), (3, 5)] {
        assert!((r.table[a][a] - r.table[b][b]).abs() < 5e-3 * r.table[a][a], "{name}: {:?}", r.table);
    }
}
