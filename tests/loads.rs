//! Loads from far away (`[load]`, configs/wave2d-load.toml): a uniform displacement gradient H
//! ramped on M's outer ring of points reaches A's atoms through M and T only, as it reaches them
//! in pure MD of the same domain with the atoms of those cells on the same path.

use std::path::Path;
use std::process::Command;

use peribridge::output::summary::Summary;

const BIN: &str = env!("CARGO_BIN_EXE_peribridge");

/// wave2d-load with the gradient `h` (rows by component).
fn scene(h: [[f64; 2]; 2]) -> String {
    let text = std::fs::read_to_string("configs/wave2d-load.toml").unwrap();
    let line = text.lines().find(|l| l.starts_with("gradient =")).unwrap();
    text.replace(line, &format!("gradient = [[{:?}, {:?}], [{:?}, {:?}]]", h[0][0], h[0][1], h[1][0], h[1][1]))
}

fn run(dir: &Path, mode: &str, text: &str) -> Summary {
    let path = dir.join(format!("{mode}.toml"));
    std::fs::write(&path, text).unwrap();
    let out = dir.join(mode);
    let status = Command::new(BIN).args([mode, path.to_str().unwrap(), "--out", out.to_str().unwrap()]).output().unwrap();
    assert!(status.status.success(), "{mode}: {}", String::from_utf8_lossy(&status.stderr));
    Summary::read(&out).unwrap()
}

/// Top-down, dynamically: each of a stretch along x, along y and a shear, ramped over 10 ps
/// (about six crossings of the 207 Å domain; s(t) with zero velocity and acceleration at both
/// ends) and held 4 ps. At the end, A's fitted gradient H_A (least squares over its 900 atoms)
/// against the applied H, in the coupled run and in pure MD of the same domain:
/// - both within 2 % of |H| (measured: coupled 0.91, 0.51 and 0.11 % of |H|; pure MD 1.30,
///   0.32 and 0.82 %): the ramp's quasi-static residue, ~(L/cτ)³ for this s(t), which T's
///   absorber partly takes and pure MD, with nothing to absorb it, keeps;
/// - coupled and pure MD within 1.5 % of |H| of each other (measured 0.39, 0.22 and 0.93 %):
///   the interface adds no reflected wave beyond the difference in what each keeps;
/// - the load's work counted in the energy balance to 1e-4 of it (the trapezoidal work over
///   macro steps of 8 fs).
#[test]
fn a_load_on_m_reaches_the_atoms_as_in_pure_md() {
    let dir = tempfile::tempdir().unwrap();
    for (name, h) in [("xx", [[0.01, 0.0], [0.0, 0.0]]), ("yy", [[0.0, 0.0], [0.0, 0.01]]), ("xy", [[0.0, 0.01], [0.0, 0.0]])] {
        let case = dir.path().join(name);
        std::fs::create_dir(&case).unwrap();
        let text = scene(h);
        let (coupled, md) = (run(&case, "run", &text), run(&case, "baseline", &text));
        let (hc, hm) = (coupled.metrics.atomistic_gradient.unwrap(), md.metrics.atomistic_gradient.unwrap());
        let off = |g: &Vec<Vec<f64>>| (0..4).map(|k| (g[k / 2][k % 2] - h[k / 2][k % 2]).abs() / 0.01).fold(0.0, f64::max);
        let (coupled_off, md_off) = (off(&hc), off(&hm));
        eprintln!("{name}: H_A {hc:?}, pure MD {hm:?}: |H_A − H| = {coupled_off:.2e} |H|, pure MD {md_off:.2e} |H|");
        let apart = (0..4).map(|k| (hc[k / 2][k % 2] - hm[k / 2][k % 2]).abs() / 0.01).fold(0.0, f64::max);
        assert!(coupled_off <= 2e-2 && md_off <= 2e-2, "{name}: coupled {hc:?} and pure MD {hm:?} against {h:?}");
        assert!(apart <= 1.5e-2, "{name}: coupled {hc:?} against pure MD {hm:?}");
        let (work, balance) = (coupled.metrics.load_work_ev.unwrap(), coupled.metrics.energy_balance.unwrap());
        assert!(work > 0.0 && balance < 1e-4, "{name}: work {work} eV, balance {balance:e}");
    }
}

/// The chain takes no load in a coupled run (`check` says so naming `load`; `run` exits 2 and
/// writes nothing), and its baseline does: the end atoms move, and A ends stretched by H to
/// 5 % (what is left of the ramp's waves in a chain with nothing to absorb them).
#[test]
fn a_coupled_chain_refuses_a_load_its_baseline_takes() {
    let dir = tempfile::tempdir().unwrap();
    // Ramped over 150 ps, five crossings of the 3.6 nm chain, and held 50 ps.
    let text = std::fs::read_to_string("configs/wave1d.toml").unwrap() + "\n[load]\ngradient = [[0.005]]\nramp = 150.0\n";
    let path = dir.path().join("chain.toml");
    std::fs::write(&path, text.replace("duration = 50.0 ", "duration = 200.0 ")).unwrap();
    let check = Command::new(BIN).args(["check", path.to_str().unwrap()]).output().unwrap();
    let said = String::from_utf8_lossy(&check.stdout);
    assert!(said.contains("coupled run: `peribridge run` refuses it (scene: `load`: a coupled chain takes no load"), "{said}");
    assert!(said.contains("pure-MD baseline: accepted"), "{said}");
    // The chain's two end cells of 5 atoms; 0.5 % of the farthest end's 1.797 nm from the centre.
    assert!(said.contains("load: 2 outer cells held (10 sites in the baseline), the farthest site moved 8.98"), "{said}");
    let refused = dir.path().join("refused");
    let out = Command::new(BIN).args(["run", path.to_str().unwrap(), "--out", refused.to_str().unwrap()]).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(!refused.exists(), "a refused run wrote {}", refused.display());
    let base = dir.path().join("base");
    let run = Command::new(BIN).args(["baseline", path.to_str().unwrap(), "--out", base.to_str().unwrap()]).output().unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let h = Summary::read(&base).unwrap().metrics.atomistic_gradient.unwrap();
    assert!((h[0][0] / 0.005 - 1.0).abs() < 0.05, "A's stretch {} against 0.005", h[0][0]);
}

/// wave2d-load as a static solve: H = 1e-3 ramped over 5 ps, then `load.damping` = 2 ps⁻¹ (about
/// critical for the domain's slowest mode, ω ≈ πc/L ≈ 0.9 rad/ps) over 25 ps more, M stepped
/// at `macro_step` (ps).
/// The Cauchy stress σ = P(F) Fᵀ / det F of wave2d's triangular Morse lattice at F = I + H
/// (eV/Å²), from the Cauchy–Born lattice sum.
fn cauchy_born_stress(h: [[f64; 2]; 2]) -> [[f64; 2]; 2] {
    let s = peribridge::scene::Scene::parse(&std::fs::read_to_string("configs/wave2d-load.toml").unwrap()).unwrap();
    let lattice = peribridge::lattice::Lattice::new(s.lattice.kind, s.lattice.a0);
    let cb = peribridge::peridynamics::CauchyBorn::new(s.material.analytic.unwrap().build(), &lattice);
    let hm: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| if i < 2 && j < 2 { h[i][j] } else { 0.0 }));
    let p = cb.stress(&hm);
    let f = |i: usize, j: usize| hm[i][j] + if i == j { 1.0 } else { 0.0 };
    let det = f(0, 0) * f(1, 1) - f(0, 1) * f(1, 0);
    std::array::from_fn(|i| std::array::from_fn(|j| (0..2).map(|k| p[i][k] * f(j, k)).sum::<f64>() / det))
}

fn static_scene(h: [[f64; 2]; 2], macro_step: f64) -> String {
    let steps = (30.0 / macro_step).round() as u64;
    scene(h)
        .replace("ramp = 10.0 ", "damping = 2.0\nramp = 5.0 ")
        .replace("duration = 14.0", "duration = 30.0")
        .replace("macro_step = 0.008", &format!("macro_step = {macro_step:?}"))
        .replace("profiles = [0, 1250, 1750]", &format!("profiles = [0, {steps}]"))
}

/// The static solution under a load: damped to rest, A's atoms carry exactly the applied
/// gradient, and their virial stress (LAMMPS's `stress/atom` over A, at their positions) is the
/// Cauchy–Born stress σ = P Fᵀ/J of the lattice sum (`peridynamics::CauchyBorn`) to 1e-8 of it
/// (measured 1.7e-11, 3.6e-11 and 2.7e-11 for xx, yy, xy). Pure MD of the same domain, the
/// outer cells' atoms on the path, gives H to 6e-12 of |H|; the coupled run, with M stepped
/// with the atoms (Δt_m = Δt_a), to 1.5e-11, 4.0e-11 and 9.8e-11 of |H| for xx, yy and xy
/// (bound 1e-9: what 25 ps of damping leaves). With r-RESPA's
/// Δt_m = k Δt_a the state at rest is not the equilibrium: M's seam points take the slow
/// force as an impulse every k steps and the join's force every step, and move by
/// ~(k Δt_a)² f_slow / 4m within each macro step, which offsets where the damped run comes to
/// rest. Measured for the stretch: 3.19e-5 of H at k = 8, 7.60e-6 at k = 4 — the (k Δt_a)² law
/// (ratio 4.2, asserted in 3.5–4.5); a static solve wants k = 1.
#[test]
fn at_rest_under_a_load_the_atoms_carry_the_applied_gradient() {
    let dir = tempfile::tempdir().unwrap();
    let off = |g: &Vec<Vec<f64>>, h: [[f64; 2]; 2]| (0..4).map(|k| (g[k / 2][k % 2] - h[k / 2][k % 2]).abs() / 1e-3).fold(0.0, f64::max);
    for (name, h) in [("xx", [[1e-3, 0.0], [0.0, 0.0]]), ("yy", [[0.0, 0.0], [0.0, 1e-3]]), ("xy", [[0.0, 1e-3], [0.0, 0.0]])] {
        let case = dir.path().join(name);
        std::fs::create_dir(&case).unwrap();
        let m = run(&case, "run", &static_scene(h, 0.001)).metrics;
        let g = m.atomistic_gradient.unwrap();
        eprintln!("{name}: at rest, |H_A − H| = {:.2e} |H|", off(&g, h));
        assert!(off(&g, h) <= 1e-9, "{name}: {g:?} against {h:?}");
        let (sigma, want) = (m.atomistic_stress.unwrap(), cauchy_born_stress(h));
        let scale = want.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()));
        let worst = (0..4).map(|k| (sigma[k / 2][k % 2] - want[k / 2][k % 2]).abs()).fold(0.0, f64::max) / scale;
        eprintln!("{name}: A's virial stress {sigma:?} against Cauchy–Born {want:?}: {worst:.2e} of it");
        assert!(worst <= 1e-8, "{name}: {sigma:?} against {want:?}");
        if name == "xx" {
            let md = run(&case, "baseline", &static_scene(h, 0.001)).metrics.atomistic_gradient.unwrap();
            assert!(off(&md, h) <= 1e-9, "pure MD at rest: {md:?}");
        }
    }
    let h = [[1e-3, 0.0], [0.0, 0.0]];
    let offset = |k: f64| {
        let case = dir.path().join(format!("k{k}"));
        std::fs::create_dir(&case).unwrap();
        off(&run(&case, "run", &static_scene(h, k * 0.001)).metrics.atomistic_gradient.unwrap(), h)
    };
    let (k4, k8) = (offset(4.0), offset(8.0));
    eprintln!("r-RESPA's offset at rest: {k4:.3e} of H at k = 4, {k8:.3e} at k = 8");
    assert!((3.5..4.5).contains(&(k8 / k4)) && k8 < 1e-4, "k = 4: {k4:e}, k = 8: {k8:e}");
}

/// The blow-up guard under a load bounds each site by its own reach: an atom at A's centre,
/// where the load moves nothing, is flagged at 0.5 a0 + 0.05 Å although the farthest site may
/// move 1 Å more (wave2d-load's H = 1 % over its 207 Å), and a boundary site moved along the
/// load's path by its full reach is not.
#[test]
fn under_a_load_the_guard_bounds_each_site_by_its_own_reach() {
    use peribridge::scene::Region;
    let s = peribridge::scene::Scene::parse(&std::fs::read_to_string("configs/wave2d-load.toml").unwrap()).unwrap();
    let g = s.geometry();
    let base = 0.5 * s.lattice.a0;
    assert!(g.displacement_bound() > base + 0.9, "the farthest site's reach: {}", g.displacement_bound() - base);
    let sites: Vec<usize> = (0..g.sites.len()).collect();
    let at_rest: Vec<f64> = g.sites.iter().flat_map(|s| s.x).collect();
    let v = vec![0.0; at_rest.len()];
    let c = g.domain_centre();
    let centre = (0..g.sites.len())
        .filter(|&i| g.sites[i].region == Region::Atomistic)
        .min_by(|&i, &j| {
            let d = |k: usize| (0..2).map(|q| (g.sites[k].x[q] - c[q]).powi(2)).sum::<f64>();
            d(i).total_cmp(&d(j))
        })
        .unwrap();
    let mut x = at_rest.clone();
    x[3 * centre] += base + 0.05;
    let flagged = peribridge::diagnostics::runaway_atom(&g, &sites, &x, &v).expect("flagged");
    assert!(flagged.starts_with(&format!("atom {} ", centre + 1)), "{flagged}");
    let edge = (0..g.sites.len()).max_by(|&i, &j| g.sites[i].x[0].total_cmp(&g.sites[j].x[0])).unwrap();
    let mut x = at_rest;
    x[3 * edge] += 0.01 * (g.sites[edge].x[0] - c[0]);
    assert!(peribridge::diagnostics::runaway_atom(&g, &sites, &x, &v).is_none(), "a site on the load's path");
}
