//! Typed indices of the coupled step: a cell of T, an atom of LAMMPS's local arrays at one
//! call, a point of M. Each indexes only what it names, so a cell cannot be used where a point
//! is meant; serialised as the bare number (checkpoints).

/// A cell of the transition zone, by its place in the zone.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
#[serde(transparent)]
pub struct CellId(pub usize);

/// An atom of LAMMPS's local arrays at one callback ([`crate::lammps::ExternalStep`]'s index);
/// valid until LAMMPS re-orders its atoms.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LocalIx(pub usize);

/// A point of M's body.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct PointIx(pub usize);
