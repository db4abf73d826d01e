//! The cubic crystals of LAMMPS's `lattice` command (issue 26, "Crystals"): peribridge's sc, bcc,
//! fcc and diamond sites and its B2 and L1₂ types against those LAMMPS's own `lattice` and
//! `create_atoms` make; the Cauchy–Born tables of bcc Fe (`Fe_mm.eam.fs`) and B2 CoAl
//! (`CoAl.eam.alloy`) against the elastic constants that the wheel's `lmp` computes on cubic
//! blocks LAMMPS builds itself; the baselines of both scenes read back from LAMMPS's dump; and
//! `run`'s refusal of a 3-D lattice.

mod common;

use std::path::Path;
use std::process::Command;

use common::{dump_frame, lammps_cubic_constants, lmp_in, potential, LammpsCrystal};
use peribridge::lattice::{Lattice, LatticeKind, Ordering};
use peribridge::material::lammps_cell::LammpsCell;
use peribridge::material::table::report;
use peribridge::scene::{LatticeSpec, Scene};

const BIN: &str = env!("CARGO_BIN_EXE_peribridge");
const FE: &str = "configs/material-fe-bcc.toml";
const COAL: &str = "configs/material-coal-b2.toml";

/// The `create_atoms` line that types LAMMPS's `lattice` basis atoms as `ordering` does: B2 on
/// bcc (basis 1 the corner, 2 the body centre), L1₂ on fcc (basis 1 the corner, 2–4 the face
/// centres).
fn create_atoms(ordering: Option<Ordering>) -> &'static str {
    match ordering {
        None => "create_atoms 1 box",
        Some(Ordering::B2) => "create_atoms 1 box basis 1 1 basis 2 2",
        Some(Ordering::L12) => "create_atoms 1 box basis 1 2 basis 2 1 basis 3 1 basis 4 1",
    }
}

/// Every site of LAMMPS's `lattice KIND C` + `create_atoms` in a 3 × 3 × 3 block of cubes is
/// a site of peribridge's lattice of `lattice.constant = C` (its positions Σ n_d a_d plus the
/// motif), of the type its ordering gives, to 1e-12 Å; and the block holds as many of
/// peribridge's sites as LAMMPS made atoms, so the two sets are one. This checks the primitive
/// vectors, the motif, the constant's convention (sc: the cube edge is a0; bcc: 2 a0/√3; fcc:
/// √2 a0; diamond: 4 a0/√3) and the orderings' placement of the types.
#[test]
fn sites_and_types_are_those_of_lammps_lattice_and_create_atoms() {
    let c = 2.9;
    for (kind, ordering) in [
        (LatticeKind::Sc, None),
        (LatticeKind::Bcc, None),
        (LatticeKind::Bcc, Some(Ordering::B2)),
        (LatticeKind::Fcc, Some(Ordering::L12)),
        (LatticeKind::Diamond, None),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let script = format!(
            "units metal\natom_style atomic\nboundary p p p\nlattice {kind} {c:?}\nregion b block 0 3 0 3 0 3\ncreate_box 2 b\n{}\nmass * 1.0\n\
             write_dump all custom sites.dump id type x y z modify sort id format float %.17g\n",
            create_atoms(ordering)
        );
        lmp_in(dir.path(), &script);
        let (columns, rows) = dump_frame(&dir.path().join("sites.dump"), 0);
        assert_eq!(columns.join(" "), "id type x y z");
        let spec: LatticeSpec = toml::from_str(&format!("kind = \"{kind}\"\nconstant = {c:?}")).unwrap();
        let lattice = Lattice::new(kind, spec.a0);
        // peribridge's sites in the block [0, 3c)³: lattice points plus the motif, typed.
        let edge = 3.0 * c;
        let reach = (2.0 * edge / spec.a0).ceil() as i64 + 2;
        let mut sites = Vec::new();
        for i in -reach..=reach {
            for j in -reach..=reach {
                for k in -reach..=reach {
                    let origin = lattice.position([i, j, k]);
                    for m in lattice.motif() {
                        let x: [f64; 3] = std::array::from_fn(|q| origin[q] + (0..3).map(|d| m[d] * lattice.basis[d][q]).sum::<f64>());
                        if x.iter().all(|&v| v > -1e-9 && v < edge - 1e-9) {
                            sites.push((x, ordering.map_or(1, |o| o.site_type([i, j, k]))));
                        }
                    }
                }
            }
        }
        let name = format!("{kind}{}", ordering.map_or(String::new(), |o| format!(" {o}")));
        assert_eq!(sites.len(), rows.len(), "{name}: peribridge has {} sites in the block, LAMMPS {}", sites.len(), rows.len());
        for r in &rows {
            let x: Vec<f64> = r[2..5].iter().map(|v| v.parse().unwrap()).collect();
            let t: i32 = r[1].parse().unwrap();
            let site = sites.iter().find(|(s, _)| (0..3).all(|q| (s[q] - x[q]).abs() < 1e-12));
            let (_, ty) = site.unwrap_or_else(|| panic!("{name}: LAMMPS's atom {} at {x:?} is no site of peribridge's lattice", r[0]));
            assert_eq!(*ty, t, "{name}: the site at {x:?}");
        }
        eprintln!("{name}: LAMMPS's {} atoms are peribridge's sites of lattice.constant = {c} (a0 = {:.6} Å)", rows.len(), spec.a0);
    }
}

/// The table of `scene` against LAMMPS's elastic constants of the cubic block that LAMMPS's
/// `lattice bcc` and `create_atoms` build with the same potential
/// ([`common::assert_table_matches_lammps`]); the energy per atom of peribridge's cell is that of
/// LAMMPS's block to 1e-11 (the same crystal: pure Co or Al, or another pattern, would differ by
/// ~0.1 eV; LAMMPS's lookup in a table of 10⁴ knots, r/dr ≈ 5000, keeps ~1e-12 of the energy,
/// and Fe's two cells differ by 1e-12); the scene's constant is the potential's zero-pressure one
/// (LAMMPS's pressure below 1e-6 bar, the table's residual stress below 1e-8 eV/Å³). LAMMPS's
/// potential lines are written here as a LAMMPS user writes them, `pair_coeff * * FILE ELEMENTS`.
fn check_bcc_scene(path: &str, pair_style: &str, file: &str, elements: &str) {
    let s = Scene::load(Path::new(path)).unwrap();
    let cube = s.lattice.kind.lammps_constant(s.lattice.a0);
    let crystal = LammpsCrystal {
        lattice: format!("lattice bcc {cube:?}"),
        create_atoms: create_atoms(s.lattice.ordering),
        types: s.type_count(),
        potential: vec![format!("pair_style {pair_style}"), format!("pair_coeff * * {} {elements}", potential(file).display())],
    };
    let lammps = lammps_cubic_constants(&crystal, cube);
    let fractions = s.lattice.ordering.map_or(vec![1.0], |o| o.fractions());
    let total: usize = lammps.counts.iter().sum();
    assert_eq!(total, 54, "{path}: 27 cubes of 2 atoms");
    for (n, f) in lammps.counts.iter().zip(&fractions) {
        assert_eq!(*n as f64, f * total as f64, "{path}: atoms by type {:?}", lammps.counts);
    }
    assert!(lammps.pressure.abs() < 1e-6, "{path}: LAMMPS's pressure {} bar at the scene's constant", lammps.pressure);
    let r = report(&s.crystal()).unwrap();
    common::assert_table_matches_lammps(path, &r, &lammps);
    let e_cell =
        LammpsCell::new(&s.crystal(), LammpsCell::reach(&s.crystal())).unwrap().site_energy(&peribridge::tensor::IDENTITY).unwrap();
    eprintln!("{path}: energy per atom, peribridge's cell {e_cell:.12} eV, LAMMPS's block {:.12} eV", lammps.energy_per_atom);
    assert!((e_cell - lammps.energy_per_atom).abs() < 1e-11 * e_cell.abs(), "{path}: {e_cell} vs {}", lammps.energy_per_atom);
    assert!(r.residual_stress.iter().all(|p| p.abs() < 1e-8), "{path}: {:?}", r.residual_stress);
}

/// bcc Fe, Mendelev et al.'s EAM (eam/fs), at the default table range ±1 %: the table within
/// 0.5 % of LAMMPS's C11, C12, C44 (measured −0.34, −0.17, −0.17 %: the quartic averages the
/// stiffness over the range, and this tabulated potential's C11 falls by 0.4 % from zero strain
/// to ±1e-3).
#[test]
fn bcc_iron_table_has_lammps_elastic_constants() {
    check_bcc_scene(FE, "eam/fs", "Fe_mm.eam.fs", "Fe");
}

/// B2 CoAl, Vailhé & Farkas's EAM (eam/alloy), with the scene's table range ±1e-4: the table
/// within 0.5 % of LAMMPS's C11, C12, C44. This potential's stiffness varies by tens of per
/// cent on the strain scale of 1e-3 (its tabulated functions' knots: LAMMPS's secant C11 over
/// successive strain steps of 5e-4 runs from 119 to 374 GPa between −1 % and +1 %), so a table
/// over the default ±1 % gives the mean stiffness over the range, 11 % below C11 at zero
/// strain: docs/material.md.
#[test]
fn b2_coal_table_has_lammps_elastic_constants() {
    let s = Scene::load(Path::new(COAL)).unwrap();
    assert_eq!((s.lattice.kind, s.lattice.ordering, s.material.table_range), (LatticeKind::Bcc, Some(Ordering::B2), Some(1e-4)));
    check_bcc_scene(COAL, "eam/alloy", "CoAl.eam.alloy", "Co Al");
}

/// The baselines of both scenes, from LAMMPS's own dump: 1728 atoms, every one on the bcc
/// grid of the scene's cube edge from atom 1 (cube coordinates in half edges all even, a
/// corner, or all odd, a body centre; to the pulse's 0.01 Å, the surfaces not relaxed here),
/// CoAl's types and elements Co on the corners and Al on the body centres, 864 each.
#[test]
fn the_bcc_and_b2_baselines_build_their_blocks() {
    for (path, elements) in [(FE, None), (COAL, Some(["Co", "Al"]))] {
        let text = std::fs::read_to_string(path)
            .unwrap()
            .replace("relax = true ", "relax = false")
            .replace("duration = 0.5", "duration = 0.01")
            .replace("energy_interval = 0.05", "energy_interval = 0.01\ndump_every = 10");
        let (_tmp, out) = common::baseline(&text);
        let s = Scene::parse(&text).unwrap();
        let half = 0.5 * s.lattice.kind.lammps_constant(s.lattice.a0);
        let (columns, rows) = dump_frame(&out.join("dump.lammpstrj"), 0);
        assert_eq!(rows.len(), 1728, "{path}");
        let col = |name: &str| columns.iter().position(|c| c == name).unwrap_or_else(|| panic!("{path}: no {name} column"));
        let (ty, x) = (col("type"), col("x"));
        let origin: Vec<f64> = rows.iter().find(|r| r[0] == "1").unwrap()[x..x + 3].iter().map(|v| v.parse().unwrap()).collect();
        let mut count = [0, 0];
        for r in &rows {
            let h: Vec<i64> = (0..3).map(|d| ((r[x + d].parse::<f64>().unwrap() - origin[d]) / half).round() as i64).collect();
            let corner = h.iter().all(|v| v.rem_euclid(2) == 0);
            assert!(corner || h.iter().all(|v| v.rem_euclid(2) == 1), "{path}: atom {} at {h:?} half edges is off the bcc grid", r[0]);
            let t: usize = r[ty].parse().unwrap();
            match elements {
                None => assert_eq!(t, 1, "{path}: atom {}", r[0]),
                Some(e) => {
                    assert_eq!(t, if corner { 1 } else { 2 }, "{path}: atom {} at {h:?} half edges", r[0]);
                    assert_eq!(r[col("element")], e[t - 1], "{path}: atom {}", r[0]);
                }
            }
            count[corner as usize] += 1;
        }
        assert_eq!(count, [864, 864], "{path}: body centres and corners");
    }
}

/// `run` refuses the 3-D lattice as bad input (exit 2), naming the field and what it takes,
/// before writing anything; `check` reports the refusal and accepts the baseline.
#[test]
fn run_refuses_a_bcc_scene_and_check_says_so() {
    let tmp = tempfile::tempdir().unwrap();
    let target = tmp.path().join("run");
    let o = Command::new(BIN).args(["run", FE, "--quiet", "--out"]).arg(&target).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("`lattice.kind`: bcc: coupled runs are built for the chain and the triangular lattice"), "{err}");
    assert!(!target.exists());
    let o = Command::new(BIN).args(["check", FE]).output().unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{text}{}", String::from_utf8_lossy(&o.stderr));
    assert!(text.contains("`peribridge run` refuses it") && text.contains("pure-MD baseline: accepted"), "{text}");
}
