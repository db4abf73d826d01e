//! `peribridge run` of a pure-PD scene and `peribridge compare`, against analytic results.

use std::path::Path;
use std::process::Command;

use peribridge::output::summary::{Metrics, Mode, Summary};
use peribridge::output::RunOptions;
use peribridge::scene::Scene;

const BIN: &str = env!("CARGO_BIN_EXE_peribridge");

#[test]
fn wave1d_on_pd_alone_keeps_the_wave_speed_and_energy() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("pd");
    let s = Scene::load(Path::new("configs/wave1d-pd.toml")).unwrap();
    let outcome =
        peribridge::run::run(&s, &RunOptions { out: Some(out.clone()), force: false, progress: false, setup_only: false }).unwrap();
    let m = &outcome.summary().unwrap().metrics;
    // a0 √(φ''(a0)/m) with φ'' = 2 D a² (eV/Å²) and 9648.533 Å/ps² per eV/Å/(g/mol).
    let c = 2.878 * (2.0 * 0.0965 * 2.71 * 2.71 * 9648.533 / 26.98f64).sqrt();
    let measured = m.wave_speed.unwrap();
    assert!((measured - c).abs() < 0.005 * c, "PD wave speed {measured} vs a0 √(φ''/m) = {c} (0.5 %)");
    // Velocity Verlet's energy fluctuation (ωΔt)²/8 at the pulse's top band (kh = 0.9,
    // ω = 4.07 rad/ps, Δt_m = 6 fs) is 7.5e-5; the drift must stay at that bound, not grow.
    let drift = m.energy_drift;
    assert!(drift < 1e-4, "energy drift {drift}");
    // G = 4/3: ω_max = (2c/h) √(1 + (G − 1)) at kh = π (sin² + G (1 − cos)² = 4G there), so the
    // stable step is h/(c √G) = 0.1924 ps for the periodic chain (free ends: a hair lower).
    let limit = m.stable_macro_step.unwrap();
    assert!((0.185..0.1925).contains(&limit), "stable step {limit}");
    assert_eq!(m.pd_points, Some(250));
    // The file reads back as the summary the run returned.
    let read = Summary::read(&out).unwrap();
    assert_eq!((read.mode, &read.metrics), (Mode::PurePd, m));
    assert_eq!(read.to_json().unwrap(), outcome.summary().unwrap().to_json().unwrap());
    for f in ["summary.json", "energy.csv", "energy.png", "profiles.png", "profile_2250.csv", "profile_5000_macro.csv"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
}

/// wave1d-pd with another macro step and duration, written to `dir`.
fn scene_with_step(dir: &Path, macro_step: &str, duration: &str) -> std::path::PathBuf {
    let text = std::fs::read_to_string("configs/wave1d-pd.toml").unwrap();
    let text = text
        .replace("macro_step = 0.006", &format!("macro_step = {macro_step}"))
        .replace("duration = 30.0", &format!("duration = {duration}"))
        .replace("profiles = [2250, 5000]", "profiles = []")
        .replace("energy_interval = 0.03", &format!("energy_interval = {macro_step}"))
        .replace("residual_times = [30.0]", "residual_times = []");
    let path = dir.join("scene.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn a_macro_step_above_the_stable_limit_is_refused_and_with_force_stopped_before_nan() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    // 0.289 ps = 1.5 × the limit 0.1924 ps.
    let scene = scene_with_step(tmp.path(), "0.289", "28.9");
    let refused = Command::new(BIN).args(["run", "--quiet", "--out"]).arg(&out).arg(&scene).output().unwrap();
    let err = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(2), "{err}");
    assert!(err.contains("`time.macro_step`: 0.289 ps is above the PD body's stable limit 2/ω_max = 0.19"), "{err}");
    assert!(!out.exists(), "a refused run must not write its directory");

    let forced = Command::new(BIN).args(["run", "--quiet", "--force", "--out"]).arg(&out).arg(&scene).output().unwrap();
    let err = String::from_utf8_lossy(&forced.stderr);
    assert_eq!(forced.status.code(), Some(1), "{err}");
    assert!(err.contains("peridynamics blew up at step") && !err.contains("NaN") && !err.contains("inf"), "{err}");
    assert!(!out.exists(), "a blown-up run must not leave a run directory");
}

#[test]
fn compare_gives_the_relative_l2_error_of_the_macro_points() {
    // Two hand-made run directories: u_run = 1.01 ū_MD on the macro points, and a baseline
    // with one more cell (in A) that the macro error must not see: e_M = 0.01 exactly. At a
    // second step the baseline's M is at rest (1e-12 Å against 5e-3 in A): e_M is undefined.
    let tmp = tempfile::tempdir().unwrap();
    let (run, base) = (tmp.path().join("run"), tmp.path().join("base"));
    let scene =
        Scene::parse(&std::fs::read_to_string("configs/wave1d-pd.toml").unwrap().replace("profiles = [2250, 5000]", "profiles = [7, 8]"))
            .unwrap();
    let lammps =
        peribridge::lammps::BuildInfo { version: 0, has_exceptions: true, has_mpi: false, packages: Vec::new(), source: "none".into() };
    for (dir, mode) in [(&run, Mode::PurePd), (&base, Mode::Baseline)] {
        std::fs::create_dir(dir).unwrap();
        Summary::new(mode, &scene, &scene.geometry(), lammps.clone(), Metrics::default()).rewrite(dir).unwrap();
    }
    let cells: Vec<(f64, f64)> = (0..20).map(|i| (i as f64 * 14.39, (i as f64 * 0.3).sin() * 1e-3)).collect();
    let mut text = String::from("x,u\n");
    for (x, u) in &cells[1..] {
        text += &format!("{x:.10e},{:.10e}\n", 1.01 * u);
    }
    std::fs::write(run.join("profile_7_macro.csv"), text).unwrap();
    let mut text = String::from("x,u\n");
    for (x, u) in &cells {
        text += &format!("{x:.10e},{u:.10e}\n");
    }
    std::fs::write(base.join("profile_7_cells.csv"), text).unwrap();
    // Cell 0 is A's; the macro points are cells 1…
    let rows = |f: &dyn Fn(usize, f64) -> f64, from: usize| {
        let body: String = (from..cells.len()).map(|i| format!("{:.10e},{:.10e}\n", cells[i].0, f(i, cells[i].1))).collect();
        String::from("x,u\n") + &body
    };
    std::fs::write(run.join("profile_8_macro.csv"), rows(&|_, u| u, 1)).unwrap();
    std::fs::write(base.join("profile_8_cells.csv"), rows(&|i, u| if i == 0 { 5e-3 } else { 1e-9 * u }, 0)).unwrap();
    let errors = peribridge::compare::compare(&run, &base).unwrap();
    assert_eq!(errors.len(), 2);
    assert!((errors[0].1.value().unwrap() - 0.01).abs() < 1e-9, "{errors:?}");
    assert!(matches!(errors[1].1, peribridge::compare::MacroError::AtRest { .. }), "{errors:?}");
    assert!(errors[1].1.to_string().starts_with("undefined: the baseline's M is at rest"), "{}", errors[1].1);
    let recorded = Summary::read(&run).unwrap().metrics;
    let e = recorded.macro_error.unwrap();
    assert!((e[&7].unwrap() - 0.01).abs() < 1e-9, "{e:?}");
    assert_eq!(e[&8], None, "{e:?}");
    assert_eq!(recorded.macro_error_baseline, Some(base.clone()));
    // A run is not a baseline.
    assert!(peribridge::compare::compare(&base, &run).unwrap_err().to_string().contains("not a baseline"));
}

#[test]
fn the_lammps_fitted_material_drives_pure_pd_as_the_analytic_one_does() {
    // wave1d-pd with its Cauchy–Born material fitted to LAMMPS instead of the analytic Morse:
    // the wave speed within 0.1 % and the final profile within 1e-3 of the pulse amplitude.
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string("configs/wave1d-pd.toml").unwrap();
    let table = text.replace(
        "analytic = { kind = \"morse\", d = 0.0965, a = 2.71, r0 = 2.878, cutoff = 4.317 }",
        "analytic = { kind = \"morse\", d = 0.0965, a = 2.71, r0 = 2.878, cutoff = 4.317 }\ncauchy_born = \"lammps\"",
    );
    let run = |t: &str, d: &str| {
        let s = Scene::parse(t).unwrap();
        peribridge::run::run(&s, &RunOptions { out: Some(tmp.path().join(d)), force: false, progress: false, setup_only: false }).unwrap()
    };
    let (a, b) = (run(&text, "analytic"), run(&table, "table"));
    let speed = |o: &peribridge::run::Outcome| o.summary().unwrap().metrics.wave_speed.unwrap();
    let (ca, cb) = (speed(&a), speed(&b));
    assert!((ca - cb).abs() < 1e-3 * ca, "wave speed {ca} (analytic) vs {cb} (table)");
    let profile = |d: &Path| peribridge::output::read_csv(&d.join("profile_5000.csv")).unwrap().1;
    let (pa, pb) = (profile(&a.dir), profile(&b.dir));
    let worst = pa.iter().zip(&pb).fold(0.0f64, |m, (x, y)| m.max((x[1] - y[1]).abs()));
    eprintln!("table vs analytic: wave speed {cb:.4} vs {ca:.4} Å/ps; largest profile difference {worst:.2e} Å");
    assert!(worst < 1e-5, "profiles differ by {worst} Å (pulse amplitude 0.01 Å)");
}
