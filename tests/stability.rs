//! The stability map (docs/stability.md) against closed forms the code does not use: the Morse
//! chain's Verlet limit 2/√(4φ''(a0)/m), its zone-edge growth rate 2√(|φ''(a0(1 + ε))|/m)
//! beyond the inflection ε_c = ln 2/(a r0), and the stabilised PD chain's dispersion relation
//! ρω²h² = E_t sin²x + G E0 (1 − cos x)² (docs/peridynamics.md) at a held strain; and the
//! command's outputs and refusals.

use std::process::Command;

use peribridge::lattice::{Lattice, LatticeKind};
use peribridge::scene::Scene;
use peribridge::stability::md_cell::LammpsCell;
use peribridge::stability::pd_cell::{PdChainCell, PdSettings};
use peribridge::stability::probe::{growth_rate, largest_stable_step};
use peribridge::stability::theory::Axis;

const BIN: &str = env!("CARGO_BIN_EXE_peribridge");
/// wave1d's Morse (eV, Å⁻¹, Å), mass (g/mol), and metal units' force-to-acceleration factor.
const D: f64 = 0.0965;
const A: f64 = 2.71;
const R0: f64 = 2.878;
const MASS: f64 = 26.98;
const FTM2V: f64 = 1.0 / 1.0364269e-4;

/// φ''(r) of the Morse potential, written out here: 2Da² e^{−aΔ} (2e^{−aΔ} − 1), Δ = r − r0.
fn morse_d2(r: f64) -> f64 {
    let e = (-A * (r - R0)).exp();
    2.0 * D * A * A * e * (2.0 * e - 1.0)
}

fn wave1d() -> Scene {
    Scene::load(std::path::Path::new("configs/wave1d.toml")).unwrap()
}

fn eps_c() -> f64 {
    2f64.ln() / (A * R0)
}

/// LAMMPS's fix nve on the 48-atom periodic chain: the bisection's largest stable step within
/// 1e-3 of 2/ω_max, ω_max² = 4φ''(r0)/m (the zone edge of the nearest-neighbour chain). Verlet's
/// limit is exact for the linearised chain, and the seed (1e-9 Å) keeps it linear; the bisection
/// stops at a width of 1e-4 and the growth test resolves an excess of ~2e-5, so 1e-3 has a
/// tenfold margin and still fails a limit off by a single Verlet subtlety (a half step, √2).
#[test]
fn lammps_chain_step_limit_is_two_over_omega_max() {
    let scene = wave1d();
    let chain = Lattice::new(LatticeKind::Chain, R0);
    let mut cell = LammpsCell::new(&scene, &chain, [48, 1], Axis::X, 0.0).unwrap();
    let exact = 2.0 / (4.0 * morse_d2(R0) * FTM2V / MASS).sqrt();
    let limit = largest_stable_step(&mut cell, 0.8 * exact).unwrap();
    assert!((limit.stable / exact - 1.0).abs() < 1e-3, "{} ps against {exact} ps", limit.stable);
    assert!(limit.unstable > exact && limit.stable <= exact * (1.0 + 1e-4), "{limit:?}");
}

/// The held chain in LAMMPS: no growth at 0.99 ε_c, and beyond ε_c the zone-edge rate
/// 2√(|φ''|/m) within 1 %. The fit is of one Fourier mode over eight e-folds, exact up to the
/// cosh(γt) start (a relative 1e-4 after three e-folds) and Verlet's O((γΔt)²) = 1e-4; the map
/// measures 1e-5. 1 % still fails a rate off by the RMS's lag (1.6 %, docs/stability.md) or a
/// φ'' taken at the reference spacing.
#[test]
fn lammps_chain_growth_rates_match_the_zone_edge_and_bracket_the_inflection() {
    let scene = wave1d();
    let chain = Lattice::new(LatticeKind::Chain, R0);
    let below = 0.99 * eps_c();
    let mut cell = LammpsCell::new(&scene, &chain, [48, 1], Axis::X, below).unwrap();
    let g = growth_rate(&mut cell, 0.001, 50, 20.0, 0.0).unwrap();
    assert!(!g.unstable && g.rate.abs() < 0.05, "at {below}: {g:?}");
    for factor in [1.01, 1.2] {
        let eps = factor * eps_c();
        let mut cell = LammpsCell::new(&scene, &chain, [48, 1], Axis::X, eps).unwrap();
        let g = growth_rate(&mut cell, 0.001, 50, 20.0, 40.0).unwrap();
        let exact = 2.0 * (-morse_d2(R0 * (1.0 + eps)) * FTM2V / MASS).sqrt();
        assert!(g.unstable && (g.rate / exact - 1.0).abs() < 0.01, "at {eps}: {} against {exact}", g.rate);
        // The fastest mode is the zone edge, k = π/(a0 (1 + ε)).
        assert!((g.k[0] * R0 * (1.0 + eps) / std::f64::consts::PI - 1.0).abs() < 1e-9, "{:?}", g.k);
        let diagnosis = g.diagnosis.unwrap();
        assert!(diagnosis.contains("atom") && diagnosis.contains("accepted: finite"), "{diagnosis}");
    }
}

/// The stabilised PD chain (h = 5 a0, δ = h, 64 points) held beyond ε_c: the growth rate of
/// the dispersion relation's most unstable mode, max_j √(−ω²(x_j)), x_j = 2πj/64, within 1 %
/// (slow modes: 0.07 ps⁻¹ for G = 1 at 1.05 ε_c, followed over 2000 ps), and G = 4/3 slower
/// than G = 1.
#[test]
fn pd_chain_growth_rates_match_its_dispersion_relation() {
    let chain = Lattice::new(LatticeKind::Chain, R0);
    let (h, points) = (5.0 * R0, 64);
    let (rho_h2, e0) = (5.0 * MASS * h, R0 * morse_d2(R0));
    let eps = 1.05 * eps_c();
    let e_t = R0 * morse_d2(R0 * (1.0 + eps));
    let mut rates = Vec::new();
    for g in [1.0, 4.0 / 3.0] {
        let exact = (1..=points / 2)
            .map(|j| std::f64::consts::TAU * j as f64 / points as f64)
            .map(|x| -(e_t * x.sin().powi(2) + g * e0 * (1.0 - x.cos()).powi(2)) * FTM2V / rho_h2)
            .fold(0.0f64, f64::max)
            .sqrt();
        let pot = wave1d().material.analytic.unwrap().build();
        let settings = PdSettings { horizon: 1.0, influence: peribridge::peridynamics::Influence::Constant, stabilization: g };
        let mut cell = PdChainCell::new(pot, &chain, MASS, 5, points, settings, eps).unwrap();
        let growth = growth_rate(&mut cell, 0.1, 1, 2000.0, 0.0).unwrap();
        assert!(growth.unstable && (growth.rate / exact - 1.0).abs() < 0.01, "G = {g}: {} against {exact}", growth.rate);
        rates.push(growth.rate);
    }
    assert!(rates[1] < rates[0], "{rates:?}");
}

/// The shipped command writes the CSV (its header, theory beside every measured step) and the
/// PNG; a scene it cannot map is refused with exit 2, naming the field, and writes nothing.
/// (About a minute: the coupled run's and MMMD cells' bisections are most of it.)
#[test]
fn the_command_writes_the_map_and_refuses_what_it_cannot_map() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("map");
    let o = Command::new(BIN).args(["stability", "configs/wave1d.toml", "--quiet", "--out"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("stability.csv")).unwrap();
    let png = std::fs::read(out.join("stability.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG"));
    let mut lines = csv.lines();
    assert_eq!(lines.next().unwrap(), peribridge::stability::report::HEADER);
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert!(rows.iter().all(|r| r.len() == 8), "a field with a comma");
    let steps: Vec<&Vec<&str>> = rows.iter().filter(|r| r[1] == "largest stable step" && !r[4].is_empty()).collect();
    assert_eq!(steps.len(), 9);
    for r in &steps {
        let ratio: f64 = r[6].parse().unwrap();
        if r[0].starts_with("MMMD cells multi-rate") && r[0].contains("impulse") {
            // The amplification matrix's edge, √(2/5) of MD's: measured on a grid of 5e-4 of
            // the MD limit, in the finite zone whose own edge lies 1.4e-4 above the infinite
            // chain's (docs/stability.md).
            assert!((ratio - 1.0).abs() < 2e-3, "{r:?}");
        } else if r[0].starts_with("MMMD cells multi-rate") {
            // Gear: the period doubling's onset. Its growth is slow near the onset (ln ρ per
            // macro step 0.014 at 1.008 of it), so 200 macro steps from the zone-edge seed see it
            // only 3 % above (docs/stability.md): never below, and within 5 %.
            assert!((0.999..1.05).contains(&ratio), "{r:?}");
        } else if r[0].starts_with("coupled run") {
            // The coupled run's steps are multiples of the MD step (1 % of wave1d's 0.095 ps),
            // and its edge lies above the isolated M body's 2/ω_max, which the refusal uses:
            // by 1.2 % on a uniform grid, by 7.2 % on wave1d's graded one (docs/stability.md),
            // where the body's top mode sits at the graded end that the join holds: within
            // 10 %, and not below the grid's step.
            assert!((0.99..1.10).contains(&ratio), "{r:?}");
        } else {
            assert!((ratio - 1.0).abs() < 1e-3, "{r:?}");
        }
    }
    // One-rate MMMD cells move atom by atom: exactly MD's limit (the `else` above, 1e-3).
    assert!(steps.iter().any(|r| r[0].starts_with("MMMD cells one rate")));
    // Every point that grew ends with the guard's diagnosis.
    let grown: Vec<&Vec<&str>> = rows.iter().filter(|r| r[1] == "growth rate" && !r[7].starts_with("stable")).collect();
    assert!(grown.len() >= 20 && grown.iter().all(|r| r[7].contains("accepted: finite")), "{grown:?}");

    let text = std::fs::read_to_string("configs/wave1d.toml").unwrap();
    let cases = [
        (text.replace("analytic = {", "# analytic = {"), "scene: `material.analytic`: missing"),
        (text.replace("influence = \"constant\"", "influence = \"gaussian\""), "scene: `peridynamics.influence`"),
    ];
    for (k, (scene, message)) in cases.iter().enumerate() {
        let path = tmp.path().join(format!("bad{k}.toml"));
        std::fs::write(&path, scene).unwrap();
        let bad_out = tmp.path().join(format!("out{k}"));
        let o = Command::new(BIN).args(["stability", "--quiet", "--out"]).arg(&bad_out).arg(&path).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(message), "{err}");
        assert!(!bad_out.exists());
    }
    // An --out beneath a regular file is refused before the map's minute of work, naming --out
    // (the outside tester's session-9 finding: it failed after 22 s, naming nothing).
    let file = tmp.path().join("a-file");
    std::fs::write(&file, "").unwrap();
    let started = std::time::Instant::now();
    let o = Command::new(BIN).args(["stability", "configs/wave1d.toml", "--quiet", "--out"]).arg(file.join("sub")).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--out") && err.contains("not a writable directory"), "{err}");
    assert!(started.elapsed().as_secs_f64() < 10.0, "refused after {:?}", started.elapsed());
}

/// The multi-rate cells in the coupled run (the map's trials: wave1d, T seeded with the
/// zone-edge packet, absorber off, 200 macro steps of 2Δt; 1000 for Gear) against the linear theory's growth
/// per period ln ρ, of the infinite chain and of the finite zone as a free block (40 atoms, T's
/// 40 cells, 10 atoms; src/stability/multirate.rs): T's energy grows as ρ^{2N} once the unstable
/// mode dominates, fitted over the last 40 macro steps before it passes 1e-5 eV (still linear: the
/// packet's 1e-6 Å gives 4e-11 eV). Prints the figures docs/stability.md quotes; about two
/// minutes (the finite zone's matrices): `cargo test --release --test stability -- --ignored
/// coupled_run_at --nocapture`.
#[test]
#[ignore]
fn multirate_cells_in_the_coupled_run_at_the_theorys_rate() {
    use peribridge::output::{read_csv, RunOptions};
    use peribridge::scene::TransitionIntegrator;
    use peribridge::stability::coupled::{cell_trial, CELL_SCHEMES};
    use peribridge::stability::multirate::{chain_springs, Scheme};
    let s = wave1d();
    let pot = s.material.analytic.unwrap().build();
    let springs = chain_springs(pot.as_ref(), R0, MASS);
    let md = 2.0 / (4.0 * morse_d2(R0) * FTM2V / MASS).sqrt();
    for (scheme, fractions) in [(CELL_SCHEMES[1], vec![0.6330, 0.6340]), (CELL_SCHEMES[2], vec![0.3900, 0.3950, 0.3985, 0.3990])] {
        let sc = Scheme { atoms: 5, steps: [2, 2, 1], integrator: scheme.2 };
        assert_eq!(sc.integrator == TransitionIntegrator::Gear, scheme.0.ends_with("Gear"));
        for f in fractions {
            let tmp = tempfile::tempdir().unwrap();
            let opts = RunOptions { out: Some(tmp.path().join("run")), force: true, progress: false, setup_only: false };
            let mut trial = cell_trial(&s, scheme, f * md, 2.0 * R0, 0.0).unwrap();
            // Gear: 1000 macro steps, long enough for its slower mode to dominate the packet.
            if sc.integrator == TransitionIntegrator::Gear {
                trial.time.duration = 1000.0 * trial.time.macro_step;
            }
            let outcome = peribridge::run::run(&trial, &opts).unwrap();
            let (_, rows) = read_csv(&outcome.dir.join("energy.csv")).unwrap();
            let e: Vec<f64> = rows.iter().map(|r| r[2]).collect();
            let end = e.iter().position(|&x| x > 1e-5).unwrap_or(e.len() - 1);
            let measured = (e[end] / e[end - 40]).ln() / 80.0;
            let infinite = sc.radius(&springs, f * md).0.ln();
            let finite = sc.finite(&springs, 40, 40, 10).radius(f * md).ln();
            eprintln!(
                "{} at {f} of 2/omega_max: T's energy {:.2e} -> {:.2e} eV; ln rho per period: coupled run {measured:.4} (macro steps {}-{end}), theory {infinite:.4} (infinite chain), {finite:.4} (finite zone)",
                scheme.0,
                e[1],
                e[end],
                end - 40
            );
        }
    }
}
