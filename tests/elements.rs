//! Several elements (issue 13): the L1₂ Ni₃Al scene `configs/ni3al-l12.toml` with the Ni–Al EAM
//! of LAMMPS's `NiAlH_jea.eam.alloy`. Its Cauchy–Born table against elastic constants that the
//! wheel's own `lmp` computes on the cubic four-atom cell built by LAMMPS's `lattice custom`
//! (not by peribridge); its baseline's types, elements and masses read back from LAMMPS's own
//! dump and log; and the scenes and commands that must refuse a type map they cannot honour.

mod common;

use std::path::Path;
use std::process::Command;

use common::{dump_frame, lmp, potential, LammpsCrystal};
use peribridge::material::lammps_cell::LammpsCell;
use peribridge::material::table::report;
use peribridge::scene::Scene;

const BIN: &str = env!("CARGO_BIN_EXE_peribridge");
const SCENE: &str = "configs/ni3al-l12.toml";

/// L1₂ Ni₃Al with cube edge `a` as LAMMPS's `lattice custom` makes it: Al (type 2) at the
/// corner, Ni (type 1) at the face centres.
fn lammps_l12(a: f64) -> LammpsCrystal<'static> {
    LammpsCrystal {
        lattice: format!("lattice custom {a:?} a1 1 0 0 a2 0 1 0 a3 0 0 1 basis 0 0 0 basis 0.5 0.5 0 basis 0.5 0 0.5 basis 0 0.5 0.5"),
        create_atoms: "create_atoms 1 box basis 1 2 basis 2 1 basis 3 1 basis 4 1",
        types: 2,
        potential: vec!["pair_style eam/alloy".into(), format!("pair_coeff * * {} Ni Al", potential("NiAlH_jea.eam.alloy").display())],
    }
}

fn scene() -> Scene {
    Scene::load(Path::new(SCENE)).unwrap()
}

/// The scene's cube edge √2 a0.
fn cube_edge(s: &Scene) -> f64 {
    2f64.sqrt() * s.lattice.a0
}

/// The table of the ordered cell and LAMMPS's elastic constants of the cubic cell agree
/// ([`common::assert_table_matches_lammps`]: 0.5 % of each constant for the table, measured
/// 0.02–0.07 %; 1e-4 for peribridge's direct differences). The energy per atom of peribridge's
/// typed cell is that of LAMMPS's L1₂ to 1e-12: the ordering is L1₂ (pure Ni or another pattern
/// would differ by ~0.1 eV).
#[test]
fn ni3al_cauchy_born_table_has_lammps_elastic_constants() {
    let s = scene();
    let lammps = common::lammps_cubic_constants(&lammps_l12(cube_edge(&s)), cube_edge(&s));
    assert_eq!(lammps.counts[1] * 4, lammps.counts.iter().sum::<usize>(), "a quarter of the atoms are Al");
    let r = report(&s.crystal()).unwrap();
    common::assert_table_matches_lammps("Ni3Al", &r, &lammps);
    let mut cell = LammpsCell::new(&s.crystal(), 5.65).unwrap();
    let e_cell = cell.site_energy(&peribridge::tensor::IDENTITY).unwrap();
    let e_atom = lammps.energy_per_atom;
    eprintln!("energy per atom: peribridge's cell {e_cell:.12} eV, LAMMPS's L1₂ {e_atom:.12} eV");
    assert!((e_cell - e_atom).abs() < 1e-12 * e_atom.abs(), "{e_cell} vs {e_atom}");
    // The lattice constant is LAMMPS's zero-pressure one: no residual stress.
    assert!(r.residual_stress.iter().all(|p| p.abs() < 1e-8), "{:?}", r.residual_stress);
}

/// Every site of L1₂ is a centre of inversion, so a homogeneous strain moves no atom off its
/// affine position: the relaxed-ion constants are the unrelaxed ones (checked, not assumed).
#[test]
fn l12_has_no_internal_relaxation() {
    let mut s = scene();
    s.material.relax_basis = Some(true);
    let relaxed = report(&s.crystal()).unwrap().direct;
    let unrelaxed = report(&scene().crystal()).unwrap().direct;
    for (a, b) in [(0, 0), (0, 1), (3, 3)] {
        eprintln!("C[{a}][{b}]: relaxed {:.9e}, unrelaxed {:.9e}", relaxed[a][b], unrelaxed[a][b]);
        assert!((relaxed[a][b] - unrelaxed[a][b]).abs() < 1e-6 * unrelaxed[0][0], "C[{a}][{b}]");
    }
}

/// LAMMPS's thermo `KinEng` at `step` from the run directory's `log.lammps`.
fn logged_ke(log: &Path, step: u64) -> f64 {
    let text = std::fs::read_to_string(log).unwrap();
    text.lines()
        .map(|l| l.split_whitespace().collect::<Vec<_>>())
        .find(|w| w.len() == 4 && w[0] == step.to_string() && w[1].parse::<f64>().is_ok())
        .map(|w| w[2].parse().unwrap())
        .unwrap_or_else(|| panic!("no thermo line of step {step}"))
}

/// The two-element baseline, from LAMMPS's own outputs: the dump's element column holds Ni and Al
/// 3 : 1, type 1 Ni and type 2 Al, Al exactly on the cube corners (positions a whole number of
/// cube edges from site 0, to the pulse's 0.01 Å: the surfaces are not relaxed first here); LAMMPS's kinetic energy is Σ ½ m v² of the
/// dumped velocities with the scene's masses (Al's made twice its own here, so that the
/// eam/alloy file's masses, which pair_coeff sets, would be off by 30 %: bound 1e-6, the log's
/// 8 digits); and E(0) is LAMMPS's alone, on the dumped atoms and their perfect sites.
#[test]
fn the_ni3al_baseline_runs_with_its_elements_and_masses() {
    let (m_ni, m_al) = (58.6934, 2.0 * 26.9815);
    let text = std::fs::read_to_string(SCENE)
        .unwrap()
        .replace("masses = [58.6934, 26.9815]", &format!("masses = [{m_ni:?}, {m_al:?}]"))
        .replace("relax = true ", "relax = false")
        .replace("duration = 0.5", "duration = 0.2")
        .replace("energy_interval = 0.05", "energy_interval = 0.05\ndump_every = 50");
    let (tmp, out) = common::baseline(&text);
    let s = Scene::parse(&text).unwrap();
    let edge = cube_edge(&s);
    let (columns, rows) = dump_frame(&out.join("dump.lammpstrj"), 0);
    assert_eq!(columns.join(" "), "id type element x y z vx vy vz");
    assert_eq!(rows.len(), 1728);
    let col = |name: &str| columns.iter().position(|c| c == name).unwrap();
    let (ty, el, x) = (col("type"), col("element"), col("x"));
    let origin = rows.iter().find(|r| r[0] == "1").unwrap()[x..x + 3].iter().map(|v| v.parse::<f64>().unwrap()).collect::<Vec<_>>();
    let mut count = [0, 0];
    for r in &rows {
        let al = match (r[ty].as_str(), r[el].as_str()) {
            ("1", "Ni") => false,
            ("2", "Al") => true,
            other => panic!("atom {}: type and element {other:?}", r[0]),
        };
        count[al as usize] += 1;
        // The perfect lattice (lattice.relax off here) plus the pulse's ≤ 0.01 Å: whole half
        // cube edges from site 0, all even at a corner.
        let half: Vec<i64> = (0..3).map(|d| ((r[x + d].parse::<f64>().unwrap() - origin[d]) / (0.5 * edge)).round() as i64).collect();
        assert_eq!(half.iter().all(|h| h % 2 == 0), al, "atom {} at {half:?} half edges", r[0]);
    }
    assert_eq!(count, [1296, 432]);
    // Σ ½ m v² of the dump at a later frame against LAMMPS's thermo KinEng there.
    let mvv2e = 1.036_426_9e-4;
    for step in [100, 200] {
        let (columns, rows) = dump_frame(&out.join("dump.lammpstrj"), step);
        let v = columns.iter().position(|c| c == "vx").unwrap();
        let ke: f64 = rows
            .iter()
            .map(|r| {
                let m = if r[el] == "Al" { m_al } else { m_ni };
                0.5 * m * mvv2e * (v..v + 3).map(|k| r[k].parse::<f64>().unwrap().powi(2)).sum::<f64>()
            })
            .sum();
        let logged = logged_ke(&out.join("log.lammps"), step);
        eprintln!("step {step}: Σ ½ m v² {ke:.9e} eV, LAMMPS KinEng {logged:.9e} eV");
        assert!(ke > 0.0 && ((ke - logged) / logged).abs() < 1e-6, "step {step}: {ke} vs {logged}");
    }
    // E(0) = E(x₀) − E(X) from LAMMPS alone: x₀ the dumped step-0 atoms with their types, X
    // those positions rounded to the half-cube-edge grid from site 0 at the origin (the perfect
    // sites: the pulse is ≤ 0.01 Å). Bound 1e-5 of E(0) (2e-8 eV): the dump's 11 digits move
    // each coordinate by up to 2e-10 Å against the unrelaxed surfaces' ~0.5 eV/Å, √(3 × 1728)
    // × 0.5 × 2e-10 ≈ 7e-9 eV (measured 2.7e-9 eV).
    let data = |perfect: bool| {
        let mut d = format!(
            "atoms\n\n{} atoms\n2 atom types\n-100 100 xlo xhi\n-100 100 ylo yhi\n-100 100 zlo zhi\n\nAtoms # atomic\n\n",
            rows.len()
        );
        for r in &rows {
            let p: Vec<f64> = (0..3)
                .map(|k| {
                    let v: f64 = r[x + k].parse().unwrap();
                    if perfect {
                        (v / (0.5 * edge)).round() * 0.5 * edge
                    } else {
                        v
                    }
                })
                .collect();
            d += &format!("{} {} {:?} {:?} {:?}\n", r[0], r[ty], p[0], p[1], p[2]);
        }
        d
    };
    let energy = |text: String| {
        let file = tmp.path().join("atoms.data");
        std::fs::write(&file, text).unwrap();
        let script = format!(
            "units metal\natom_style atomic\nboundary s s s\nread_data {}\npair_style eam/alloy\npair_coeff * * {} Ni Al\nrun 0\nprint \"KEY pe $(pe:%.17e)\"\n",
            file.display(),
            potential("NiAlH_jea.eam.alloy").display()
        );
        lmp(&script)[0].1[0]
    };
    let e0 = energy(data(false)) - energy(data(true));
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let reported = summary["metrics"]["initial_energy_ev"].as_f64().unwrap();
    eprintln!("E(0): baseline {reported:.12e} eV, LAMMPS alone {e0:.12e} eV");
    assert!((reported - e0).abs() < 1e-5 * e0.abs(), "E(0) {reported} vs {e0}");
    assert_eq!(summary["scene"]["material"]["elements"], serde_json::json!(["Ni", "Al"]));
}

/// What cannot honour several species refuses them as bad input (exit 2), naming the field:
/// `check` the issue's `pair_coeff * * AlCu.eam.alloy Al Cu` without a type map, `run` and
/// `export` the two-element scene (which `check` accepts, reporting that `run` refuses it).
#[test]
fn commands_refuse_what_they_cannot_do_with_several_elements() {
    let run = |args: &[&str]| {
        let o = Command::new(BIN).args(args).output().unwrap();
        (o.status.code(), String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr))
    };
    let (code, text) = run(&["check", "tests/bad_scenes/pair_coeff_elements_without_type_map.toml"]);
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("`material.pair_coeff`") && text.contains("material.elements and material.masses"), "{text}");
    let (code, text) = run(&["check", SCENE]);
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("`peribridge run` refuses it") && text.contains("`material.masses`"), "{text}");
    let tmp = tempfile::tempdir().unwrap();
    for cmd in ["run", "export"] {
        let target = tmp.path().join(cmd);
        let (code, text) = run(&[cmd, SCENE, "--out", target.to_str().unwrap()]);
        assert_eq!(code, Some(2), "{cmd}: {text}");
        assert!(text.contains(&format!("`material.masses`: 2 atom types are not accepted by `peribridge {cmd}`")), "{cmd}: {text}");
        assert!(!target.exists(), "{cmd} wrote {}", target.display());
    }
}

/// A coupled run of one species with a type map (`elements = ["Al"]`, `masses`) writes the
/// element column in its own dump of A ∪ T, for every atom (the 2-D seam's atoms of their own
/// mass types included), and moves the atoms exactly as the same scene with `mass` does.
#[test]
fn a_coupled_run_of_one_element_dumps_its_element_column() {
    use peribridge::output::dump::read;
    let plain = std::fs::read_to_string("configs/wave2d-small.toml")
        .unwrap()
        .replace("duration = 2.0", "duration = 0.08")
        .replace("profiles = [0, 125, 250]", "profiles = [0, 10]")
        .replace("\n[output]", "\n[output]\ndump_every = 80");
    let typed = plain.replace("mass = 26.98", "elements = [\"Al\"]\nmasses = [26.98]");
    assert_ne!(plain, typed);
    let tmp = tempfile::tempdir().unwrap();
    let mut dumps = Vec::new();
    for (name, text) in [("plain", &plain), ("typed", &typed)] {
        let scene = tmp.path().join(format!("{name}.toml"));
        std::fs::write(&scene, text).unwrap();
        let out = tmp.path().join(name);
        let o = Command::new(BIN).args(["run", "--quiet", "--out"]).arg(&out).arg(&scene).output().unwrap();
        assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
        dumps.push(read(&out.join("dump_atoms.80.lammpstrj")).unwrap());
    }
    let (plain, typed) = (&dumps[0], &dumps[1]);
    assert_eq!(plain.elements, None);
    let elements = typed.elements.as_ref().unwrap();
    assert_eq!(elements.len(), typed.rows.len());
    assert!(elements.iter().all(|e| e == "Al"));
    assert!(typed.rows.iter().any(|r| r[1] > 1.0), "no seam atom of its own mass type");
    assert_eq!((&typed.columns, &typed.rows), (&plain.columns, &plain.rows));
}
