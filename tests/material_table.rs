//! The Cauchy–Born response from LAMMPS itself (`material::lammps_cell`) against the analytic
//! Cauchy–Born material of the PD engine, and the fitted table against LAMMPS.

use std::path::Path;

use peribridge::lattice::Lattice;
use peribridge::material::lammps_cell::LammpsCell;
use peribridge::peridynamics::CauchyBorn;
use peribridge::scene::Scene;

fn scene(kind: &str) -> Scene {
    let text = std::fs::read_to_string("configs/wave1d.toml").unwrap().replace("kind = \"chain\"", &format!("kind = \"{kind}\""));
    let text = match kind {
        "chain" => text,
        // A 2-D or 3-D scene needs per-axis regions; only the lattice and material matter here.
        "triangular" => text
            .replace("atomistic = [475]", "atomistic = [30, 30]")
            .replace("cell = [5]", "cell = [3, 3]")
            .replace("macro_points = [115]", "macro_points = [40, 40]")
            .replace("layout = \"one_sided\"", "layout = \"centered\"")
            .replace("transition_cells = 40", "transition_cells = 2")
            .replace("filter_cells = 36", "filter_cells = 1"),
        _ => text
            .replace("atomistic = [475]", "atomistic = [4, 4, 4]")
            .replace("cell = [5]", "cell = [2, 2, 2]")
            .replace("macro_points = [115]", "macro_points = [8, 8, 8]")
            .replace("layout = \"one_sided\"", "layout = \"centered\"")
            .replace("transition_cells = 40", "transition_cells = 1")
            .replace("filter_cells = 36", "filter_cells = 0"),
    };
    Scene::parse(&text).unwrap_or_else(|e| panic!("{kind}: {e}"))
}

#[test]
fn lammps_cell_gives_the_analytic_cauchy_born_energy_and_stress() {
    for kind in ["chain", "triangular", "fcc"] {
        let s = scene(kind);
        let lat = Lattice::new(s.lattice.kind, s.lattice.a0);
        let cb = CauchyBorn::new(s.material.analytic.unwrap().build(), &lat);
        let mut cell = LammpsCell::new(&s, 4.317).unwrap_or_else(|e| panic!("{kind}: {e}"));
        let dim = lat.dim();
        let mut h = [[0.0; 3]; 3];
        h[0][0] = 0.012;
        if dim > 1 {
            (h[0][1], h[1][0], h[1][1]) = (-0.007, 0.004, -0.009);
        }
        if dim > 2 {
            (h[2][2], h[0][2], h[2][1]) = (0.005, 0.003, -0.002);
        }
        let f = std::array::from_fn(|i| std::array::from_fn(|j| h[i][j] + if i == j { 1.0 } else { 0.0 }));
        let (w, p) = cell.evaluate(&f).unwrap();
        let (wa, pa) = (cb.energy(&h), cb.stress(&h));
        let pscale = pa.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        eprintln!("{kind}: W {w:.10e} vs {wa:.10e}; P[0][0] {:.10e} vs {:.10e}", p[0][0], pa[0][0]);
        assert!((w - wa).abs() < 1e-7 * wa.abs(), "{kind}: W {w} vs {wa}");
        for i in 0..dim {
            for j in 0..dim {
                assert!((p[i][j] - pa[i][j]).abs() < 1e-6 * pscale, "{kind}: P[{i}][{j}] {} vs {}", p[i][j], pa[i][j]);
            }
        }
    }
}
