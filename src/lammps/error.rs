//! Typed errors of the LAMMPS binding.

/// An error reported by LAMMPS or by the binding around it.
#[derive(Debug, thiserror::Error)]
pub enum LammpsError {
    /// LAMMPS reported an error while executing `command`; `message` is LAMMPS's own text.
    #[error("LAMMPS error in `{command}`: {message}")]
    Command { command: String, message: String },
    /// `lammps_open_no_mpi` failed.
    #[error("LAMMPS could not be opened: {0}")]
    Open(String),
    /// The integer sizes of the LAMMPS library differ from those the bindings were built for.
    #[error("LAMMPS was built with {setting} of {actual} bytes, the bindings expect {expected}; rebuild peribridge against this LAMMPS (LAMMPS_BIGBIG)")]
    IntSize { setting: &'static str, actual: i32, expected: usize },
    /// A Rust callback of `fix external` failed or panicked during `command`.
    #[error("callback of fix {fix} failed during `{command}` at step {step}: {message}")]
    Callback { fix: String, command: String, step: i64, message: String },
    /// The caller passed something LAMMPS cannot take (an interior NUL, a mismatched length…).
    #[error("invalid argument to LAMMPS: {0}")]
    Argument(String),
    /// Under mpirun: another rank stopped (failed, or ended without LAMMPS) before this one's
    /// LAMMPS opened; that rank says why, if it failed.
    #[error("another rank ended before LAMMPS opened")]
    OtherRankStopped,
    /// peribridge's own MPI calls (src/lammps/mpi.rs) failed, or use another MPI than LAMMPS.
    #[error("MPI: {0}")]
    Mpi(String),
    /// Validation of a LAMMPS input in a child `lmp` process failed.
    #[error("LAMMPS (child lmp) rejected the input: {message}")]
    Child { message: String },
}
