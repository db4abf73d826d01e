//! `peribridge bench …`: speed and memory measured against a yardstick run in the same process
//! (docs/design.md section 5).

pub mod coupling;
pub mod material;
pub mod pd;
pub mod scaling;
