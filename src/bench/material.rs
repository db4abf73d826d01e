//! `peribridge bench material`: the LAMMPS-fitted Cauchy–Born table against the analytic Morse
//! material — build time, and the PD step cost with each on the same body, in the same run.

use std::time::Instant;

use anyhow::Result;

use crate::lattice::{Lattice, LatticeKind};
use crate::material::lammps_cell::LammpsCell;
use crate::material::table::FittedMaterial;
use crate::peridynamics::grid::simple_cubic;
use crate::peridynamics::{verlet_step, CauchyBorn, Influence, Material, PdBody, PdOptions};
use crate::scene::Scene;

/// One case: seconds to build the table, and seconds per PD step with (analytic, table).
#[derive(Debug, serde::Serialize)]
pub struct Case {
    pub name: String,
    pub build_seconds: f64,
    pub analytic_step: f64,
    pub table_step: f64,
}

/// Alternating timed runs per material.
const REPEATS: usize = 5;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn step_time(body: &mut PdBody, steps: usize) -> f64 {
    for a in 0..body.len() {
        body.u[a] = [0, 1, 2].map(|k| if k < body.dim { 1e-4 * ((((a * 7 + k * 13) % 17) as f64) / 8.0 - 1.0) } else { 0.0 });
    }
    body.compute_forces();
    let t0 = Instant::now();
    for _ in 0..steps {
        verlet_step(body, 0.001);
    }
    t0.elapsed().as_secs_f64() / steps as f64
}

/// A scene on `kind` with the Morse potential of wave1d (cutoff `cutoff`), for the cell only.
fn morse_scene(kind: &str, cutoff: f64) -> Result<Scene> {
    let text = std::fs::read_to_string("configs/wave1d-pd.toml")?
        .replace("morse 4.317", &format!("morse {cutoff}"))
        .replace("cutoff = 4.317", &format!("cutoff = {cutoff}"));
    let mut s = Scene::parse(&text)?;
    s.lattice.kind = match kind {
        "fcc" => LatticeKind::Fcc,
        _ => LatticeKind::Chain,
    };
    Ok(s)
}

fn case(name: &str, scene: &Scene, x: Vec<[f64; 3]>, dim: usize, spacing: f64, volume: f64, steps: usize) -> Result<Case> {
    let lattice = Lattice::new(scene.lattice.kind, scene.lattice.a0);
    let pot = scene.material.analytic.expect("Morse").build();
    let cutoff = pot.cutoff();
    let t0 = Instant::now();
    let mut cell = LammpsCell::new(&scene.crystal(), cutoff)?;
    let table = FittedMaterial::build(&mut cell, dim, 0.01)?;
    let build_seconds = t0.elapsed().as_secs_f64();
    let opts = PdOptions { horizon: spacing, influence: Influence::Constant, stabilization: 1.0, periodic: [0.0; 3] };
    let n = x.len();
    let body = |m: Box<dyn Material>| PdBody::new(dim, x.clone(), vec![1000.0; n], vec![volume; n], m, &opts);
    let (mut analytic, mut fitted) = (body(Box::new(CauchyBorn::new(pot, &lattice)))?, body(Box::new(table))?);
    // Medians of alternating runs: single runs on this 2-core machine vary by ±50 %.
    let (mut a, mut t): (Vec<f64>, Vec<f64>) =
        (0..REPEATS).map(|_| (step_time(&mut analytic, steps), step_time(&mut fitted, steps))).unzip();
    Ok(Case { name: name.into(), build_seconds, analytic_step: median(&mut a), table_step: median(&mut t) })
}

pub fn run() -> Result<Vec<Case>> {
    let chain = morse_scene("chain", 4.317)?;
    let h1 = 5.0 * chain.lattice.a0;
    let x1: Vec<[f64; 3]> = (0..250).map(|i| [i as f64 * h1, 0.0, 0.0]).collect();
    let fcc = morse_scene("fcc", 1.2 * 2.878)?;
    let h3 = 2.0 * 2f64.sqrt() * 2.878;
    Ok(vec![
        case("chain, 250 points (wave1d-pd)", &chain, x1, 1, h1, h1, 2000)?,
        case("fcc on a 22³ simple-cubic grid, δ = h", &fcc, simple_cubic([22; 3], h3), 3, h3, h3.powi(3), 20)?,
    ])
}
