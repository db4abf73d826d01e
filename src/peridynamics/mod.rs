//! Cauchy–Born state-based correspondence peridynamics (Sec. 2.2; docs/design.md section 2):
//! one dimension-generic implementation for the chain, the triangular super-lattice and simple
//! cubic grids.

pub mod body;
pub mod grid;
pub mod integrate;
pub mod material;

pub use body::{BuildError, Influence, PdBody, PdOptions};
pub use integrate::{guard, max_frequency, stable_step, verlet_step, BlowUp};
pub use material::{CauchyBorn, Material};
