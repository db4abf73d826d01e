//! The coupled run (docs/design.md sections 1 and 6): A in LAMMPS under `fix nve`, T as MMMD
//! supercells and M as the macro body, both advanced by peribridge inside LAMMPS's
//! `fix external` callback every MD step. The set-up that differs with the dimension — M, its
//! join to T and T's filter — is the chain's (`chain`: the PD body, the interface bond or the
//! paper's ghost joins, the 1-D absorber) or the plane's (`plane`: the Cauchy–Born mesh, the
//! seam, the 2-D absorber); what they share is in `setup`. Region energies use the half-bond
//! split: LAMMPS's per-atom energies for A and T, M's own energy, and the join's energy half to
//! T, half to M.

mod chain;
mod checks;
mod plane;
mod setup;

use std::time::Instant;

use anyhow::{Context, Result};

pub use checks::check_coupled;
pub use setup::Coupled;

use crate::diagnostics;
use crate::error::InputError;
use crate::initial::initial_state;
use crate::interrupt::Interrupted;
use crate::lammps::Tag;
use crate::lattice::Dimension;
use crate::md;
use crate::output::report::EnergySample;
use crate::output::summary::{Metrics, Mode, Mpi, Summary};
use crate::output::{report, Claim, Reopened, RunDir, RunOptions};
use crate::run::checkpoint::{self, Checkpoint, Expected, SceneSource, CHECKPOINT_VERSION};
use crate::run::Outcome;
use crate::scene::{Geometry, Region, Scene};
use crate::tensor::V3;
use setup::mass_types;

impl Coupled {
    /// Sets up `scene` with the initial displacements and velocities `u0`, `v0` of every site
    /// (LAMMPS's `run 0` has not run yet: the first call of the callback starts the step).
    /// `force` accepts a macro step above M's stable limit.
    pub fn new(scene: &Scene, geometry: Geometry, u0: &[V3], v0: &[V3], force: bool) -> Result<Self> {
        check_coupled(scene)?;
        md::check_md_step(scene, force)?;
        let parts = match geometry.lattice.dimension() {
            Dimension::Chain(chain) => chain::parts(chain, scene, &geometry, u0, v0, force)?,
            Dimension::Plane(plane) => plane::parts(plane, scene, &geometry, u0, v0, force)?,
            Dimension::Solid(_) => return Err(checks::solid_refused(scene)),
        };
        parts.assemble(geometry, u0, v0)
    }
}

/// Runs the coupled scene and writes its run directory (default `runs/<scene>-coupled`);
/// `source` is the scene file it came from, recorded in its checkpoints.
pub fn run(scene: &Scene, opts: &RunOptions, source: Option<SceneSource>) -> Result<Outcome> {
    // From here a signal is a checkpoint at the first stop (under mpirun a set-up takes seconds).
    crate::interrupt::install();
    let target = opts.out.clone().unwrap_or_else(|| super::default_out(scene));
    // Claimed first: a second run of the target is refused before this one's set-up.
    let claim = Claim::new(&target, opts.force).map_err(InputError::from)?;
    let geometry = md::reference_geometry(scene)?;
    let (u0, v0) = crate::initial::checked_initial_state(scene, &geometry)?;
    let c = Coupled::new(scene, geometry, &u0, &v0, opts.force)?;
    let dir = RunDir::create_resumable(claim, source.as_ref().map(|s| s.path.as_path())).map_err(InputError::from)?;
    let opts = RunOptions { out: Some(target), ..opts.clone() };
    drive(scene, &opts, c, dir, None, source)
}

/// Continues the interrupted coupled run of `target` from its last checkpoint (or puts a run
/// killed after it had finished in place). The checkpoint holds every atom by id, so the run
/// continues on any number of ranks; [`resume_alongside`] is the other ranks' part.
pub fn resume(target: &std::path::Path, opts: &RunOptions) -> Result<Outcome> {
    crate::interrupt::install();
    let reopened = RunDir::reopen(target).map_err(InputError::from);
    // Under mpirun the other ranks continue only if this rank does (resume_alongside).
    crate::lammps::rank0s_verdict(matches!(reopened, Ok(Reopened::Resume(_))))?;
    let dir = match reopened? {
        Reopened::Resume(dir) => dir,
        Reopened::Finished(dir) => {
            let summary = Summary::read(&dir)?;
            return Ok(Outcome::finished(dir, summary));
        }
    };
    let path = dir.path(checkpoint::FILE);
    let ck = Checkpoint::read(&dir.path(""), target)?;
    refuse_replacing(target, &ck)?;
    match ck.source.as_ref().map(|s| (s, s.changed())) {
        Some((s, Some(true))) => eprintln!(
            "warning: {} has changed since this run started; the run continues with the scene stored in {} (the edit does not apply): to run the edited scene, start over with `peribridge run {} --out {} --force`",
            s.path.display(),
            path.display(),
            s.path.display(),
            target.display()
        ),
        Some((s, None)) => {
            eprintln!("note: {} is gone or unreadable; the run continues with the scene stored in {}", s.path.display(), path.display())
        }
        _ => {}
    }
    let opts = RunOptions { out: Some(target.to_path_buf()), force: ck.force, ..opts.clone() };
    continue_from(ck, &path, target, dir, &opts)
}

/// A rank other than 0 under `mpirun` resuming `target` with rank 0: once rank 0 has found a
/// run to continue, it reads the same checkpoint (rank 0 moves and writes nothing before the
/// ranks' first `run` together) and writes into `stand_in`. Nothing when rank 0 only puts a
/// finished run in place, or refuses.
pub fn resume_alongside(target: &std::path::Path, stand_in: &std::path::Path, opts: &RunOptions) -> Result<Option<Outcome>> {
    crate::interrupt::install();
    if !crate::lammps::rank0s_verdict(false)? {
        return Ok(None);
    }
    let partial = crate::output::partial_dir(target).map_err(InputError::from)?;
    let path = partial.join(super::checkpoint::FILE);
    let ck = Checkpoint::read(&partial, target)?;
    refuse_replacing(target, &ck)?;
    let dir = RunDir::create_resumable(Claim::new(stand_in, true).map_err(InputError::from)?, None).map_err(InputError::from)?;
    let opts = RunOptions { out: Some(stand_in.to_path_buf()), force: true, ..opts.clone() };
    continue_from(ck, &path, target, dir, &opts).map(Some)
}

/// A run started without --force replaces nothing: whatever is at the target now was put
/// there after the interruption.
fn refuse_replacing(target: &std::path::Path, ck: &Checkpoint) -> Result<()> {
    if std::fs::symlink_metadata(target).is_ok() && !ck.force {
        return Err(InputError(format!(
            "{} exists, and this run was started without --force, so it is not replaced: move it away, then `peribridge run --resume {}` again",
            target.display(),
            target.display()
        ))
        .into());
    }
    Ok(())
}

/// The coupled run of checkpoint `ck` (read from `path`, of the run `target`), continued
/// into `dir`.
fn continue_from(ck: Checkpoint, path: &std::path::Path, target: &std::path::Path, dir: RunDir, opts: &RunOptions) -> Result<Outcome> {
    let scene = ck.scene.clone();
    let stored = |e: anyhow::Error| match e.downcast_ref::<InputError>() {
        Some(_) => InputError(format!("{}: the scene it holds: {e:#}", path.display())).into(),
        None => e,
    };
    let geometry = md::reference_geometry(&scene).map_err(stored)?;
    let (u0, v0) = initial_state(&scene, &geometry);
    let mut c = Coupled::new(&scene, geometry, &u0, &v0, ck.force).map_err(stored)?;
    {
        let side = c.side.state();
        let sites = &c.geometry.sites;
        let a_atoms = c.lmp_sites.iter().filter(|&&i| sites[i].region == Region::Atomistic).count();
        let points = (0..side.u.len()).filter(|&a| c.side.own(a)).count();
        let profile_atoms = a_atoms + c.zone.atoms();
        let expected = Expected { zone: c.zone.state(), side: &side, atoms: c.lmp_sites.len(), profile_atoms, profile_points: points };
        ck.check(path, target, &expected)?;
    }
    // LAMMPS's atoms as they were at step n: those LAMMPS integrates from LAMMPS, the zone's
    // own cells and the pads at the zone's x^n (LAMMPS had x^{n+1}; the first call of the
    // callback writes that again), so that the forces LAMMPS recomputes at the set-up are the
    // step's own (a run continued with `pre no` keeps them and does not recompute).
    let (mut x, mut v) = (ck.atom_x.clone(), ck.atom_v.clone());
    {
        let z = &c.zone;
        // The pads too: LAMMPS's forces of step n saw them at x^n.
        for (t, xi) in z.pads().iter().zip(&ck.zone.pad_x_now) {
            let k = 3 * (*t as usize - 1);
            x[k..k + 3].copy_from_slice(xi);
        }
        let own = (0..z.cells().len()).filter(|&cell| !z.cartesian(cell));
        for (tags, (xs, vs)) in own.map(|cell| (&z.tags()[cell], (&ck.zone.x_now[cell], &ck.zone.v_now[cell]))) {
            for (t, (xi, vi)) in tags.iter().zip(xs.iter().zip(vs)) {
                let k = 3 * (*t as usize - 1);
                x[k..k + 3].copy_from_slice(xi);
                v[k..k + 3].copy_from_slice(vi);
            }
        }
    }
    let ids: Vec<Tag> = (1..=c.lmp_sites.len() as Tag).collect();
    c.lmp.scatter_subset("x", 3, &ids, &x)?;
    c.lmp.scatter_subset("v", 3, &ids, &v)?;
    c.lmp.command(&format!("reset_timestep {}", ck.step))?;
    c.zone.restore(ck.zone.clone());
    c.side.restore(ck.side.clone());
    let source = ck.source.clone();
    drive(&scene, opts, c, dir, Some(ck), source)
}

/// The run loop of a fresh or resumed coupled run.
fn drive(
    scene: &Scene,
    opts: &RunOptions,
    mut c: Coupled,
    mut dir: RunDir,
    resumed: Option<Checkpoint>,
    source: Option<SceneSource>,
) -> Result<Outcome> {
    let wall = Instant::now();
    let per_macro = scene.md_steps_per_macro();
    let every = scene.energy_every();
    let checkpoint_every = scene.output.checkpoint_interval.map(|t| ((t / scene.time.md_step).round() as u64).max(1));
    crate::interrupt::install();
    // LAMMPS's own log (A ∪ T's thermo output) in the run directory; a resumed run appends.
    let append = if resumed.is_some() { " append" } else { "" };
    c.lmp.command(&format!("log {}{append}", crate::output::lammps_file_arg(&dir.path("log.lammps"))?))?;
    let resumed_at = resumed.as_ref().map(|ck| ck.step);
    c.lammps(|lmp| md::user::issue(lmp, scene, &dir, resumed_at))??;
    if opts.setup_only {
        return Ok(Outcome::set_up(std::path::PathBuf::new()));
    }

    let total = scene.md_steps();
    let stops = scene.stops();
    let mut bar = report::progress_bar(total, opts.progress, format!("{} coupled", scene.name), "MD steps");
    let (mut samples, mut removed, mut work, mut profiles, mut loop_seconds, mut step) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), 0.0, 0u64);
    let mut sample_now = true;
    if let Some(ck) = resumed {
        (samples, removed, work, profiles, loop_seconds, step) = (ck.samples, ck.removed, ck.work, ck.profiles, ck.loop_seconds, ck.step);
        // The checkpoint was taken after this stop's samples.
        sample_now = false;
        bar.set_position(step);
    }
    let mut last_checkpoint = step;
    let looped = Instant::now();
    let mut run_seconds = 0.0;
    loop {
        let stop_now = crate::interrupt::requested_on_any(&c.lmp)?;
        let due = checkpoint_every.is_some_and(|k| step >= last_checkpoint + k);
        let checkpoint_now = (stop_now || due) && step < total && step % per_macro == 0;
        let dump = sample_now && scene.output.dump_every.is_some_and(|k| step % k == 0);
        let profile = sample_now && step % per_macro == 0 && scene.output.profiles.contains(&(step / per_macro));
        // Every atom's x and v: serially at every stop; on several ranks (2-D) only where the
        // reduced guard flags or an output or checkpoint needs them.
        let (x, v) = match &c.reduced {
            Some(r) if !(r.flags(&mut c.lmp)? || dump || profile || checkpoint_now) => (Vec::new(), Vec::new()),
            _ => {
                let (x, v) = (c.lmp.gather("x", 3)?, c.lmp.gather("v", 3)?);
                // LAMMPS holds x^{n+1} for T's atoms; A's are at x^n. Both are guarded.
                diagnostics::guard_atoms(step, &c.geometry, &c.lmp_sites, &x, &v)?;
                (x, v)
            }
        };
        if sample_now && (step % every == 0 || step == total) {
            samples.push(c.energies(step as f64 * scene.time.md_step)?);
            removed.push(c.zone.absorbed().unwrap_or(0.0));
            if scene.load.is_some() {
                work.push(c.side.load_work());
            }
        }
        if dump {
            c.write_dump(scene, &dir, step, &x, &v)?;
        }
        if profile {
            match c.geometry.lattice.dimension() {
                Dimension::Chain(chain) => profiles.push(c.profile(chain, step / per_macro, &x)),
                Dimension::Plane(plane) => c.write_fields(plane, &dir, step / per_macro, &x)?,
                Dimension::Solid(_) => unreachable!("Coupled::new refuses solids"),
            }
        }
        sample_now = true;
        if checkpoint_now {
            let ck = Checkpoint {
                version: CHECKPOINT_VERSION,
                scene: scene.clone(),
                source: source.clone(),
                force: opts.force,
                step,
                atom_x: x,
                atom_v: v,
                zone: c.zone.state().clone(),
                side: c.side.state(),
                samples: samples.clone(),
                removed: removed.clone(),
                work: work.clone(),
                profiles: profiles.clone(),
                loop_seconds,
                digest: String::new(),
            };
            write_checkpoint(&ck, &dir, last_checkpoint)?;
            dir.keep_on_failure();
            last_checkpoint = step;
            if stop_now {
                bar.finish_and_clear();
                let target = opts.out.clone().unwrap_or_default();
                return Err(Interrupted(format!(
                    "interrupted at MD step {step}; the run is checkpointed in {}: continue it with `peribridge run --resume {}`",
                    dir.path("").display(),
                    target.display()
                ))
                .into());
            }
        }
        let Some(&next) = stops.iter().find(|&&s| s > step) else { break };
        let t0 = Instant::now();
        let partial = dir.path("");
        let checkpointed = partial.join(checkpoint::FILE).is_file();
        c.run_guarded(step, next - step).with_context(|| {
            let kept = if checkpointed {
                format!("; the last good checkpoint (MD step {last_checkpoint}) is kept in {}", partial.display())
            } else {
                String::new()
            };
            format!("coupled run stopped between MD steps {step} and {next}{kept}")
        })?;
        loop_seconds += t0.elapsed().as_secs_f64();
        run_seconds += t0.elapsed().as_secs_f64();
        step = next;
        bar.set_position(step);
    }
    bar.finish_and_clear();
    // This process's part of the run (a resumed run's earlier part is not in it).
    let sampling_seconds = looped.elapsed().as_secs_f64() - run_seconds;
    let coupler_seconds = c.zone.state().seconds;

    let filter = scene.filter.kind;
    let absorbed = c.zone.absorbed().is_some().then_some(removed.as_slice());
    report::write_energy(&dir, &format!("{}: region energies (coupled, filter {filter})", scene.name), &samples, absorbed)?;
    if let Some(chain) = c.geometry.lattice.chain() {
        c.write_profiles(chain, scene, &dir, &profiles)?;
    }

    let times = Times { wall: wall.elapsed().as_secs_f64(), looped: loop_seconds, sampling: sampling_seconds, coupler: coupler_seconds };
    let metrics = metrics(scene, &mut c, &samples, &removed, &work, times)?;
    let summary = Summary::new(Mode::Coupled, scene, &c.geometry, c.lmp.build_info(), metrics);
    // Only rank 0 stepped M: every rank returns its summary, so that what a sweep or the
    // stability map decides from it is decided alike on all ranks.
    let summary = c.lmp.world()?.broadcast_json(summary)?;
    summary.write(&dir)?;
    // Complete from here: a kill leaves a finished run that `run --resume` puts in place. The
    // checkpoint goes only then.
    dir.mark_complete()?;
    crate::output::remove_if_present(&dir.path(checkpoint::FILE))?;
    Ok(Outcome::finished(dir.finish()?, summary))
}

/// Wall seconds of the whole command, of the loop's LAMMPS runs, of the loop between them, and
/// of the coupler's callback within the runs.
struct Times {
    wall: f64,
    looped: f64,
    sampling: f64,
    coupler: f64,
}

/// The coupled run's figures from its energy samples, what the absorber took and the load did
/// at each (`removed`, `work`), and its final state in `c`.
fn metrics(scene: &Scene, c: &mut Coupled, samples: &[EnergySample], removed: &[f64], work: &[f64], times: Times) -> Result<Metrics> {
    let total = scene.md_steps();
    let (p, p_scale) = c.momentum()?;
    let e0 = samples.first().map_or(1.0, EnergySample::total);
    // With a load, the work it did counted out, relative to the larger of E(0) and that work.
    let work_at = |k: usize| work.get(k).copied().unwrap_or(0.0);
    let scale = work.iter().fold(e0, |m, w| m.max(w.abs()));
    let balance =
        samples.iter().zip(removed).enumerate().map(|(k, (s, r))| ((s.total() + r - e0 - work_at(k)) / scale).abs()).fold(0.0, f64::max);
    // A load's damping takes energy that no term counts: then there is no balance to give.
    let damped = scene.load.as_ref().is_some_and(|l| l.damping.is_some());
    let mut metrics = Metrics {
        energy_drift: diagnostics::energy_drift(samples),
        energy_balance: (!damped).then_some(balance),
        absorbed_energy: Some(removed.last().copied().unwrap_or(0.0) / e0),
        type_masses_g_per_mol: Some(mass_types(&mut c.atom_mass.clone(), scene.mass()).1),
        final_energy_fractions: samples.last().map(|s| s.regions.map(|e| e / e0)),
        initial_energy_ev: Some(e0),
        stable_macro_step: Some(c.stable_step),
        momentum_relative: Some(if p_scale > 0.0 { p.iter().map(|c| c * c).sum::<f64>().sqrt() / p_scale } else { 0.0 }),
        wall_seconds: times.wall,
        md_steps: Some(total),
        seconds_per_md_step: Some(times.looped / total.max(1) as f64),
        lammps_seconds: times.looped - times.coupler,
        coupler_seconds: times.coupler,
        sampling_seconds: Some(times.sampling),
        load_work_ev: scene.load.as_ref().map(|_| c.side.load_work()),
        ..Metrics::default()
    };
    if scene.load.is_some() {
        let Coupled { lmp, zone, side, coupler, geometry, lmp_sites, .. } = c;
        let run0 = |lmp: &mut crate::lammps::Lammps| coupler.lend(lmp, zone, Some(side), |l| l.command("run 0 post no"))?;
        (metrics.atomistic_gradient, metrics.atomistic_stress) = md::load::measure(lmp, geometry, lmp_sites, run0)?;
    }
    diagnostics::record_residuals(&mut metrics, scene, samples);
    let traffic = c.coupler.traffic();
    if traffic.ranks > 1 {
        let per_call = |n: u64| n as f64 / traffic.calls.max(1) as f64;
        metrics.mpi = Some(Mpi {
            ranks: traffic.ranks,
            doubles_per_step: per_call(traffic.doubles),
            bytes_per_step: 8.0 * per_call(traffic.doubles),
            messages_per_step: per_call(traffic.messages),
            exchange_seconds_rank0: traffic.seconds,
        });
    }
    if let Dimension::Plane(_) = c.geometry.lattice.dimension() {
        // The model M ran with, default or not, so that a summary says it.
        metrics.dispersion = Some(scene.dispersion());
    }
    Ok(metrics)
}

/// Writes checkpoint `ck` into the run directory (the last good one, at MD step `last`, is
/// kept if this one cannot be written).
fn write_checkpoint(ck: &Checkpoint, dir: &RunDir, last: u64) -> Result<()> {
    let step = ck.step;
    let checkpointed = dir.path(checkpoint::FILE).is_file();
    ck.write(&dir.path("")).with_context(|| {
        if checkpointed {
            format!("checkpoint at MD step {step} not written; the last good one (MD step {last}) is kept in {}", dir.path("").display())
        } else {
            format!("checkpoint at MD step {step} not written; the run has no other")
        }
    })
}
