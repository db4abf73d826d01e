//! The pure-MD baseline of a scene (docs/design.md section 4): the whole domain atomistic in LAMMPS,
//! with the scene's potential, time step and initial condition, and the same diagnostics as a
//! coupled run, coarse-grained to the PD cells.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;

use crate::diagnostics;
use crate::error::InputError;
use crate::initial::checked_initial_state;
use crate::lammps::{Lammps, Tag};
use crate::md::{self, KE_COMPUTE, PE_COMPUTE};
use crate::output::report;
use crate::output::report::EnergySample;
use crate::output::summary::{Metrics, Mode, Summary};
use crate::output::{Claim, RunDir};
use crate::scene::{Geometry, Region, Scene};

pub use crate::output::RunOptions as Options;

pub use crate::output::summary::Outcome;

/// Displacements u = x − X of all atoms, ordered by id (= site index + 1).
fn displacements(x: &[f64], geometry: &Geometry) -> Vec<[f64; 3]> {
    geometry.sites.iter().enumerate().map(|(i, s)| [0, 1, 2].map(|d| x[3 * i + d] - s.x[d])).collect()
}

/// Where a baseline of `scene` goes without `--out`: `runs/<name>-baseline`.
pub fn default_out(scene: &Scene) -> PathBuf {
    PathBuf::from(format!("runs/{}-baseline", scene.name))
}

/// Runs the baseline of `scene` and writes its run directory.
pub fn run(scene: &Scene, opts: &Options) -> Result<Outcome> {
    scene.check_runnable().map_err(InputError::from)?;
    crate::interrupt::install();
    let wall = Instant::now();
    md::check_md_step(scene, opts.force)?;
    let target = opts.out.clone().unwrap_or_else(|| default_out(scene));
    // Claimed first: a second run of the target is refused before this one's set-up.
    let claim = Claim::new(&target, opts.force).map_err(InputError::from)?;
    let geometry = md::reference_geometry(scene)?;
    let mut lmp = md::open_checked(scene, &geometry)?;
    let dir = RunDir::create(claim, "baseline").map_err(InputError::from)?;
    let dim = geometry.lattice.dim();
    let n = geometry.sites.len();
    let ids: Vec<Tag> = (1..=n as Tag).collect();

    // Reference per-atom energies of the perfect lattice (surfaces included).
    let every = scene.energy_every();
    lmp.command(&format!("thermo {every}"))?;
    lmp.command("thermo_style custom step pe ke etotal")?;
    let in_region = |r: Region| -> Vec<Tag> { (0..n).filter(|&i| geometry.sites[i].region == r).map(|i| i as Tag + 1).collect() };
    md::user::define_groups(&mut lmp, &in_region(Region::Atomistic), &in_region(Region::Transition))?;
    lmp.command("run 0 post no")?;
    let pe_ref = lmp.gather(&format!("c_{PE_COMPUTE}"), 1)?;
    warn_unrelaxed(scene, &lmp.gather("f", 3)?);
    // On several ranks, the stops reduce inside LAMMPS what one rank would gather
    // (md::reduced); a chain, whose centroid needs every atom at every sample, gathers.
    let reduced = if lmp.world()?.size() > 1 && dim > 1 {
        let has = |r: Region| geometry.sites.iter().any(|s| s.region == r);
        if has(Region::Macro) {
            lmp.command("group macro subtract all atomistic transition")?;
        }
        let groups = [("atomistic", Region::Atomistic), ("transition", Region::Transition), ("macro", Region::Macro)]
            .map(|(g, r)| has(r).then_some(g));
        let mut r = md::reduced::Reduced::at_reference(&mut lmp, geometry.displacement_bound())?;
        r.sum_over(&mut lmp, groups)?;
        Some(r)
    } else {
        None
    };

    let (u0, v0) = checked_initial_state(scene, &geometry)?;
    let x0: Vec<f64> = geometry.sites.iter().zip(&u0).flat_map(|(s, u)| [0, 1, 2].map(|d| s.x[d] + u[d])).collect();
    lmp.scatter_subset("x", 3, &ids, &x0)?;
    lmp.scatter_subset("v", 3, &ids, &v0.concat())?;
    for command in md::load::integration(scene, &geometry) {
        lmp.command(&command)?;
    }
    // LAMMPS's own log, with its thermo output, in the run directory.
    lmp.command(&format!("log {}", crate::output::lammps_file_arg(&dir.path("log.lammps"))?))?;
    if let Some(k) = scene.output.dump_every {
        let element = if scene.material.elements.is_some() { " element" } else { "" };
        lmp.command(&format!(
            "dump ovito all custom {k} {} id type{element} x y z vx vy vz",
            crate::output::lammps_file_arg(&dir.path("dump.lammpstrj"))?
        ))?;
        // LAMMPS's default %g keeps 6 digits, 1e-3 Å of a coordinate: the pulse is 0.01 Å.
        lmp.command("dump_modify ovito format float %.10e")?;
        if let Some(elements) = &scene.material.elements {
            lmp.command(&format!("dump_modify ovito element {}", elements.join(" ")))?;
        }
    }
    md::user::issue(&mut lmp, scene, &dir, None)?;
    if opts.setup_only {
        return Ok(Outcome::set_up(target));
    }

    let total = scene.md_steps();
    let per_macro = scene.md_steps_per_macro();
    let stops = scene.stops();
    let all_sites: Vec<usize> = (0..geometry.sites.len()).collect();

    let mut bar = report::progress_bar(total, opts.progress, format!("{} baseline", scene.name), "MD steps");
    let mut samples: Vec<EnergySample> = Vec::new();
    let mut centroid: Vec<(f64, f64)> = Vec::new();
    let mut profiles: Vec<(u64, Vec<[f64; 3]>)> = Vec::new();
    let mut lammps_seconds = 0.0;
    let mut step = 0u64;
    let looped = Instant::now();
    loop {
        let t = step as f64 * scene.time.md_step;
        let sample = step.is_multiple_of(every) || step == total;
        let profile = step.is_multiple_of(per_macro) && scene.output.profiles.contains(&(step / per_macro));
        // Every atom's x and v: serially at every stop; on several ranks where the reduced
        // guard flags, and at profiles.
        let gathered = match &reduced {
            Some(r) if !(r.flags(&mut lmp)? || profile) => None,
            _ => {
                let (x, v) = (lmp.gather("x", 3)?, lmp.gather("v", 3)?);
                diagnostics::guard_atoms(step, &geometry, &all_sites, &x, &v)?;
                Some(displacements(&x, &geometry))
            }
        };
        if sample {
            let (regions, kinetic_atomistic) = match &reduced {
                Some(r) => r.energies(&mut lmp)?,
                None => {
                    let ke = lmp.gather(&format!("c_{KE_COMPUTE}"), 1)?;
                    let pe = lmp.gather(&format!("c_{PE_COMPUTE}"), 1)?;
                    diagnostics::region_energies(&geometry, &ke, &pe, &pe_ref)
                }
            };
            samples.push(EnergySample { t, regions, kinetic_atomistic });
            if let (1, Some(u)) = (dim, &gathered) {
                centroid.push((t, diagnostics::centroid_x(geometry.sites.iter().zip(u).map(|(s, u)| (s.x[0], u[0])))));
            }
        }
        if let (true, Some(u)) = (profile, gathered) {
            profiles.push((step / per_macro, u));
        }
        let Some(&next) = stops.iter().find(|&&s| s > step) else { break };
        if crate::interrupt::requested_on_any(&lmp)? {
            bar.finish_and_clear();
            return Err(crate::interrupt::Interrupted(format!(
                "interrupted at MD step {step}; a baseline is not resumable: its partial directory is removed, run it again"
            ))
            .into());
        }
        let t0 = Instant::now();
        md::run_guarded(&mut lmp, step, next - step, &geometry, &all_sites)?;
        lammps_seconds += t0.elapsed().as_secs_f64();
        step = next;
        bar.set_position(step);
    }
    bar.finish_and_clear();

    write_outputs(scene, &geometry, &dir, &samples, &profiles)?;
    let times =
        Times { wall: wall.elapsed().as_secs_f64(), lammps: lammps_seconds, sampling: looped.elapsed().as_secs_f64() - lammps_seconds };
    let mut summary = summary(scene, &geometry, &lmp, &samples, &centroid, times);
    if scene.load.is_some() {
        let m = &mut summary.metrics;
        (m.atomistic_gradient, m.atomistic_stress) = md::load::measure(&mut lmp, &geometry, &all_sites, |l| l.command("run 0 post no"))?;
    }
    summary.write(&dir)?;
    Ok(Outcome::finished(dir.finish()?, summary))
}

/// A perfect lattice whose free surfaces are not in equilibrium (EAM, a chain off the
/// potential's minimum) starts relaxing at t = 0 and swamps a small pulse: say so.
fn warn_unrelaxed(scene: &Scene, f: &[f64]) {
    let (k, worst) = f.iter().enumerate().fold((0, 0.0f64), |m, (k, v)| if v.abs() > m.1 { (k, v.abs()) } else { m });
    if scene.lattice.relax || worst <= 1e3 * md::RELAX_FTOL {
        return;
    }
    match &scene.lattice.read_data {
        Some(file) => eprintln!(
            "warning: the structure of lattice.read_data ({file:?}) puts {worst:.3e} eV/Å on atom {} (it relaxes from t = 0 and adds its own waves): relax it in LAMMPS before reading it",
            k / 3 + 1
        ),
        None => eprintln!(
            "warning: the perfect lattice puts {worst:.3e} eV/Å on atom {} (a free surface relaxing from t = 0 adds its own waves); `lattice.relax = true` starts from the relaxed reference",
            k / 3 + 1
        ),
    }
}

fn write_outputs(
    scene: &Scene,
    geometry: &Geometry,
    dir: &RunDir,
    samples: &[EnergySample],
    profiles: &[(u64, Vec<[f64; 3]>)],
) -> Result<()> {
    let dim = geometry.lattice.dim();
    for (step, u) in profiles {
        let cells = diagnostics::coarse_grain(geometry, u);
        if dim == 1 {
            dir.write_csv(
                &format!("profile_{step}.csv"),
                &crate::output::PROFILE_HEADER,
                geometry.sites.iter().zip(u).map(|(s, u)| vec![s.x[0], u[0]]),
            )?;
            dir.write_csv(
                &format!("profile_{step}_cells.csv"),
                &crate::output::PROFILE_HEADER,
                geometry.cell_centres.iter().zip(&cells).map(|(c, u)| vec![c[0], u[0]]),
            )?;
        } else {
            dir.write_field(&format!("field_{step}.csv"), dim, geometry.cell_centres.iter().zip(&cells))?;
        }
    }
    report::write_energy(dir, &format!("{}: region energies (pure MD)", scene.name), samples, None)?;
    if dim == 1 {
        let curves: Vec<(u64, Vec<(f64, f64)>)> =
            profiles.iter().map(|(step, u)| (*step, geometry.sites.iter().zip(u).map(|(s, u)| (s.x[0], u[0])).collect())).collect();
        report::plot_profiles(dir, &format!("{}: displacement (pure MD)", scene.name), geometry, scene.time.macro_step, &curves)?;
    }
    Ok(())
}

/// Wall seconds of the whole command, of LAMMPS's `run`s, and of the loop between them
/// (gathers, guards, samples: under MPI, gathers of every atom to every rank).
struct Times {
    wall: f64,
    lammps: f64,
    sampling: f64,
}

fn summary(scene: &Scene, geometry: &Geometry, lmp: &Lammps, samples: &[EnergySample], centroid: &[(f64, f64)], times: Times) -> Summary {
    let md_steps = scene.md_steps();
    let Times { wall, lammps: lammps_seconds, sampling } = times;
    let mut metrics = Metrics {
        energy_drift: diagnostics::energy_drift(samples),
        initial_energy_ev: samples.first().map(EnergySample::total),
        wall_seconds: wall,
        md_steps: Some(md_steps),
        seconds_per_md_step: Some(lammps_seconds / md_steps.max(1) as f64),
        lammps_seconds,
        coupler_seconds: 0.0,
        sampling_seconds: Some(sampling),
        ..Metrics::default()
    };
    diagnostics::record_residuals(&mut metrics, scene, samples);
    if geometry.lattice.dim() == 1 {
        diagnostics::record_wave_speeds(&mut metrics, scene, centroid);
    }
    Summary::new(Mode::Baseline, scene, geometry, lmp.build_info(), metrics)
}
