//! `peribridge bench scaling`: a scene's pure-MD baseline and its coupled run on 1, 2, … ranks
//! of this machine (each a `peribridge` child under the MPI's `mpirun`, the two kinds
//! alternating), their wall time, speed-ups and per-step traffic, and a projection to 64 ranks
//! from the measured per-rank costs (docs/mpi.md, "Scaling"). The yardstick is the same run on
//! one rank, measured in the same command.
//!
//! The projection per MD step, every term measured here except the network's latency:
//! - LAMMPS: W/N + K·h(N) — W its one-rank time, K what the cut of two ranks added
//!   (t(2) − W/2: halo exchange and imbalance), h(N) a √N × √N decomposition's halo per rank
//!   against the 1 × 2 cut's, 4/√N (1 at N = 2, 0 at N = 1);
//! - sampling (the stops between `run`s: on several ranks 2-D runs reduce their energies and
//!   guard inside LAMMPS, `md::reduced`, work per atom of each rank): the largest measured
//!   rank count's per-step time scaled by its rank count over N (the rare gathers of every atom
//!   for profiles do not shrink so, and are in it);
//! - coupled only: rank 0's continuum (T's zone, M, the join, the absorber), its one-rank
//!   time, which does not shrink with N; and the exchange: its measured time at 2 ranks, plus
//!   2(N − 2) more messages of [`LATENCY`] each, the volume staying the interface's.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, Context, Result};
use serde_json::json;

use crate::error::InputError;
use crate::output::plot::{line_plot, Axes, Series};
use crate::output::summary::Summary;
use crate::scene::Scene;

/// Assumed latency of one message between nodes (s), the only figure not measured here.
pub const LATENCY: f64 = 2e-6;

/// Rank counts of the projection.
pub const PROJECTED: [usize; 7] = [1, 2, 4, 8, 16, 32, 64];

/// One measured run.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Measured {
    pub kind: &'static str,
    pub ranks: usize,
    pub wall_seconds: f64,
    /// Per MD step: LAMMPS's own share, rank 0's coupler, the loop between `run`s.
    pub lammps: f64,
    pub coupler: f64,
    pub sampling: f64,
    pub exchange: f64,
    pub bytes_per_step: f64,
    pub messages_per_step: f64,
    pub dir: PathBuf,
}

impl Measured {
    pub fn per_step(&self) -> f64 {
        self.lammps + self.coupler + self.exchange + self.sampling
    }
}

/// The `mpirun` of the MPI LAMMPS links: the one beside the wheel's `lmp`, else on PATH.
pub fn default_mpirun() -> PathBuf {
    let lmp = Path::new(env!("PERIBRIDGE_LAMMPS_LMP"));
    lmp.parent().map(|d| d.join("mpirun")).filter(|m| m.is_file()).unwrap_or_else(|| "mpirun".into())
}

/// Runs the baseline and coupled run of `scene` (read from `scene_file`) on each of `ranks`
/// into `out` (with `reuse`, reads the runs a previous call left there instead).
pub fn measure(scene: &Scene, scene_file: &Path, ranks: &[usize], out: &Path, mpirun: &Path, reuse: bool) -> Result<Vec<Measured>> {
    if scene.is_pure_pd() {
        bail!(InputError(format!("--scene {}: a pure-PD scene has no atoms to run on ranks: give a coupled scene", scene_file.display())));
    }
    if ranks.is_empty() || ranks[0] != 1 || ranks.windows(2).any(|w| w[1] <= w[0]) {
        bail!(InputError(format!("--ranks {ranks:?}: give increasing rank counts starting at 1 (the yardstick), e.g. 1,2")));
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    if let Some(&r) = ranks.iter().find(|&&r| r > cores) {
        bail!(InputError(format!("--ranks: {r} ranks on {cores} cores would measure the oversubscription, not the code")));
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let exe = std::env::current_exe()?;
    let mut measured = Vec::new();
    for &n in ranks {
        for (kind, command) in [("full MD", "baseline"), ("coupled", "run")] {
            let dir = out.join(format!("{}-{n}ranks", if command == "run" { "coupled" } else { "baseline" }));
            if reuse {
                measured.push(read(kind, n, &dir)?);
                continue;
            }
            let mut cmd = if n == 1 { Command::new(&exe) } else { Command::new(mpirun) };
            if n > 1 {
                cmd.arg("-np").arg(n.to_string()).arg(&exe);
            }
            cmd.arg(command).arg(scene_file).arg("--out").arg(&dir).args(["--force", "--quiet"]);
            eprintln!("bench scaling: {kind} on {n} rank(s) …");
            let o = cmd.output().with_context(|| format!("starting {}", if n == 1 { exe.display() } else { mpirun.display() }))?;
            if !o.status.success() {
                bail!("{kind} on {n} rank(s) failed: {}", String::from_utf8_lossy(&o.stderr).trim());
            }
            measured.push(read(kind, n, &dir)?);
        }
    }
    Ok(measured)
}

fn read(kind: &'static str, ranks: usize, dir: &Path) -> Result<Measured> {
    let m = Summary::read(dir)?.metrics;
    let steps = m.md_steps.unwrap_or(0).max(1) as f64;
    // A baseline, and a coupled run on one rank, exchange nothing.
    let mpi = m.mpi.unwrap_or_default();
    // Rank 0's exchange happens inside LAMMPS's `run` (in the callback) and is counted there.
    Ok(Measured {
        kind,
        ranks,
        wall_seconds: m.wall_seconds,
        lammps: (m.lammps_seconds - mpi.exchange_seconds_rank0) / steps,
        coupler: m.coupler_seconds / steps,
        sampling: m.sampling_seconds.unwrap_or(0.0) / steps,
        exchange: mpi.exchange_seconds_rank0 / steps,
        bytes_per_step: mpi.bytes_per_step,
        messages_per_step: mpi.messages_per_step,
        dir: dir.to_path_buf(),
    })
}

/// A projected MD step's terms (s): LAMMPS's work, its halo, the sampling, rank 0's
/// continuum and the exchange (module doc).
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Projected {
    pub ranks: usize,
    pub work: f64,
    pub halo: f64,
    pub sampling: f64,
    pub continuum: f64,
    pub exchange: f64,
}

impl Projected {
    pub fn total(&self) -> f64 {
        self.work + self.halo + self.sampling + self.continuum + self.exchange
    }

    /// The largest term and its name.
    pub fn limit(&self) -> (&'static str, f64) {
        [
            ("LAMMPS's work per rank", self.work),
            ("LAMMPS's halo exchange and imbalance", self.halo),
            ("the stops between runs (sampling)", self.sampling),
            ("rank 0's continuum (T's zone, M, join, absorber) on one core", self.continuum),
            ("the T-atom exchange with rank 0", self.exchange),
        ]
        .into_iter()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .expect("five terms")
    }
}

/// The projected MD step of `kind` on `n` ranks from the measured runs (module doc).
pub fn project(measured: &[Measured], kind: &str, n: usize) -> Option<Projected> {
    let of = |r: usize| measured.iter().find(|m| m.kind == kind && m.ranks == r);
    let one = of(1)?;
    let halo = |n: usize| match n {
        1 => 0.0,
        2 => 1.0,
        n => 4.0 / (n as f64).sqrt(),
    };
    let k = of(2).map_or(0.0, |two| (two.lammps - one.lammps / 2.0).max(0.0));
    let last = measured.iter().filter(|m| m.kind == kind).max_by_key(|m| m.ranks)?;
    let exchange = match (n, of(2)) {
        (n, Some(two)) if n > 1 && kind == "coupled" => two.exchange + 2.0 * (n as f64 - 2.0) * LATENCY,
        _ => 0.0,
    };
    Some(Projected {
        ranks: n,
        work: one.lammps / n as f64,
        halo: k * halo(n),
        sampling: if n == 1 { one.sampling } else { last.sampling * last.ranks as f64 / n as f64 },
        continuum: one.coupler,
        exchange,
    })
}

/// The report: a table of the measured runs, the projection, `scaling.csv`, `scaling.json`
/// and `scaling.png` in `out`.
pub fn report(measured: &[Measured], out: &Path) -> Result<()> {
    let yard = |kind: &str| measured.iter().find(|m| m.kind == kind && m.ranks == 1).map(Measured::per_step);
    println!(
        "{:<8} {:>5} {:>9} {:>11} {:>9} {:>9} {:>9} {:>9} {:>12} {:>9}",
        "", "ranks", "wall s", "ms/MD step", "LAMMPS", "coupler", "exchange", "sampling", "speed-up", "bytes/step"
    );
    for m in measured {
        let speedup = yard(m.kind).map_or(f64::NAN, |y| y / m.per_step());
        println!(
            "{:<8} {:>5} {:>9.1} {:>11.3} {:>9.3} {:>9.3} {:>9.3} {:>9.3} {:>11.2}× {:>9.0}",
            m.kind,
            m.ranks,
            m.wall_seconds,
            1e3 * m.per_step(),
            1e3 * m.lammps,
            1e3 * m.coupler,
            1e3 * m.exchange,
            1e3 * m.sampling,
            speedup,
            m.bytes_per_step
        );
    }
    for n in measured.iter().map(|m| m.ranks).collect::<std::collections::BTreeSet<_>>() {
        let of = |kind: &str| measured.iter().find(|m| m.kind == kind && m.ranks == n).map(Measured::per_step);
        if let (Some(md), Some(c)) = (of("full MD"), of("coupled")) {
            println!("on {n} rank(s): coupled {:.2}× faster than full MD per MD step", md / c);
        }
    }
    println!(
        "projection (ms per MD step; LAMMPS W/N + K·4/√N, sampling per rank's atoms, rank 0's continuum serial, {LATENCY:.0e} s per extra message):"
    );
    let mut rows = Vec::new();
    for n in PROJECTED {
        if let (Some(md), Some(c)) = (project(measured, "full MD", n), project(measured, "coupled", n)) {
            println!(
                "  {n:>3} ranks: full MD {:>9.3}  coupled {:>9.3}  coupled/full MD speed {:>6.2}×",
                1e3 * md.total(),
                1e3 * c.total(),
                md.total() / c.total()
            );
            rows.push((md, c));
        }
    }
    if let Some((md, c)) = rows.iter().find(|(md, c)| md.total() < c.total()) {
        println!("  from {} ranks on, full MD is the faster ({:.3} against {:.3} ms)", md.ranks, 1e3 * md.total(), 1e3 * c.total());
    }
    if let Some((md, c)) = rows.last() {
        for (kind, p) in [("full MD", md), ("coupled", c)] {
            let (what, t) = p.limit();
            println!("  at {} ranks the {kind} step's largest term: {what}, {:.3} of its {:.3} ms", p.ranks, 1e3 * t, 1e3 * p.total());
        }
    }
    let mut csv = String::from("kind,ranks,measured,ms_per_md_step\n");
    for m in measured {
        csv.push_str(&format!("{},{},1,{:.6}\n", m.kind, m.ranks, 1e3 * m.per_step()));
    }
    for (md, c) in &rows {
        csv.push_str(&format!("full MD,{},0,{:.6}\ncoupled,{},0,{:.6}\n", md.ranks, 1e3 * md.total(), c.ranks, 1e3 * c.total()));
    }
    crate::files::write_atomic(&out.join("scaling.csv"), &csv)?;
    let json = json!({ "measured": measured, "projected": rows.iter().map(|(md, c)| json!({"full_md": md, "coupled": c})).collect::<Vec<_>>(), "latency_assumed_s": LATENCY });
    crate::files::write_atomic(&out.join("scaling.json"), &(serde_json::to_string_pretty(&json)? + "\n"))?;
    let log = |n: usize, t: f64| ((n as f64).log2(), (1e3 * t).log10());
    let series = vec![
        Series::new("full MD, measured", measured.iter().filter(|m| m.kind == "full MD").map(|m| log(m.ranks, m.per_step())).collect()),
        Series::new("coupled, measured", measured.iter().filter(|m| m.kind == "coupled").map(|m| log(m.ranks, m.per_step())).collect()),
        Series::new("full MD, projected", rows.iter().map(|(md, _)| log(md.ranks, md.total())).collect()),
        Series::new("coupled, projected", rows.iter().map(|(_, c)| log(c.ranks, c.total())).collect()),
    ];
    let axes = Axes { title: "time per MD step against ranks", x: "log2 ranks", y: "log10 ms per MD step", marks: &[] };
    line_plot(&out.join("scaling.png"), &axes, &series)?;
    println!("written: {0}/scaling.csv, {0}/scaling.json, {0}/scaling.png", out.display());
    Ok(())
}
