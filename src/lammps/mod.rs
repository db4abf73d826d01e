//! Safe binding to the LAMMPS C library (`library.h`), the only `unsafe` code in the crate.
//!
//! * [`Lammps`] owns one LAMMPS instance: opened with arguments, closed on drop.
//! * Every call goes through one checked path: `lammps_has_error` →
//!   `lammps_get_last_error_message` → [`LammpsError`], so a LAMMPS error (built with
//!   exceptions, as the PyPI wheel is) comes back as a Rust error carrying LAMMPS's message.
//! * Per-atom arrays are lent as [`AtomArrays`] for the lifetime of a `&mut Lammps` borrow, so
//!   no command (which may re-neighbour and move the arrays) can run while they are held.
//! * `fix external … pf/callback` takes a Rust closure ([`Lammps::set_external_callback`]); the
//!   closure is kept alive as long as the instance, panics are caught in the trampoline and
//!   reported when the command that ran it returns.
//! * [`World`]: peribridge's own MPI calls, on LAMMPS's communicator and its MPI.
//!
//! (`unsafe` is allowed for this module alone, where `lib.rs` declares it.)

mod atoms;
mod child;
mod error;
mod external;
mod handle;
mod mpi;
#[allow(non_upper_case_globals, non_camel_case_types, non_snake_case, dead_code, clippy::all)]
mod sys {
    include!(concat!(env!("OUT_DIR"), "/lammps_bindings.rs"));
}

pub use atoms::AtomArrays;
pub use child::validate_in_child;
pub use error::LammpsError;
pub use external::{CallbackResult, ExternalStep};
pub use handle::{finalize_mpi, BuildInfo, Lammps};
pub use mpi::{finish as finish_mpi_job, rank0s_verdict, start as start_mpi, Ending, World};

/// LAMMPS atom id (`tagint`): 32 bit in the default `-DLAMMPS_SMALLBIG` build.
#[cfg(not(lammps_bigbig))]
pub type Tag = i32;
/// LAMMPS atom id (`tagint`) of a `-DLAMMPS_BIGBIG` build.
#[cfg(lammps_bigbig)]
pub type Tag = i64;

/// Result of a LAMMPS call.
pub type Result<T> = std::result::Result<T, LammpsError>;
