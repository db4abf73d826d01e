//! `peribridge bench pd`: seconds per point-step and bond-steps per second of the PD engine on
//! the 2-D wave2d macro grid and on a ~100,000-point 3-D simple-cubic grid, each against LAMMPS
//! `peri/lps` on the same number of points with the same horizon (serial, and on
//! every core as MPI ranks), and the memory per bond of both.

use std::time::Instant;

use anyhow::{Context, Result};

use crate::lammps::Lammps;
use crate::lattice::{Lattice, LatticeKind};
use crate::material::Morse;
use crate::peridynamics::grid::simple_cubic;
use crate::peridynamics::{verlet_step, CauchyBorn, Influence, PdBody, PdOptions};
use crate::tensor::V3;

const A0: f64 = 2.878;
const MASS: f64 = 26.98;

/// One engine measurement.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Timing {
    pub label: String,
    pub points: usize,
    /// Directed bonds (each pair counted from both ends), the count `peri/lps` loops over.
    pub bonds: usize,
    pub steps: usize,
    pub seconds_per_point_step: f64,
    pub bond_steps_per_second: f64,
    pub bytes_per_bond: f64,
}

/// One case of the benchmark: peribridge and LAMMPS on the same point count and horizon.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Case {
    pub name: String,
    pub peribridge: Timing,
    pub lammps: Vec<Timing>,
    /// LAMMPS's best seconds per point-step over peribridge's.
    pub speedup: f64,
}

/// Small deterministic displacements, so that every bond is stretched.
fn perturb(body: &mut PdBody) {
    for a in 0..body.len() {
        body.u[a] = [0, 1, 2].map(|k| if k < body.dim { 1e-4 * ((((a * 7 + k * 13) % 17) as f64) / 8.0 - 1.0) } else { 0.0 });
    }
    body.compute_forces();
}

fn time_engine(label: &str, mut body: PdBody, steps: usize) -> Timing {
    perturb(&mut body);
    verlet_step(&mut body, 0.006);
    let t0 = Instant::now();
    for _ in 0..steps {
        verlet_step(&mut body, 0.006);
    }
    let s = t0.elapsed().as_secs_f64();
    Timing {
        label: label.into(),
        points: body.len(),
        bonds: body.bonds(),
        steps,
        seconds_per_point_step: s / (steps * body.len()) as f64,
        bond_steps_per_second: (steps * body.bonds()) as f64 / s,
        bytes_per_bond: body.heap_bytes() as f64 / body.bonds() as f64,
    }
}

/// The LAMMPS input of a `peri/lps` run on an n₀ × n₁ × n₂ simple-cubic block of spacing h
/// with horizon `delta`; the first `run 1` builds the bond families and is not timed.
fn lammps_script(n: [usize; 3], h: f64, delta: f64, steps: usize) -> Vec<String> {
    vec![
        "units metal".into(),
        "dimension 3".into(),
        "boundary s s s".into(),
        "atom_style peri".into(),
        "atom_modify map array".into(),
        format!("lattice sc {h}"),
        format!("region b block 0 {} 0 {} 0 {}", n[0] - 1, n[1] - 1, n[2] - 1),
        "create_box 1 b".into(),
        "create_atoms 1 region b".into(),
        "pair_style peri/lps".into(),
        // Bulk and shear moduli (bar): soft enough to be stable at this step with PERI's masses
        // (their values do not change the cost); s00 is large so that no bond breaks.
        format!("pair_coeff * * 1.0 0.5 {delta} 10.0 0.25"),
        "set group all density 2.7".into(),
        format!("set group all volume {}", h * h * h),
        "velocity all create 1e-4 4928 dist gaussian".into(),
        "neighbor 1.0 bin".into(),
        "fix integrate all nve".into(),
        "timestep 0.001".into(),
        "thermo 0".into(),
        "run 1".into(),
        format!("run {steps} pre no post no"),
    ]
}

fn lammps_timing(label: String, points: usize, bonds: usize, steps: usize, seconds: f64, mib: f64) -> Timing {
    Timing {
        label,
        points,
        bonds,
        steps,
        seconds_per_point_step: seconds / (steps * points) as f64,
        bond_steps_per_second: (steps * bonds) as f64 / seconds,
        bytes_per_bond: mib * 1048576.0 / bonds as f64,
    }
}

/// Serial `peri/lps` in this process, timed around the last `run`.
fn time_lammps(n: [usize; 3], h: f64, delta: f64, steps: usize, bonds: usize) -> Result<Timing> {
    let mut lmp = Lammps::open_quiet()?;
    let script = lammps_script(n, h, delta, steps);
    let (timed, setup) = script.split_last().expect("script has a run");
    lmp.commands(setup.iter().map(String::as_str))?;
    let t0 = Instant::now();
    lmp.command(timed)?;
    let s = t0.elapsed().as_secs_f64();
    Ok(lammps_timing("LAMMPS peri/lps, serial".into(), lmp.natoms(), bonds, steps, s, lmp.memory_mib()))
}

/// `peri/lps` on `ranks` MPI ranks (`mpiexec -np ranks lmp`, the wheel's own), timed by LAMMPS's
/// "Loop time" of the last run; None when no mpiexec sits beside `lmp`.
/// (`peri/lps/omp` is not used: in this LAMMPS it computes no forces at all — the temperature of
/// a perturbed block stays constant and E_pair = 0 — so its timing would mean nothing.)
fn time_lammps_mpi(n: [usize; 3], h: f64, delta: f64, steps: usize, bonds: usize, ranks: usize) -> Result<Option<Timing>> {
    let lmp = std::path::Path::new(env!("PERIBRIDGE_LAMMPS_LMP"));
    let Some(mpiexec) = lmp.parent().map(|d| d.join("mpiexec")).filter(|p| p.is_file()) else { return Ok(None) };
    let dir = tempfile::tempdir()?;
    let input = dir.path().join("in.peri");
    std::fs::write(&input, lammps_script(n, h, delta, steps).join("\n") + "\n")?;
    let out = std::process::Command::new(mpiexec)
        .args(["-np", &ranks.to_string()])
        .arg(lmp)
        .args(["-log", "none", "-in"])
        .arg(&input)
        .output()?;
    let text = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        anyhow::bail!("mpiexec -np {ranks} lmp failed: {}", text.lines().rev().take(3).collect::<Vec<_>>().join(" | "));
    }
    // "Loop time of 0.23 on 2 procs for 10 steps with 10648 atoms"
    let loop_line = text.lines().rfind(|l| l.starts_with("Loop time of")).context("no Loop time line")?;
    let words: Vec<&str> = loop_line.split_whitespace().collect();
    let (seconds, points): (f64, usize) = (words[3].parse()?, words[words.len() - 2].parse()?);
    // "Per MPI rank memory allocation (min/avg/max) = a | b | c Mbytes"
    let mib = text
        .lines()
        .rfind(|l| l.starts_with("Per MPI rank memory"))
        .and_then(|l| l.split('=').nth(1)?.split('|').nth(1)?.trim().parse::<f64>().ok())
        .map_or(0.0, |m| m * ranks as f64);
    Ok(Some(lammps_timing(format!("LAMMPS peri/lps, {ranks} MPI ranks"), points, bonds, steps, seconds, mib)))
}

fn body(dim: usize, x: Vec<V3>, lattice: &Lattice, pot: Morse, point_volume: f64, sites: f64, horizon: f64) -> Result<PdBody> {
    let n = x.len();
    let opts = PdOptions { horizon, influence: Influence::Constant, stabilization: 1.0, periodic: [0.0; 3] };
    Ok(PdBody::new(dim, x, vec![sites * MASS; n], vec![point_volume; n], CauchyBorn::new(Box::new(pot), lattice), &opts)?)
}

/// Runs both cases; `scale` < 1 shrinks the grids (for a quick look).
pub fn run(scale: f64, threads: usize) -> Result<Vec<Case>> {
    let morse = |cutoff| Morse { d: 0.0965, a: 2.71, r0: A0, cutoff };
    let mut cases = Vec::new();

    // 2-D: wave2d's 160 × 160 triangular super-lattice of 3 a0 (9 atoms per point), δ = h.
    let n2 = ((160.0 * scale.sqrt()).round() as usize).max(8);
    let tri = Lattice::new(LatticeKind::Triangular, A0);
    let sup = Lattice::new(LatticeKind::Triangular, 3.0 * A0);
    let x: Vec<V3> = (0..n2 * n2).map(|i| sup.position([(i % n2) as i64, (i / n2) as i64, 0])).collect();
    let h2 = 3.0 * A0;
    let b2 = body(2, x, &tri, morse(4.317), 9.0 * tri.site_volume(), 9.0, h2)?;
    let engine = time_engine(&format!("peribridge 2-D {n2}×{n2}, δ = h"), b2, 200);
    // LAMMPS PERI is 3-D only: the same number of points as a simple-cubic block, same δ/h.
    // 160 × 160 = 40 × 40 × 16.
    let nx = ((engine.points as f64 / 16.0).sqrt().round() as usize).max(2);
    let block = [nx, nx, (engine.points / (nx * nx)).max(1)];
    let lmp_bonds = body(3, simple_cubic(block, h2), &Lattice::new(LatticeKind::Fcc, A0), morse(1.2 * A0), h2.powi(3), 1.0, h2)?.bonds();
    cases.push(case(
        format!("2-D {n2}×{n2} grid vs LAMMPS {}×{}×{} block, δ = h", block[0], block[1], block[2]),
        engine,
        block,
        h2,
        h2,
        lmp_bonds,
        200,
        threads,
    )?);

    // 3-D: a 47³ simple-cubic grid (103,823 points), δ = 3.015 h (LAMMPS PERI's usual horizon).
    let n3 = ((47.0 * scale.cbrt()).round() as usize).max(8);
    let fcc = Lattice::new(LatticeKind::Fcc, A0);
    let h3 = 2.0 * 2f64.sqrt() * A0;
    let delta3 = 3.015 * h3;
    let b3 = body(3, simple_cubic([n3; 3], h3), &fcc, morse(1.2 * A0), h3.powi(3), 32.0, delta3)?;
    let bonds = b3.bonds();
    let engine = time_engine(&format!("peribridge 3-D {n3}³, δ = 3.015 h"), b3, 10);
    cases.push(case(format!("3-D {n3}³ grid, δ = 3.015 h"), engine, [n3; 3], h3, delta3, bonds, 10, threads)?);
    Ok(cases)
}

#[allow(clippy::too_many_arguments)]
fn case(name: String, engine: Timing, block: [usize; 3], h: f64, delta: f64, bonds: usize, steps: usize, threads: usize) -> Result<Case> {
    let mut lammps = vec![time_lammps(block, h, delta, steps, bonds)?];
    if threads > 1 {
        lammps.extend(time_lammps_mpi(block, h, delta, steps, bonds, threads)?);
    }
    let best = lammps.iter().map(|t| t.seconds_per_point_step).fold(f64::INFINITY, f64::min);
    Ok(Case { name, speedup: best / engine.seconds_per_point_step, peribridge: engine, lammps })
}
