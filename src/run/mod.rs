//! `peribridge run SCENE`: a pure-PD scene runs on the PD engine alone ([`pure_pd`]); a scene
//! with atoms is the coupled run.

pub mod pure_pd;

use anyhow::{bail, Result};

use crate::output::RunOptions;
use crate::scene::Scene;

/// What a finished run reports.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub dir: std::path::PathBuf,
    pub summary: serde_json::Value,
}

/// Runs `scene` and writes its run directory.
pub fn run(scene: &Scene, opts: &RunOptions) -> Result<Outcome> {
    if scene.is_pure_pd() {
        return pure_pd::run(scene, opts);
    }
    bail!("scene {}: coupled runs (atoms and PD) are not available in this build yet; `peribridge baseline` runs it as pure MD", scene.name)
}
