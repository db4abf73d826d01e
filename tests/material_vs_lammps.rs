//! The analytic Cauchy–Born site energy against LAMMPS on deformed periodic cells.

use peribridge::material::check::{check_against_lammps, CheckError};
use peribridge::scene::Scene;

fn scene(path: &str) -> Scene {
    Scene::load(std::path::Path::new(path)).unwrap()
}

#[test]
fn morse_chain_and_triangular_agree_with_lammps() {
    for p in ["configs/wave1d.toml", "configs/wave2d-small.toml"] {
        let rows = check_against_lammps(&scene(p).crystal()).unwrap().unwrap();
        assert!(rows.len() >= 4);
        // The reference energy per site is −D (chain, 2 bonds/2) and −3D (triangular, 6 bonds/2).
        let per_site = if p.contains("1d") { -0.0965 } else { -3.0 * 0.0965 };
        assert!((rows[0].lammps - per_site).abs() < 1e-13, "{p}: {}", rows[0].lammps);
    }
}

#[test]
fn fcc_lennard_jones_agrees_with_lammps() {
    let mut s = scene("configs/wave1d.toml");
    s.lattice.kind = peribridge::lattice::LatticeKind::Fcc;
    s.lattice.a0 = 3.82;
    s.material.pair_style = "lj/cut 8.0".into();
    s.material.pair_coeff = vec!["* * 0.0104 3.40".into()];
    s.material.analytic = Some(peribridge::material::AnalyticPotential::LennardJones { epsilon: 0.0104, sigma: 3.40, cutoff: 8.0 });
    let rows = check_against_lammps(&s.crystal()).unwrap().unwrap();
    assert!(rows.len() >= 5);
}

#[test]
fn a_different_cutoff_is_caught() {
    let mut s = scene("configs/wave1d.toml");
    // LAMMPS reaches the second neighbour (2 a0 = 5.756 Å), the analytic form does not.
    s.material.pair_style = "morse 6.0".into();
    let err = check_against_lammps(&s.crystal()).unwrap_err();
    assert!(matches!(err, CheckError::Mismatch { .. }), "{err}");
    assert!(err.to_string().contains("material.analytic"));
}

#[test]
fn a_wrong_parameter_is_caught() {
    let mut s = scene("configs/wave1d.toml");
    s.material.pair_coeff = vec!["* * 0.0965 2.7101 2.878".into()];
    assert!(matches!(check_against_lammps(&s.crystal()), Err(CheckError::Mismatch { .. })));
}
