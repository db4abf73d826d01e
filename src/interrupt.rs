//! SIGINT and SIGTERM. The first sets a flag that long commands poll at their stops between
//! LAMMPS `run`s: a coupled run checkpoints and says how to resume, a baseline or a sweep
//! removes its partial directory. A second signal ends the process at once, with status 130.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

/// A command stopped by SIGINT or SIGTERM (exit status 130); the message says what was kept.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Interrupted(pub String);

/// The flag, with the handlers installed on first use.
fn flag() -> &'static Arc<AtomicBool> {
    static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            // Handlers run in the order registered: the shutdown sees the flag as the previous
            // signal left it. If registration fails, the signal keeps its default action.
            let _ = signal_hook::flag::register_conditional_shutdown(sig, 130, Arc::clone(&flag));
            let _ = signal_hook::flag::register(sig, Arc::clone(&flag));
        }
        flag
    })
}

/// Installs the handlers: from here on a first signal only sets the flag.
pub fn install() {
    flag();
}

/// Whether a signal has arrived since [`install`].
pub fn requested() -> bool {
    flag().load(Ordering::Relaxed)
}

/// Whether a signal has arrived on any rank of `lmp`'s job: every rank must call it at the
/// same stop (under `mpirun` the ranks get the signal at different moments, and must stop at
/// one step together); one rank alone asks nothing of MPI.
pub fn requested_on_any(lmp: &crate::lammps::Lammps) -> crate::lammps::Result<bool> {
    lmp.world()?.any(requested())
}

/// Whether `e` is an [`Interrupted`].
pub fn is(e: &anyhow::Error) -> bool {
    e.downcast_ref::<Interrupted>().is_some()
}

/// `e`, an interruption restated for a command that keeps nothing of the runs it makes (the
/// R(k) and speed–accuracy sweeps): `what` says where it stopped. Other errors pass as they are.
pub fn restate(e: anyhow::Error, what: &str) -> anyhow::Error {
    if is(&e) {
        Interrupted(format!("interrupted {what}; a sweep is not resumable, and nothing of it was kept")).into()
    } else {
        e
    }
}
