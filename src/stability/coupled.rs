//! The coupled run's macro step: the scene's own coupled run (`peribridge run`, with `--force`
//! past the limit) seeded with a small zone-edge packet in M, judged by the growth of M's
//! energy, against the limit 2/ω_max the run computes for its PD body.
//!
//! A blow-up bisection on the scene's own pulse (docs/sweep.md) lets 0.22 ps pass for wave1d,
//! above 2/ω_max = 0.2194 ps, because its seed is round-off and 227 steps at 1.15 per step
//! stay below the guard. Seeding M's top mode makes the growth visible at once.

use anyhow::{Context, Result};

use super::probe::TRIAL_STEPS;
use super::Row;
use crate::output::{read_csv, RunOptions};
use crate::peridynamics::grid::spacing;
use crate::scene::{InitialCondition, Region, Scene};

/// Amplitude of the seeded packet (Å): linear, and far above round-off.
const PACKET: f64 = 1e-6;

/// The variant of `scene` that one trial runs: the macro step `dt`, [`TRIAL_STEPS`]/2 macro
/// steps long (the PD body's top mode grows 10-fold within that once ε ≳ 1e-4 above the limit),
/// energies every macro step, no profiles, and a Gaussian packet modulated at the PD grid's zone
/// edge (wavelength 2h: its cell means alternate from point to point) over the whole of M and
/// nothing beyond: centred on M, cut off at its ends, where it is still e⁻² of its peak, so
/// that modes at M's free end and at its join to T are seeded too.
fn trial(scene: &Scene, dt: f64) -> Result<Scene> {
    let geometry = scene.geometry();
    let macro_x: Vec<f64> = geometry.sites.iter().filter(|s| s.region == Region::Macro).map(|s| s.x[0]).collect();
    anyhow::ensure!(!macro_x.is_empty() && geometry.lattice.dim() == 1, "the coupled macro step is mapped for chains with a macro region");
    let (lo, hi) = macro_x.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
    let h = spacing(scene);
    let mut v = scene.clone();
    v.name = format!("{}-stability", scene.name);
    v.initial = InitialCondition::GaussianPulse {
        amplitude: PACKET,
        sigma: 0.25 * (hi - lo),
        modulation: 1.0,
        wavelength: 2.0 * h,
        cutoff: 0.5 * (hi - lo),
        center: Some(vec![0.5 * (lo + hi)]),
    };
    v.time.macro_step = dt;
    v.time.duration = dt * (TRIAL_STEPS / 2) as f64;
    v.output.energy_interval = Some(dt);
    v.output.profiles.clear();
    v.output.residual_times.clear();
    v.output.checkpoint_interval = None;
    v.output.dump_every = None;
    Ok(Scene::from_value(serde_json::to_value(&v)?)?)
}

/// One trial: Ok(stable, the run's own 2/ω_max) or, for a run that blew up, its error.
fn stable(scene: &Scene, dt: f64) -> Result<std::result::Result<(bool, f64), String>> {
    let tmp = tempfile::tempdir()?;
    let opts = RunOptions { out: Some(tmp.path().join("run")), force: true, progress: false };
    let outcome = match crate::run::run(&trial(scene, dt)?, &opts) {
        Ok(o) => o,
        Err(e) if e.downcast_ref::<crate::error::InputError>().is_some() => return Err(e),
        Err(e) => return Ok(Err(format!("{e:#}"))),
    };
    let limit = outcome.summary["metrics"]["stable_macro_step"].as_f64().context("the run's summary has no stable_macro_step")?;
    let (_, rows) = read_csv(&outcome.dir.join("energy.csv"))?;
    let half = rows.len() / 2;
    let envelope = |r: &[Vec<f64>]| r.iter().map(|row| row[3].abs()).fold(0.0, f64::max);
    Ok(Ok((envelope(&rows[half..]) <= 10.0 * envelope(&rows[1..half]), limit)))
}

/// The largest stable macro step among multiples of the MD step (a coupled run's macro step
/// is one), bisected between 0.9 and 1.1 times the run's own limit, against that limit.
pub fn macro_step_limit(scene: &Scene, say: &dyn Fn(String)) -> Result<Row> {
    let md = scene.time.md_step;
    let on_grid = |x: f64| (x / md).round() * md;
    let first = stable(scene, scene.time.macro_step)?.map_err(|e| anyhow::anyhow!("the scene's own macro step is unstable: {e}"))?;
    anyhow::ensure!(first.0, "the scene's own macro step {} ps is unstable", scene.time.macro_step);
    let theory = first.1;
    let (mut lo, mut hi) = ((0.9 * theory / md).floor() as i64, (1.1 * theory / md).ceil() as i64);
    let mut diagnosis = None;
    anyhow::ensure!(matches!(stable(scene, lo as f64 * md)?, Ok((true, _))), "the macro step {} ps is unstable", lo as f64 * md);
    match stable(scene, hi as f64 * md)? {
        Ok((true, _)) => anyhow::bail!("the macro step {} ps, 1.1 times the run's limit, is stable", hi as f64 * md),
        Ok(_) => {}
        Err(e) => diagnosis = Some(e),
    }
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        match stable(scene, mid as f64 * md)? {
            Ok((true, _)) => lo = mid,
            Ok(_) => (hi, diagnosis) = (mid, None),
            Err(e) => (hi, diagnosis) = (mid, Some(e)),
        }
        say(format!("coupled run: macro step bracket [{}, {}] ps", on_grid(lo as f64 * md), on_grid(hi as f64 * md)));
    }
    let (stable_dt, unstable_dt) = (on_grid(lo as f64 * md), on_grid(hi as f64 * md));
    let diagnosis = diagnosis
        .unwrap_or_else(|| format!("M's energy grew more than 10-fold within {} macro steps; the guard did not trip", TRIAL_STEPS / 2));
    say(format!("coupled run: largest stable macro step {stable_dt} ps (theory {theory:.6} ps)"));
    Ok(Row {
        method: format!("coupled run {} (macro step)", scene.name),
        quantity: "largest stable step",
        strain: 0.0,
        unit: "ps",
        measured: Some(stable_dt),
        theory: Some(theory),
        diagnosis: format!(
            "theory 2/omega_max of the run's PD body alone (power iteration; the periodic PD chain's is the G = {} row's); steps on the MD step's grid of {md} ps; M seeded with a {PACKET} A zone-edge packet; unstable at {unstable_dt} ps: {diagnosis}",
            scene.peridynamics.stabilization
        ),
    })
}
