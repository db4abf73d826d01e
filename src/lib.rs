//! peribridge: concurrent multiscale simulation of solids after Tong & Li (2016), with LAMMPS
//! moving the atoms and peribridge the transition zone and the peridynamic far field.
#![deny(unsafe_code)]
// Index loops over 0..3 (and 0..D) are the tensor notation of the paper's equations; the
// iterator forms clippy suggests hide which index is which.
#![allow(clippy::needless_range_loop)]
// The binding module is the one exception: it is the only place that talks to C.
pub mod baseline;
pub mod bench;
pub mod check;
pub mod compare;
pub mod coupling;
pub mod diagnostics;
pub mod dispersion;
pub mod error;
pub mod export;
pub mod files;
pub mod initial;
pub mod interrupt;
#[allow(unsafe_code)]
pub mod lammps;
pub mod lammps_input;
pub mod lattice;
pub mod linalg;
pub mod material;
pub mod md;
pub mod mmmd;
pub mod output;
pub mod parallel;
pub mod peridynamics;
pub mod rk;
pub mod run;
pub mod scene;
pub mod stability;
pub mod sweep;
pub mod tensor;
pub mod units;
