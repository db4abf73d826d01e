//! The pure-MD baseline of a scene (DESIGN.md section 4): the whole domain atomistic in LAMMPS,
//! with the scene's potential, time step and initial condition, and the same diagnostics as a
//! coupled run, coarse-grained to the PD cells.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Result};
use serde_json::json;

use crate::diagnostics::{self, EnergySample};
use crate::error::InputError;
use crate::initial::{chain_wave_speed, initial_state};
use crate::lammps::{validate_in_child, Lammps, Tag};
use crate::material::check::check_against_lammps;
use crate::md::{self, KE_COMPUTE, PE_COMPUTE};
use crate::output::plot::{line_plot, Axes, Series};
use crate::output::RunDir;
use crate::scene::{Geometry, InitialCondition, Region, Scene};

/// Options of `peribridge baseline`.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Run directory; default `runs/<scene>-baseline`.
    pub out: Option<PathBuf>,
    pub force: bool,
    /// Show a progress bar on the terminal.
    pub progress: bool,
}

/// What a finished baseline reports.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub dir: PathBuf,
    pub summary: serde_json::Value,
}

/// Largest displacement (in a0) the blow-up guard accepts before it stops the run.
const MAX_DISPLACEMENT: f64 = 0.5;

/// Checks what can be checked before any output exists: the potential against LAMMPS (also in a
/// child `lmp` when this LAMMPS has no exceptions) and LAMMPS's acceptance of the set-up.
fn open(scene: &Scene, geometry: &Geometry) -> Result<Lammps> {
    let sites: Vec<[f64; 3]> = geometry.sites.iter().map(|s| s.x).collect();
    let dim = geometry.lattice.dim();
    let probe = Lammps::open_quiet()?;
    if !probe.build_info().has_exceptions || std::env::var_os("PERIBRIDGE_VALIDATE_IN_CHILD").is_some() {
        let lmp = env!("PERIBRIDGE_LAMMPS_LMP");
        if lmp.is_empty() {
            bail!("this LAMMPS has no exceptions and no lmp executable was found to validate the input with");
        }
        let mut script: Vec<String> = md::header(dim);
        script.push("region b block -10 10 -10 10 -10 10 units box".into());
        script.push("create_box 1 b".into());
        script.extend(md::potential(scene));
        script.push("create_atoms 1 single 0 0 0 units box".into());
        script.push("run 0".into());
        validate_in_child(Path::new(lmp), &script.join("\n")).map_err(InputError::from)?;
    }
    drop(probe);
    check_against_lammps(scene).map_err(InputError::from)?;
    md::open_scene(scene, &sites, dim).map_err(InputError::from)
}

/// Displacements u = x − X of all atoms, ordered by id (= site index + 1).
fn displacements(x: &[f64], geometry: &Geometry) -> Vec<[f64; 3]> {
    geometry.sites.iter().enumerate().map(|(i, s)| [0, 1, 2].map(|d| x[3 * i + d] - s.x[d])).collect()
}

/// Stops a run whose state is not finite or has moved beyond physical bounds.
fn guard(step: u64, geometry: &Geometry, u: &[[f64; 3]], v: &[f64]) -> Result<()> {
    let bound = MAX_DISPLACEMENT * geometry.lattice.a0;
    for (i, (ui, s)) in u.iter().zip(&geometry.sites).enumerate() {
        let vi = &v[3 * i..3 * i + 3];
        let bad_u = ui.iter().any(|c| !c.is_finite() || c.abs() > bound);
        if bad_u || vi.iter().any(|c| !c.is_finite()) {
            bail!(
                "blow-up at MD step {step}: atom {} ({:?} region, reference x = {:?}) has u = {:?} Å, v = {:?} Å/ps (accepted: finite, |u| ≤ {bound:.3} Å)",
                i + 1,
                s.region,
                s.x,
                ui,
                vi
            );
        }
    }
    Ok(())
}

/// Runs the baseline of `scene` and writes its run directory.
pub fn run(scene: &Scene, opts: &Options) -> Result<Outcome> {
    let wall = Instant::now();
    let geometry = scene.geometry();
    let mut lmp = open(scene, &geometry)?;
    let target = opts.out.clone().unwrap_or_else(|| PathBuf::from(format!("runs/{}-baseline", scene.name)));
    let dir = RunDir::create(&target, opts.force).map_err(InputError::from)?;
    let dim = geometry.lattice.dim();
    let n = geometry.sites.len();
    let ids: Vec<Tag> = (1..=n as Tag).collect();

    // Reference per-atom energies of the perfect lattice (surfaces included).
    let every = scene.energy_every();
    lmp.command(&format!("thermo {every}"))?;
    lmp.command("thermo_style custom step pe ke etotal")?;
    lmp.command("run 0 post no")?;
    let pe_ref = lmp.gather(&format!("c_{PE_COMPUTE}"), 1)?;

    let (u0, v0) = initial_state(scene, &geometry);
    let x0: Vec<f64> = geometry.sites.iter().zip(&u0).flat_map(|(s, u)| [0, 1, 2].map(|d| s.x[d] + u[d])).collect();
    lmp.scatter_subset("x", 3, &ids, &x0)?;
    lmp.scatter_subset("v", 3, &ids, &v0.concat())?;
    lmp.command("fix integrate all nve")?;
    if let Some(k) = scene.output.dump_every {
        lmp.command(&format!("dump ovito all custom {k} {} id type x y z vx vy vz", dir.path("dump.lammpstrj").display()))?;
    }
    lmp.command("run 0 post no")?;

    let total = scene.md_steps();
    let per_macro = scene.md_steps_per_macro();
    let mut stops: Vec<u64> = (1..=total / every).map(|k| k * every).collect();
    stops.extend(scene.output.profiles.iter().map(|p| p * per_macro));
    stops.push(total);
    stops.retain(|&s| s > 0);
    stops.sort_unstable();
    stops.dedup();

    let bar = progress_bar(total, opts.progress, &scene.name);
    let mut samples: Vec<EnergySample> = Vec::new();
    let mut centroid: Vec<(f64, f64)> = Vec::new();
    let mut profiles: Vec<(u64, Vec<[f64; 3]>)> = Vec::new();
    let mut lammps_seconds = 0.0;
    let mut step = 0u64;
    loop {
        let x = lmp.gather("x", 3)?;
        let v = lmp.gather("v", 3)?;
        let u = displacements(&x, &geometry);
        guard(step, &geometry, &u, &v)?;
        let t = step as f64 * scene.time.md_step;
        if step % every == 0 || step == total {
            let ke = lmp.gather(&format!("c_{KE_COMPUTE}"), 1)?;
            let pe = lmp.gather(&format!("c_{PE_COMPUTE}"), 1)?;
            samples.push(EnergySample { t, regions: diagnostics::region_energies(&geometry, &ke, &pe, &pe_ref) });
            if dim == 1 {
                centroid.push((t, diagnostics::centroid_x(&geometry, &u)));
            }
        }
        if step % per_macro == 0 && scene.output.profiles.contains(&(step / per_macro)) {
            profiles.push((step / per_macro, u));
        }
        let Some(&next) = stops.iter().find(|&&s| s > step) else { break };
        let t0 = Instant::now();
        lmp.command(&format!("run {} pre no post no", next - step))?;
        lammps_seconds += t0.elapsed().as_secs_f64();
        step = next;
        bar.set_position(step);
    }
    bar.finish_and_clear();

    write_outputs(scene, &geometry, &dir, &samples, &profiles)?;
    let summary = summary(scene, &geometry, &lmp, &samples, &centroid, wall.elapsed().as_secs_f64(), lammps_seconds);
    dir.write_json("summary.json", &summary)?;
    let dir = dir.finish()?;
    Ok(Outcome { dir, summary })
}

fn progress_bar(total: u64, show: bool, name: &str) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{prefix} [{bar:40}] {pos}/{len} MD steps, {per_sec}, ETA {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_prefix(format!("{name} baseline"));
    bar
}

fn write_outputs(
    scene: &Scene,
    geometry: &Geometry,
    dir: &RunDir,
    samples: &[EnergySample],
    profiles: &[(u64, Vec<[f64; 3]>)],
) -> Result<()> {
    let dim = geometry.lattice.dim();
    dir.write_csv(
        "energy.csv",
        &["t_ps", "E_atomistic", "E_transition", "E_macro", "E_total"],
        samples.iter().map(|s| vec![s.t, s.regions[0], s.regions[1], s.regions[2], s.total()]),
    )?;
    for (step, u) in profiles {
        let cells = diagnostics::coarse_grain(geometry, u);
        if dim == 1 {
            dir.write_csv(&format!("profile_{step}.csv"), &["x", "u"], geometry.sites.iter().zip(u).map(|(s, u)| vec![s.x[0], u[0]]))?;
            dir.write_csv(
                &format!("profile_{step}_cells.csv"),
                &["x", "u"],
                geometry.cell_centres.iter().zip(&cells).map(|(c, u)| vec![c[0], u[0]]),
            )?;
        } else {
            let header: &[&str] = if dim == 2 { &["X", "Y", "ux", "uy"] } else { &["X", "Y", "Z", "ux", "uy", "uz"] };
            dir.write_csv(
                &format!("field_{step}.csv"),
                header,
                geometry.cell_centres.iter().zip(&cells).map(|(c, u)| c[..dim].iter().chain(&u[..dim]).copied().collect()),
            )?;
        }
    }
    let e0 = samples.first().map_or(1.0, EnergySample::total);
    let names = ["atomistic", "transition", "macro"];
    let mut series: Vec<Series> =
        (0..3).map(|r| Series::new(format!("E_{} / E0", names[r]), samples.iter().map(|s| (s.t, s.regions[r] / e0)).collect())).collect();
    series.push(Series::new("E_total / E0", samples.iter().map(|s| (s.t, s.total() / e0)).collect()));
    line_plot(
        &dir.path("energy.png"),
        &Axes { title: &format!("{}: region energies (pure MD)", scene.name), x: "t (ps)", y: "E / E(0)", marks: &[] },
        &series,
    )?;
    if dim == 1 && !profiles.is_empty() {
        let series: Vec<Series> = profiles
            .iter()
            .map(|(step, u)| Series::new(format!("{step} Δt_m"), geometry.sites.iter().zip(u).map(|(s, u)| (s.x[0], u[0])).collect()))
            .collect();
        let marks = region_marks(geometry);
        line_plot(
            &dir.path("profiles.png"),
            &Axes { title: &format!("{}: displacement (pure MD)", scene.name), x: "x (Å)", y: "u (Å)", marks: &marks },
            &series,
        )?;
    }
    Ok(())
}

/// x positions of the A|T and T|M boundaries (1-D).
pub fn region_marks(geometry: &Geometry) -> Vec<f64> {
    let a0 = geometry.lattice.a0;
    let (a, t) = (geometry.atomistic_box.1[0] as f64, geometry.inner_box.1[0] as f64);
    vec![(a - 0.5) * a0, (t - 0.5) * a0]
}

fn summary(
    scene: &Scene,
    geometry: &Geometry,
    lmp: &Lammps,
    samples: &[EnergySample],
    centroid: &[(f64, f64)],
    wall: f64,
    lammps_seconds: f64,
) -> serde_json::Value {
    let md_steps = scene.md_steps();
    let mut metrics = json!({
        "residual_energy": diagnostics::residual_at(samples, scene.time.duration),
        "energy_drift": diagnostics::energy_drift(samples),
        "initial_energy_ev": samples.first().map(EnergySample::total),
        "wall_seconds": wall,
        "md_steps": md_steps,
        "seconds_per_md_step": lammps_seconds / md_steps.max(1) as f64,
        "lammps_seconds": lammps_seconds,
        "coupler_seconds": 0.0,
    });
    let residuals: serde_json::Map<String, serde_json::Value> =
        scene.output.residual_times.iter().map(|&t| (format!("{t}"), json!(diagnostics::residual_at(samples, t)))).collect();
    metrics["residual_energy_at"] = residuals.into();
    if geometry.lattice.dim() == 1 {
        if let Some(c) = wave_speed(scene, centroid) {
            metrics["wave_speed"] = json!(c);
        }
        if let Some(p) = scene.material.analytic {
            metrics["wave_speed_analytic"] = json!(chain_wave_speed(p.build().as_ref(), scene.lattice.a0, scene.material.mass));
        }
    }
    let counts = geometry.region_counts();
    json!({
        "mode": "baseline",
        "scene": scene,
        "versions": { "peribridge": env!("CARGO_PKG_VERSION"), "lammps": lmp.build_info() },
        "machine": machine(),
        "regions": { "atomistic_atoms": counts[Region::Atomistic as usize], "transition_atoms": counts[Region::Transition as usize], "macro_atoms": counts[Region::Macro as usize] },
        "metrics": metrics,
    })
}

/// Slope of the displacement centroid over the second half of the run, once the pulse has left
/// the free end (needs a gaussian pulse on the chain).
fn wave_speed(scene: &Scene, centroid: &[(f64, f64)]) -> Option<f64> {
    let InitialCondition::GaussianPulse { cutoff, .. } = scene.initial else { return None };
    let c_guess = scene.material.analytic.map(|p| chain_wave_speed(p.build().as_ref(), scene.lattice.a0, scene.material.mass));
    let t_free = c_guess.map_or(0.0, |c| 1.1 * cutoff / c);
    let t_lo = t_free.max(0.5 * scene.time.duration);
    let window: Vec<(f64, f64)> = centroid.iter().copied().filter(|p| p.0 >= t_lo).collect();
    (window.len() >= 3).then(|| diagnostics::slope(&window))
}

/// Host name and cores of this machine.
pub fn machine() -> serde_json::Value {
    let host = std::fs::read_to_string("/etc/hostname").map(|s| s.trim().to_string()).unwrap_or_default();
    json!({ "host": host, "cores": std::thread::available_parallelism().map_or(1, |n| n.get()), "os": std::env::consts::OS })
}
