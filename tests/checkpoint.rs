//! Checkpoint and resume: a coupled run killed with SIGKILL mid-run and resumed ends with the
//! same physics as an uninterrupted one, bit for bit, and no torn file.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_peribridge");

/// Every file of a run directory parses (CSV numbers, JSON).
fn assert_untorn(dir: &Path) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        match path.extension().and_then(|e| e.to_str()) {
            Some("csv") => {
                peribridge::output::read_csv(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            }
            Some("json") => {
                serde_json::from_str::<serde_json::Value>(&std::fs::read_to_string(&path).unwrap())
                    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            }
            _ => {}
        }
    }
}

/// Runs `config` whole, and killed after its checkpoint at MD step 10,000 and resumed; the
/// two must agree on every metric and on `profile` (its last profile's file) and `energy.csv`.
fn kill_and_resume(config: &str, profile: &str) {
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(config).unwrap();
    assert!(text.contains("\n[output]"));
    let text = text.replace("\n[output]", "\n[output]\ncheckpoint_interval = 1.0");
    let scene = tmp.path().join("scene.toml");
    std::fs::write(&scene, text).unwrap();
    let (full, killed) = (tmp.path().join("full"), tmp.path().join("killed"));
    let ok = Command::new(BIN).args(["run", "--quiet", "--out"]).arg(&full).arg(&scene).status().unwrap();
    assert!(ok.success());

    let mut child = Command::new(BIN).args(["run", "--quiet", "--out"]).arg(&killed).arg(&scene).spawn().unwrap();
    let checkpoint = tmp.path().join(".killed.partial/checkpoint.json");
    let t0 = Instant::now();
    let step = loop {
        // The checkpoint is renamed into place, so whatever is there parses.
        let step = std::fs::read_to_string(&checkpoint)
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .and_then(|v| v["step"].as_u64());
        if step.is_some_and(|s| s >= 10_000) {
            break step.unwrap();
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "no checkpoint after 60 s");
        std::thread::sleep(Duration::from_millis(2));
    };
    child.kill().unwrap();
    let status = child.wait().unwrap();
    assert!(!status.success(), "the run finished before it was killed");
    assert!(!killed.exists(), "a killed run must not leave its run directory");
    eprintln!("{config}: killed after the checkpoint at MD step {step}");

    let resumed = Command::new(BIN).args(["run", "--quiet", "--resume"]).arg(&killed).output().unwrap();
    assert!(resumed.status.success(), "{}", String::from_utf8_lossy(&resumed.stderr));
    assert!(!tmp.path().join(".killed.partial").exists(), "the partial directory is gone once the run is complete");
    assert_untorn(&killed);

    let metrics = |d: &Path| {
        serde_json::from_str::<serde_json::Value>(&std::fs::read_to_string(d.join("summary.json")).unwrap()).unwrap()["metrics"].clone()
    };
    let (a, b) = (metrics(&full), metrics(&killed));
    for (key, value) in a.as_object().unwrap() {
        // Timings are not physics.
        if !key.contains("seconds") {
            assert_eq!(value, &b[key], "{config}: metric {key} differs after resume");
        }
    }
    let macro_profile = profile.replace(".csv", "_macro.csv");
    for file in [profile, &macro_profile, "energy.csv"] {
        assert_eq!(
            std::fs::read(full.join(file)).unwrap(),
            std::fs::read(killed.join(file)).unwrap(),
            "{config}: {file} differs after resume"
        );
    }
}

#[test]
fn a_killed_coupled_run_resumes_bit_for_bit() {
    // wave1d: atom-by-atom cells and the absorber; wave1d-paperfilter: the cells' own variables
    // on the paper's multi-rate schedule, frozen filter cells; wave1d-eam: a relaxed reference,
    // the displacement join's ghost point and pad atoms.
    kill_and_resume("configs/wave1d.toml", "profile_5000.csv");
    kill_and_resume("configs/wave1d-paperfilter.toml", "profile_5000.csv");
    kill_and_resume("configs/wave1d-eam.toml", "profile_1527.csv");
}
