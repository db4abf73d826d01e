//! `mpirun -np 2 peribridge …` with the MPICH of the `lammps[mpi]` wheel (src/parallel.rs,
//! src/coupling/ranks.rs, docs/mpi.md): LAMMPS on both ranks, rank 0 alone writing and
//! speaking and stepping the coupled run's continuum, the serial run's figures.
//!
//! Tolerances: the chain's forces and energies are sums of two terms per atom, which LAMMPS's
//! decomposition leaves in the same order, so the 1-D baseline must match bit for bit. In 2-D
//! an atom's six pair terms are summed in another order where its neighbours sit across the
//! ranks' boundary (ghost atoms): round-off of 1e-16 per term, carried linearly by a small
//! pulse over 2 ps, measured 5e-11 of E0; the bound is 1e-9 of E0 on every energy sample.
//! The coupled runs hand T's atoms to rank 0 with their exact bits, so they inherit exactly
//! these round-offs: bit for bit in 1-D (checked also across an interruption on one rank
//! count and its resumption on the other), and the same bound in 2-D.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_peribridge");

fn mpirun() -> PathBuf {
    let lmp = Path::new(env!("PERIBRIDGE_LAMMPS_LMP"));
    let m = lmp.parent().expect("lmp has a directory").join("mpirun");
    assert!(m.is_file(), "no mpirun next to {} (the wheel's MPICH)", lmp.display());
    m
}

/// The tests of this file one at a time: each runs two ranks on the machine's cores, and
/// counts the scratch directories ranks leave in the shared temporary directory.
fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|p| p.into_inner())
}

fn on_two_ranks(args: &[&str]) -> Output {
    Command::new(mpirun()).args(["-np", "2", BIN]).args(args).output().unwrap()
}

fn serial(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn energies(dir: &Path) -> Vec<Vec<f64>> {
    peribridge::output::read_csv(&dir.join("energy.csv")).unwrap().1
}

/// Scratch directories of ranks other than 0 (`peribridge-rank<r>-<pid>` in the temporary
/// directory) left behind.
fn scratch_left() -> usize {
    std::fs::read_dir(std::env::temp_dir())
        .unwrap()
        .filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().starts_with("peribridge-rank"))
        .count()
}

/// `command` (`baseline` or `run`) of each scene serially and on two ranks, both succeeding,
/// rank 0 alone reporting (`report` once in its output), LAMMPS on both ranks; the energies
/// within `bound` of E0 of each other, nothing but the run directories left. Returns the
/// two-rank runs' summaries.
fn serially_and_on_two_ranks(command: &str, report: &str, scenes: &[(&str, f64)]) -> Vec<serde_json::Value> {
    let tmp = tempfile::tempdir().unwrap();
    let before = scratch_left();
    let mut summaries = Vec::new();
    for &(scene, bound) in scenes {
        let (one, two) = (tmp.path().join("one"), tmp.path().join("two"));
        let _ = std::fs::remove_dir_all(&one);
        let _ = std::fs::remove_dir_all(&two);
        let o = serial(&[command, scene, "--quiet", "--out", one.to_str().unwrap()]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        // Without --quiet, which prints no summary: rank 0's must come once.
        let o = on_two_ranks(&[command, scene, "--out", two.to_str().unwrap()]);
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "{scene}: {}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(out.matches(report).count(), 1, "{scene}: one rank reports: {out}");
        let log = std::fs::read_to_string(two.join("log.lammps")).unwrap();
        assert!(log.contains("on 2 procs"), "{scene}: LAMMPS did not run on both ranks");
        let worst = worst_difference(&one, &two);
        eprintln!("{command} {scene}: largest energy difference, 2 ranks against 1: {worst:.2e} of E0");
        assert!(worst <= bound, "{scene}: {worst} of E0 (bound {bound})");
        summaries.push(serde_json::from_str(&std::fs::read_to_string(two.join("summary.json")).unwrap()).unwrap());
    }
    assert_eq!(scratch_left(), before, "a rank's scratch directory was left behind");
    let left: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left.len(), 2, "only the two run directories: {left:?}");
    summaries
}

fn worst_difference(one: &Path, two: &Path) -> f64 {
    let (a, b) = (energies(one), energies(two));
    assert_eq!(a.len(), b.len());
    let e0 = a[0][4];
    a.iter().zip(&b).flat_map(|(x, y)| x.iter().zip(y).skip(1).map(|(p, q)| (p - q).abs() / e0)).fold(0.0, f64::max)
}

#[test]
fn baselines_on_two_ranks_give_the_serial_figures_with_one_writer() {
    let _one = one_at_a_time();
    serially_and_on_two_ranks("baseline", "baseline run of", &[("configs/wave1d.toml", 0.0), ("configs/wave2d-small.toml", 1e-9)]);
}

/// Refusals come once, with the serial run's exit code, and leave nothing: bad input, a
/// command that launches mpirun itself, and a refusal only rank 0 can make (its run directory
/// exists; the other ranks write elsewhere), which once left rank 1 waiting in LAMMPS's open.
#[test]
fn refusals_under_mpirun_come_once_with_nothing_left() {
    let _one = one_at_a_time();
    let tmp = tempfile::tempdir().unwrap();
    let taken = tmp.path().join("taken");
    std::fs::create_dir(&taken).unwrap();
    std::fs::write(taken.join("mine"), "").unwrap();
    for (args, says, out) in [
        (vec!["baseline", "tests/bad_scenes/negative_a0.toml"], "lattice.a0", tmp.path().join("x")),
        (vec!["bench", "scaling", "--scene", "configs/wave1d.toml", "--out"], "measures its own runs", tmp.path().join("x")),
        (vec!["baseline", "configs/wave1d.toml"], "exists", taken.clone()),
        (vec!["run", "configs/wave1d.toml"], "exists", taken.clone()),
    ] {
        let mut all = args.clone();
        if all.last() != Some(&"--out") {
            all.extend(["--quiet", "--out"]);
        }
        all.push(out.to_str().unwrap());
        let t0 = std::time::Instant::now();
        let o = on_two_ranks(&all);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.matches("peribridge: error").count(), 1, "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(t0.elapsed().as_secs_f64() < 15.0, "{args:?}: the ranks did not stop together");
        assert!(out == taken || !out.exists());
    }
    assert!(taken.join("mine").exists(), "the existing directory was touched");
}

/// A scene file in `dir`: `configs/wave1d.toml` with `edit` applied to its text.
fn wave1d_with(dir: &Path, name: &str, edit: impl Fn(String) -> String) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, edit(std::fs::read_to_string("configs/wave1d.toml").unwrap())).unwrap();
    path
}

/// The coupled runs on two ranks: wave1d bit for bit, wave2d-small within the baseline's
/// round-off bound; one writer, one report, the traffic recorded, nothing left behind.
#[test]
fn coupled_runs_on_two_ranks_give_the_serial_figures() {
    let _one = one_at_a_time();
    let summaries = serially_and_on_two_ranks("run", "plots:", &[("configs/wave1d.toml", 0.0), ("configs/wave2d-small.toml", 1e-9)]);
    for summary in summaries {
        let mpi = &summary["metrics"]["mpi"];
        eprintln!("traffic {mpi}");
        assert_eq!(mpi["ranks"], 2, "{mpi}");
        assert_eq!(mpi["messages_per_step"], 2.0, "one message each way per step: {mpi}");
    }
}

/// Interrupted on one rank count and resumed on the other, both ways, the run is the
/// uninterrupted serial one bit for bit; one killed once complete is put in place. SIGINT goes to the launcher (which passes it on) once
/// the first checkpoint is there, so the run is mid-way when it arrives.
#[test]
fn a_run_interrupted_on_n_ranks_resumes_on_m() {
    let _one = one_at_a_time();
    let tmp = tempfile::tempdir().unwrap();
    let scene = wave1d_with(tmp.path(), "ck.toml", |t| t.replacen("[output]", "[output]\ncheckpoint_interval = 2.0", 1));
    let whole = tmp.path().join("whole");
    assert!(serial(&["run", scene.to_str().unwrap(), "--quiet", "--out", whole.to_str().unwrap()]).status.success());
    for (start, resume) in [(2, 1), (1, 2)] {
        let out = tmp.path().join(format!("from{start}"));
        let mut cmd = if start == 2 { Command::new(mpirun()) } else { Command::new(BIN) };
        if start == 2 {
            cmd.args(["-np", "2", BIN]);
        }
        let mut child = cmd.args(["run", scene.to_str().unwrap(), "--quiet", "--out", out.to_str().unwrap()]).spawn().unwrap();
        let first = tmp.path().join(format!(".from{start}.partial/checkpoint.json"));
        let t0 = std::time::Instant::now();
        while !first.exists() && t0.elapsed().as_secs() < 60 {
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
        assert_eq!(child.wait().unwrap().code(), Some(130), "from {start} rank(s): not interrupted");
        std::fs::copy(&first, tmp.path().join("checkpoint.json")).unwrap();
        let args = ["run", "--resume", out.to_str().unwrap(), "--quiet"];
        let o = if resume == 2 { on_two_ranks(&args) } else { serial(&args) };
        assert!(o.status.success(), "resumed on {resume}: {}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(worst_difference(&whole, &out), 0.0, "{start} → {resume} ranks: not the serial run");
    }
    // Killed once complete, its checkpoint not yet removed: rank 0 puts the run in place, and
    // the other ranks, which follow rank 0's verdict, continue nothing (they used to look for
    // themselves, and refused the target rank 0 had just put there: exit 2).
    let (done, partial) = (tmp.path().join("done"), tmp.path().join(".done.partial"));
    std::fs::create_dir(&partial).unwrap();
    for e in std::fs::read_dir(&whole).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), partial.join(e.file_name())).unwrap();
    }
    std::fs::copy(tmp.path().join("checkpoint.json"), partial.join("checkpoint.json")).unwrap();
    let o = on_two_ranks(&["run", "--resume", done.to_str().unwrap(), "--quiet"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert_eq!(err.matches("put in place").count(), 1, "{err}");
    assert!(!partial.exists() && !done.join("checkpoint.json").exists());
    assert_eq!(worst_difference(&whole, &done), 0.0);
}

/// A blow-up of M on rank 0 stops every rank at the same step, with the serial diagnosis,
/// once, and no directory.
#[test]
fn a_blow_up_on_rank_0_stops_all_ranks_with_its_diagnosis() {
    let _one = one_at_a_time();
    let tmp = tempfile::tempdir().unwrap();
    let scene = wave1d_with(tmp.path(), "blow.toml", |t| {
        let t = t.replace("macro_step = 0.006", "macro_step = 0.2");
        let t = t.replace("profiles = [2250, 5000]", "profiles = [10]");
        t.replacen("energy_interval = 0.03", "energy_interval = 0.2", 1)
    });
    let out = tmp.path().join("b");
    let o = on_two_ranks(&["run", scene.to_str().unwrap(), "--quiet", "--force", "--out", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.matches("peribridge: error").count(), 1, "{err}");
    assert!(err.contains("blew up") && err.contains("point 1"), "{err}");
    let left: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left.len(), 1, "only the scene file: {left:?}");
}

/// A pure-PD run opens LAMMPS (its material check) on every rank's world: every rank runs it,
/// as the serial run does (it once hung with rank 0 alone in LAMMPS's open). A failure only
/// rank 1 meets (its scratch directory cannot be made) is said once, by rank 1, with the
/// reason, where rank 0 has nothing to say.
#[test]
fn a_pure_pd_run_and_a_failure_of_rank_1_alone_end_the_job_with_their_message() {
    let _one = one_at_a_time();
    let tmp = tempfile::tempdir().unwrap();
    let (one, two) = (tmp.path().join("one"), tmp.path().join("two"));
    assert!(serial(&["run", "configs/wave1d-pd.toml", "--quiet", "--out", one.to_str().unwrap()]).status.success());
    let o = on_two_ranks(&["run", "configs/wave1d-pd.toml", "--quiet", "--out", two.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(worst_difference(&one, &two), 0.0);
    let out = tmp.path().join("x");
    let o = Command::new(mpirun())
        .args(["-np", "2", BIN, "run", "configs/wave2d-small.toml", "--quiet", "--out", out.to_str().unwrap()])
        .env("TMPDIR", "/proc")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.matches("peribridge: error").count(), 1, "{err}");
    assert!(err.contains("(rank 1)") && err.contains("TMPDIR"), "{err}");
    assert!(!out.exists());
}

/// An `mpirun` of another MPI starts singletons that each see a world of one: refused, not run
/// twice. Its launcher's environment (Open MPI's) is what tells them apart.
#[test]
fn an_mpirun_of_another_mpi_is_caught() {
    let _one = one_at_a_time();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("x");
    let child = Command::new(BIN)
        .args(["baseline", "configs/wave1d.toml", "--quiet", "--out", out.to_str().unwrap()])
        .env("OMPI_COMM_WORLD_RANK", "0")
        .env("OMPI_COMM_WORLD_SIZE", "2")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let segment = format!("mpich_shm_{:x}_", child.id());
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    let left = std::fs::read_dir("/dev/shm")
        .map_or(0, |d| d.filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().starts_with(&segment)).count());
    assert_eq!(left, 0, "the singleton left its MPICH segment {segment}* in /dev/shm");
    assert!(err.contains("rank 0 of 2") && err.contains("rank 0 of 1") && err.contains("another MPI"), "{err}");
    assert!(!out.exists());
}
