//! Multiscale micromorphic MD (MMMD) supercells of the transition zone (Sec. 2.1, Eqs. 1,
//! 12–18; docs/design.md section 2, "MMMD supercells").
//!
//! A cell's atoms sit at x_i = r + φ S_i. As printed, the paper's decomposition is redundant
//! and its equations count the mean and affine forces twice. Here the two constraints that make
//! it MD are imposed exactly: Σ m_i S_i = 0 (r is the centre of mass) and J = Σ m_i S_i ⊗ S_i
//! stays J⁰. In 2-D and 3-D a third condition fixes the gauge: Σ m_i Ṡ_i ⊗ S_i = 0, so the
//! cell's rotation rate lives in φ̇, not in S. With these constraints the kinetic energy of
//! Eq. (12) becomes ½ M ṙ² + ½ φ̇ J : φ̇ + ½ Σ m_i |φ Ṡ_i|², the true one. The equations of
//! motion, with f_i the *total* LAMMPS force on atom i, are
//!   M r̈ = Σ f_i,
//!   φ̈ J = Σ f_i ⊗ S_i + φ Σ m_i Ṡ_i ⊗ Ṡ_i   (Eqs. 15, 17, 18 with "·" for ":"),
//!   S̈_i = φ⁻¹ (f_i / m_i − r̈ − φ̈ S_i − 2 φ̇ Ṡ_i),
//! and the last is Eq. (16), m_i C S̈_i = φᵀ f_i − m_i Ċ Ṡ_i, with the constraint forces
//! written in closed form. A free block of cells therefore moves exactly as the atoms would.

pub mod absorber;
pub mod cell;
pub mod gear;

pub use absorber::{Absorber, Absorber2, Damper};
pub use cell::Supercell;
