//! `mpirun -np 2 peribridge …` with the MPICH of the `lammps[mpi]` wheel (src/parallel.rs,
//! docs/mpi.md): LAMMPS on both ranks, rank 0 alone writing and speaking, the serial run's
//! figures.
//!
//! Tolerances: the chain's forces and energies are sums of two terms per atom, which LAMMPS's
//! decomposition leaves in the same order, so the 1-D baseline must match bit for bit. In 2-D
//! an atom's six pair terms are summed in another order where its neighbours sit across the
//! ranks' boundary (ghost atoms): round-off of 1e-16 per term, carried linearly by a small
//! pulse over 2 ps, measured 5e-11 of E0; the bound is 1e-9 of E0 on every energy sample.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_peribridge");

fn mpirun() -> PathBuf {
    let lmp = Path::new(env!("PERIBRIDGE_LAMMPS_LMP"));
    let m = lmp.parent().expect("lmp has a directory").join("mpirun");
    assert!(m.is_file(), "no mpirun next to {} (the wheel's MPICH)", lmp.display());
    m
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

#[test]
fn baselines_on_two_ranks_give_the_serial_figures_with_one_writer() {
    let tmp = tempfile::tempdir().unwrap();
    let before = scratch_left();
    for (scene, bound) in [("configs/wave1d.toml", 0.0), ("configs/wave2d-small.toml", 1e-9)] {
        let (one, two) = (tmp.path().join("one"), tmp.path().join("two"));
        let _ = std::fs::remove_dir_all(&one);
        let _ = std::fs::remove_dir_all(&two);
        let o = serial(&["baseline", scene, "--quiet", "--out", one.to_str().unwrap()]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let o = on_two_ranks(&["baseline", scene, "--quiet", "--out", two.to_str().unwrap()]);
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "{scene}: {}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(out.matches("baseline run of").count(), 1, "{scene}: one rank reports: {out}");
        let log = std::fs::read_to_string(two.join("log.lammps")).unwrap();
        assert!(log.contains("on 2 procs"), "{scene}: LAMMPS did not run on both ranks");
        let (a, b) = (energies(&one), energies(&two));
        assert_eq!(a.len(), b.len());
        let e0 = a[0][4];
        let worst = a.iter().zip(&b).flat_map(|(x, y)| x.iter().zip(y).skip(1).map(|(p, q)| (p - q).abs() / e0)).fold(0.0, f64::max);
        eprintln!("{scene}: largest energy difference, 2 ranks against 1: {worst:.2e} of E0");
        assert!(worst <= bound, "{scene}: {worst} of E0 (bound {bound})");
    }
    assert_eq!(scratch_left(), before, "a rank's scratch directory was left behind");
    let left: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left.len(), 2, "only the two run directories: {left:?}");
}

/// Refusals come once, with the serial run's exit code, and leave nothing: bad input, and a
/// coupled run (serial so far).
#[test]
fn refusals_under_mpirun_come_once_with_nothing_left() {
    let tmp = tempfile::tempdir().unwrap();
    for (args, says) in
        [(vec!["baseline", "tests/bad_scenes/negative_a0.toml"], "lattice.a0"), (vec!["run", "configs/wave1d.toml"], "serial so far")]
    {
        let out = tmp.path().join("x");
        let mut all = args.clone();
        all.extend(["--quiet", "--out", out.to_str().unwrap()]);
        let o = on_two_ranks(&all);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.matches("peribridge: error").count(), 1, "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(!out.exists());
    }
}

/// An `mpirun` of another MPI starts singletons that each see a world of one: refused, not run
/// twice. Its launcher's environment (Open MPI's) is what tells them apart.
#[test]
fn an_mpirun_of_another_mpi_is_caught() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("x");
    let o = Command::new(BIN)
        .args(["baseline", "configs/wave1d.toml", "--quiet", "--out", out.to_str().unwrap()])
        .env("OMPI_COMM_WORLD_RANK", "0")
        .env("OMPI_COMM_WORLD_SIZE", "2")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("rank 0 of 2") && err.contains("rank 0 of 1") && err.contains("another MPI"), "{err}");
    assert!(!out.exists());
}
