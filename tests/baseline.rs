//! The pure-MD baseline against analytic results.

use std::path::Path;
use std::process::Command;

use peribridge::baseline::{run, Options};
use peribridge::scene::Scene;

fn scene(path: &str) -> Scene {
    Scene::load(Path::new(path)).unwrap()
}

/// D, a, a0, m of wave1d (the paper's Morse aluminium chain).
const D: f64 = 0.0965;
const A: f64 = 2.71;
const A0: f64 = 2.878;
const M: f64 = 26.98;
/// eV/Å/(g/mol) in Å/ps² (docs/design.md section 2).
const EV_A_AMU: f64 = 9648.533;

#[test]
fn wave1d_baseline_speed_energy_and_residual() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("b");
    let s = scene("configs/wave1d.toml");
    let outcome = run(&s, &Options { out: Some(out.clone()), force: false, progress: false, setup_only: false }).unwrap();
    let m = &outcome.summary().unwrap().metrics;

    // Long-wave speed of the nearest-neighbour chain: a0 √(φ''(a0)/m), φ''(r0) = 2 D a².
    let c = A0 * (2.0 * D * A * A * EV_A_AMU / M).sqrt();
    let measured = m.wave_speed.unwrap();
    assert!((measured - c).abs() / c < 0.005, "wave speed {measured} vs analytic {c} (tolerance 0.5 %)");

    // Velocity Verlet at Δt = 1 fs: the pulse's energy fluctuates by ~(ωΔt)²/8 ≈ 2e-6 at its
    // highest band (ω ≈ 4 rad/ps); 1e-5 is the bound.
    assert!(m.energy_drift < 1e-5, "drift {}", m.energy_drift);

    // At 30 ps the pulse's own tail is still in A (2.3e-4 docs/design.md section 4); no reflection exists.
    let res = m.residual_energy_at(30.0).unwrap();
    assert!(res < 1e-3 && res > 1e-5, "residual {res}");

    // E(0) from LAMMPS's per-atom energies equals the chain's bond energy sum in Rust:
    // Σ_bonds D(1 − e^{−a(r−a0)})² with r the initial bond lengths (u from Eq. 32).
    let u = |x: f64| {
        if x <= 800.0 {
            0.01 * (-x * x / 80000.0).exp() * (1.0 + 0.08 * (2.0 * std::f64::consts::PI * x / 100.0).cos())
        } else {
            0.0
        }
    };
    let e0: f64 = (0..1249)
        .map(|i| {
            let (x0, x1) = (i as f64 * A0, (i + 1) as f64 * A0);
            let r = x1 + u(x1) - x0 - u(x0);
            D * (1.0 - (-A * (r - A0)).exp()).powi(2)
        })
        .sum();
    let lammps_e0 = m.initial_energy_ev.unwrap();
    assert!((lammps_e0 - e0).abs() / e0 < 1e-6, "E0 {lammps_e0} (LAMMPS) vs {e0} (bond sum)");
    // The file reads back as the summary the run returned.
    let read = peribridge::output::summary::Summary::read(&out).unwrap();
    assert_eq!((read.mode, &read.metrics), (peribridge::output::summary::Mode::Baseline, m));

    for f in ["summary.json", "energy.csv", "energy.png", "profiles.png", "profile_2250.csv", "profile_5000_cells.csv"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    // The coarse-grained profile has one row per PD cell of the whole chain (250 cells of 5).
    let (_, rows) = peribridge::output::read_csv(&out.join("profile_5000_cells.csv")).unwrap();
    assert_eq!(rows.len(), 250);
    // Refused a second time without --force.
    assert!(run(&s, &Options { out: Some(out.clone()), force: false, progress: false, setup_only: false }).is_err());
}

#[test]
fn wave2d_small_baseline_energy_error_falls_as_dt_squared() {
    let tmp = tempfile::tempdir().unwrap();
    let mut drifts = Vec::new();
    for (k, dt) in [0.001, 0.0005].into_iter().enumerate() {
        let mut s = scene("configs/wave2d-small.toml");
        s.time.md_step = dt;
        let out = tmp.path().join(format!("b{k}"));
        let outcome = run(&s, &Options { out: Some(out.clone()), force: false, progress: false, setup_only: false }).unwrap();
        drifts.push(outcome.summary().unwrap().metrics.energy_drift);
        let (header, rows) = peribridge::output::read_csv(&out.join("field_250.csv")).unwrap();
        assert_eq!(header, ["X_A", "Y_A", "ux_A", "uy_A"]);
        assert_eq!(rows.len(), 24 * 24);
    }
    // Velocity Verlet: the energy error is (ωΔt)²/8 at the pulse's top band (H = 8 Å puts the
    // modulation at k a0 ≈ 2.3, ω ≈ 41 rad/ps: 2e-4 at 1 fs), and falls as Δt².
    assert!(drifts[0] < 3e-4, "drift {drifts:?}");
    let ratio = drifts[0] / drifts[1];
    assert!((3.5..4.5).contains(&ratio), "drift ratio {ratio} for Δt halved (expected 4): {drifts:?}");
}

/// wave1d with `pair_style bogus` (and no analytic form, which the scene check would set
/// against it first), written into `dir`.
fn bogus_scene(dir: &Path) -> std::path::PathBuf {
    let text = std::fs::read_to_string("configs/wave1d.toml")
        .unwrap()
        .replace("pair_style = \"morse 4.317\"", "pair_style = \"bogus 4.317\"")
        .replace("analytic = { kind = \"morse\", d = 0.0965, a = 2.71, r0 = 2.878, cutoff = 4.317 }", "");
    let path = dir.join("bad.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_peribridge"))
}

#[test]
fn bad_pair_style_exits_2_with_lammps_message_and_no_run_dir() {
    let tmp = tempfile::tempdir().unwrap();
    let path = bogus_scene(tmp.path());
    let out_dir = tmp.path().join("run");
    let out = bin().args(["baseline", path.to_str().unwrap(), "--quiet", "--out", out_dir.to_str().unwrap()]).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("Unrecognized pair style 'bogus'"), "{stderr}");
    assert!(!out_dir.exists());
    assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 1, "nothing but the scene file is left");
}

#[test]
fn bad_pair_style_is_caught_in_a_child_lmp_too() {
    // The path a LAMMPS without exceptions takes, forced on the wheel's LAMMPS.
    let tmp = tempfile::tempdir().unwrap();
    let path = bogus_scene(tmp.path());
    let out = bin()
        .args(["baseline", path.to_str().unwrap(), "--quiet"])
        .env("PERIBRIDGE_VALIDATE_IN_CHILD", "1")
        .current_dir(tmp.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("child lmp") && stderr.contains("Unrecognized pair style 'bogus'"), "{stderr}");
    assert!(!tmp.path().join("runs").exists());
}

#[test]
fn a_bad_scene_exits_2_naming_the_field() {
    let out = bin().args(["baseline", "tests/bad_scenes/macro_step_not_multiple.toml", "--quiet"]).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr.contains("`time.macro_step`"), "{stderr}");
}
