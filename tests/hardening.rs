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

/// wave1d shortened to `duration` ps with `edits` (old, new) applied to its text.
fn short_wave1d(duration: f64, edits: &[(&str, &str)]) -> String {
    let mut text = std::fs::read_to_string("configs/wave1d.toml").unwrap();
    for (old, new) in [
        ("duration = 50.0", format!("duration = {duration}").as_str()),
        ("profiles = [2250, 5000]", "profiles = []"),
        ("residual_times = [30.0, 50.0]", "residual_times = []"),
    ]
    .iter()
    .copied()
    .chain(edits.iter().copied())
    {
        assert!(text.contains(old), "{old}");
        text = text.replacen(old, new, 1);
    }
    text
}

/// An MD step above the lattice's stable limit 2/ω_max (0.0444 ps for wave1d's Morse chain,
/// also reached by a light mass) is refused before LAMMPS runs; with --force the run blows up
/// and ends with the guard's diagnosis (atom, region, displacement) next to LAMMPS's own words,
/// exit 1, nothing left behind. LAMMPS alone said "Too many neighbor bins" and nothing else.
#[test]
fn an_unstable_md_step_is_refused_and_forced_it_ends_with_the_guards_diagnosis() {
    let unstable = [
        ("md_step = 0.001 ", "md_step = 0.05 "),
        ("macro_step = 0.006 ", "macro_step = 0.15 "),
        ("energy_interval = 0.03 ", "energy_interval = 0.6 "),
    ];
    let no_transition = ("transition = { r = 0.001, phi = 0.001, s = 0.001 }", "");
    let light = [("mass = 26.98 ", "mass = 0.01 ")];
    let cases =
        [("md_step", short_wave1d(1.2, &[unstable[0], unstable[1], unstable[2], no_transition])), ("mass", short_wave1d(0.6, &light))];
    for (what, text) in cases {
        let tmp = tempfile::tempdir().unwrap();
        std::fs::write(tmp.path().join("scene.toml"), text).unwrap();
        for mode in ["baseline", "run"] {
            let out = peribridge(tmp.path(), &[mode, "scene.toml", "--quiet", "--out", "out"]);
            assert_refused(&out, "time.md_step", &format!("{mode} with an unstable {what}"));
            assert!(String::from_utf8_lossy(&out.stderr).contains("MD stable limit 2/ω_max"));
            assert_nothing_written(tmp.path(), &[], mode);
        }
    }
    // Forced: LAMMPS fails between two samples, and the guard explains it (`run` goes through
    // the same md::run_guarded; one mode is enough, since LAMMPS spends ~20 s of page faults
    // binning the exploded chain before it gives up).
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("scene.toml"), short_wave1d(1.2, &[unstable[0], unstable[1], unstable[2], no_transition])).unwrap();
    let mode = "baseline";
    let out = peribridge(tmp.path(), &[mode, "scene.toml", "--quiet", "--out", "out", "--force"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{mode} --force: {stderr}");
    assert!(stderr.contains("blow-up between MD steps") && stderr.contains("Atomistic region"), "{mode}: no diagnosis: {stderr}");
    assert!(stderr.contains("LAMMPS stopped there with"), "{mode}: LAMMPS's own words are dropped: {stderr}");
    assert_nothing_written(tmp.path(), &[], &format!("{mode} --force"));
}

/// A scene path that is not a regular file, or a file too large to be a scene, is refused at
/// once (`check /dev/zero` used to read until memory ran out).
#[test]
fn endless_or_oversized_scene_files_are_refused_at_once() {
    let tmp = tempfile::tempdir().unwrap();
    let big = tmp.path().join("big.toml");
    std::fs::write(&big, " ".repeat(2 << 20)).unwrap();
    let fifo = tmp.path().join("fifo.toml");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    for (path, why) in
        [(Path::new("/dev/zero"), "not a regular file"), (fifo.as_path(), "not a regular file"), (big.as_path(), "larger than")]
    {
        let t0 = std::time::Instant::now();
        let out = Command::new(BIN).arg("check").arg(path).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{}: {stderr}", path.display());
        assert!(stderr.contains(why), "{}: {stderr}", path.display());
        assert!(t0.elapsed().as_secs_f64() < 10.0, "{} took {:?}", path.display(), t0.elapsed());
    }
}

/// LAMMPS writes its log (and dumps) into the run directory, so the directory's path goes into
/// LAMMPS commands: one with blanks is quoted and works, one with what LAMMPS would read as
/// something else ($, #, &, a quote, a line break) is refused at once with exit 2.
#[test]
fn run_directory_paths_reach_lammps_as_one_file_name() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("scene.toml"), short_wave1d(0.6, &[])).unwrap();
    for mode in ["baseline", "run"] {
        let out = peribridge(tmp.path(), &[mode, "scene.toml", "--quiet", "--out", "with blanks/run"]);
        assert!(out.status.success(), "{mode}: {}", String::from_utf8_lossy(&out.stderr));
        let log = std::fs::read_to_string(tmp.path().join("with blanks/run/log.lammps")).unwrap();
        assert!(log.contains("Step") && log.contains("PotEng"), "{mode}: log.lammps has no thermo output");
        std::fs::remove_dir_all(tmp.path().join("with blanks")).unwrap();
        for bad in ["a$b", "a#b", "a&b", "a\"b", "a'b", "a\nshell touch marker"] {
            let out = peribridge(tmp.path(), &[mode, "scene.toml", "--quiet", "--out", bad]);
            assert_refused(&out, "--out", &format!("{mode} --out {bad:?}"));
            assert_nothing_written(tmp.path(), &[], &format!("{mode} --out {bad:?}"));
        }
    }
}

/// `compare` compares like with like: a baseline of another potential or another pulse is
/// refused (exit 2, naming what differs); one that differs only in what the run models
/// (the filter) is accepted.
#[test]
fn compare_refuses_a_baseline_of_other_physics() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = short_wave1d(3.0, &[("profiles = []", "profiles = [500]")]);
    std::fs::write(tmp.path().join("scene.toml"), &scene).unwrap();
    assert!(peribridge(tmp.path(), &["run", "scene.toml", "--quiet", "--out", "run"]).status.success());
    let variants = [
        ("material.pair_coeff", scene.replace("* * 0.0965 2.71 2.878", "* * 0.193 2.71 2.878").replace("d = 0.0965", "d = 0.193")),
        ("initial", scene.replace("amplitude = 0.01 ", "amplitude = 0.02 ")),
        ("ok", scene.replace("kind = \"absorber\"", "kind = \"none\"")),
    ];
    for (what, text) in variants {
        std::fs::write(tmp.path().join("other.toml"), text).unwrap();
        let base = format!("base-{}", what.replace('.', "-"));
        assert!(peribridge(tmp.path(), &["baseline", "other.toml", "--quiet", "--out", &base]).status.success(), "{what}");
        let out = peribridge(tmp.path(), &["compare", "run", &base]);
        if what == "ok" {
            assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
            // A baseline against itself, a missing directory: bad input too.
            assert_refused(&peribridge(tmp.path(), &["compare", &base, &base]), "is a baseline itself", "baseline against itself");
            assert_refused(&peribridge(tmp.path(), &["compare", "run", "missing"]), "missing/summary.json", "missing baseline");
        } else {
            assert_refused(&out, &format!("scene.{what} differs"), &format!("compare against a baseline whose {what} differs"));
        }
    }
}

/// A pulse that moves no site (centred far outside the domain) is refused by every mode before
/// anything is written: every figure is relative to E(0) (the outside tester's third round).
#[test]
fn an_initial_condition_that_moves_nothing_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let text =
        std::fs::read_to_string("configs/wave2d-small.toml").unwrap().replace("cutoff = 48.0", "cutoff = 48.0\ncenter = [5000.0, 5000.0]");
    std::fs::write(tmp.path().join("scene.toml"), text).unwrap();
    for args in [&["baseline", "scene.toml", "--quiet"][..], &["run", "scene.toml", "--quiet"], &["export", "scene.toml", "--out", "x"]] {
        assert_refused(&peribridge(tmp.path(), args), "displaces no site", args[0]);
        assert_nothing_written(tmp.path(), &[], args[0]);
    }
}

/// A format string (`%s` reads memory, `%n` writes it; LAMMPS crashed with SIGSEGV) and an id
/// of peribridge's own (`variable pb_e atom 0.0` zeroed every energy under mpirun) in
/// `[lammps] commands` are refused by every mode, and by a resume from a checkpoint whose
/// stored scene carries them.
#[test]
fn format_strings_and_peribridge_ids_in_user_commands_are_refused() {
    let commands = [
        "fix a all ave/time 1 1 1 c_thermo_temp format %s",
        "fix a all ave/time 1 1 1 c_thermo_temp title1 %n",
        "variable f format v %n",
        "thermo_modify format line %s",
        "variable pb_e atom 0.0",
        "variable pb_speed atom 0",
        "compute pb_umax all reduce max x",
        "region pb_x block 0 1 0 1 0 1",
    ];
    for command in commands {
        let tmp = tempfile::tempdir().unwrap();
        std::fs::write(tmp.path().join("scene.toml"), format!("{}\n[lammps]\ncommands = [{command:?}]\n", short_wave1d(0.6, &[]))).unwrap();
        for args in [
            &["check", "scene.toml"][..],
            &["baseline", "scene.toml", "--quiet"],
            &["run", "scene.toml", "--quiet"],
            &["export", "scene.toml", "--out", "x"],
        ] {
            let what = format!("{} with {command:?}", args[0]);
            assert_refused(&peribridge(tmp.path(), args), "lammps.commands[0]", &what);
            assert_nothing_written(tmp.path(), &[], &what);
        }
        let partial = tmp.path().join(".run.partial");
        std::fs::create_dir(&partial).unwrap();
        let scene = peribridge::scene::Scene::parse(&short_wave1d(0.6, &[])).unwrap();
        let mut value = serde_json::json!({ "version": peribridge::run::checkpoint::CHECKPOINT_VERSION, "scene": scene });
        value["scene"]["lammps"] = serde_json::json!({ "commands": [command] });
        std::fs::write(partial.join("checkpoint.json"), value.to_string()).unwrap();
        assert_refused(&peribridge(tmp.path(), &["run", "--resume", "run", "--quiet"]), "lammps.commands[0]", "run --resume");
        assert!(!tmp.path().join("run").exists());
    }
}

/// Runs peribridge in `dir` under a watchdog: killed, and the test failed, after 20 s.
fn peribridge_bounded(dir: &Path, args: &[&str]) -> Output {
    let mut child = Command::new(BIN)
        .current_dir(dir)
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed().as_secs() >= 20 {
            child.kill().unwrap();
            panic!("{args:?} in {} hung: killed after 20 s", dir.display());
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    child.wait_with_output().unwrap()
}

/// Files a scene names get the scene file's checks before anything reads them: a structure
/// (`lattice.read_data`, read for its digest before validation) or a pair table (plain or in
/// `hybrid/overlay`, opened by LAMMPS in `check`) that is a FIFO hung `check`, `/dev/zero`
/// filled memory, a file of zero bytes was "valid". Each is refused at once, exit 2.
#[test]
fn files_a_scene_names_are_regular_text_files_checked_before_any_read() {
    let tmp = tempfile::tempdir().unwrap();
    assert!(Command::new("mkfifo").arg(tmp.path().join("fifo")).status().unwrap().success());
    std::fs::write(tmp.path().join("zeros"), vec![0u8; 1 << 20]).unwrap();
    std::fs::write(tmp.path().join("headless"), "LAMMPS data file\n\nno header here\n").unwrap();
    let wave1d = short_wave1d(0.6, &[]);
    let analytic = wave1d.lines().find(|l| l.starts_with("analytic = ")).unwrap();
    let structure = |file: &str| wave1d.replacen("[material]", &format!("read_data = {file:?}\n\n[material]"), 1);
    let table = |file: &str| {
        wave1d
            .replace(analytic, "")
            .replace("pair_style = \"morse 4.317\"", "pair_style = \"table linear 100\"")
            .replace("\"* * 0.0965 2.71 2.878\"", &format!("\"* * {file} MORSE\""))
    };
    let hybrid = |file: &str| {
        wave1d
            .replace(analytic, "")
            .replace("pair_style = \"morse 4.317\"", "pair_style = \"hybrid/overlay morse 4.317 table linear 100\"")
            .replace("\"* * 0.0965 2.71 2.878\"", &format!("\"* * morse 0.0965 2.71 2.878\", \"* * table {file} MORSE\""))
    };
    // (field, the scene naming a file, and the files with what the refusal says of each)
    type Case<'a> = (&'a str, &'a dyn Fn(&str) -> String, &'a [(&'a str, &'a str)]);
    let cases: [Case; 3] = [
        (
            "lattice.read_data",
            &structure,
            &[("fifo", "not a regular file"), ("/dev/zero", "not a regular file"), ("zeros", "NUL"), ("headless", "atoms")],
        ),
        ("material.pair_coeff", &table, &[("fifo", "not a regular file"), ("/dev/zero", "not a regular file"), ("zeros", "NUL")]),
        ("material.pair_coeff", &hybrid, &[("fifo", "not a regular file"), ("zeros", "NUL")]),
    ];
    for (field, scene, files) in cases {
        for (file, why) in files {
            std::fs::write(tmp.path().join("scene.toml"), scene(file)).unwrap();
            let out = peribridge_bounded(tmp.path(), &["check", "scene.toml"]);
            let what = format!("{field} = {file}");
            assert_refused(&out, field, &what);
            assert!(String::from_utf8_lossy(&out.stderr).contains(why), "{what}: {}", String::from_utf8_lossy(&out.stderr));
            assert_nothing_written(tmp.path(), &["fifo", "zeros", "headless"], &what);
        }
    }
}

/// 2-D scenes hold z: a 300 K Langevin bath on A of wave2d-small heated the out-of-plane
/// motion (⟨vz²⟩ ≈ ½⟨vx²⟩), in the baseline and the coupled run alike, and in `export`'s input.
/// After 300 steps of the bath every atom of A still has z = 0 and vz = 0.
#[test]
fn a_thermostat_in_2d_moves_no_atom_out_of_the_plane() {
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string("configs/wave2d-small.toml")
        .unwrap()
        .replace("duration = 2.0", "duration = 0.32")
        .replace("profiles = [0, 125, 250]", "profiles = [0]");
    let commands = ["fix hot atomistic langevin 300 300 0.1 1", "dump z atomistic custom 300 z.txt id z vz"];
    std::fs::write(tmp.path().join("scene.toml"), format!("{text}\n[lammps]\ncommands = {commands:?}\n")).unwrap();
    for mode in ["baseline", "run"] {
        let out = peribridge(tmp.path(), &[mode, "scene.toml", "--quiet", "--out", mode]);
        assert!(out.status.success(), "{mode}: {}", String::from_utf8_lossy(&out.stderr));
        let dump = std::fs::read_to_string(tmp.path().join(mode).join("z.txt")).unwrap();
        let frames: Vec<&str> = dump.split("ITEM: TIMESTEP").collect();
        let last = frames.last().unwrap().split("ITEM: ATOMS id z vz").nth(1).unwrap();
        let rows: Vec<Vec<f64>> =
            last.lines().filter(|l| !l.trim().is_empty()).map(|l| l.split_whitespace().map(|w| w.parse().unwrap()).collect()).collect();
        assert!(rows.len() > 100, "{mode}: {} atoms in the last frame", rows.len());
        let worst = rows.iter().map(|r| r[1].abs().max(r[2].abs())).fold(0.0, f64::max);
        assert_eq!(worst, 0.0, "{mode}: an atom of A left the plane (max |z|, |vz| = {worst})");
    }
    let out = peribridge(tmp.path(), &["export", "scene.toml", "--out", "export"]);
    assert!(out.status.success(), "export: {}", String::from_utf8_lossy(&out.stderr));
    let input = std::fs::read_to_string(tmp.path().join("export/in.lammps")).unwrap();
    let (bath, hold) = (input.find("langevin").unwrap(), input.find("enforce2d").expect("export's in.lammps holds no z"));
    assert!(hold > bath, "enforce2d must come after the bath");
}

/// `check` said "coupled run: accepted" for scenes `run` refuses (a pulse cut off at 1e-300 Å,
/// a dump every MD step, a [peridynamics] stabilization in 2-D): it reports run's own refusal,
/// word for word, through the same validation, and refuses (exit 2) what the baseline refuses
/// too (the pulse that displaces no site), where it said "`peribridge baseline` runs it".
#[test]
fn check_reports_what_run_refuses_in_runs_words() {
    let text = std::fs::read_to_string("configs/wave2d-small.toml").unwrap();
    let scenes = [
        (text.replace("cutoff = 48.0", "cutoff = 1e-300"), 2),
        (text.replace("energy_interval = 0.04", "energy_interval = 0.04\ndump_every = 1"), 0),
        (format!("{text}\n[peridynamics]\nstabilization = 0.5\n"), 0),
    ];
    for (scene, code) in scenes {
        let tmp = tempfile::tempdir().unwrap();
        std::fs::write(tmp.path().join("scene.toml"), &scene).unwrap();
        let run = peribridge(tmp.path(), &["run", "scene.toml", "--quiet", "--out", "run"]);
        assert_eq!(run.status.code(), Some(2));
        let refusal = String::from_utf8_lossy(&run.stderr).trim().trim_start_matches("peribridge: error: ").to_string();
        let check = peribridge(tmp.path(), &["check", "scene.toml"]);
        let said = String::from_utf8_lossy(&check.stdout).to_string() + &String::from_utf8_lossy(&check.stderr);
        assert!(!said.contains("coupled run: accepted") && said.contains(&refusal), "check: {said}\nrun: {refusal}");
        assert_eq!(check.status.code(), Some(code), "check: {said}");
        assert_eq!(said.contains("pure-MD baseline: accepted"), code == 0, "check: {said}");
        assert_nothing_written(tmp.path(), &[], "check");
    }
}
