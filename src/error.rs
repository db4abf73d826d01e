//! The two kinds of failure the command line tells apart: bad input (exit code 2, nothing
//! written) and a run that failed (exit code 1).

/// The input — scene, potential, LAMMPS commands — cannot be run; the message says why.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

impl InputError {
    /// `e` as bad input; an `anyhow::Error` keeps its whole chain of causes (`{:#}`), so that
    /// "creating DIR" still says why the OS refused.
    pub fn from(e: impl std::fmt::Display) -> anyhow::Error {
        InputError(format!("{e:#}")).into()
    }
}
