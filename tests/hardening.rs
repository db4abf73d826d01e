//! Hostile input through the command line (the hardening issue): every path by which a scene
//! string reaches LAMMPS refuses a second command smuggled into it, with exit 2, the field
//! named, nothing written and nothing run.

use std::path::Path;
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_peribridge");

/// wave1d with `pair_style` replaced by `style` (a TOML string literal, escapes and all).
fn wave1d_with_pair_style(style: &str) -> String {
    let text = std::fs::read_to_string("configs/wave1d.toml").unwrap();
    let old = "pair_style = \"morse 4.317\"";
    assert!(text.contains(old));
    text.replace(old, &format!("pair_style = {style}"))
}

/// Runs peribridge in `dir` (so that a relative path a smuggled command writes lands there).
fn peribridge(dir: &Path, args: &[&str]) -> Output {
    Command::new(BIN).current_dir(dir).args(args).env("CARGO_MANIFEST_DIR", env!("CARGO_MANIFEST_DIR")).output().unwrap()
}

fn assert_refused(out: &Output, field: &str, what: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{what}: expected exit 2, got {:?}: {stderr}", out.status);
    assert!(stderr.contains(field), "{what}: the message must name `{field}`: {stderr}");
}

/// Nothing but the scene file (and `keep`) is left in `dir`: no marker, no run directory.
fn assert_nothing_written(dir: &Path, keep: &[&str], what: &str) {
    let mut left: Vec<String> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    left.retain(|n| n != "scene.toml" && !keep.contains(&n.as_str()));
    assert!(left.is_empty(), "{what}: left {left:?}");
}

#[test]
fn a_line_break_in_a_scene_string_runs_nothing_in_check_baseline_run_or_sweep() {
    let smuggled = [
        "\"morse 4.317\\nshell touch marker\"",
        "\"morse 4.317\\r\\nshell touch marker\"",
        "\"\"\"morse 4.317\ninclude marker\"\"\"",
        "\"morse 4.317\\u2028shell touch marker\"",
        "\"morse 4.317 &\"",
    ];
    for style in smuggled {
        let tmp = tempfile::tempdir().unwrap();
        std::fs::write(tmp.path().join("scene.toml"), wave1d_with_pair_style(style)).unwrap();
        for cmd in [&["check", "scene.toml"][..], &["baseline", "scene.toml", "--quiet"], &["run", "scene.toml", "--quiet"]] {
            let what = format!("{} with pair_style = {style}", cmd[0]);
            assert_refused(&peribridge(tmp.path(), cmd), "material.pair_style", &what);
            assert_nothing_written(tmp.path(), &[], &what);
        }
    }
    // The same through a sweep's --vary, whose value is a real line break on the command line.
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("scene.toml"), wave1d_with_pair_style("\"morse 4.317\"")).unwrap();
    let out = peribridge(tmp.path(), &["sweep", "scene.toml", "--vary", "material.pair_style=morse 4.317\nshell touch marker"]);
    assert_refused(&out, "material.pair_style", "sweep --vary");
    assert_nothing_written(tmp.path(), &[], "sweep --vary");
}

#[test]
fn a_checkpoint_whose_scene_smuggles_a_command_is_refused_on_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let partial = tmp.path().join(".run.partial");
    std::fs::create_dir(&partial).unwrap();
    let scene = peribridge::scene::Scene::load(Path::new("configs/wave1d.toml")).unwrap();
    let mut value = serde_json::json!({ "version": peribridge::run::checkpoint::CHECKPOINT_VERSION, "scene": scene });
    value["scene"]["material"]["pair_coeff"][0] = "* * 0.0965 2.71 2.878\nshell touch marker".into();
    std::fs::write(partial.join("checkpoint.json"), value.to_string()).unwrap();
    let out = peribridge(tmp.path(), &["run", "--resume", "run", "--quiet"]);
    assert_refused(&out, "material.pair_coeff", "run --resume");
    assert!(!tmp.path().join("marker").exists() && !tmp.path().join("run").exists());
}
