//! `peribridge export`: the baseline as a plain LAMMPS input. Run with LAMMPS's own `lmp` (the
//! executable of the LAMMPS peribridge links), it gives the baseline's E(0) and ε_res to 1e-8
//! relative: the same LAMMPS on the same atoms, potential and time step, so the difference is
//! the initial condition's evaluation (LAMMPS's formula parser against Rust, 1 ulp of 0.01 Å)
//! and the order of the energy sums, both ~1e-12. The shipped `lammps_inputs/` must be what
//! the command writes today.

use std::path::Path;
use std::process::Command;

use peribridge::scene::Scene;

const BIN: &str = env!("CARGO_BIN_EXE_peribridge");
const LMP: &str = env!("PERIBRIDGE_LAMMPS_LMP");

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * a.abs().max(b.abs())
}

/// Exports `config`, runs it with `lmp`, runs `peribridge baseline`, and compares E(0) and
/// ε_res at `times` (ps); returns `lmp`'s log.
fn round_trip(config: &str, times: &[f64]) -> String {
    assert!(!LMP.is_empty(), "no lmp executable next to the LAMMPS library");
    let tmp = tempfile::tempdir().unwrap();
    let exported = tmp.path().join("input");
    let ok = Command::new(BIN).args(["export", config, "--out"]).arg(&exported).status().unwrap();
    assert!(ok.success());
    // The exported input names potential files as the scene does; LAMMPS finds the wheel's
    // through LAMMPS_POTENTIALS, as a user's LAMMPS would.
    let out = Command::new(LMP)
        .args(["-in", "in.lammps"])
        .current_dir(&exported)
        .env("LAMMPS_POTENTIALS", env!("PERIBRIDGE_LAMMPS_POTENTIALS"))
        .output()
        .unwrap();
    assert!(out.status.success(), "lmp failed: {}", String::from_utf8_lossy(&out.stdout));
    let rows = peribridge::export::read_log(&exported.join("log.lammps")).unwrap();

    let scene = Scene::load(Path::new(config)).unwrap();
    let base = tmp.path().join("baseline");
    let ok = Command::new(BIN).args(["baseline", config, "--quiet", "--out"]).arg(&base).status().unwrap();
    assert!(ok.success());
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(base.join("summary.json")).unwrap()).unwrap();
    let m = &summary["metrics"];
    let e0 = rows[0][2];
    assert!(close(e0, m["initial_energy_ev"].as_f64().unwrap(), 1e-8), "{config}: E(0) {e0} against {}", m["initial_energy_ev"]);
    let baseline_rows = peribridge::output::read_csv(&base.join("energy.csv")).unwrap().1;
    for &t in times {
        let step = (t / scene.time.md_step).round();
        let row = rows.iter().find(|r| r[0] == step).unwrap_or_else(|| panic!("{config}: lmp printed no step {step}"));
        let mine = row[3] / e0;
        let theirs = baseline_rows.iter().find(|r| (r[0] - t).abs() < 1e-9).map(|r| r[1] / baseline_rows[0][4]).unwrap();
        eprintln!("{config}: ε_res({t} ps) = {mine:.15e} (lmp) against {theirs:.15e} (peribridge baseline)");
        assert!(close(mine, theirs, 1e-8), "{config}: ε_res({t}) {mine} against {theirs}");
    }
    std::fs::read_to_string(exported.join("log.lammps")).unwrap()
}

/// A `[load]` (configs/wave2d-load.toml): the outer cells' atoms on the load's path by `fix
/// move variable` in the exported input as in the baseline, during the ramp and after.
#[test]
fn the_exported_loaded_input_gives_the_baselines_figures() {
    round_trip("configs/wave2d-load.toml", &[5.0, 14.0]);
}

#[test]
fn the_exported_wave1d_input_run_by_lmp_gives_the_baselines_figures() {
    round_trip("configs/wave1d.toml", &[30.0, 50.0]);
}

/// The scene's own LAMMPS commands (a 0 K Langevin bath on A) go into the exported input too.
#[test]
fn the_exported_input_with_the_scenes_own_commands_gives_the_baselines_figures() {
    round_trip("configs/wave1d-thermostat.toml", &[12.0, 30.0]);
}

#[test]
fn the_exported_2d_input_run_by_lmp_gives_the_baselines_figures() {
    round_trip("configs/wave2d-small.toml", &[1.0, 2.0]);
}

/// A 3-D lattice: bcc Fe with its EAM (configs/material-fe-bcc.toml), the free surfaces relaxed
/// by LAMMPS before the export writes them, the radial pulse along x, y and z.
#[test]
fn the_exported_3d_input_run_by_lmp_gives_the_baselines_figures() {
    round_trip("configs/material-fe-bcc.toml", &[0.25, 0.5]);
}

/// A void in A exports as the baseline builds it: `lmp` reads 5165 atoms (LAMMPS's own
/// `read_data` count in its log: wave2d-small's 72 × 72 sites less the void's 19) and gives the
/// baseline's E(0) and ε_res.
#[test]
fn the_exported_void_gives_the_baselines_figures() {
    let log = round_trip("configs/wave2d-void.toml", &[1.0, 2.0]);
    assert!(log.lines().any(|l| l.trim() == "5165 atoms"), "no read_data count of 5165 atoms in lmp's log");
}

/// `lammps_inputs/` holds every runnable shipped scene's export as the command writes it now
/// (a scene of several atom types and a strip, which `export` refuses, aside: tests/elements.rs;
/// and the benchmark scenes of `configs/scaling/`, whose 10⁶ atoms would be 45 MB of data).
#[test]
fn the_shipped_lammps_inputs_are_current() {
    for entry in std::fs::read_dir("configs").unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            continue;
        }
        let scene = Scene::load(&path).unwrap();
        if scene.check_runnable().is_err() || scene.type_count() > 1 || scene.layout() == peribridge::scene::Layout::Strip {
            continue;
        }
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("x");
        assert!(Command::new(BIN).arg("export").arg(&path).arg("--out").arg(&out).status().unwrap().success());
        for file in ["in.lammps", "reference.data"] {
            let shipped = Path::new("lammps_inputs").join(&scene.name).join(file);
            let fresh = std::fs::read_to_string(out.join(file)).unwrap();
            let kept = std::fs::read_to_string(&shipped)
                .unwrap_or_else(|_| panic!("{} is missing: run `peribridge export {}`", shipped.display(), path.display()));
            assert!(kept == fresh, "{} differs from what `peribridge export {}` writes now", shipped.display(), path.display());
        }
    }
}

/// The wavepacket (an initial velocity from the chain's dispersion) and the EAM chain (a
/// reference relaxed by LAMMPS's `minimize` before the export writes it).
#[test]
fn the_exported_wavepacket_and_relaxed_eam_inputs_give_the_baselines_figures() {
    round_trip("configs/wavepacket1d.toml", &[15.0, 30.0]);
    round_trip("configs/wave1d-eam.toml", &[9.18]);
}
