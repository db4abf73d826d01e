//! `peribridge bench …`: speed and memory measured against a yardstick run in the same process
//! (DESIGN.md section 7 gives the figures these replace).

pub mod coupling;
pub mod material;
pub mod pd;
pub mod scaling;
