//! Run directories and checkpoints against a hostile user and badly timed kills (the hardening
//! issue, items 2, 3, 4, 8, 9 and 11): a tampered checkpoint is refused naming the file and what
//! is wrong; every state a kill can leave has a way forward; `--force` replaces peribridge's runs
//! only; one run per target at a time; no shared-memory segment, temporary file or stale partial
//! directory left behind.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output};
use std::time::{Duration, Instant};

use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_peribridge");

/// configs/wave1d.toml lasting `duration` ps (at least 2.4), with profiles at macro steps 100 and 400
/// and `output` lines added (e.g. a checkpoint interval), written to `dir/name`.
fn scene(dir: &Path, name: &str, duration: f64, output: &str) -> PathBuf {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/wave1d.toml")).unwrap();
    let edits = [
        ("duration = 50.0", format!("duration = {duration:.1}")),
        ("profiles = [2250, 5000]", "profiles = [100, 400]".to_string()),
        ("residual_times = [30.0, 50.0]", "residual_times = [3.0]".to_string()),
        ("\n[output]", format!("\n[output]\n{output}")),
    ];
    let mut text = text;
    for (old, new) in edits {
        assert!(text.contains(old), "wave1d.toml has no {old:?}");
        text = text.replacen(old, &new, 1);
    }
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// peribridge with `args`, run in `dir`.
fn peribridge(dir: &Path, args: &[&str]) -> Output {
    Command::new(BIN).current_dir(dir).args(args).output().unwrap()
}

fn spawn(dir: &Path, args: &[&str]) -> Child {
    Command::new(BIN).current_dir(dir).args(args).stdout(std::process::Stdio::null()).stderr(std::process::Stdio::piped()).spawn().unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Asserts exit code `code` and that stderr holds every one of `words`.
fn assert_exit(out: &Output, code: i32, words: &[&str], what: &str) {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(code), "{what}: expected exit {code}: {err}");
    for w in words {
        assert!(err.contains(w), "{what}: stderr must name {w:?}: {err}");
    }
}

/// Waits until `ready` holds (at most 60 s).
fn wait_for(what: &str, mut ready: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !ready() {
        assert!(t0.elapsed() < Duration::from_secs(60), "{what}: not after 60 s");
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// The step of the checkpoint at `path`, once one is there.
fn checkpoint_step(path: &Path) -> Option<u64> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str::<Value>(&text).ok()?["step"].as_u64()
}

/// Entries of `dir` (names), sorted.
fn entries(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    names.sort();
    names
}

/// Starts a coupled run of `scene` into `dir/out`, kills it with SIGKILL after its checkpoint
/// at MD step ≥ `step`, and returns the checkpoint's path.
fn killed_after_checkpoint(dir: &Path, scene: &Path, out: &str, step: u64) -> PathBuf {
    let mut child = spawn(dir, &["run", "--quiet", "--out", out, scene.to_str().unwrap()]);
    let checkpoint = dir.join(format!(".{out}.partial/checkpoint.json"));
    wait_for("a checkpoint", || checkpoint_step(&checkpoint).is_some_and(|s| s >= step));
    child.kill().unwrap();
    assert!(!child.wait().unwrap().success(), "the run finished before it was killed");
    checkpoint
}

#[test]
fn a_tampered_checkpoint_is_refused_with_exit_2_naming_the_file_and_what_is_wrong() {
    let tmp = tempfile::tempdir().unwrap();
    let s = scene(tmp.path(), "scene.toml", 40.0, "checkpoint_interval = 1.0");
    let checkpoint = killed_after_checkpoint(tmp.path(), &s, "r", 1000);
    let pristine = std::fs::read_to_string(&checkpoint).unwrap();
    let original: Value = serde_json::from_str(&pristine).unwrap();
    let step = original["step"].as_u64().unwrap();
    assert_eq!(original["version"], 3);

    type Edit = Box<dyn Fn(&mut Value)>;
    let set = |ptr: &'static str, v: Value| -> Edit { Box::new(move |c: &mut Value| *c.pointer_mut(ptr).unwrap() = v.clone()) };
    let shorten = |ptr: &'static str| -> Edit {
        Box::new(move |c: &mut Value| {
            c.pointer_mut(ptr).unwrap().as_array_mut().unwrap().pop();
        })
    };
    let cases: Vec<(&str, Edit, &str)> = vec![
        // Used to panic in run/coupled.rs with exit 101.
        ("md_step = -1", set("/scene/time/md_step", (-1.0).into()), "time.md_step"),
        ("step = -1", set("/step", (-1).into()), "`step`"),
        // Used to "complete" with exit 0.
        ("step beyond the end", set("/step", 10_000_000.into()), "not before the end of the run (40000 MD steps)"),
        ("step off a stop", set("/step", (step + 1).into()), "not one of the run's stops"),
        ("samples emptied", set("/samples", Value::Array(vec![])), "`samples` has 0 entries"),
        ("removed shortened", shorten("/removed"), "`removed` has"),
        ("profiles emptied", set("/profiles", Value::Array(vec![])), "`profiles` are of macro steps []"),
        // Used to give an index panic.
        ("atom_x shortened", shorten("/atom_x"), "`atom_x` has"),
        ("a cell's x_now shortened", shorten("/zone/x_now/3"), "`zone.x_now[3]` has 4 entries"),
        ("a cell removed", shorten("/zone/cells"), "`zone.cells` has 39 entries"),
        ("a cell's atoms shortened", shorten("/zone/cells/0/s"), "`zone.cells[0].s` has 4 entries"),
        ("PD displacements shortened", shorten("/side/u"), "`side.u` has"),
        ("an interface force on no atom", set("/zone/external", serde_json::json!([[99, 0, [0.0, 0.0, 0.0]]])), "`zone.external`"),
        ("zone at another step", set("/zone/last_step", 5.into()), "`zone.last_step` is 5"),
        // Consistent with itself, and used to finish with other figures: the digest.
        ("duration changed", set("/scene/time/duration", 60.0.into()), "`digest` does not match"),
        ("name changed", set("/scene/name", "other".into()), "`digest` does not match"),
        ("an older version", set("/version", 2.into()), "is checkpoint version 2; this peribridge reads version 3"),
        ("an unknown field", Box::new(|c: &mut Value| c["junk"] = 1.into()), "unknown field `junk`"),
        ("digest removed", Box::new(|c: &mut Value| drop(c.as_object_mut().unwrap().remove("digest"))), "`digest` is missing"),
    ];
    for (what, edit, words) in &cases {
        let mut c = original.clone();
        edit(&mut c);
        std::fs::write(&checkpoint, c.to_string()).unwrap();
        let out = peribridge(tmp.path(), &["run", "--quiet", "--resume", "r"]);
        let again = format!("start over with `peribridge run {} --out r --force`", std::fs::canonicalize(&s).unwrap().display());
        assert_exit(&out, 2, &[".r.partial/checkpoint.json", words, &again], what);
        assert!(!stderr(&out).contains("panicked"), "{what}: {}", stderr(&out));
        assert!(!tmp.path().join("r").exists(), "{what}: a refused checkpoint must not complete a run");
        assert!(checkpoint.exists(), "{what}: the refused checkpoint is kept");
    }
    // Not JSON at all (a torn file by some other means).
    std::fs::write(&checkpoint, &pristine[..pristine.len() / 2]).unwrap();
    assert_exit(&peribridge(tmp.path(), &["run", "--resume", "r"]), 2, &["checkpoint.json", "not JSON"], "half a checkpoint");

    // The checkpoint as written resumes, and the run completes.
    std::fs::write(&checkpoint, &pristine).unwrap();
    let out = peribridge(tmp.path(), &["run", "--quiet", "--resume", "r"]);
    assert_exit(&out, 0, &[], "the untouched checkpoint");
    assert!(tmp.path().join("r/summary.json").is_file() && !tmp.path().join(".r.partial").exists());
}

#[test]
fn a_scene_file_edited_after_the_interruption_is_named_on_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let s = scene(tmp.path(), "scene.toml", 40.0, "checkpoint_interval = 1.0");
    let checkpoint = killed_after_checkpoint(tmp.path(), &s, "r", 1000);
    let c: Value = serde_json::from_str(&std::fs::read_to_string(&checkpoint).unwrap()).unwrap();
    assert_eq!(Path::new(c["source"]["path"].as_str().unwrap()), std::fs::canonicalize(&s).unwrap());

    // Unedited: nothing said.
    let saved = tmp.path().join("saved");
    copy_dir(&tmp.path().join(".r.partial"), &saved);
    let out = peribridge(tmp.path(), &["run", "--quiet", "--resume", "r"]);
    assert_exit(&out, 0, &[], "unedited");
    assert!(!stderr(&out).contains("changed"), "{}", stderr(&out));

    // Edited: the file named, the stored scene used (the run is the one that was started).
    std::fs::remove_dir_all(tmp.path().join("r")).unwrap();
    copy_dir(&saved, &tmp.path().join(".r.partial"));
    let text = std::fs::read_to_string(&s).unwrap().replace("amplitude = 0.01 ", "amplitude = 0.02 ");
    std::fs::write(&s, text).unwrap();
    let out = peribridge(tmp.path(), &["run", "--quiet", "--resume", "r"]);
    assert_exit(
        &out,
        0,
        &["warning:", &std::fs::canonicalize(&s).unwrap().display().to_string(), "has changed since this run started"],
        "edited",
    );
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(tmp.path().join("r/summary.json")).unwrap()).unwrap();
    assert_eq!(summary["scene"]["initial"]["amplitude"], 0.01, "the checkpoint's scene is the one run");
}

fn copy_dir(from: &Path, to: &Path) {
    if to.exists() {
        std::fs::remove_dir_all(to).unwrap();
    }
    std::fs::create_dir(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

/// Sets the marker of the run directory `dir` to `complete` and returns it.
fn set_marker(dir: &Path, complete: bool) {
    let path = dir.join("peribridge-run.json");
    let mut m: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    m["complete"] = complete.into();
    std::fs::write(&path, m.to_string()).unwrap();
}

/// A PID that no process has (above any `pid_max`).
const DEAD: u32 = 4_194_999;

#[test]
fn every_state_a_kill_leaves_has_one_way_forward() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    scene(dir, "scene.toml", 3.0, "");
    let long = scene(dir, "long.toml", 200.0, "");

    // SIGKILL before the first checkpoint (there is none without an interval or a signal).
    let mut child = spawn(dir, &["run", "--quiet", "--out", "r", "long.toml"]);
    wait_for("the partial directory", || dir.join(".r.partial").exists());
    std::thread::sleep(Duration::from_millis(300));
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(dir.join(".r.partial").exists() && !dir.join(".r.partial/checkpoint.json").exists());
    let out = peribridge(dir, &["run", "--resume", "r"]);
    let start_over = format!("start over with `peribridge run {} --out r --force`", std::fs::canonicalize(&long).unwrap().display());
    assert_exit(&out, 2, &["nothing to resume", "holds no checkpoint", &start_over], "resume without a checkpoint");
    // ... and the run started again does not insist on --resume: it removes the partial directory.
    let out = peribridge(dir, &["run", "--quiet", "--out", "r", "scene.toml"]);
    assert_exit(&out, 0, &["removed ./.r.partial: a run killed before its first checkpoint"], "a new run over it");
    assert!(dir.join("r/summary.json").is_file());
    let finished = std::fs::read(dir.join("r/summary.json")).unwrap();

    // Killed after the run was complete (checkpoint gone), before the rename: a finished run waits.
    std::fs::rename(dir.join("r"), dir.join(".r.partial")).unwrap();
    let out = peribridge(dir, &["run", "--quiet", "--out", "r", "scene.toml"]);
    assert_exit(&out, 2, &["a finished run is waiting in ./.r.partial", "`peribridge run --resume r` puts it in place"], "run over it");
    let out = peribridge(dir, &["run", "--quiet", "--resume", "r"]);
    assert_exit(&out, 0, &["the run had finished before it was killed: put in place in r"], "resume of a finished run");
    assert_eq!(std::fs::read(dir.join("r/summary.json")).unwrap(), finished, "the finished run itself is put in place");
    assert!(!dir.join(".r.partial").exists());

    // Killed during a --force replacement, between moving the old run aside and moving the new
    // one in: the target is missing, both runs are there. The next resume finishes the job...
    let old = dir.join(format!(".r.old-{DEAD}"));
    std::fs::rename(dir.join("r"), &old).unwrap();
    copy_dir(&old, &dir.join(".r.partial"));
    std::fs::write(dir.join(".r.partial/new"), "").unwrap();
    let out = peribridge(dir, &["run", "--quiet", "--resume", "r"]);
    assert_exit(
        &out,
        0,
        &["r was left empty by a replacement a kill interrupted: put the finished run that was replacing it in place"],
        "resume",
    );
    assert!(dir.join("r/new").exists() && !old.exists() && !dir.join(".r.partial").exists(), "{:?}", entries(dir));
    // ... and so does any run of the target; a replacement whose new run was not complete puts
    // the old run back instead.
    std::fs::rename(dir.join("r"), &old).unwrap();
    let out = peribridge(dir, &["baseline", "--quiet", "--out", "r", "scene.toml"]);
    assert_exit(&out, 2, &["put back the run it held before", "run directory r exists"], "baseline over a cut replacement");
    assert!(dir.join("r/new").exists() && !old.exists());
    // A non-resumable run's replacement cut short: its complete partial directory goes in.
    std::fs::rename(dir.join("r"), &old).unwrap();
    let partial = dir.join(format!(".r.partial-{DEAD}"));
    copy_dir(&old, &partial);
    std::fs::remove_file(partial.join("new")).unwrap();
    set_marker(&partial, true);
    let out = peribridge(dir, &["baseline", "--quiet", "--out", "r", "--force", "scene.toml"]);
    assert_exit(&out, 0, &["put the finished run that was replacing it in place"], "baseline --force over a cut replacement");
    assert!(!dir.join("r/new").exists() && !old.exists() && !partial.exists());
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("r/summary.json")).unwrap()).unwrap();
    assert_eq!(summary["mode"], "baseline");

    // A --force run leaves only the new run: nothing aside, no partial, no lock.
    let out = peribridge(dir, &["run", "--quiet", "--out", "r", "--force", "scene.toml"]);
    assert_exit(&out, 0, &[], "run --force");
    assert_eq!(entries(dir), ["long.toml", "r", "scene.toml"]);
}

#[test]
fn force_replaces_only_peribridge_runs_and_out_never_names_a_file() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    scene(dir, "scene.toml", 3.0, "");
    std::fs::create_dir(dir.join("thesis")).unwrap();
    std::fs::write(dir.join("thesis/chapter1.tex"), "years of work").unwrap();
    std::fs::write(dir.join("notes"), "a file").unwrap();
    let pd = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/wave1d-pd.toml")).unwrap();
    std::fs::write(dir.join("pd.toml"), pd).unwrap();
    let cmds = [
        &["run", "--quiet", "scene.toml"][..],
        &["baseline", "--quiet", "scene.toml"],
        &["run", "--quiet", "pd.toml"],
        &["sweep", "--quiet", "scene.toml", "--vary", "filter.kind=none"],
        &["rk", "scene.toml", "--kh", "0.9"],
    ];
    for cmd in cmds {
        let what = cmd.join(" ");
        let t0 = Instant::now();
        let out = peribridge(dir, &[cmd, &["--force", "--out", "thesis"]].concat());
        assert_exit(&out, 2, &["thesis is not a peribridge run directory", "left alone"], &what);
        for force in [&[][..], &["--force"]] {
            let out = peribridge(dir, &[cmd, &["--out", "notes"], force].concat());
            assert_exit(&out, 2, &["--out notes: exists and is not a directory"], &what);
        }
        // Up front: before any LAMMPS set-up, let alone the run (which takes longer than this).
        assert!(t0.elapsed() < Duration::from_secs(5), "{what}: refused late");
        assert_eq!(std::fs::read_to_string(dir.join("thesis/chapter1.tex")).unwrap(), "years of work");
        assert_eq!(std::fs::read_to_string(dir.join("notes")).unwrap(), "a file");
        assert_eq!(entries(dir), ["notes", "pd.toml", "scene.toml", "thesis"], "{what}");
    }
    // A peribridge run is replaced, and so is one written before the marker (summary.json only).
    assert_exit(&peribridge(dir, &["run", "--quiet", "--out", "r", "scene.toml"]), 0, &[], "run");
    std::fs::remove_file(dir.join("r/peribridge-run.json")).unwrap();
    assert_exit(&peribridge(dir, &["baseline", "--quiet", "--out", "r", "--force", "scene.toml"]), 0, &[], "baseline --force over a run");
    assert!(dir.join("r/peribridge-run.json").is_file());
}

#[test]
fn a_second_run_or_resume_of_one_target_is_refused_at_once_naming_the_first() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    scene(dir, "scene.toml", 3.0, "");
    scene(dir, "long.toml", 400.0, "checkpoint_interval = 1.0");
    let mut first = spawn(dir, &["run", "--quiet", "--out", "r", "long.toml"]);
    wait_for("the first run's checkpoint", || checkpoint_step(&dir.join(".r.partial/checkpoint.json")).is_some());
    let pid = format!("peribridge process {}", first.id());
    for (args, what) in [
        (&["run", "--quiet", "--out", "r", "long.toml"][..], "a second run"),
        (&["run", "--quiet", "--out", "r", "--force", "long.toml"], "a second run with --force"),
        (&["run", "--quiet", "--resume", "r"], "a resume"),
        (&["baseline", "--quiet", "--out", "r", "--force", "long.toml"], "a baseline"),
    ] {
        let t0 = Instant::now();
        let out = peribridge(dir, args);
        assert_exit(&out, 2, &["r is in use by", &pid, ".r.lock"], what);
        assert!(t0.elapsed() < Duration::from_secs(5), "{what}: not refused at once");
    }
    assert!(first.try_wait().unwrap().is_none(), "the first run goes on");
    first.kill().unwrap();
    first.wait().unwrap();
    // The lock ends with its process, however it ends (its file stays, and is taken again; the
    // first run's checkpoint waits, so only with --force).
    assert!(dir.join(".r.lock").exists());
    let out = peribridge(dir, &["baseline", "--quiet", "--force", "--out", "r", "scene.toml"]);
    assert_exit(&out, 0, &[], "a run after the first was killed");
    assert!(!dir.join(".r.lock").exists(), "the lock file goes with the lock");
}

/// Names in /dev/shm of MPICH's segments of process `pid`.
fn mpich_segments(pid: u32) -> Vec<String> {
    let prefix = format!("mpich_shm_{pid:x}_");
    std::fs::read_dir("/dev/shm")
        .map_or(vec![], |d| d.flatten().map(|e| e.file_name().to_string_lossy().into_owned()).filter(|n| n.starts_with(&prefix)).collect())
}

#[test]
fn no_mpich_segment_outlives_a_process_not_even_a_killed_one() {
    if !Path::new("/dev/shm").is_dir() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    scene(dir, "scene.toml", 3.0, "");
    scene(dir, "long.toml", 200.0, "checkpoint_interval = 1.0");
    for args in [
        &["check", "scene.toml"][..],
        &["run", "--quiet", "--out", "r", "scene.toml"],
        &["baseline", "--quiet", "--out", "b", "scene.toml"],
    ] {
        let child = spawn(dir, args);
        let pid = child.id();
        let out = child.wait_with_output().unwrap();
        assert!(out.status.success(), "{args:?}: {}", stderr(&out));
        assert_eq!(mpich_segments(pid), Vec::<String>::new(), "{args:?} left its segment");
    }
    // Killed with SIGKILL in the middle of its run: its segment's name was removed at the start.
    let mut child = spawn(dir, &["run", "--quiet", "--out", "k", "long.toml"]);
    wait_for("a checkpoint", || checkpoint_step(&dir.join(".k.partial/checkpoint.json")).is_some());
    child.kill().unwrap();
    child.wait().unwrap();
    assert_eq!(mpich_segments(child.id()), Vec::<String>::new(), "a killed run left its segment");
}

#[test]
fn a_checkpoint_cut_short_by_a_full_disk_leaves_no_temporary_file_and_resumes() {
    // A file size limit set on the running process once it has a checkpoint, 6 KiB above that
    // checkpoint's size: the next ones, 13 KiB larger each (an energy sample every macro step),
    // are refused as on a full disk. (A limit from the start would refuse MPI's own shared
    // memory, which needs megabytes.) SIGXFSZ is ignored, so the write fails instead.
    if Command::new("prlimit").arg("--version").output().is_err() {
        eprintln!("no prlimit (util-linux): skipped");
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    scene(dir, "scene.toml", 40.0, "checkpoint_interval = 1.0\nenergy_interval = 0.006");
    let text = std::fs::read_to_string(dir.join("scene.toml")).unwrap().replace("energy_interval = 0.03 ", "# ");
    std::fs::write(dir.join("scene.toml"), text).unwrap();
    let checkpoint = dir.join(".r.partial/checkpoint.json");
    let child = Command::new("bash")
        .current_dir(dir)
        .args(["-c", "trap '' XFSZ; exec \"$0\" run --quiet --out r scene.toml", BIN])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    wait_for("a checkpoint", || checkpoint_step(&checkpoint).is_some());
    let limit = std::fs::metadata(&checkpoint).unwrap().len() + 6 * 1024;
    let set = Command::new("prlimit").arg(format!("--fsize={limit}")).arg(format!("--pid={}", child.id())).status().unwrap();
    assert!(set.success());
    let out = child.wait_with_output().unwrap();
    let step = checkpoint_step(&checkpoint).expect("the last good checkpoint is kept");
    let kept = format!("not written; the last good one (MD step {step}) is kept in ./.r.partial");
    assert_exit(&out, 1, &["checkpoint at MD step", &kept, "File too large"], "full disk");
    let left = entries(&dir.join(".r.partial"));
    assert_eq!(left, ["checkpoint.json", "log.lammps", "peribridge-run.json"], "the temporary file of the failed checkpoint must go");
    // With room again, the run resumes from the last good checkpoint.
    assert_exit(&peribridge(dir, &["run", "--quiet", "--resume", "r"]), 0, &[], "resume");
    assert!(dir.join("r/summary.json").is_file());
}

#[test]
fn a_killed_baselines_partial_directory_is_removed_by_the_next_run_of_its_target() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    scene(dir, "scene.toml", 3.0, "");
    scene(dir, "long.toml", 400.0, "");
    let mut child = spawn(dir, &["baseline", "--quiet", "--out", "b", "long.toml"]);
    let partial = dir.join(format!(".b.partial-{}", child.id()));
    wait_for("the baseline's partial directory", || partial.join("peribridge-run.json").exists());
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(partial.exists(), "SIGKILL leaves the partial directory");
    // One of a process still alive (this test's) is not touched.
    let alive = dir.join(format!(".b.partial-{}", std::process::id()));
    std::fs::create_dir(&alive).unwrap();
    let out = peribridge(dir, &["baseline", "--quiet", "--out", "b", "scene.toml"]);
    let said = format!("removed ./.b.partial-{}, the partial directory of process {}, which is no longer running", child.id(), child.id());
    assert_exit(&out, 0, &[&said], "the next baseline");
    assert!(!partial.exists() && alive.exists());
    // A killed sweep's partial directory too (its runs and baselines inside).
    let sweep_partial = dir.join(format!(".s.partial-{DEAD}"));
    std::fs::create_dir_all(sweep_partial.join("runs/01")).unwrap();
    // With its marker, as every directory peribridge makes has from the start.
    std::fs::write(sweep_partial.join("peribridge-run.json"), r#"{"peribridge": "0.1.0", "mode": "sweep", "complete": false}"#).unwrap();
    let out = peribridge(dir, &["sweep", "scene.toml", "--quiet", "--repeats", "1", "--vary", "filter.kind=none", "--out", "s"]);
    assert_exit(&out, 0, &[&format!("removed ./.s.partial-{DEAD}")], "the next sweep");
    assert!(!sweep_partial.exists());
}

#[test]
fn small_refusals_exit_2_with_the_reason() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    scene(dir, "scene.toml", 3.0, "");
    std::fs::write(dir.join("file"), "").unwrap();
    // Directory creation: the OS's reason is kept.
    let out = peribridge(dir, &["baseline", "--quiet", "--out", "file/sub", "scene.toml"]);
    assert_exit(&out, 2, &["creating file", "(os error"], "--out under a file");
    // --resume with --out: refused, not ignored.
    let out = peribridge(dir, &["run", "--resume", "r", "--out", "y"]);
    assert_exit(&out, 2, &["--resume r continues the run in place: it takes no --out (given y)"], "--resume with --out");
    // overlay with no runs, or into a file.
    assert_exit(&peribridge(dir, &["overlay", "--out", "o"]), 2, &["<RUNS>"], "overlay without runs");
    assert_exit(
        &peribridge(dir, &["overlay", "--out", "file", "r"]),
        2,
        &["--out file: exists and is not a directory"],
        "overlay --out file",
    );
    // overlay of something that is not a run: refused, and the --out it would have made is gone.
    assert_exit(&peribridge(dir, &["overlay", "--out", "ovx", "scene.toml"]), 2, &["scene.toml"], "overlay of no run");
    assert_eq!(entries(dir), ["file", "scene.toml"]);
}

/// The outside tester's second round: a resume must not replace a run made at its target after
/// the interruption (it was started without --force), a marker edited to "complete" does not
/// make a finished run of a checkpoint, a FIFO where a marker belongs does not hang, and
/// `--out X/.` is refused before anything runs.
#[test]
fn resume_replaces_nothing_it_was_not_asked_to_and_trusts_no_edited_marker() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let long = scene(dir, "long.toml", 60.0, "checkpoint_interval = 0.5");
    let short = scene(dir, "short.toml", 3.0, "");
    killed_after_checkpoint(dir, &long, "r", 1000);
    // A baseline at the target is refused while the checkpoint waits (it used to go ahead) ...
    let out = peribridge(dir, &["baseline", "--quiet", "--out", "r", short.to_str().unwrap()]);
    let waiting = ["an interrupted run is waiting in ./.r.partial", "`peribridge run --resume r`", "--force"];
    assert_exit(&out, 2, &waiting, "baseline over a waiting checkpoint");
    assert!(!dir.join("r").exists() && dir.join(".r.partial/checkpoint.json").is_file());
    // ... and made with --force, after the interruption, leaving the checkpoint.
    let out = peribridge(dir, &["baseline", "--quiet", "--force", "--out", "r", short.to_str().unwrap()]);
    assert_exit(&out, 0, &[], "baseline --force at the target");
    let before = std::fs::read(dir.join("r/summary.json")).unwrap();
    let out = peribridge(dir, &["run", "--quiet", "--resume", "r"]);
    assert_exit(&out, 2, &["r exists, and this run was started without --force", "move it away"], "resume over a newer run");
    assert_eq!(std::fs::read(dir.join("r/summary.json")).unwrap(), before, "the newer run is untouched");
    assert!(dir.join(".r.partial/checkpoint.json").is_file(), "the checkpoint is kept");
    std::fs::remove_dir_all(dir.join("r")).unwrap();

    // The marker edited to "complete": there is no summary, so it is still a checkpoint to resume.
    set_marker(&dir.join(".r.partial"), true);
    let out = peribridge(dir, &["run", "--quiet", "--resume", "r"]);
    assert_exit(&out, 0, &[], "resume with an edited marker");
    assert!(dir.join("r/summary.json").is_file() && !dir.join(".r.partial").exists());

    // A FIFO as a run directory's marker: refused at once, not read.
    std::fs::create_dir(dir.join("f")).unwrap();
    assert!(Command::new("mkfifo").arg(dir.join("f/peribridge-run.json")).status().unwrap().success());
    let t0 = Instant::now();
    let out = peribridge(dir, &["baseline", "--quiet", "--force", "--out", "f", short.to_str().unwrap()]);
    assert_exit(&out, 2, &["not a peribridge run directory"], "--force over a FIFO marker");
    assert!(t0.elapsed() < Duration::from_secs(10), "hung on the FIFO");

    // `--out r/.`: refused up front, the finished run kept.
    let out = peribridge(dir, &["baseline", "--quiet", "--force", "--out", "r/.", short.to_str().unwrap()]);
    assert_exit(&out, 2, &["name the run directory itself"], "--out r/.");
    assert!(dir.join("r/summary.json").is_file());
}

/// The hardening issue, item 2: a link planted where peribridge keeps its lock, a replaced run
/// or a partial directory is not followed: not written through, not moved into place, not
/// deleted through.
#[test]
fn nothing_peribridge_creates_moves_or_deletes_follows_a_planted_link() {
    use std::os::unix::fs::symlink;
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let s = scene(dir, "scene.toml", 3.0, "");
    std::fs::write(dir.join("victim"), "mine").unwrap();
    for d in ["keep_old", "keep_partial", "keep_resumable"] {
        std::fs::create_dir(dir.join(d)).unwrap();
        std::fs::write(dir.join(d).join("data"), "mine").unwrap();
    }
    let intact = || {
        assert_eq!(std::fs::read_to_string(dir.join("victim")).unwrap(), "mine", "the victim file was written");
        for d in ["keep_old", "keep_partial", "keep_resumable"] {
            assert_eq!(std::fs::read_to_string(dir.join(d).join("data")).unwrap(), "mine", "{d} was changed");
        }
    };
    let is_link = |name: &str| std::fs::symlink_metadata(dir.join(name)).is_ok_and(|m| m.file_type().is_symlink());

    // The lock: used to be truncated and given peribridge's PID.
    symlink("victim", dir.join(".r.lock")).unwrap();
    let out = peribridge(dir, &["export", "scene.toml", "--out", "r"]);
    assert_exit(&out, 2, &["./.r.lock", "symbolic link", "remove it"], "a linked lock");
    intact();
    assert!(is_link(".r.lock") && !dir.join("r").exists());
    std::fs::remove_file(dir.join(".r.lock")).unwrap();

    // A replaced run aside, of a dead process: used to be moved into place as the run directory.
    let old = format!(".r.old-{DEAD}");
    symlink("keep_old", dir.join(&old)).unwrap();
    let out = peribridge(dir, &["export", "scene.toml", "--out", "r"]);
    assert_exit(&out, 0, &[&format!("left ./{old} alone"), "symbolic link"], "a linked old run");
    intact();
    assert!(is_link(&old) && !is_link("r") && dir.join("r/in.lammps").is_file());

    // A partial directory of a dead process: left alone, its link's target untouched.
    let partial = format!(".q.partial-{DEAD}");
    symlink("keep_partial", dir.join(&partial)).unwrap();
    let out = peribridge(dir, &["export", "scene.toml", "--out", "q"]);
    assert_exit(&out, 0, &[&format!("left ./{partial} alone")], "a linked partial directory");
    intact();
    assert!(is_link(&partial));

    // The resumable run's partial directory: refused by a run and a resume, not removed.
    symlink("keep_resumable", dir.join(".p.partial")).unwrap();
    for args in [&["run", "--quiet", "--out", "p", s.to_str().unwrap()][..], &["run", "--quiet", "--resume", "p"]] {
        let out = peribridge(dir, args);
        assert_exit(&out, 2, &["./.p.partial", "symbolic link", "remove it"], &args.join(" "));
        intact();
        assert!(is_link(".p.partial") && !dir.join("p").exists());
    }
}

/// What a second round of outside testing planted: links inside a resumable run's partial
/// directory (LAMMPS appended its log to a linked file on resume; a hard-linked summary.json
/// was overwritten), a hard link or FIFO where the lock belongs (given the pid), links where
/// `overlay --force` draws its figures (drawn through), and a file named like a replaced run
/// (moved into place as the run directory). None may write, move or truncate what it points to.
#[test]
fn no_link_planted_in_or_beside_a_run_directory_is_written_through() {
    use std::os::unix::fs::symlink;
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    std::fs::write(dir.join("victim"), "mine").unwrap();
    let intact = |what: &str| assert_eq!(std::fs::read_to_string(dir.join("victim")).unwrap(), "mine", "{what}: the victim was written");

    // Inside a checkpointed partial directory.
    let s = scene(dir, "long.toml", 30.0, "checkpoint_interval = 0.6");
    killed_after_checkpoint(dir, &s, "cp", 600);
    for (name, hard) in [("log.lammps", false), ("energy.csv", true)] {
        let planted = dir.join(".cp.partial").join(name);
        let _ = std::fs::remove_file(&planted);
        if hard {
            std::fs::hard_link(dir.join("victim"), &planted).unwrap();
        } else {
            symlink(dir.join("victim"), &planted).unwrap();
        }
        let out = peribridge(dir, &["run", "--quiet", "--resume", "cp"]);
        let kind = if hard { "hard link" } else { "symbolic link" };
        assert_exit(&out, 2, &[name, kind, "remove it"], &format!("a {kind} as {name}"));
        intact(name);
        std::fs::remove_file(&planted).unwrap();
    }

    // The lock, a hard link and then a FIFO.
    let s = scene(dir, "scene.toml", 3.0, "");
    std::fs::hard_link(dir.join("victim"), dir.join(".h.lock")).unwrap();
    let out = peribridge(dir, &["baseline", "--quiet", "--out", "h", s.to_str().unwrap()]);
    assert_exit(&out, 2, &[".h.lock", "hard link", "remove it"], "a hard-linked lock");
    intact("the lock");
    let fifo = dir.join(".f.lock");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let out = peribridge(dir, &["baseline", "--quiet", "--out", "f", s.to_str().unwrap()]);
    assert_exit(&out, 2, &[".f.lock", "not a regular file"], "a FIFO as the lock");

    // A directory as the lock, and a user's directory named like a dead run's partial one.
    std::fs::create_dir(dir.join(".d.lock")).unwrap();
    let out = peribridge(dir, &["baseline", "--quiet", "--out", "d", s.to_str().unwrap()]);
    assert_exit(&out, 2, &[".d.lock", "not a regular file"], "a directory as the lock");
    let mine = dir.join(format!(".u.partial-{DEAD}"));
    std::fs::create_dir(&mine).unwrap();
    std::fs::write(mine.join("junk"), "mine").unwrap();
    let out = peribridge(dir, &["baseline", "--quiet", "--out", "u", s.to_str().unwrap()]);
    assert_exit(&out, 0, &["left", "not a directory of a peribridge run"], "a user's directory named like a partial one");
    assert_eq!(std::fs::read_to_string(mine.join("junk")).unwrap(), "mine", "a user's directory was removed");

    // A file named like a replaced run of a dead process: left alone, not moved into place.
    std::fs::write(dir.join(format!(".o.old-{DEAD}")), "not a run").unwrap();
    let out = peribridge(dir, &["baseline", "--quiet", "--out", "o", s.to_str().unwrap()]);
    assert_exit(&out, 0, &["left", "not a directory of a peribridge run"], "a file as an old run");
    assert!(dir.join("o/summary.json").is_file());

    // Figures drawn into a directory with links where they go.
    let out = peribridge(dir, &["overlay", "--out", "figs", "o"]);
    assert!(out.status.success(), "{}", stderr(&out));
    std::fs::remove_file(dir.join("figs/residual.png")).unwrap();
    symlink(dir.join("victim"), dir.join("figs/residual.png")).unwrap();
    std::fs::remove_file(dir.join("figs/profiles_100.png")).unwrap();
    std::fs::hard_link(dir.join("victim"), dir.join("figs/profiles_100.png")).unwrap();
    let out = peribridge(dir, &["overlay", "--force", "--out", "figs", "o"]);
    assert!(out.status.success(), "{}", stderr(&out));
    intact("overlay");
    assert!(std::fs::symlink_metadata(dir.join("figs/residual.png")).unwrap().file_type().is_file());
}

/// The hardening issue, item 3: `%` and `*` in a run directory's path are LAMMPS's rank and
/// step in its file names; refused before anything is written.
#[test]
fn out_paths_with_characters_lammps_reads_as_rank_or_step_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    scene(dir, "scene.toml", 3.0, "");
    for c in ["%", "*"] {
        let target = format!("x/r{c}");
        for cmd in
            [&["baseline", "--quiet"][..], &["run", "--quiet"], &["rk", "--kh", "0.9"], &["sweep", "--quiet", "--vary", "filter.kind=none"]]
        {
            let what = format!("{} --out {target}", cmd.join(" "));
            let t0 = Instant::now();
            let out = peribridge(dir, &[cmd, &["scene.toml", "--out", &target]].concat());
            assert_exit(&out, 2, &["--out", &format!("'{c}'")], &what);
            assert!(t0.elapsed() < Duration::from_secs(5), "{what}: refused late");
            assert_eq!(entries(dir), ["scene.toml"], "{what}");
        }
    }
}

/// The hardening issue, item 9: bad input exits 2 and writes nothing, and nothing is written
/// into an existing directory without --force.
#[test]
fn bad_input_exits_2_and_overlay_needs_force_for_an_existing_directory() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let s = scene(dir, "scene.toml", 3.0, "");
    // LAMMPS's own thermo computes are not the user's to remove (it used to fail at run time, exit 1).
    for (k, command) in ["uncompute thermo_pe", "uncompute thermo_temp", "compute thermo_press all pressure thermo_temp"].iter().enumerate()
    {
        let text = std::fs::read_to_string(&s).unwrap() + &format!("\n[lammps]\ncommands = [\"{command}\"]\n");
        std::fs::write(dir.join("bad.toml"), text).unwrap();
        let out = peribridge(dir, &["baseline", "--quiet", "--out", &format!("b{k}"), "bad.toml"]);
        assert_exit(&out, 2, &["lammps.commands[0]", command.split(' ').nth(1).unwrap(), "LAMMPS's own"], command);
        std::fs::remove_file(dir.join("bad.toml")).unwrap();
        assert_eq!(entries(dir), ["scene.toml"], "{command}");
    }
    // bench pd --json onto a directory: refused before the benchmark (it used to run it first).
    std::fs::create_dir(dir.join("j")).unwrap();
    let t0 = Instant::now();
    assert_exit(&peribridge(dir, &["bench", "pd", "--scale", "0.05", "--json", "j"]), 2, &["--json j", "directory"], "--json DIR");
    assert_exit(&peribridge(dir, &["bench", "pd", "--scale", "0.05", "--json", "no/f.json"]), 2, &["--json no/f.json"], "--json in no dir");
    assert!(t0.elapsed() < Duration::from_secs(5), "--json refused late");
    std::fs::remove_dir(dir.join("j")).unwrap();

    // overlay into an existing directory, e.g. a run's: only with --force.
    assert_exit(&peribridge(dir, &["baseline", "--quiet", "--out", "b", "scene.toml"]), 0, &[], "baseline");
    let before = entries(&dir.join("b"));
    let out = peribridge(dir, &["overlay", "--out", "b", "b"]);
    assert_exit(&out, 2, &["--out b exists", "--force"], "overlay onto a run");
    assert_eq!(entries(&dir.join("b")), before, "overlay wrote into an existing directory");
    assert_exit(&peribridge(dir, &["overlay", "--out", "figs", "b"]), 0, &[], "overlay into a new directory");
    assert_exit(&peribridge(dir, &["overlay", "--out", "figs", "b"]), 2, &["--out figs exists"], "overlay again");
    assert_exit(&peribridge(dir, &["overlay", "--force", "--out", "figs", "b"]), 0, &[], "overlay --force");
}

/// The pids of peribridge processes running in `dir`.
fn ranks_in(dir: &Path) -> Vec<u32> {
    let dir = std::fs::canonicalize(dir).unwrap();
    std::fs::read_dir("/proc")
        .unwrap()
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
        .filter(|pid| {
            let exe = std::fs::read_link(format!("/proc/{pid}/exe")).ok();
            exe.is_some_and(|e| e == std::fs::canonicalize(BIN).unwrap())
                && std::fs::read_link(format!("/proc/{pid}/cwd")).is_ok_and(|c| c == dir)
        })
        .collect()
}

/// The hardening issue, item 9: a job of 2 ranks under mpirun killed with SIGKILL used to leave
/// its node's 2 MiB `/dev/shm/mpich_shm_*` (named by MPICH, not by a pid).
#[test]
fn no_mpich_segment_outlives_a_killed_job_of_two_ranks() {
    let mpiexec = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.venv/bin/mpiexec"));
    if !mpiexec.exists() || !Path::new("/dev/shm").is_dir() {
        eprintln!("no .venv/bin/mpiexec or /dev/shm: skipped");
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    scene(dir, "long.toml", 200.0, "checkpoint_interval = 1.0");
    let mut job = Command::new(mpiexec)
        .current_dir(dir)
        .args(["-np", "2", BIN, "run", "--quiet", "--out", "k", "long.toml"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    wait_for("a checkpoint", || checkpoint_step(&dir.join(".k.partial/checkpoint.json")).is_some());
    let ranks = ranks_in(dir);
    assert_eq!(ranks.len(), 2, "two ranks");
    let segments: Vec<String> = ranks
        .iter()
        .flat_map(|pid| {
            std::fs::read_to_string(format!("/proc/{pid}/maps")).unwrap_or_default().lines().map(str::to_string).collect::<Vec<_>>()
        })
        .filter_map(|l| l.split_whitespace().nth(5).filter(|p| p.starts_with("/dev/shm/mpich_shm_")).map(str::to_string))
        .collect();
    assert!(!segments.is_empty(), "the ranks map no MPICH segment");
    // One signal for both: once one rank dies the launcher may end the other before a second
    // kill reaches it (so `kill`'s status says nothing); both must be gone after.
    let pids: Vec<String> = ranks.iter().map(u32::to_string).collect();
    let _ = Command::new("kill").arg("-KILL").args(&pids).status();
    let _ = job.kill();
    job.wait().unwrap();
    wait_for("the ranks to end", || ranks.iter().all(|pid| !Path::new(&format!("/proc/{pid}")).exists()));
    for s in segments {
        assert!(!Path::new(&s).exists(), "{s} outlived the killed job");
    }
}
