//! A scene with no atoms on the PD engine alone: the macro region fills the domain, velocity
//! Verlet at Δt_m, the same diagnostics as the other modes (docs/design.md section 6).

use std::time::Instant;

use anyhow::{Context, Result};

use super::macro_body::macro_body;
use super::{check_stable_step, Outcome};
use crate::diagnostics::{self, MAX_DISPLACEMENT};
use crate::error::InputError;
use crate::initial::checked_initial_state;
use crate::lammps::Lammps;
use crate::material::check::check_against_lammps;
use crate::output::report::EnergySample;
use crate::output::summary::{Metrics, Mode, Summary};
use crate::output::{report, Claim, RunDir, RunOptions};
use crate::peridynamics::{guard, verlet_step};
use crate::scene::Scene;

/// Runs a pure-PD scene and writes its run directory (default `runs/<scene>-pd`).
pub fn run(scene: &Scene, opts: &RunOptions) -> Result<Outcome> {
    if scene.output.dump_every.is_some() {
        return Err(InputError(
            "scene: `output.dump_every`: a pure-PD run writes no dumps yet (its displacements are in profile_<step>.csv / field_<step>.csv at output.profiles); leave it out".into(),
        )
        .into());
    }
    let wall = Instant::now();
    let target = opts.out.clone().unwrap_or_else(|| super::default_out(scene));
    let claim = Claim::new(&target, opts.force).map_err(InputError::from)?;
    let geometry = scene.geometry();
    let dim = geometry.lattice.dim();
    // The PD material must be the potential LAMMPS would use: checked before anything is written.
    check_against_lammps(&scene.crystal()).map_err(InputError::from)?;
    let lammps_info = Lammps::open_quiet()?.build_info();
    let (u0, v0) = checked_initial_state(scene, &geometry)?;
    let (mut body, _) = macro_body(scene, &geometry, &u0, &v0, &[]).map_err(InputError::from)?;
    let limit = check_stable_step(scene, &mut body, opts.force)?;
    crate::interrupt::install();
    let dir = RunDir::create(claim, "pure_pd").map_err(InputError::from)?;
    if opts.setup_only {
        return Ok(Outcome::set_up(target));
    }

    let dt = scene.time.macro_step;
    let total = (scene.time.duration / dt).round() as u64;
    let every = (scene.energy_every() / scene.md_steps_per_macro()).max(1);
    let bound = MAX_DISPLACEMENT * scene.lattice.a0;
    let mut bar = report::progress_bar(total, opts.progress, format!("{} pure PD", scene.name), "macro steps");
    let (mut samples, mut centroid, mut profiles) = (Vec::new(), Vec::new(), Vec::new());
    let pd_clock = Instant::now();
    for step in 0..=total {
        if step > 0 {
            verlet_step(&mut body, dt);
            guard(&body, step, bound).context("pure-PD run stopped; nothing was written")?;
        }
        let t = step as f64 * dt;
        if step % every == 0 || step == total {
            samples.push(EnergySample { t, regions: [0.0, 0.0, body.potential_energy() + body.kinetic_energy()], kinetic_atomistic: 0.0 });
            if dim == 1 {
                centroid.push((t, diagnostics::centroid_x(body.x.iter().zip(&body.u).map(|(x, u)| (x[0], u[0])))));
            }
        }
        if scene.output.profiles.contains(&step) {
            profiles.push((step, body.u.clone()));
        }
        if step % 64 == 0 {
            bar.set_position(step);
            if crate::interrupt::requested() {
                bar.finish_and_clear();
                return Err(crate::interrupt::Interrupted(format!(
                    "interrupted at macro step {step}; a pure-PD run is not resumable: its partial directory is removed, run it again"
                ))
                .into());
            }
        }
    }
    let pd_seconds = pd_clock.elapsed().as_secs_f64();
    bar.finish_and_clear();

    for (step, u) in &profiles {
        if dim == 1 {
            // All points are macro points: the same file under both names of a coupled run's.
            for name in [format!("profile_{step}.csv"), format!("profile_{step}_macro.csv")] {
                dir.write_csv(&name, &crate::output::PROFILE_HEADER, body.x.iter().zip(u).map(|(x, u)| vec![x[0], u[0]]))?;
            }
        } else {
            dir.write_field(&format!("field_{step}.csv"), dim, body.x.iter().zip(u))?;
        }
    }
    report::write_energy(&dir, &format!("{}: energy (pure PD)", scene.name), &samples, None)?;
    if dim == 1 {
        let curves: Vec<(u64, Vec<(f64, f64)>)> =
            profiles.iter().map(|(step, u)| (*step, body.x.iter().zip(u).map(|(x, u)| (x[0], u[0])).collect())).collect();
        report::plot_profiles(&dir, &format!("{}: displacement (pure PD)", scene.name), &geometry, scene.time.macro_step, &curves)?;
    }
    let mut metrics = Metrics {
        energy_drift: diagnostics::energy_drift(&samples),
        initial_energy_ev: samples.first().map(EnergySample::total),
        stable_macro_step: Some(limit),
        pd_points: Some(body.len()),
        pd_bonds: Some(body.bonds()),
        macro_steps: Some(total),
        wall_seconds: wall.elapsed().as_secs_f64(),
        seconds_per_point_step: Some(pd_seconds / (total.max(1) as f64 * body.len() as f64)),
        lammps_seconds: 0.0,
        coupler_seconds: pd_seconds,
        ..Metrics::default()
    };
    if dim == 1 {
        diagnostics::record_wave_speeds(&mut metrics, scene, &centroid);
    }
    let summary = Summary::new(Mode::PurePd, scene, &geometry, lammps_info, metrics);
    summary.write(&dir)?;
    Ok(Outcome::finished(dir.finish()?, summary))
}
