//! M's dispersion in 3-D against the lattice's (issue 26, "M in 3-D"; docs/dispersion3d.md):
//! the lattice's force constants (from the pair potential and from LAMMPS's forces) against the
//! nearest-neighbour closed form and LAMMPS's own elastic constants; M's long-wave limit (the
//! PD body and the Kuhn mesh) against the lattice's; the PD body's [100] branch against its
//! closed form; and the command's outputs.

mod common;

use std::path::Path;
use std::process::Command;

use common::{lammps_cubic_constants, potential, LammpsCrystal, GPA_PER_BAR, NKTV2P};
use peribridge::dispersion::report::{relative_error, KH};
use peribridge::dispersion::{lattice, long_wave_moduli, measure, Direction, Measured, BRANCHES};
use peribridge::lattice::{Lattice, LatticeKind};
use peribridge::material::AnalyticPotential;
use peribridge::scene::Scene;
use peribridge::units::FTM2V;

const BIN: &str = env!("CARGO_BIN_EXE_peribridge");
const MORSE: &str = "configs/dispersion-morse-fcc.toml";
const CU: &str = "configs/dispersion-cu-fcc.toml";

fn measured(path: &str) -> Measured {
    measure(&Scene::load(Path::new(path)).unwrap(), &[2, 3]).unwrap()
}

/// Nearest-neighbour fcc at the Morse minimum (φ' = 0), k along [100]: the eight bonds
/// (a/2)(±1, ±1, 0), (a/2)(±1, 0, ±1) have k·R = ±ka/2 and the four in the yz plane 0, so
/// m ω_L² = Σ φ'' R̂_x² (1 − cos k·R) = 4 φ'' (1 − cos ka/2) and m ω_T² = 2 φ'' (1 − cos ka/2)
/// (four bonds with R̂_y² = ½). The Rust D(k) agrees to 1e-12 (the same sums in another
/// order); LAMMPS's force constants (central differences at ±1e-5 Å: truncation ~(ε/a)² = 1e-11,
/// round-off ~1e-16 eV/Å over a change of 1e-5 eV/Å) agree with the Rust D(k) to 1e-7 along
/// every direction, at kh = 0.5 and at the zone edge of h = 2a.
#[test]
fn morse_lattice_is_the_nearest_neighbour_closed_form_and_lammps_agrees() {
    let s = Scene::load(Path::new(MORSE)).unwrap();
    let spec = s.material.analytic.unwrap();
    let AnalyticPotential::Morse { d, a, .. } = spec else { panic!("{MORSE} is a Morse scene") };
    let (mass, a0) = (s.mass(), s.lattice.a0);
    let lat = Lattice::new(LatticeKind::Fcc, a0);
    let pair = lattice::pair(&lat, spec.build().as_ref(), mass);
    let cube = std::f64::consts::SQRT_2 * a0;
    let k2 = 2.0 * d * a * a * FTM2V / mass; // φ''(r0)/m
    for ka in [0.05, 1.0, 2.5, std::f64::consts::TAU] {
        let w = pair.branches([ka / cube, 0.0, 0.0]);
        let closed = [4.0, 2.0, 2.0].map(|c: f64| (c * k2 * (1.0 - (ka / 2.0).cos())).sqrt());
        for b in 0..3 {
            assert!((w[b] / closed[b] - 1.0).abs() < 1e-12, "[100] {} at ka = {ka}: {} against {}", BRANCHES[b], w[b], closed[b]);
        }
    }
    let from_lammps = lattice::lammps(&s.crystal(), mass, lat.site_volume()).unwrap();
    let h = 2.0 * cube;
    for dir in Direction::ALL {
        for kh in [0.5, dir.zone_edge()] {
            let k = dir.unit().map(|c| c * kh / h);
            let (p, l) = (pair.branches(k), from_lammps.branches(k));
            for b in 0..3 {
                assert!((l[b] / p[b] - 1.0).abs() < 1e-7, "{} {} at kh = {kh}: LAMMPS {} against {}", dir.name(), BRANCHES[b], l[b], p[b]);
            }
        }
    }
}

/// Cu_u3.eam: the long-wave ρc² of the lattice from LAMMPS's force constants, along the three
/// directions and all branches, against the closed forms in LAMMPS's own C11, C12, C44 (the
/// wheel's `lmp` on a block LAMMPS builds, tests/common) and its residual pressure, within
/// 0.5 % (the bound). Both are second derivatives of the same energy at the same
/// point, the force constants' at k a = 1e-3, where the dispersion correction is 1e-7.
#[test]
fn eam_lattice_long_waves_are_lammps_elastic_constants() {
    let m = measured(CU);
    let s = Scene::load(Path::new(CU)).unwrap();
    let cube = s.lattice.kind.lammps_constant(s.lattice.a0);
    let crystal = LammpsCrystal {
        lattice: format!("lattice fcc {cube:?}"),
        create_atoms: "create_atoms 1 box",
        types: 1,
        potential: vec!["pair_style eam".into(), format!("pair_coeff 1 1 {}", potential("Cu_u3.eam").display())],
    };
    let lammps = lammps_cubic_constants(&crystal, cube);
    let per_gpa = 1.0 / (NKTV2P * GPA_PER_BAR);
    let c = lammps.derivative().map(|v| v * per_gpa);
    let sigma = -lammps.pressure / NKTV2P;
    for d in Direction::ALL {
        let want = d.long_wave(c, sigma);
        let got = long_wave_moduli(&m.lattice, d, 1e-3 / cube);
        for b in 0..3 {
            let rel = got[b] / want[b] - 1.0;
            eprintln!(
                "Cu {} {}: lattice ρc² {:.4} GPa, LAMMPS's C {:.4} GPa ({rel:+.2e})",
                d.name(),
                BRANCHES[b],
                got[b] / per_gpa,
                want[b] / per_gpa
            );
            assert!(rel.abs() < 5e-3, "Cu {} {}: {} against {}", d.name(), BRANCHES[b], got[b], want[b]);
        }
    }
}

/// M's long waves are the lattice's: the Cauchy–Born continuum is exact at k → 0, so the PD
/// body's and the mesh's ρc² on grids of 2 and 3 cubes equal the lattice's to 1e-3 in every
/// branch, for the analytic Morse (exact Cauchy–Born: measured ≤ 5e-6, the force differences'
/// round-off) and for Cu's fitted table (its elastic constants within 5e-5 of LAMMPS's,
/// `peribridge material`). Beyond the long waves M's error at kh = 0.5 and 1 is reported, and
/// bounded loosely, below 25 % and 60 % (a model broken by a factor would fail; measured at most 12.9 %
/// and 42 %, the mesh's [110] T1 of Cu).
#[test]
fn m_long_waves_are_the_lattice_and_its_errors_are_reported() {
    for path in [MORSE, CU] {
        let m = measured(path);
        let k = 1e-3 / m.cube;
        for d in Direction::ALL {
            let lattice = long_wave_moduli(&m.lattice, d, k);
            for g in &m.grids {
                for (name, fc) in [("PD", &g.pd), ("mesh", &g.mesh)] {
                    let ours = long_wave_moduli(fc, d, k);
                    let errors = KH.map(|kh| relative_error(fc, &m.lattice, d, kh, g.spacing));
                    for b in 0..3 {
                        let rel = ours[b] / lattice[b] - 1.0;
                        eprintln!(
                            "{path} {name} h = {}a {} {}: long wave {rel:+.1e}; ω error {:+.4} at kh = 0.5, {:+.4} at kh = 1",
                            g.cells,
                            d.name(),
                            BRANCHES[b],
                            errors[0][b],
                            errors[1][b]
                        );
                        assert!(
                            rel.abs() < 1e-3,
                            "{path} {name} {} {}: ρc² {} against the lattice's {}",
                            d.name(),
                            BRANCHES[b],
                            ours[b],
                            lattice[b]
                        );
                        assert!(errors[0][b].abs() < 0.25 && errors[1][b].abs() < 0.6, "{path} {name} {}: {errors:?}", d.name());
                    }
                }
            }
        }
    }
}

/// The PD body along [100] is its own closed form (docs/peridynamics.md, "3-D"): with δ = h and
/// G = 1 on the simple-cubic grid, ρω² = (C11/h²)[sin² kh + (G/3)(1 − cos kh)²] for the
/// longitudinal branch, measured from the body's forces to 1e-6 (the central differences'
/// round-off) at every kh up to the zone edge. C11 = √2 φ''/a0 for nearest-neighbour Morse.
#[test]
fn pd_body_along_100_is_its_closed_form() {
    let m = measured(MORSE);
    let s = Scene::load(Path::new(MORSE)).unwrap();
    let AnalyticPotential::Morse { d, a, .. } = s.material.analytic.unwrap() else { panic!("Morse") };
    let c11 = std::f64::consts::SQRT_2 * 2.0 * d * a * a / s.lattice.a0;
    let rho = s.mass() / Lattice::new(LatticeKind::Fcc, s.lattice.a0).site_volume();
    for g in &m.grids {
        let h = g.spacing;
        for i in 1..=12 {
            let kh = std::f64::consts::PI * i as f64 / 12.0;
            let w = g.pd.branches([kh / h, 0.0, 0.0])[0];
            let closed = (c11 * FTM2V / rho * (kh.sin().powi(2) + (1.0 - kh.cos()).powi(2) / 3.0)).sqrt() / h;
            assert!((w / closed - 1.0).abs() < 1e-6, "h = {}a, kh = {kh}: {w} against {closed}", g.cells);
        }
    }
}

/// `peribridge dispersion` writes the CSV (a row per model, grid, direction, branch and
/// sample) and the PNG, and prints both tables; a lattice it does not take is refused with
/// exit 2, naming the field.
#[test]
fn the_command_writes_its_csv_and_png() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("morse");
    let run = Command::new(BIN).args(["dispersion", MORSE, "--cells", "2", "--out"]).arg(&out).output().unwrap();
    let text = String::from_utf8_lossy(&run.stdout);
    assert!(run.status.success(), "{text}{}", String::from_utf8_lossy(&run.stderr));
    assert!(text.contains("long waves") && text.contains("kh = 0.5 | 1.0"), "{text}");
    let csv = std::fs::read_to_string(out.join("dispersion.csv")).unwrap();
    let rows = csv.lines().count() - 1;
    assert_eq!(rows, 3 * 3 * 3 * peribridge::dispersion::report::SAMPLES, "3 models × 3 directions × 3 branches × samples");
    assert!(std::fs::metadata(out.join("dispersion.png")).unwrap().len() > 10_000);
    let chain = Command::new(BIN).args(["dispersion", "configs/wave1d.toml", "--out"]).arg(dir.path().join("chain")).output().unwrap();
    assert_eq!(chain.status.code(), Some(2), "{}", String::from_utf8_lossy(&chain.stderr));
    assert!(String::from_utf8_lossy(&chain.stderr).contains("lattice.kind = \"chain\""));
}
