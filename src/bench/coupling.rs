//! `peribridge bench coupling`: the coupled run's cost against LAMMPS alone, both timed in the
//! same process (docs/design.md section 4, "cost"; issue item 6).
//! 1. The coupled wave1d (seconds per MD step inside LAMMPS's `run`, callback included) against
//!    a plain LAMMPS run of the same atoms (A ∪ T) under `fix nve`, same steps, same chunks,
//!    the two interleaved chunk by chunk.
//! 2. The binding's own callback cost: a 150 × 150 triangular Morse lattice (22,500 atoms) under
//!    `fix nve`, with and without a `fix external` whose callback reads the forces and writes the
//!    positions of the outer 4 rows of atoms (2,336) every step; the two interleaved.

use std::time::Instant;

use anyhow::Result;

use crate::initial::initial_state;
use crate::lammps::{Lammps, Tag};
use crate::lattice::{Lattice, LatticeKind};
use crate::md;
use crate::run::coupled::Coupled;
use crate::scene::{Geometry, Region, Scene};
use crate::tensor::V3;

/// One line of the report.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Line {
    pub label: String,
    pub seconds_per_step: f64,
}

/// Repeats of the interleaved measurement in [`coupled_vs_lammps`] (one with full MD: it takes
/// seven times as long as the other two together).
const REPEATS: usize = 3;

/// What [`coupled_vs_lammps`] measured: seconds per MD step of the coupled run, of LAMMPS alone
/// on its A ∪ T atoms, of full MD of the whole domain when asked, and of the coupled run's
/// callback; each pass's ratio coupled / LAMMPS alone.
pub struct CouplingCost {
    pub coupled: Line,
    pub alone: Line,
    pub full: Option<Line>,
    pub callback: f64,
    pub ratios: Vec<f64>,
    /// A ∪ T's atoms and the whole domain's.
    pub atoms: [usize; 2],
}

/// The coupled run of `scene` against LAMMPS alone on its A ∪ T atoms (and, with `full_md`,
/// against full MD of the whole domain, the pure-MD baseline's atoms), interleaved: all are set
/// up side by side in this process and advance in turns, one of the coupled run's chunks (its
/// stops between samples, `run N pre no post no`) at a time, which goes first rotating. So the
/// machine's drift, ±15 % between runs a minute apart on this VM (whole wave2d baselines of
/// 169 and 210 s back to back), falls on all alike; whole runs one after the other gave paired
/// ratios of 1.06–1.50 for the same code. Only the `run` commands are timed; between them the
/// coupled run gathers and guards its atoms and samples its energies as `peribridge run` does
/// (outputs aside), and the others gather the same per-atom energies. The scene's own
/// `[lammps] commands` are not issued in any of them: the bench measures the coupling.
pub fn coupled_vs_lammps(scene: &Scene, full_md: bool) -> Result<CouplingCost> {
    let (mut coupled, mut alone, mut full, mut callback) = (0.0, 0.0, 0.0, 0.0);
    let (mut ratios, mut steps) = (Vec::new(), 0);
    for _ in 0..if full_md { 1 } else { REPEATS } {
        let (c, a, f, cb) = interleaved(scene, full_md)?;
        ratios.push(c / a);
        full += f.unwrap_or(0.0);
        (coupled, alone, callback) = (coupled + c, alone + a, callback + cb);
        steps += scene.md_steps();
    }
    let g = scene.geometry();
    let atoms = g.sites.iter().filter(|s| s.region != Region::Macro).count();
    let per_step = |t: f64| t / steps as f64;
    Ok(CouplingCost {
        coupled: Line {
            label: format!("coupled {} (A ∪ T in LAMMPS, T and M in the callback)", scene.name),
            seconds_per_step: per_step(coupled),
        },
        alone: Line { label: format!("LAMMPS alone, the same {atoms} atoms, fix nve"), seconds_per_step: per_step(alone) },
        full: full_md.then(|| Line {
            label: format!("full MD of the whole domain, {} atoms, fix nve", g.sites.len()),
            seconds_per_step: per_step(full),
        }),
        callback: per_step(callback),
        ratios,
        atoms: [atoms, g.sites.len()],
    })
}

pub fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// One interleaved pass over the scene's steps: seconds in the coupled run's `run` commands,
/// in LAMMPS alone's, in full MD's (when asked), and in the coupled run's callback.
fn interleaved(scene: &Scene, full_md: bool) -> Result<(f64, f64, Option<f64>, f64)> {
    let geometry = md::reference_geometry(scene)?;
    let (u0, v0) = initial_state(scene, &geometry);
    let mut alone = plain_md(scene, &geometry, &u0, &v0, false)?;
    let mut full = if full_md { Some(plain_md(scene, &geometry, &u0, &v0, true)?) } else { None };
    let mut c = Coupled::new(scene, geometry, &u0, &v0, false)?;
    c.lammps(|lmp| lmp.command("run 0 post no"))??;
    let (every, mut step) = (scene.energy_every(), 0);
    let mut seconds = [0.0; 3];
    for (k, next) in scene.stops().into_iter().enumerate() {
        let run = format!("run {} pre no post no", next - step);
        for turn in 0..3 {
            let which = (turn + k) % 3;
            let t0 = Instant::now();
            match which {
                0 => c.lammps(|lmp| lmp.command(&run))??,
                1 => alone.command(&run)?,
                _ => match full.as_mut() {
                    Some(f) => f.command(&run)?,
                    None => continue,
                },
            }
            seconds[which] += t0.elapsed().as_secs_f64();
        }
        step = next;
        let (x, v) = (c.lmp.gather("x", 3)?, c.lmp.gather("v", 3)?);
        crate::diagnostics::guard_atoms(step, &c.geometry, &c.lmp_sites, &x, &v)?;
        if step % every == 0 {
            c.energies(0.0)?;
        }
        for lmp in std::iter::once(&mut alone).chain(full.as_mut()) {
            lmp.gather(&format!("c_{}", md::PE_COMPUTE), 1)?;
            lmp.gather(&format!("c_{}", md::KE_COMPUTE), 1)?;
        }
    }
    let callback = c.zone.state().seconds;
    Ok((seconds[0], seconds[1], full_md.then_some(seconds[2]), callback))
}

/// Plain LAMMPS under `fix nve` from the scene's initial state, set up: on its A ∪ T atoms, or
/// with `whole` on every site of the domain (the pure-MD baseline's atoms).
fn plain_md(scene: &Scene, g: &Geometry, u0: &[V3], v0: &[V3], whole: bool) -> Result<Lammps> {
    let sites: Vec<usize> = (0..g.sites.len()).filter(|&i| whole || g.sites[i].region != Region::Macro).collect();
    let x_ref: Vec<[f64; 3]> = sites.iter().map(|&i| g.sites[i].x).collect();
    let mut lmp = md::open_scene(scene, &x_ref, g.lattice.dim())?;
    let ids: Vec<Tag> = (1..=sites.len() as Tag).collect();
    let x0: Vec<f64> = sites.iter().flat_map(|&i| [0, 1, 2].map(|k| g.sites[i].x[k] + u0[i][k])).collect();
    let vv: Vec<f64> = sites.iter().flat_map(|&i| v0[i]).collect();
    lmp.scatter_subset("x", 3, &ids, &x0)?;
    lmp.scatter_subset("v", 3, &ids, &vv)?;
    lmp.command("fix integrate all nve")?;
    lmp.command(&format!("thermo {}", scene.energy_every()))?;
    lmp.command("run 0 post no")?;
    Ok(lmp)
}

/// Steps per turn of [`callback_cost`]'s interleaved runs.
const CHUNK: u64 = 50;

/// The callback cost on a 150 × 150 triangular lattice: (without, with) seconds per step, and
/// the seconds per step spent inside the Rust closure, medians of `REPEATS` pairs. A pair's
/// two instances are set up side by side and advance in turns of `CHUNK` steps, which goes
/// first alternating (whole runs one after the other varied by ±30 % on this 2-core machine,
/// more than the cost measured).
pub fn callback_cost(steps: u64) -> Result<(Line, Line, f64)> {
    let n = 150;
    let lat = Lattice::new(LatticeKind::Triangular, 2.878);
    let mut x = Vec::new();
    let mut boundary = Vec::new();
    for j in 0..n {
        for i in 0..n {
            x.push(lat.position([i as i64, j as i64, 0]));
            if i < 4 || j < 4 || i >= n - 4 || j >= n - 4 {
                boundary.push(x.len() as Tag);
            }
        }
    }
    let inside = std::rc::Rc::new(std::cell::Cell::new(0.0));
    let open = |with_callback: bool| -> Result<Lammps> {
        let mut lmp = Lammps::open_quiet()?;
        let script = crate::lammps_input::header(2)
            .into_iter()
            .chain(["region box block -10 700 -10 400 -0.5 0.5 units box".to_string(), "create_box 1 box".into()])
            .chain(["mass * 26.98".into(), "pair_style morse 4.317".into(), "pair_coeff * * 0.0965 2.71 2.878".into()])
            .collect::<Vec<_>>();
        lmp.commands(script.iter().map(String::as_str))?;
        let ids: Vec<Tag> = (1..=x.len() as Tag).collect();
        lmp.create_atoms(&ids, &vec![1; x.len()], &x, None)?;
        lmp.command("velocity all create 10.0 4928 dist gaussian")?;
        lmp.command("fix integrate all nve")?;
        lmp.command("timestep 0.001")?;
        lmp.command("thermo 0")?;
        if with_callback {
            lmp.command(&format!("group boundary id {}", md::id_ranges(&boundary)))?;
            let tags = boundary.clone();
            let mut local: Vec<usize> = Vec::new();
            let mut sink = 0.0;
            let clock = std::rc::Rc::clone(&inside);
            lmp.callback_fix("boundary", "boundary", move |s| {
                let t0 = Instant::now();
                if local.len() != tags.len() || tags.iter().zip(&local).any(|(t, &i)| s.ids.get(i) != Some(t)) {
                    let mut index = vec![usize::MAX; s.ids.len() + 1];
                    for (i, &t) in s.ids.iter().enumerate() {
                        index[t as usize] = i;
                    }
                    local = tags.iter().map(|&t| index[t as usize]).collect();
                }
                for &i in &local {
                    sink += s.f[i][0];
                    // The write is the cost measured: black_box keeps it.
                    s.x[i] = std::hint::black_box(s.x[i]);
                }
                std::hint::black_box(sink);
                clock.set(clock.get() + t0.elapsed().as_secs_f64());
                Ok(())
            })?;
        }
        lmp.command("run 10")?;
        Ok(lmp)
    };
    // Pairs of fresh instances, each pair interleaved: a pair's two instances can differ by a
    // few per cent by where their arrays fall in memory, whichever has the callback.
    let (mut without, mut with, mut closure) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..REPEATS {
        let mut lmps = [open(false)?, open(true)?];
        inside.set(0.0);
        let mut seconds = [0.0; 2];
        for k in 0..steps.div_ceil(CHUNK) {
            for j in if k % 2 == 0 { [0, 1] } else { [1, 0] } {
                let t0 = Instant::now();
                lmps[j].command(&format!("run {CHUNK} pre no post no"))?;
                seconds[j] += t0.elapsed().as_secs_f64();
            }
        }
        let done = (steps.div_ceil(CHUNK) * CHUNK) as f64;
        without.push(seconds[0] / done);
        with.push(seconds[1] / done);
        closure.push(inside.get() / done);
    }
    Ok((
        Line { label: format!("LAMMPS, {} atoms, fix nve", x.len()), seconds_per_step: median(&mut without) },
        Line {
            label: format!("the same with a callback reading f and writing x of {} atoms", boundary.len()),
            seconds_per_step: median(&mut with),
        },
        median(&mut closure),
    ))
}
