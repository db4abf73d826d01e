//! `peribridge run SCENE`: a pure-PD scene runs on the PD engine alone ([`pure_pd`]); a scene
//! with atoms is the coupled run.

pub mod checkpoint;
pub mod coupled;
pub mod macro_body;
pub mod pure_pd;

use anyhow::Result;

use crate::coupling::body::MacroBody;
use crate::error::InputError;
use crate::output::RunOptions;
use crate::scene::Scene;

pub use crate::output::summary::Outcome;

/// The run's directory unless `--out` names one: `runs/<name>-coupled`, or `-pd` for a
/// pure-PD scene.
pub fn default_out(scene: &Scene) -> std::path::PathBuf {
    format!("runs/{}-{}", scene.name, if scene.is_pure_pd() { "pd" } else { "coupled" }).into()
}

/// Runs `scene` and writes its run directory.
pub fn run(scene: &Scene, opts: &RunOptions) -> Result<Outcome> {
    run_from(scene, opts, None)
}

/// Runs `scene`, read from the scene file `source` (a coupled run's checkpoints record it, so
/// that a resume notices the file edited since), and writes its run directory.
pub fn run_from(scene: &Scene, opts: &RunOptions, source: Option<checkpoint::SceneSource>) -> Result<Outcome> {
    scene.check_runnable().map_err(InputError::from)?;
    scene.check_one_species("run", crate::scene::ONE_SPECIES_RUN).map_err(InputError::from)?;
    if scene.is_pure_pd() {
        return pure_pd::run(scene, opts);
    }
    coupled::run(scene, opts, source)
}

/// What `run` refuses of `scene` before opening LAMMPS for it (exit 2, naming the field): a
/// lattice and species it runs, a coupled run's scope ([`coupled::check_coupled`]), the
/// reference structure (a `read_data` with a vacancy or an off-site atom) and the initial
/// condition. `rk` checks every packet's scene with it before running any; `run` itself meets
/// each refusal in its set-up, and `peribridge check` takes that whole set-up
/// ([`crate::check`]).
pub fn validate(scene: &Scene) -> Result<()> {
    scene.check_runnable().map_err(InputError::from)?;
    scene.check_one_species("run", crate::scene::ONE_SPECIES_RUN).map_err(InputError::from)?;
    if scene.is_pure_pd() {
        return Ok(());
    }
    coupled::check_coupled(scene)?;
    let geometry = crate::md::reference_geometry(scene)?;
    crate::initial::checked_initial_state(scene, &geometry)?;
    Ok(())
}

/// Refuses a macro step above M's stable limit 2/ω_max unless `force`; returns the limit
/// (the PD body: power iteration; the 2-D mesh: a Gershgorin bound).
pub fn check_stable_step(scene: &Scene, body: &mut dyn MacroBody, force: bool) -> Result<f64> {
    let (limit, what, how) = body.stable_step();
    if scene.time.macro_step > limit && !force {
        return Err(InputError(format!(
            "scene: `time.macro_step`: {} ps is above the {what}'s stable limit 2/ω_max = {limit:.6} ps ({how}); lower it, or pass --force to run anyway",
            scene.time.macro_step
        ))
        .into());
    }
    Ok(limit)
}
