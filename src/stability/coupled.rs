//! The coupled run's steps, measured on the scene's own coupled run (`peribridge run`, with
//! `--force` past the limit) seeded with a small zone-edge packet in one region and judged by
//! the growth of that region's energy:
//! - the macro step, M seeded, against the limit 2/ω_max the run computes for its PD body;
//! - the MD step with T's MMMD cells one-rate or multi-rate (impulse or Gear), T seeded and
//!   the absorber off, against the MD limit 2/ω_max of A's LAMMPS chain (one rate) or the
//!   cells' own linear theory ([`super::multirate`]).
//!
//! A blow-up bisection on the scene's own pulse (docs/sweep.md) lets 0.22 ps pass for wave1d,
//! and calls it round-off too small to grow; seeding the region makes growth visible at once.

use anyhow::{Context, Result};

use super::probe::TRIAL_STEPS;
use super::Row;
use crate::output::{read_csv, RunOptions};
use crate::scene::{FilterKind, InitialCondition, Region, Scene, TransitionIntegrator, TransitionSteps};

/// Amplitude of the seeded packet (Å): linear, and far above round-off.
const PACKET: f64 = 1e-6;
/// Columns of a run's energy.csv: t, then A, T, M.
const COLUMN: [usize; 3] = [1, 2, 3];

/// `scene` with a Gaussian packet over the whole of `region` and nothing beyond (centred on it,
/// cut off at its ends, where it is still e⁻² of its peak), modulated at the zone edge of the
/// region's grid (`wavelength`: 2h for M, whose cell means then alternate point to point; 2a0 for
/// T; the centre moved by `shift` puts the modulation's phase elsewhere on the cells),
/// [`TRIAL_STEPS`]/2 macro steps of `set`'s time steps, energies every macro step, nothing else
/// written.
fn seeded(scene: &Scene, region: Region, wavelength: f64, shift: f64, set: impl FnOnce(&mut Scene)) -> Result<Scene> {
    let geometry = scene.geometry();
    let xs: Vec<f64> = geometry.sites.iter().filter(|s| s.region == region).map(|s| s.x[0]).collect();
    anyhow::ensure!(!xs.is_empty() && geometry.lattice.dim() == 1, "the coupled steps are mapped for chains with a {region:?} region");
    let (lo, hi) = xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
    let mut v = scene.clone();
    v.name = format!("{}-stability", scene.name);
    v.initial = InitialCondition::GaussianPulse {
        amplitude: PACKET,
        sigma: 0.25 * (hi - lo),
        modulation: 1.0,
        wavelength,
        cutoff: 0.5 * (hi - lo),
        center: Some(vec![0.5 * (lo + hi) + shift]),
    };
    set(&mut v);
    v.time.duration = v.time.macro_step * (TRIAL_STEPS / 2) as f64;
    v.output.energy_interval = Some(v.time.macro_step);
    v.output.profiles.clear();
    v.output.residual_times.clear();
    v.output.checkpoint_interval = None;
    v.output.dump_every = None;
    Ok(Scene::from_value(serde_json::to_value(&v)?)?)
}

/// One trial of `variant`: Ok(whether the energy of `region` stayed within ten times its first
/// half's envelope, the run's own macro-step limit), or the error of a run that blew up.
fn stable(variant: &Scene, region: Region) -> Result<std::result::Result<(bool, f64), String>> {
    let tmp = tempfile::tempdir()?;
    let opts = RunOptions { out: Some(tmp.path().join("run")), force: true, progress: false, setup_only: false };
    let outcome = match crate::run::run(variant, &opts) {
        Ok(o) => o,
        Err(e) if e.downcast_ref::<crate::error::InputError>().is_some() => return Err(e),
        Err(e) => return Ok(Err(format!("{e:#}"))),
    };
    let limit = outcome.summary()?.metrics.stable_macro_step.context("the run's summary has no stable_macro_step")?;
    let (_, rows) = read_csv(&outcome.dir.join("energy.csv"))?;
    let (half, c) = (rows.len() / 2, COLUMN[region as usize]);
    let envelope = |r: &[Vec<f64>]| r.iter().map(|row| row[c].abs()).fold(0.0, f64::max);
    Ok(Ok((envelope(&rows[half..]) <= 10.0 * envelope(&rows[1..half]), limit)))
}

/// Bisection on `k` between a stable `lo` and an unstable `hi` (integers: the step is k × unit)
/// until they are adjacent: the last two, and the unstable one's diagnosis (a blow-up's error, or
/// the energy's growth).
fn bisect(
    mut lo: i64,
    mut hi: i64,
    trial: impl Fn(i64) -> Result<std::result::Result<(bool, f64), String>>,
    say: &dyn Fn(String),
) -> Result<(i64, i64, String)> {
    let grew =
        || format!("the seeded region's energy grew more than 10-fold within {} macro steps; the guard did not trip", TRIAL_STEPS / 2);
    let mut diagnosis = match trial(hi)? {
        Ok((true, _)) => anyhow::bail!("the bracket's upper end ({hi}) is stable"),
        Ok(_) => grew(),
        Err(e) => e,
    };
    // A lower end found unstable becomes the upper one, halved until stable (five times).
    for _ in 0..5 {
        match trial(lo)? {
            Ok((true, _)) => break,
            Ok(_) => (hi, diagnosis) = (lo, grew()),
            Err(e) => (hi, diagnosis) = (lo, e),
        }
        anyhow::ensure!(lo > 1, "no stable step in the bracket down to one grid step");
        lo /= 2;
    }
    anyhow::ensure!(matches!(trial(lo)?, Ok((true, _))), "no stable step in the bracket down to {lo} grid steps");
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        match trial(mid)? {
            Ok((true, _)) => lo = mid,
            Ok(_) => (hi, diagnosis) = (mid, grew()),
            Err(e) => (hi, diagnosis) = (mid, e),
        }
        say(format!("coupled run: bracket [{lo}, {hi}]"));
    }
    Ok((lo, hi, diagnosis))
}

/// The largest stable macro step among multiples of the MD step (a coupled run's macro step
/// is one), bisected between 0.9 and 1.1 times the run's own limit, against that limit.
pub fn macro_step_limit(scene: &Scene, say: &dyn Fn(String)) -> Result<Row> {
    let md = scene.time.md_step;
    let wavelength = 2.0 * scene.pd_spacing();
    let variant = |k: i64| seeded(scene, Region::Macro, wavelength, 0.0, |v| v.time.macro_step = k as f64 * md);
    let own = (scene.time.macro_step / md).round() as i64;
    let theory = match stable(&variant(own)?, Region::Macro)? {
        Ok((true, limit)) => limit,
        _ => anyhow::bail!("the scene's own macro step {} ps is unstable", scene.time.macro_step),
    };
    let (lo, hi) = ((0.9 * theory / md).floor() as i64, (1.1 * theory / md).ceil() as i64);
    let (lo, hi, diagnosis) = bisect(lo, hi, |k| stable(&variant(k)?, Region::Macro), say)?;
    let (stable_dt, unstable_dt) = (lo as f64 * md, hi as f64 * md);
    say(format!("coupled run: largest stable macro step {stable_dt:.6} ps (theory {theory:.6} ps)"));
    Ok(Row {
        method: format!("coupled run {} (macro step)", scene.name),
        quantity: "largest stable step",
        strain: 0.0,
        unit: "ps",
        measured: Some(stable_dt),
        theory: Some(theory),
        diagnosis: format!(
            "theory 2/omega_max of the run's PD body alone (power iteration; the periodic PD chain's is the G = {} row's); steps on the MD step's grid of {md} ps; M seeded with a {PACKET} A zone-edge packet; unstable at {unstable_dt:.6} ps: {diagnosis}",
            scene.peridynamics.stabilization
        ),
    })
}

/// T's cells' schemes: one rate (every variable at the MD step: exactly MD), and the paper's
/// multi-rate steps r = φ = 2Δt, S = Δt with impulse or Gear integration of φ and S.
pub const CELL_SCHEMES: [(&str, [u32; 3], TransitionIntegrator); 3] = [
    ("one rate (r = phi = S = dt) impulse", [1, 1, 1], TransitionIntegrator::Impulse),
    ("multi-rate (r = phi = 2dt; S = dt) impulse", [2, 2, 1], TransitionIntegrator::Impulse),
    ("multi-rate (r = phi = 2dt; S = dt) Gear", [2, 2, 1], TransitionIntegrator::Gear),
];

/// Steps of the MD step's bisection per 2/ω_max: a resolution of 1/2000 of the limit.
const STEP_GRID: f64 = 2000.0;

/// The coupled scene with T's cells on `scheme` at MD step `dt`, as a stability trial: T seeded
/// with a Gaussian packet of `wavelength` over the whole of T, the absorber off so that nothing
/// damps the cells, the macro step 2Δt (a whole number of the cells' steps, and below M's limit
/// up to Δt = 1.07 × the MD limit on wave1d's graded M, whose 2 a0 points limit it to 0.095 ps);
/// the packet's centre is T's middle moved by `shift` (Å).
pub fn cell_trial(scene: &Scene, scheme: (&str, [u32; 3], TransitionIntegrator), dt: f64, wavelength: f64, shift: f64) -> Result<Scene> {
    let (_, k, integrator) = scheme;
    seeded(scene, Region::Transition, wavelength, shift, |v| {
        v.filter.kind = FilterKind::None;
        v.time.md_step = dt;
        v.time.macro_step = 2.0 * dt;
        v.time.transition = Some(TransitionSteps { r: k[0] as f64 * dt, phi: k[1] as f64 * dt, s: k[2] as f64 * dt, integrator });
    })
}

/// The measured edge of T's cells on `scheme`: the largest stable and the smallest unstable MD
/// step of [`cell_trial`] (packet of `wavelength`, centre moved by `shift`) on a grid of
/// `md_limit`/2000, bisected from [0.5, 1.2] × `md_limit`, and the unstable one's diagnosis.
pub fn cell_edge(
    scene: &Scene,
    md_limit: f64,
    scheme: (&str, [u32; 3], TransitionIntegrator),
    wavelength: f64,
    shift: f64,
    say: &dyn Fn(String),
) -> Result<(f64, f64, String)> {
    let unit = md_limit / STEP_GRID;
    let variant = |n: i64| cell_trial(scene, scheme, n as f64 * unit, wavelength, shift);
    let (lo, hi) = ((0.5 * STEP_GRID) as i64, (1.2 * STEP_GRID) as i64);
    let (lo, hi, diagnosis) = bisect(lo, hi, |n| stable(&variant(n)?, Region::Transition), say)?;
    Ok((lo as f64 * unit, hi as f64 * unit, diagnosis))
}

/// The largest stable MD step Δt of the coupled run with T's cells on `scheme` ([`cell_trial`]
/// with a zone-edge packet of the atoms, wavelength 2 a0), bisected on a grid of
/// `md_limit`/2000, against `theory`: (the linear theory's limit, how it was found). One-rate
/// cells are exactly MD, A's limit 2/ω_max `md_limit`; the multi-rate cells' limit is their
/// amplification matrix's ([`super::multirate`]).
pub fn cell_step_limit(
    scene: &Scene,
    md_limit: f64,
    theory: (f64, String),
    scheme: (&str, [u32; 3], TransitionIntegrator),
    say: &dyn Fn(String),
) -> Result<Row> {
    let name = scheme.0;
    let (stable_dt, unstable_dt, diagnosis) = cell_edge(scene, md_limit, scheme, 2.0 * scene.lattice.a0, 0.0, say)?;
    say(format!("coupled run, MMMD cells {name}: largest stable MD step {stable_dt:.6} ps (theory {:.6} ps)", theory.0));
    Ok(Row {
        method: format!("MMMD cells {name} in the coupled run {} (MD step)", scene.name),
        quantity: "largest stable step",
        strain: 0.0,
        unit: "ps",
        measured: Some(stable_dt),
        theory: Some(theory.0),
        diagnosis: format!(
            "theory: {}; steps on a grid of 2/omega_max/{STEP_GRID} (2/omega_max = {md_limit:.6} ps); absorber off; T seeded with a {PACKET} A zone-edge packet; unstable at {unstable_dt:.6} ps: {diagnosis}",
            theory.1
        ),
    })
}
