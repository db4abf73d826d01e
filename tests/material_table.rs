//! The Cauchy–Born response from LAMMPS itself (`material::lammps_cell`) against the analytic
//! Cauchy–Born material of the PD engine, and the fitted table against LAMMPS.

use peribridge::lattice::Lattice;
use peribridge::material::lammps_cell::LammpsCell;
use peribridge::peridynamics::CauchyBorn;
use peribridge::scene::Scene;

fn scene(kind: &str) -> Scene {
    let text = std::fs::read_to_string("configs/wave1d.toml").unwrap().replace("kind = \"chain\"", &format!("kind = \"{kind}\""));
    // wave1d's graded junction is the 1-D coupled chain's: left out of the other lattices.
    let grading = text.lines().find(|l| l.starts_with("grading")).unwrap_or_default().to_string();
    let text = match kind {
        "chain" => text,
        // A 2-D or 3-D scene needs per-axis regions; only the lattice and material matter here.
        "triangular" => text
            .replace(&grading, "")
            .replace("atomistic = [475]", "atomistic = [30, 30]")
            .replace("cell = [5]", "cell = [3, 3]")
            .replace("macro_points = [115]", "macro_points = [40, 40]")
            .replace("layout = \"one_sided\"", "layout = \"centered\"")
            .replace("transition_cells = 40", "transition_cells = 2")
            .replace("filter_cells = 36", "filter_cells = 1"),
        _ => text
            .replace(&grading, "")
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
    for kind in ["chain", "triangular", "sc", "bcc", "fcc"] {
        let s = scene(kind);
        let lat = Lattice::new(s.lattice.kind, s.lattice.a0);
        let cb = CauchyBorn::new(s.material.analytic.unwrap().build(), &lat);
        let mut cell = LammpsCell::new(&s.crystal(), 4.317).unwrap_or_else(|e| panic!("{kind}: {e}"));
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

/// A scene of `lattice` with the given material lines (for the LAMMPS cell only).
fn material_scene(kind: &str, a0: f64, pair_style: &str, pair_coeff: &str, analytic: Option<&str>) -> Scene {
    // The placeholder regions come from an fcc scene: diamond takes no analytic material.
    let mut s = scene(if kind == "diamond" { "fcc" } else { kind });
    let text = format!(
        "version = 1\nname = \"m\"\n[lattice]\nkind = \"{kind}\"\na0 = {a0}\n[material]\nmass = 26.98\npair_style = \"{pair_style}\"\npair_coeff = [\"{pair_coeff}\"]\n{}",
        analytic.map_or(String::new(), |a| format!("analytic = {a}\n"))
    );
    let part: toml::Value = toml::from_str(&text).unwrap();
    s.lattice = part["lattice"].clone().try_into().unwrap();
    s.material = part["material"].clone().try_into().unwrap();
    s
}

/// Fits the material and compares its elastic constants with LAMMPS's direct finite-strain
/// ones: within 0.5 % of the largest constant (the bound).
fn check_family(name: &str, s: &Scene, cutoff: f64) -> Vec<Vec<f64>> {
    use peribridge::material::table::{direct_elastic_constants, FittedMaterial};
    let dim = Lattice::new(s.lattice.kind, s.lattice.a0).dim();
    let mut cell = LammpsCell::new(&s.crystal(), cutoff).unwrap_or_else(|e| panic!("{name}: {e}"));
    let fit = FittedMaterial::build(&mut cell, dim, 0.01).unwrap();
    let direct = direct_elastic_constants(&mut cell, dim, 1e-4).unwrap();
    let table = fit.elastic_constants();
    let scale = direct.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    eprintln!(
        "{name}: fit from {} LAMMPS cells in {:.2} s, held-out stress error {:.1e}",
        fit.samples, fit.build_seconds, fit.stress_error
    );
    for (a, (rt, rd)) in table.iter().zip(&direct).enumerate() {
        eprintln!("  C[{a}]: table {:?}", rt.iter().map(|v| format!("{v:.5e}")).collect::<Vec<_>>());
        eprintln!("        LAMMPS {:?}", rd.iter().map(|v| format!("{v:.5e}")).collect::<Vec<_>>());
        for (t, d) in rt.iter().zip(rd) {
            assert!((t - d).abs() <= 0.005 * scale, "{name}: C {t} vs LAMMPS {d} (scale {scale})");
        }
    }
    // The quartic's truncation error over ±1 %: largest for the stiff Morse (≈ 1.4e-3).
    assert!(fit.stress_error < 3e-3, "{name}: held-out stress error {}", fit.stress_error);
    direct
}

#[test]
fn elastic_constants_from_the_table_match_lammps_for_four_potential_families() {
    // Morse and Lennard-Jones (fcc) also against the analytic Cauchy–Born tangent. Their
    // cutoffs sit between neighbour shells (a truncated pair potential jumps at the cutoff, and
    // a shell crossing it within the fitted strains would make W discontinuous): Morse 1.2 a0
    // (first shell only), LJ 5.4 Å (shells at 5.02 and 5.80 Å).
    let morse = material_scene(
        "fcc",
        2.878,
        "morse 3.4536",
        "* * 0.0965 2.71 2.878",
        Some("{ kind = \"morse\", d = 0.0965, a = 2.71, r0 = 2.878, cutoff = 3.4536 }"),
    );
    let lj = material_scene(
        "fcc",
        2.9,
        "lj/cut 5.4",
        "* * 0.0103 2.6",
        Some("{ kind = \"lennard_jones\", epsilon = 0.0103, sigma = 2.6, cutoff = 5.4 }"),
    );
    for (name, s, cutoff) in [("Morse", &morse, 3.4536), ("Lennard-Jones", &lj, 5.4)] {
        let direct = check_family(name, s, cutoff);
        let lat = Lattice::new(s.lattice.kind, s.lattice.a0);
        let cb = CauchyBorn::new(s.material.analytic.unwrap().build(), &lat);
        let c1111 = cb.tangent(&[[0.0; 3]; 3])[0][0][0][0];
        // The tangent is ∂P/∂F; at F = I with residual stress S₀ it is C + S₀ ⊗ I terms, so
        // compare C_1111 + S₀_11 (the LJ lattice here is not at its equilibrium spacing).
        let s0 = cb.stress(&[[0.0; 3]; 3])[0][0];
        assert!(
            (direct[0][0] + s0 - c1111).abs() < 0.005 * c1111.abs(),
            "{name}: C11 {} + S0 {s0} vs analytic tangent {c1111}",
            direct[0][0]
        );
    }
    // EAM aluminium (the wheel's AlCu.eam.alloy, Al only) at its fcc spacing 4.05/√2.
    let eam = material_scene("fcc", 4.05 / 2f64.sqrt(), "eam/alloy", "* * AlCu.eam.alloy Al", None);
    let c = check_family("EAM Al", &eam, 6.5);
    // Published for this kind of potential: C11 ≈ 110, C12 ≈ 60, C44 ≈ 30 GPa (1 eV/Å³ = 160.2 GPa).
    let gpa = |x: f64| x * 160.2177;
    eprintln!("EAM Al: C11 {:.1} GPa, C12 {:.1} GPa, C44 {:.1} GPa", gpa(c[0][0]), gpa(c[0][1]), gpa(c[3][3]));
    assert!((80.0..140.0).contains(&gpa(c[0][0])) && (40.0..90.0).contains(&gpa(c[0][1])) && (15.0..50.0).contains(&gpa(c[3][3])));
    // A three-body potential: Stillinger-Weber silicon on the triangular lattice (a Bravais
    // lattice: the diamond lattice's two-atom basis would need internal relaxation).
    let sw = material_scene("triangular", 2.35, "sw", "* * Si.sw Si", None);
    check_family("Stillinger-Weber Si (triangular)", &sw, 4.0);
}

#[test]
fn diamond_silicon_with_its_basis_relaxed_has_the_published_elastic_constants() {
    // Stillinger-Weber silicon on its own lattice, diamond, at the potential's equilibrium
    // (nearest neighbours at 2^{1/6} σ = 2.351670 Å): the motif's second atom relaxes inside
    // every deformed cell. Against E. R. Cowley's analytic values for this potential, quoted
    // by LAMMPS's examples/ELASTIC: C11 = 151.4, C12 = 76.4, C44 = 56.4 GPa, within 0.5 %
    // (the bound; the values have four digits). Without the relaxation C44 is the
    // unrelaxed C44⁰, far above: the internal strain is what the option is for.
    let gpa = |x: f64| x * 160.217_66;
    let mut sw = material_scene("diamond", 2.351670, "sw", "* * Si.sw Si", None);
    assert!(sw.relax_basis());
    let c = check_family("Stillinger-Weber Si (diamond, relaxed)", &sw, 4.0);
    let (c11, c12, c44) = (gpa(c[0][0]), gpa(c[0][1]), gpa(c[3][3]));
    eprintln!("SW diamond, relaxed: C11 {c11:.2}, C12 {c12:.2}, C44 {c44:.2} GPa (Cowley: 151.4, 76.4, 56.4)");
    for (got, published) in [(c11, 151.4), (c12, 76.4), (c44, 56.4)] {
        assert!((got - published).abs() <= 0.005 * published, "{got} GPa vs {published}");
    }
    sw.material.relax_basis = Some(false);
    let c0 = check_family("Stillinger-Weber Si (diamond, unrelaxed)", &sw, 4.0);
    let c44_0 = gpa(c0[3][3]);
    eprintln!("SW diamond, unrelaxed: C11 {:.2}, C12 {:.2}, C44⁰ {c44_0:.2} GPa", gpa(c0[0][0]), gpa(c0[0][1]));
    assert!((gpa(c0[0][0]) - c11).abs() <= 0.005 * c11, "C11 has no internal strain in a cubic crystal");
    assert!(c44_0 > 1.5 * c44, "C44⁰ {c44_0} vs C44 {c44}");
    // Tersoff silicon (the wheel's Si.tersoff, PRB 37, 6991), relaxed, table against LAMMPS.
    let tersoff = material_scene("diamond", 5.432 * 3f64.sqrt() / 4.0, "tersoff", "* * Si.tersoff Si", None);
    let c = check_family("Tersoff Si (diamond, relaxed)", &tersoff, 3.2);
    eprintln!("Tersoff diamond, relaxed: C11 {:.2}, C12 {:.2}, C44 {:.2} GPa", gpa(c[0][0]), gpa(c[0][1]), gpa(c[3][3]));
}

#[test]
fn lammps_stress_is_the_derivative_of_lammps_energy_for_every_family() {
    // P(F) from LAMMPS's virial against central differences of W(F) from LAMMPS's energy, for
    // each potential family and, for diamond, with the motif relaxed (where P = ∂W/∂F holds
    // only because the relaxed forces vanish). Step 1e-5 of F: truncation W''' h²/6 and the
    // energy's round-off (1e-12 of the cell's cohesive energy over ΔW ≈ P h V) are both below
    // 1e-5 of P's scale; the bound is 1e-4 of it.
    let cases = [
        ("Morse fcc", material_scene("fcc", 2.878, "morse 3.4536", "* * 0.0965 2.71 2.878", None), 3.4536),
        ("EAM Al fcc", material_scene("fcc", 4.05 / 2f64.sqrt(), "eam/alloy", "* * AlCu.eam.alloy Al", None), 6.5),
        ("SW Si triangular", material_scene("triangular", 2.35, "sw", "* * Si.sw Si", None), 4.0),
        ("SW Si diamond, relaxed", material_scene("diamond", 2.351670, "sw", "* * Si.sw Si", None), 4.0),
        ("Tersoff Si diamond, relaxed", material_scene("diamond", 5.432 * 3f64.sqrt() / 4.0, "tersoff", "* * Si.tersoff Si", None), 3.2),
    ];
    for (name, s, cutoff) in cases {
        let dim = Lattice::new(s.lattice.kind, s.lattice.a0).dim();
        let mut cell = LammpsCell::new(&s.crystal(), cutoff).unwrap_or_else(|e| panic!("{name}: {e}"));
        let mut f = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let shear = [[0.004, 0.003, -0.002], [-0.001, -0.003, 0.002], [0.002, 0.001, 0.005]];
        for i in 0..dim {
            for j in 0..dim {
                f[i][j] += shear[i][j];
            }
        }
        let (_, p) = cell.evaluate(&f).unwrap();
        let scale = p.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        let mut worst = 0.0f64;
        for i in 0..dim {
            for j in 0..dim {
                let h = 1e-5;
                let (mut fp, mut fm) = (f, f);
                fp[i][j] += h;
                fm[i][j] -= h;
                let fd = (cell.evaluate(&fp).unwrap().0 - cell.evaluate(&fm).unwrap().0) / (2.0 * h);
                worst = worst.max((fd - p[i][j]).abs() / scale);
            }
        }
        eprintln!("{name}: largest |P − ∂W/∂F| = {worst:.2e} of max |P| = {scale:.3e}");
        assert!(worst <= 1e-4, "{name}: {worst:e}");
    }
}
