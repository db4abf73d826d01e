//! What `peribridge check` says of a scene, and the sweep's check of its variants: each mode's
//! own set-up (`run` and `baseline`, LAMMPS and the user's commands included) taken to its
//! first step in a scratch directory that is then removed, so that a scene is refused exactly
//! where a mode would refuse it.

use anyhow::Result;

use crate::error::InputError;
use crate::output::RunOptions;
use crate::scene::Scene;

/// Each mode's answer to a scene: `Ok` if it sets the run up, its refusal otherwise.
pub struct Verdicts {
    pub run: Result<()>,
    pub baseline: Result<()>,
}

impl Verdicts {
    /// The refusal when no mode runs the scene: the shared message once, or each mode's.
    pub fn refusal(self) -> Option<anyhow::Error> {
        match (self.run, self.baseline) {
            (Err(r), Err(b)) if format!("{r:#}") == format!("{b:#}") => Some(r),
            (Err(r), Err(b)) => {
                Some(InputError(format!("`peribridge run` refuses it: {r:#}; `peribridge baseline` refuses it: {b:#}")).into())
            }
            _ => None,
        }
    }
}

/// Sets `scene` up as `run` and as `baseline` would (without `--force`), writing nothing that
/// stays. An interruption (SIGINT) is returned as the error it is.
pub fn judge(scene: &Scene) -> Result<Verdicts> {
    let scratch = tempfile::Builder::new().prefix("peribridge-check-").tempdir()?;
    let at = |name: &str| RunOptions { out: Some(scratch.path().join(name)), force: false, progress: false, setup_only: true };
    let run = crate::run::run_from(scene, &at("run"), None).map(drop);
    let baseline = crate::baseline::run(scene, &at("baseline")).map(drop);
    // The set-ups poll no signal (they stop before the first step): one that came is said here.
    if crate::interrupt::requested() || [&run, &baseline].iter().any(|v| v.as_ref().is_err_and(crate::interrupt::is)) {
        anyhow::bail!(crate::interrupt::Interrupted("interrupted while checking the scene; nothing was written".into()));
    }
    Ok(Verdicts { run, baseline })
}
