//! `mpirun -np N peribridge …` (docs/mpi.md). Every LAMMPS instance is opened on
//! MPI_COMM_WORLD, so LAMMPS runs on all N ranks with its own domain decomposition, and every
//! rank runs the same command, so that LAMMPS's collective calls (open, `run`, gather, scatter)
//! meet. Rank 0 alone writes the run directory and speaks: the other ranks write into a scratch
//! directory of their own, removed when they end, with their standard output and error sent to
//! /dev/null. The rank is read from the launcher's environment before anything opens (a run
//! directory is claimed before LAMMPS starts), and checked against LAMMPS's own communicator
//! when LAMMPS opens: an `mpirun` of another MPI than the one LAMMPS links starts N singletons,
//! which is refused with a message rather than run N times.

use std::path::{Path, PathBuf};

/// This process's rank and the job's size as its launcher set them: MPICH's Hydra (`PMI_RANK`,
/// `PMI_SIZE`), Open MPI (`OMPI_COMM_WORLD_*`), PMIx (`PMIX_RANK`, with the size from
/// `OMPI_COMM_WORLD_SIZE`); (0, 1) without a launcher.
pub fn launcher() -> (usize, usize) {
    let var = |name: &str| std::env::var(name).ok().and_then(|v| v.trim().parse::<usize>().ok());
    let rank = var("PMI_RANK").or_else(|| var("OMPI_COMM_WORLD_RANK")).or_else(|| var("PMIX_RANK")).unwrap_or(0);
    let size = var("PMI_SIZE").or_else(|| var("OMPI_COMM_WORLD_SIZE")).unwrap_or(1).max(1);
    (rank, size)
}

/// Whether this process writes the run directory and prints: rank 0.
pub fn is_writer() -> bool {
    launcher().0 == 0
}

/// Where a rank other than 0 writes what rank 0 writes at `target`: its own directory under
/// the system's temporary directory (removed by [`Scratch`]'s drop).
pub struct Scratch {
    root: PathBuf,
}

impl Scratch {
    pub fn new() -> std::io::Result<Self> {
        let (rank, _) = launcher();
        let root = std::env::temp_dir().join(format!("peribridge-rank{rank}-{}", std::process::id()));
        std::fs::create_dir_all(&root)?;
        Ok(Scratch { root })
    }

    /// The stand-in for `target` (its last component, inside the scratch directory).
    pub fn stand_in(&self, target: &Path) -> PathBuf {
        self.root.join(target.file_name().unwrap_or_else(|| std::ffi::OsStr::new("run")))
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.root);
    }
}

/// This process's standard error as it was before [`silence`].
static SAVED_STDERR: std::sync::OnceLock<std::fs::File> = std::sync::OnceLock::new();

/// Sends this process's standard output and error to /dev/null (ranks other than 0), keeping
/// the standard error for [`say`].
pub fn silence() -> std::io::Result<()> {
    let null = std::fs::OpenOptions::new().write(true).open("/dev/null")?;
    let _ = SAVED_STDERR.set(std::fs::File::from(rustix::io::dup(std::io::stderr())?));
    rustix::stdio::dup2_stdout(&null)?;
    rustix::stdio::dup2_stderr(&null)?;
    Ok(())
}

/// Writes `line` to the standard error this process started with, silenced or not: a rank
/// other than 0 says why it failed when rank 0 cannot.
pub fn say(line: &str) {
    use std::io::Write;
    match SAVED_STDERR.get() {
        Some(mut f) => {
            let _ = writeln!(f, "{line}");
        }
        None => eprintln!("{line}"),
    }
}

/// Under a launcher, the threads of this rank's continuum (rayon's pool): the node's cores
/// shared among the ranks on it (`MPI_LOCALNRANKS` of MPICH's Hydra,
/// `OMPI_COMM_WORLD_LOCAL_SIZE` of Open MPI), so that rank 0's M does not take the cores
/// the other ranks' LAMMPS runs on. `RAYON_NUM_THREADS`, if set, decides instead.
pub fn share_cores() {
    if std::env::var_os("RAYON_NUM_THREADS").is_some() {
        return;
    }
    let var = |name: &str| std::env::var(name).ok().and_then(|v| v.trim().parse::<usize>().ok());
    let Some(local) = var("MPI_LOCALNRANKS").or_else(|| var("OMPI_COMM_WORLD_LOCAL_SIZE")) else { return };
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let _ = rayon::ThreadPoolBuilder::new().num_threads((cores / local.max(1)).max(1)).build_global();
}
