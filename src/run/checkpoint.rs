//! Checkpoints of a coupled run: the whole state at a step boundary — LAMMPS's atoms, every
//! supercell with its rates and the accelerations it will reuse, the PD body with its last
//! forces, the r-RESPA phase, the step counter and the diagnostics so far — so that a killed run
//! continues bit for bit (`peribridge run --resume`). JSON with round-trip floats; written to a
//! temporary file and renamed, so a kill never leaves a torn checkpoint.

use std::path::Path;

use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};

use crate::coupling::macro_side::MacroState;
use crate::coupling::zone::ZoneState;
use crate::diagnostics::EnergySample;
use crate::error::InputError;
use crate::scene::Scene;

/// The checkpoint format this build reads.
pub const CHECKPOINT_VERSION: u32 = 2;
pub const FILE: &str = "checkpoint.json";

/// A 1-D profile: macro step, atoms (x, u), macro points (x, u).
pub type Profile = (u64, Vec<(f64, f64)>, Vec<(f64, f64)>);

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    pub version: u32,
    pub scene: Scene,
    /// `--force` of the original run (a macro step above the stable limit stays accepted).
    pub force: bool,
    pub step: u64,
    /// LAMMPS's x and v of A ∪ T by id (T's entries are replaced by the zone's x^n, v^n).
    pub atom_x: Vec<f64>,
    pub atom_v: Vec<f64>,
    pub zone: ZoneState,
    pub side: MacroState,
    pub samples: Vec<EnergySample>,
    pub removed: Vec<f64>,
    pub profiles: Vec<Profile>,
    pub loop_seconds: f64,
}

impl Checkpoint {
    pub fn write(&self, dir: &Path) -> Result<()> {
        crate::output::write_atomic(&dir.join(FILE), &serde_json::to_string(self)?)
    }

    pub fn read(dir: &Path) -> Result<Self> {
        let path = dir.join(FILE);
        let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
        let not_ours = || format!("{} is not a peribridge checkpoint", path.display());
        let value: serde_json::Value = serde_json::from_str(&text).with_context(not_ours)?;
        let version = value.get("version").and_then(serde_json::Value::as_u64);
        if version != Some(CHECKPOINT_VERSION as u64) {
            bail!("{} is checkpoint version {version:?}; this peribridge reads version {CHECKPOINT_VERSION}", path.display());
        }
        // The scene inside is input like any scene file: validated as strictly, before any of it
        // reaches LAMMPS, so that an edited checkpoint cannot carry what a scene file may not.
        let scene = value.get("scene").cloned().with_context(not_ours)?;
        let scene = Scene::from_value(scene).map_err(|e| InputError(format!("{}: the scene it holds: {e}", path.display())))?;
        let mut c: Checkpoint = serde_json::from_value(value).with_context(not_ours)?;
        c.scene = scene;
        Ok(c)
    }
}
