//! A scene's own LAMMPS commands (`[lammps] commands`): a 0 K Langevin bath on A, a compute in
//! the thermo output and a dump, issued alike by `baseline` and the coupled `run`
//! (configs/wave1d-thermostat.toml), and what would fight the coupler refused.

use std::path::Path;
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_peribridge");
const SCENE: &str = "configs/wave1d-thermostat.toml";

fn peribridge(args: &[&str], out: &Path) -> Output {
    Command::new(BIN).args(args).arg("--quiet").arg("--out").arg(out).output().unwrap()
}

/// ε_res at `t` ps (a key of summary.json's `residual_energy_at`).
fn residual(dir: &Path, t: &str) -> f64 {
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    s["metrics"]["residual_energy_at"][t].as_f64().unwrap_or_else(|| panic!("ε_res({t} ps) in {}", dir.display()))
}

/// The scene with its `[lammps]` section replaced by `commands` (none: no section).
fn variant(tmp: &Path, name: &str, commands: &[&str]) -> std::path::PathBuf {
    let text = std::fs::read_to_string(SCENE).unwrap();
    let mut text = text[..text.find("[lammps]").unwrap()].to_string();
    if !commands.is_empty() {
        let list: Vec<String> = commands.iter().map(|c| format!("{c:?}")).collect();
        text += &format!("[lammps]\ncommands = [{}]\n", list.join(", "));
    }
    let path = tmp.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// The bath acts on A alike in both runs: with single-rate cells T is MD atom by atom, so the
/// coupled run's ε_res equals the baseline's while the pulse is in A ∪ T (wave1d's own excess
/// at 30 ps is 4e-8 of E0); bound 1e-6 of E0. It takes effect: at 12 ps, with the pulse still
/// crossing A, A keeps less than half of what it keeps without the bath (5 ps damping time).
#[test]
fn a_thermostat_on_a_acts_alike_in_the_baseline_and_the_coupled_run() {
    let tmp = tempfile::tempdir().unwrap();
    let (base, run) = (tmp.path().join("base"), tmp.path().join("run"));
    let b = peribridge(&["baseline", SCENE], &base);
    assert!(b.status.success(), "{}", String::from_utf8_lossy(&b.stderr));
    let r = peribridge(&["run", SCENE], &run);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    for t in ["12", "30"] {
        let (mine, theirs) = (residual(&run, t), residual(&base, t));
        eprintln!("ε_res({t} ps): coupled {mine:.12e}, baseline {theirs:.12e}");
        assert!((mine - theirs).abs() < 1e-6, "ε_res({t} ps): {mine} against {theirs}");
    }
    let plain = variant(tmp.path(), "plain", &[]);
    let free = tmp.path().join("free");
    assert!(peribridge(&["baseline", plain.to_str().unwrap()], &free).status.success());
    let (cold, warm) = (residual(&base, "12"), residual(&free, "12"));
    eprintln!("ε_res(12 ps) with the bath {cold:.4e}, without {warm:.4e}");
    assert!(cold < 0.5 * warm, "the bath did not act: {cold} against {warm}");

    // Its compute is in LAMMPS's log, its dump in the run directory: A's 475 atoms per frame.
    for dir in [&base, &run] {
        let log = std::fs::read_to_string(dir.join("log.lammps")).unwrap();
        assert!(log.contains("c_temp_a"), "{}: no c_temp_a column in log.lammps", dir.display());
        let dump = std::fs::read_to_string(dir.join("own.lammpstrj")).unwrap();
        let frames: Vec<&str> = dump.split("ITEM: NUMBER OF ATOMS\n").skip(1).collect();
        assert_eq!(frames.len(), 7, "{}: frames at 0, 5000, …, 30000 steps", dir.display());
        assert!(frames.iter().all(|f| f.starts_with("475\n")));
    }

    // `compare` takes this baseline, and refuses the one without the bath, naming why.
    let ok = Command::new(BIN).arg("compare").arg(&run).arg(&base).output().unwrap();
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    let no = Command::new(BIN).arg("compare").arg(&run).arg(&free).output().unwrap();
    assert_eq!(no.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&no.stderr).contains("change the dynamics"));
}

/// A bath on group `all` reaches T's atoms (and M's sites in the baseline): refused with exit 2
/// once LAMMPS knows the group, and no run directory is left behind; so is a command LAMMPS
/// itself refuses, with LAMMPS's words.
#[test]
fn a_fix_reaching_beyond_a_is_refused_with_nothing_left() {
    let tmp = tempfile::tempdir().unwrap();
    for (name, cmds, says) in [
        ("all", vec!["fix cold all langevin 0.0 0.0 5.0 48279"], "atoms outside A"),
        ("unknown", vec!["compute c atomistic no/such/style"], "Unrecognized compute style"),
    ] {
        let scene = variant(tmp.path(), name, &cmds);
        for mode in ["baseline", "run"] {
            let out = tmp.path().join(format!("{name}-{mode}"));
            let o = peribridge(&[mode, scene.to_str().unwrap()], &out);
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{name} {mode}: {err}");
            assert!(err.contains("lammps.commands[0]") && err.contains(says), "{name} {mode}: {err}");
            assert!(!out.exists(), "{name} {mode}: {} left behind", out.display());
        }
    }
    let leftovers: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .filter(|n| !n.to_string_lossy().ends_with(".toml"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

/// An outside tester's finds: a group grown after its thermostat's line (`group g id …` adds
/// to g) is checked once every command is issued; a Langevin bath above 0 K on the chain keeps
/// its kicks along the chain (its y and z parts would drift atoms sideways into the guard).
#[test]
fn a_group_grown_after_its_fix_is_caught_and_a_warm_bath_keeps_the_chain_straight() {
    let tmp = tempfile::tempdir().unwrap();
    let grown = variant(tmp.path(), "grown", &["group g id 1:10", "fix hot g langevin 0.0 0.0 0.01 1", "group g id 476:675"]);
    let out = tmp.path().join("grown-run");
    let o = peribridge(&["run", grown.to_str().unwrap()], &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("lammps.commands[1]") && err.contains("200 atoms outside A"), "{err}");
    assert!(!out.exists());
    let warm = variant(tmp.path(), "warm", &["fix hot atomistic langevin 30.0 30.0 0.1 1"]);
    let out = tmp.path().join("warm");
    let o = peribridge(&["baseline", warm.to_str().unwrap()], &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// The MD steps of a LAMMPS text dump's frames, in file order.
fn frame_steps(path: &Path) -> Vec<u64> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    (0..lines.len())
        .filter(|&i| lines[i] == "ITEM: TIMESTEP" && i + 1 < lines.len())
        .filter_map(|i| lines[i + 1].trim().parse().ok())
        .collect()
}

/// A run killed after a checkpoint and resumed writes the scene's one-file dump as the
/// uninterrupted run does: the frames the first run wrote after its checkpoint are cut before
/// LAMMPS writes them again, so every frame of the uninterrupted run is there once, in order
/// (before this, they repeated), with a plain dump and with one whose frames carry `ITEM: TIME`
/// and which writes its first frame off its cadence (`time yes first yes`: before the fix the
/// first went uncut, the second gained a frame at the checkpoint's step). The test kills the run
/// only once the dump holds frames beyond the last checkpoint, so that the cut has something
/// to do.
#[test]
fn a_resumed_run_cuts_its_one_file_dump_at_the_checkpoint() {
    for (name, modify) in [("plain", None), ("timed", Some("dump_modify own time yes first yes"))] {
        let tmp = tempfile::tempdir().unwrap();
        let mut commands = vec!["dump own atomistic custom 500 own.lammpstrj id type x vx"];
        commands.extend(modify);
        let text = std::fs::read_to_string(variant(tmp.path(), "dumped", &commands)).unwrap();
        let scene = tmp.path().join("dumped.toml");
        std::fs::write(&scene, text.replace("[output]", "[output]\ncheckpoint_interval = 6.0")).unwrap();
        let (full, killed) = (tmp.path().join("full"), tmp.path().join("killed"));
        assert!(peribridge(&["run", scene.to_str().unwrap()], &full).status.success());
        let expected = frame_steps(&full.join("own.lammpstrj"));
        assert_eq!(expected, (0..=30000).step_by(500).collect::<Vec<u64>>(), "{name}: the uninterrupted run's frames");
        let partial = tmp.path().join(".killed.partial");
        let checkpoint_step = || -> Option<u64> {
            let text = std::fs::read_to_string(partial.join("checkpoint.json")).ok()?;
            serde_json::from_str::<serde_json::Value>(&text).ok()?["step"].as_u64()
        };
        let mut child =
            Command::new(BIN).args(["run", "--quiet", scene.to_str().unwrap(), "--out", killed.to_str().unwrap()]).spawn().unwrap();
        let t0 = std::time::Instant::now();
        loop {
            assert!(t0.elapsed().as_secs() < 120, "{name}: no checkpoint followed by frames after 120 s");
            let dumped = frame_steps(&partial.join("own.lammpstrj"));
            if checkpoint_step().is_some_and(|s| dumped.last().is_some_and(|&last| last >= s + 1500)) {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        child.kill().unwrap();
        assert!(!child.wait().unwrap().success(), "{name}: the run finished before it was killed");
        let (at, before) = (checkpoint_step().unwrap(), frame_steps(&partial.join("own.lammpstrj")));
        assert!(before.last().is_some_and(|&last| last > at), "{name}: frames after the checkpoint at step {at}: {before:?}");
        let out = Command::new(BIN).args(["run", "--quiet", "--resume", killed.to_str().unwrap()]).output().unwrap();
        assert!(out.status.success(), "{name}: resume: {}", String::from_utf8_lossy(&out.stderr));
        let resumed = std::fs::read_to_string(killed.join("own.lammpstrj")).unwrap();
        assert_eq!(
            frame_steps(&killed.join("own.lammpstrj")),
            expected,
            "{name}: killed after step {at} with frames to {:?}",
            before.last()
        );
        let headings = |t: &str| t.lines().filter(|l| *l == "ITEM: TIME").count();
        assert_eq!(
            headings(&resumed),
            headings(&std::fs::read_to_string(full.join("own.lammpstrj")).unwrap()),
            "{name}: ITEM: TIME headings"
        );
    }
}
