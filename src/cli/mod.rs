//! The command line: its arguments (clap), parsed at the edge, and one module per family of
//! commands, each a function from its arguments to the library's calls and what it prints.
//! `main.rs` parses and dispatches.

use std::path::{Path, PathBuf};

use clap::{Parser, Subcommand};
use peribridge::error::InputError;
use peribridge::output::summary::Summary;
use peribridge::output::RunOptions;
use peribridge::scene::{Scene, SceneError};

pub mod bench;
pub mod inspect;
pub mod runs;
pub mod sweeps;

#[derive(Parser)]
#[command(name = "peribridge", version, about = "Concurrent MD–peridynamics coupling driven through LAMMPS (Tong & Li 2016)")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// Output arguments every run mode takes.
#[derive(clap::Args)]
pub struct RunArgs {
    /// Run directory (default runs/<scene name>-<mode>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace an existing run directory, and run even with a macro step above the stable limit.
    #[arg(long)]
    pub force: bool,
    /// No progress bar and no summary on standard output: errors and warnings only.
    #[arg(long)]
    pub quiet: bool,
}

impl RunArgs {
    pub fn options(&self) -> RunOptions {
        RunOptions { out: self.out.clone(), force: self.force, progress: !self.quiet, setup_only: false }
    }
}

#[derive(Subcommand)]
pub enum Command {
    /// The scene's pure-MD baseline as a plain LAMMPS input (in.lammps, reference.data) that
    /// `lmp -in in.lammps` runs; writes lammps_inputs/<scene>.
    Export {
        /// Scene file (TOML).
        scene: PathBuf,
        /// Directory (default lammps_inputs/<scene name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace an existing directory.
        #[arg(long)]
        force: bool,
    },
    /// Pure-MD baseline: the whole scene atomistic in LAMMPS; writes runs/<scene>-baseline.
    Baseline {
        /// Scene file (TOML), e.g. configs/wave1d.toml.
        scene: PathBuf,
        #[command(flatten)]
        args: RunArgs,
    },
    /// Run a scene: pure PD when it has no atoms (writes runs/<scene>-pd), otherwise coupled
    /// (runs/<scene>-coupled; checkpointed on SIGINT/SIGTERM and every output.checkpoint_interval).
    Run {
        /// Scene file (TOML), e.g. configs/wave1d.toml (not with --resume).
        #[arg(required_unless_present = "resume")]
        scene: Option<PathBuf>,
        /// Continue the interrupted coupled run whose run directory this would have been.
        #[arg(long, conflicts_with = "scene")]
        resume: Option<PathBuf>,
        #[command(flatten)]
        args: RunArgs,
    },
    /// Macro error of RUN against the pure-MD BASELINE at their common profile steps; recorded
    /// in RUN's summary.json.
    Compare { run: PathBuf, baseline: PathBuf },
    /// Spectral reflection sweep R(k) of a 1-D scene (e.g. configs/wavepacket1d.toml): writes
    /// rk.csv, rk.json and rk.png.
    Rk(sweeps::RkArgs),
    /// The speed–accuracy chart: every combination of the varied keys run and compared with its
    /// pure-MD baseline; writes sweep.csv, sweep.json and two PNGs (runs/<scene>-sweep).
    Sweep(sweeps::SweepArgs),
    /// Benchmarks against a yardstick measured in the same run.
    Bench {
        #[command(subcommand)]
        what: BenchKind,
    },
    /// The per-method stability map (docs/stability.md): largest stable steps and growth rates
    /// under held strain, measured against their linearised theory; writes stability.csv and
    /// stability.png.
    Stability {
        /// Scene file (TOML) with `material.analytic`, e.g. configs/wave1d.toml.
        scene: PathBuf,
        /// Directory for stability.csv and stability.png.
        #[arg(long, default_value = "docs")]
        out: PathBuf,
        /// No line per measurement and no summary on standard output.
        #[arg(long)]
        quiet: bool,
    },
    /// The paper's Figs. 7–9 over several runs of one scene: profiles_<step>.png, residual.png.
    Overlay {
        /// Directory for the figures.
        #[arg(long)]
        out: PathBuf,
        /// Write into an existing --out directory (its figures of the same names replaced).
        #[arg(long)]
        force: bool,
        /// Run directories (at least one).
        #[arg(required = true)]
        runs: Vec<PathBuf>,
    },
    /// M's dispersion in 3-D against the lattice's (docs/dispersion3d.md): ω(k) along [100],
    /// [110] and [111], all three branches, of the lattice (LAMMPS's forces), the PD body and
    /// the Kuhn tetrahedral mesh; writes dispersion.csv and dispersion.png.
    Dispersion {
        /// A scene on a cubic Bravais lattice, one species, e.g. configs/dispersion-cu-fcc.toml.
        scene: PathBuf,
        /// Directory for dispersion.csv and dispersion.png (default runs/<scene name>-dispersion).
        #[arg(long)]
        out: Option<PathBuf>,
        /// M's grid spacings, in conventional cubes (h = n a), e.g. 2,3.
        #[arg(long, value_delimiter = ',', default_value = "2,3", value_parser = clap::value_parser!(u64).range(1..=8))]
        cells: Vec<u64>,
        /// No tables on standard output.
        #[arg(long)]
        quiet: bool,
    },
    /// The Cauchy–Born elastic constants of the scene's potential and lattice: from the fitted
    /// table and from LAMMPS directly (finite strain of a periodic cell), side by side.
    Material { scene: PathBuf },
    /// Validate a scene and check its analytic potential against LAMMPS; writes nothing.
    Check { scene: PathBuf },
}

#[derive(Subcommand)]
pub enum BenchKind {
    /// The PD engine against LAMMPS peri/lps: 2-D 160×160 grid and 3-D 47³ grid.
    Pd {
        /// Shrink the grids by this factor in point count (e.g. 0.1 for a quick look).
        #[arg(long, default_value_t = 1.0)]
        scale: f64,
        /// Write the figures as JSON here too.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// The LAMMPS-fitted Cauchy–Born table against the analytic Morse material: build time and
    /// PD step cost.
    Material,
    /// The coupled run against LAMMPS alone on the same atoms, and the callback's own cost.
    Coupling {
        /// The coupled scene (default configs/wave1d.toml).
        #[arg(long, default_value = "configs/wave1d.toml")]
        scene: PathBuf,
        /// MD steps of the callback-cost runs.
        #[arg(long, default_value_t = 1000)]
        steps: u64,
        /// Also full MD of the whole domain (the pure-MD baseline's atoms), interleaved with the
        /// other two in one pass: the coupled run's speed-up, measured under the same machine.
        #[arg(long)]
        full_md: bool,
    },
    /// The scene's pure-MD baseline and coupled run on 1, 2, … ranks (children under mpirun):
    /// wall time, speed-ups, traffic, and a projection to 64 ranks.
    Scaling {
        /// A 2-D coupled scene (default configs/wave2d.toml).
        #[arg(long, default_value = "configs/wave2d.toml")]
        scene: PathBuf,
        /// Rank counts, from 1 (the yardstick), e.g. 1,2.
        #[arg(long, value_delimiter = ',', default_value = "1,2", value_parser = clap::value_parser!(usize))]
        ranks: Vec<usize>,
        /// Where the runs and scaling.{csv,json,png} go.
        #[arg(long, default_value = "runs/scaling")]
        out: PathBuf,
        /// The launcher of the MPI LAMMPS links (default: the one beside the wheel's lmp).
        #[arg(long)]
        mpirun: Option<PathBuf>,
        /// Report (and project) from the runs a previous call left in --out, running none.
        #[arg(long)]
        reuse: bool,
    },
}

/// Where this rank writes: rank 0 (and a serial run) where it is told; under `mpirun` every
/// other rank, which runs LAMMPS alongside rank 0, into a scratch directory of its own
/// (`peribridge::parallel`).
pub struct Context {
    pub scratch: Option<peribridge::parallel::Scratch>,
}

impl Context {
    /// `target`, or this rank's stand-in for it.
    pub fn stand_in(&self, target: PathBuf) -> PathBuf {
        self.scratch.as_ref().map_or(target.clone(), |s| s.stand_in(&target))
    }

    /// Whether this is a rank other than 0 of an `mpirun` job.
    pub fn other_rank(&self) -> bool {
        self.scratch.is_some()
    }
}

pub fn load(path: &Path) -> anyhow::Result<Scene> {
    Scene::load(path).map_err(|e: SceneError| InputError(format!("{}: {e}", path.display())).into())
}

/// Prints where a run went and its headline metrics.
pub fn report(dir: &Path, summary: &Summary) {
    let (s, m) = (&summary.scene, &summary.metrics);
    println!("{} run of {} written to {}", summary.mode, s.name, dir.display());
    let figures = [
        ("residual_energy", m.residual_energy),
        ("residual_kinetic_energy", m.residuals.as_ref().and_then(|r| r.residual_kinetic_energy)),
        ("energy_drift", Some(m.energy_drift)),
        ("wave_speed", m.wave_speed),
        ("wave_speed_analytic", m.wave_speed_analytic),
        ("stable_macro_step", m.stable_macro_step),
        ("wall_seconds", Some(m.wall_seconds)),
        ("seconds_per_md_step", m.seconds_per_md_step),
    ];
    for (key, value) in figures {
        if let Some(v) = value {
            // As summary.json writes it.
            println!("  {key:<24} {}", serde_json::Value::from(v));
        }
    }
    if m.residual_energy.is_some_and(|r| r < 0.0) {
        println!(
            "  (E_A < 0: the per-atom energies carry terms linear in the displacements, which cancel over the whole body only: a many-body or longer-range potential's, or a reference not at rest; residual_kinetic_energy, 2 KE_A / E(0), is the residual in a gauge without them)"
        );
    }
    let chain = s.lattice.kind == peribridge::lattice::LatticeKind::Chain;
    println!("  plots: {0}/energy.png{1}", dir.display(), if chain { format!(", {}/profiles.png", dir.display()) } else { String::new() });
}
