//! The `peribridge` command line.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use peribridge::error::InputError;
use peribridge::output::RunOptions;
use peribridge::scene::{FilterKind, Scene, SceneError};

#[derive(Parser)]
#[command(name = "peribridge", version, about = "Concurrent MD–peridynamics coupling driven through LAMMPS (Tong & Li 2016)")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Output arguments every run mode takes.
#[derive(clap::Args)]
struct RunArgs {
    /// Run directory (default runs/<scene name>-<mode>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Replace an existing run directory, and run even with a macro step above the stable limit.
    #[arg(long)]
    force: bool,
    /// No progress bar and no summary on standard output: errors and warnings only.
    #[arg(long)]
    quiet: bool,
}

impl RunArgs {
    fn options(&self) -> RunOptions {
        RunOptions { out: self.out.clone(), force: self.force, progress: !self.quiet, setup_only: false }
    }
}

#[derive(Subcommand)]
enum Command {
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
    Rk {
        scene: PathBuf,
        /// k h values: FROM:TO:STEP.
        #[arg(long, default_value = "0.1:3.0:0.1")]
        kh: String,
        /// Filter kinds to compare (comma separated: none, frozen, absorber).
        #[arg(long, default_value = "none,frozen,absorber")]
        filters: String,
        /// Also run each packet in pure MD (its own dispersive tail).
        #[arg(long)]
        baseline: bool,
        /// A strip's interface angles to a lattice row, degrees (comma separated multiples of
        /// 30 from 0 to 150; default: the scene's `regions.interface_angle`).
        #[arg(long)]
        angles: Option<String>,
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long)]
        force: bool,
    },
    /// The speed–accuracy chart: every combination of the varied keys run and compared with its
    /// pure-MD baseline; writes sweep.csv, sweep.json and two PNGs (runs/<scene>-sweep).
    Sweep {
        scene: PathBuf,
        /// KEY=V1,V2,… (repeatable; all combinations), e.g. filter.kind=none,absorber; keys that
        /// vary in step: KEY1,KEY2=V1a:V1b,V2a:V2b,… (regions.transition_cells,regions.filter_cells=10:6,40:36).
        #[arg(long, required = true)]
        vary: Vec<String>,
        /// Keep the domain the base scene's: regions.macro_points absorbs any change in the
        /// atoms of A and T (1-D), so that ε_res and e_M compare across variants.
        #[arg(long)]
        keep_domain: bool,
        /// e_m=VALUE or eps_res=VALUE (repeatable): name the cheapest variant within them.
        #[arg(long)]
        tolerance: Vec<String>,
        /// The sweep's directory [default: runs/<scene>-sweep].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace an existing sweep directory, and run macro steps above the stable limit.
        #[arg(long)]
        force: bool,
        /// Runs timed per variant and baseline, the least time kept: single runs of wave1d
        /// spread over ±25 % on a shared machine. At most 100, and variants × repeats at most 2000.
        #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=100))]
        repeats: u32,
        /// No line per variant and no summary on standard output.
        #[arg(long)]
        quiet: bool,
    },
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
    /// The Cauchy–Born elastic constants of the scene's potential and lattice: from the fitted
    /// table and from LAMMPS directly (finite strain of a periodic cell), side by side.
    Material { scene: PathBuf },
    /// Validate a scene and check its analytic potential against LAMMPS; writes nothing.
    Check { scene: PathBuf },
}

#[derive(Subcommand)]
enum BenchKind {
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
        #[arg(long, default_value = "1,2")]
        ranks: String,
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

/// At most this many values in `rk --kh`'s range.
const MAX_KH: usize = 1000;
/// At most this many runs of `rk`: k h values × filters × angles.
const MAX_RK_RUNS: usize = 3000;

/// FROM:TO:STEP, inclusive of TO (to 1e-9): finite, at most [`MAX_KH`] values.
fn parse_range(text: &str) -> anyhow::Result<Vec<f64>> {
    let bad = || {
        InputError(format!(
            "--kh: {text:?} is not accepted: FROM:TO:STEP of finite numbers with 0 < FROM ≤ TO and STEP > 0 (at most {MAX_KH} values), e.g. 0.1:3.0:0.1"
        ))
    };
    let parts: Vec<f64> = text.split(':').map(|p| p.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|_| bad())?;
    if parts.iter().any(|v| !v.is_finite()) {
        return Err(bad().into());
    }
    match parts[..] {
        [from, to, step] if from > 0.0 && to >= from && step > 0.0 => {
            let n = (to - from) / step + 1e-9;
            if n >= MAX_KH as f64 {
                return Err(InputError(format!(
                    "--kh: {text:?} is {:.0} values; at most {MAX_KH} values are accepted: take a larger STEP",
                    n.floor() + 1.0
                ))
                .into());
            }
            Ok((0..=n.floor() as usize).map(|i| from + i as f64 * step).collect())
        }
        [single] if single > 0.0 => Ok(vec![single]),
        _ => Err(bad().into()),
    }
}

/// Refuses a value `flag` lists twice (each would be run again, for nothing).
fn distinct<T: PartialEq + std::fmt::Display>(flag: &str, values: &[T]) -> anyhow::Result<()> {
    match values.iter().enumerate().find(|(i, v)| values[..*i].contains(v)) {
        Some((_, v)) => Err(InputError(format!("{flag}: {v} is given twice: list each value once")).into()),
        None => Ok(()),
    }
}

/// `--angles` of `rk`: a strip's interface angles (multiples of 30° from 0 to 150, the scene's
/// own by default); none for other layouts, which refuse the flag.
fn parse_angles(scene: &Scene, text: Option<&str>) -> anyhow::Result<Vec<f64>> {
    let strip = scene.layout() == peribridge::scene::Layout::Strip;
    let Some(text) = text else { return Ok(scene.regions.interface_angle.filter(|_| strip).into_iter().collect()) };
    if !strip {
        return Err(
            InputError(format!("--angles: {text:?} is for a strip scene (regions.layout = \"strip\"); {} is not one", scene.name)).into()
        );
    }
    text.split(',')
        .map(|a| match a.trim().parse::<f64>() {
            Ok(v) if (0.0..180.0).contains(&v) && v % 30.0 == 0.0 => Ok(v),
            _ => Err(InputError(format!(
                "--angles: {:?} is not accepted: comma separated multiples of 30 degrees from 0 to 150, e.g. 0,30,90",
                a.trim()
            ))
            .into()),
        })
        .collect()
}

/// Refuses a file `path` that `flag` names for output, before any work: a directory, a
/// symbolic link, or a place whose directory does not exist.
fn writable_file(flag: &str, path: &Path) -> anyhow::Result<()> {
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let why = match std::fs::symlink_metadata(path) {
        Ok(m) if m.is_dir() => "is a directory: name a file in it",
        Ok(m) if m.file_type().is_symlink() => "is a symbolic link: name a file",
        Ok(m) if !m.is_file() => "is not a regular file (a FIFO or a device): name a file",
        Ok(_) => return Ok(()),
        Err(_) if !parent.is_dir() => "is in no directory: its directory does not exist",
        Err(_) => return Ok(()),
    };
    Err(InputError(format!("{flag} {}: {why}", path.display())).into())
}

fn load(path: &Path) -> anyhow::Result<Scene> {
    Scene::load(path).map_err(|e: SceneError| InputError(format!("{}: {e}", path.display())).into())
}

/// Prints where a run went and its headline metrics.
fn report(mode: &str, s: &Scene, dir: &Path, summary: &serde_json::Value) {
    let m = &summary["metrics"];
    println!("{mode} run of {} written to {}", s.name, dir.display());
    let keys = [
        "residual_energy",
        "residual_kinetic_energy",
        "energy_drift",
        "wave_speed",
        "wave_speed_analytic",
        "stable_macro_step",
        "wall_seconds",
        "seconds_per_md_step",
    ];
    for key in keys {
        if !m[key].is_null() {
            println!("  {key:<24} {}", m[key]);
        }
    }
    if m["residual_energy"].as_f64().is_some_and(|r| r < 0.0) {
        println!(
            "  (E_A < 0: the per-atom energies carry terms linear in the displacements, which cancel over the whole body only: a many-body or longer-range potential's, or a reference not at rest; residual_kinetic_energy, 2 KE_A / E(0), is the residual in a gauge without them)"
        );
    }
    let chain = s.lattice.kind == peribridge::lattice::LatticeKind::Chain;
    println!("  plots: {0}/energy.png{1}", dir.display(), if chain { format!(", {}/profiles.png", dir.display()) } else { String::new() });
}

/// Under `mpirun -np N` (src/parallel.rs): what a command does on ranks other than 0, which
/// run it alongside rank 0 wherever LAMMPS is involved, write into `scratch`, and say nothing.
/// Commands without LAMMPS run on rank 0 alone; `bench` is refused (it starts its own runs).
fn under_mpi(command: &Command) -> anyhow::Result<bool> {
    let (_, size) = peribridge::parallel::launcher();
    if size == 1 {
        return Ok(true);
    }
    // Every other command runs on every rank: a pure-PD run too, which opens LAMMPS for its
    // material check.
    match command {
        Command::Bench { .. } => Err(InputError(
            "`peribridge bench` measures its own runs (`bench scaling` and `bench pd` start mpirun themselves): run it without mpirun"
                .into(),
        )
        .into()),
        Command::Compare { .. } | Command::Overlay { .. } => Ok(peribridge::parallel::is_writer()),
        _ => Ok(true),
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    if !under_mpi(&cli.command)? {
        return Ok(());
    }
    // Ranks other than 0 write what rank 0 writes into a scratch directory of their own.
    let scratch = if peribridge::parallel::is_writer() {
        None
    } else {
        let tmp = std::env::temp_dir();
        Some(peribridge::parallel::Scratch::new().with_context(|| {
            format!("this rank's scratch directory in {} (TMPDIR): set TMPDIR to a writable directory on every node", tmp.display())
        })?)
    };
    let stand_in = |target: PathBuf| scratch.as_ref().map_or(target.clone(), |s| s.stand_in(&target));
    match cli.command {
        Command::Export { scene, out, force } => {
            let s = load(&scene)?;
            let out = out.or_else(|| scratch.is_some().then(|| peribridge::export::default_out(&s))).map(stand_in);
            let dir = peribridge::export::export(&s, out, force)?;
            println!("{}: LAMMPS input written to {} (run it there with `lmp -in in.lammps`)", scene.display(), dir.display());
            Ok(())
        }
        Command::Baseline { scene, args } => {
            let s = load(&scene)?;
            let mut opts = args.options();
            if scratch.is_some() {
                opts.out = Some(stand_in(opts.out.unwrap_or_else(|| peribridge::baseline::default_out(&s))));
            }
            let outcome = peribridge::baseline::run(&s, &opts)?;
            if !args.quiet {
                report("baseline", &s, &outcome.dir, &outcome.summary);
            }
            Ok(())
        }
        Command::Run { scene, resume, args } => {
            let opts = args.options();
            let outcome = match (scene, resume) {
                (_, Some(target)) => {
                    if let Some(out) = &args.out {
                        return Err(InputError(format!(
                            "--resume {} continues the run in place: it takes no --out (given {}); a resumed run cannot move",
                            target.display(),
                            out.display()
                        ))
                        .into());
                    }
                    if scratch.is_some() {
                        // Another rank than 0: alongside rank 0, into its scratch directory.
                        peribridge::run::coupled::resume_alongside(&target, &stand_in(target.clone()), &opts)?;
                        return Ok(());
                    }
                    peribridge::run::coupled::resume(&target, &opts)?
                }
                (Some(scene), None) => {
                    let s = load(&scene)?;
                    let mut opts = opts;
                    if scratch.is_some() {
                        opts.out = Some(stand_in(opts.out.unwrap_or_else(|| peribridge::run::default_out(&s))));
                    }
                    peribridge::run::run_from(&s, &opts, peribridge::run::checkpoint::SceneSource::of_file(&scene))?
                }
                (None, None) => unreachable!("clap requires a scene or --resume"),
            };
            let s: Scene = serde_json::from_value(outcome.summary["scene"].clone())?;
            if !args.quiet {
                report(outcome.summary["mode"].as_str().unwrap_or("run"), &s, &outcome.dir, &outcome.summary);
            }
            Ok(())
        }
        Command::Compare { run, baseline } => {
            for (step, e) in peribridge::compare::compare(&run, &baseline)? {
                println!("macro_error at macro step {step}: {e}");
            }
            println!("recorded in {}/summary.json", run.display());
            Ok(())
        }
        Command::Rk { scene, kh, filters, baseline, angles, out, force } => {
            let s = load(&scene)?;
            let angles = parse_angles(&s, angles.as_deref())?;
            let khs = parse_range(&kh)?;
            let filters = filters
                .split(',')
                .map(|f| match f.trim() {
                    "none" => Ok(FilterKind::None),
                    "frozen" => Ok(FilterKind::Frozen),
                    "absorber" => Ok(FilterKind::Absorber),
                    other => Err(InputError(format!("--filters: {other:?} is not accepted: none, frozen or absorber"))),
                })
                .collect::<Result<Vec<_>, _>>()?;
            distinct("--angles", &angles)?;
            distinct("--filters", &filters)?;
            let runs = khs.len() * filters.len() * angles.len().max(1);
            if runs > MAX_RK_RUNS {
                return Err(InputError(format!(
                    "--kh, --filters, --angles: {} k h values × {} filters × {} angles are {runs} runs; at most {MAX_RK_RUNS} are accepted",
                    khs.len(),
                    filters.len(),
                    angles.len().max(1)
                ))
                .into());
            }
            let out = out.unwrap_or_else(|| PathBuf::from(format!("runs/{}-rk", s.name)));
            peribridge::rk::sweep(&s, &khs, &filters, &angles, baseline, &stand_in(out.clone()), force)?;
            println!("R(k) written to {0}/rk.csv and {0}/rk.png", out.display());
            Ok(())
        }
        Command::Bench { what: BenchKind::Pd { scale, json } } => {
            if !(scale > 0.0 && scale <= 1.0) {
                return Err(InputError(format!("--scale: {scale} is not accepted: a number in (0, 1]")).into());
            }
            if let Some(path) = &json {
                writable_file("--json", path)?;
            }
            let threads = rayon::current_num_threads();
            println!("PD engine vs LAMMPS peri/lps ({threads} cores; peribridge uses rayon on all of them)");
            let cases = peribridge::bench::pd::run(scale, threads)?;
            for c in &cases {
                println!("\n{}", c.name);
                for t in std::iter::once(&c.peribridge).chain(&c.lammps) {
                    println!(
                        "  {:<36} {:>7} points {:>9} bonds  {:>8.3} µs/point-step  {:>7.1} M bond-steps/s  {:>6.1} B/bond",
                        t.label,
                        t.points,
                        t.bonds,
                        t.seconds_per_point_step * 1e6,
                        t.bond_steps_per_second / 1e6,
                        t.bytes_per_bond
                    );
                }
                println!("  speed-up per point-step over the faster LAMMPS run: {:.2}× (> 1: peribridge is faster)", c.speedup);
            }
            if let Some(path) = json {
                std::fs::write(&path, serde_json::to_string_pretty(&cases)?)?;
            }
            Ok(())
        }
        Command::Stability { scene, out, quiet } => {
            let s = load(&scene)?;
            let map = peribridge::stability::run(&s, &peribridge::stability::Options { out: stand_in(out.clone()), progress: !quiet })?;
            if !quiet {
                println!("{} rows: {}, {}", map.rows.len(), out.join("stability.csv").display(), out.join("stability.png").display());
            }
            Ok(())
        }
        Command::Overlay { out, force, runs } => {
            for f in peribridge::compare::overlay(&out, &runs, force)? {
                println!("{}", f.display());
            }
            Ok(())
        }
        Command::Sweep { scene, vary, keep_domain, tolerance, out, force, repeats, quiet } => {
            let base = load(&scene)?;
            let text = std::fs::read_to_string(&scene).with_context(|| format!("reading {}", scene.display()))?;
            let vary = vary.iter().map(|v| v.parse()).collect::<Result<Vec<peribridge::sweep::Variation>, _>>()?;
            peribridge::sweep::check_counts(&vary, repeats as usize)?;
            let tolerances = tolerance.iter().map(|t| t.parse()).collect::<Result<Vec<peribridge::sweep::Tolerance>, _>>()?;
            let mut variants = peribridge::sweep::variants(&text, &vary)?;
            if keep_domain {
                peribridge::sweep::keep_domain(&base, &mut variants)?;
            }
            let out = stand_in(out.unwrap_or_else(|| PathBuf::from(format!("runs/{}-sweep", base.name))));
            let done = peribridge::sweep::run(
                &variants,
                &tolerances,
                &peribridge::sweep::Options { out, force, progress: !quiet, repeats: repeats as usize },
            )?;
            if quiet {
                return Ok(());
            }
            println!("{} variants: {}/sweep.csv, sweep_macro_error.png, sweep_residual.png", done.rows.len(), done.dir.display());
            match (tolerances.is_empty(), done.cheapest) {
                (true, _) => {}
                (false, Some(i)) => println!(
                    "cheapest within {}: variant {} ({}), {:.3} × pure MD; its scene: {}",
                    tolerance.join(", "),
                    i + 1,
                    done.rows[i].label,
                    done.rows[i].relative_cost.unwrap_or(f64::NAN),
                    done.dir.join("cheapest.toml").display()
                ),
                (false, None) => println!("no variant is within {}", tolerance.join(", ")),
            }
            Ok(())
        }
        Command::Bench { what: BenchKind::Material } => {
            for c in peribridge::bench::material::run()? {
                println!(
                    "{}: table built in {:.3} s; PD step {:.2} µs analytic, {:.2} µs table: ratio {:.2}",
                    c.name,
                    c.build_seconds,
                    c.analytic_step * 1e6,
                    c.table_step * 1e6,
                    c.table_step / c.analytic_step
                );
            }
            Ok(())
        }
        Command::Bench { what: BenchKind::Coupling { scene, steps, full_md } } => {
            let s = load(&scene)?;
            if s.is_pure_pd() {
                return Err(InputError(format!(
                    "--scene {}: a pure-PD scene (regions.atomistic has no atoms) has no coupled run to measure: `peribridge bench pd` measures the PD engine",
                    scene.display()
                ))
                .into());
            }
            if !(1..=10_000_000).contains(&steps) {
                return Err(InputError(format!("--steps {steps}: the callback-cost runs take 1 to 10,000,000 MD steps")).into());
            }
            let mut cost = peribridge::bench::coupling::coupled_vs_lammps(&s, full_md)?;
            let (coupled, alone) = (&cost.coupled, &cost.alone);
            println!("{:<72} {:>9.2} µs/step", coupled.label, coupled.seconds_per_step * 1e6);
            println!("  of which the callback (T, M, interface, absorber)                        {:>9.2} µs/step", cost.callback * 1e6);
            println!("{:<72} {:>9.2} µs/step", alone.label, alone.seconds_per_step * 1e6);
            let listed: Vec<String> = cost.ratios.iter().map(|r| format!("{r:.3}")).collect();
            let runs = if cost.ratios.len() == 1 {
                "one interleaved pass".to_string()
            } else {
                format!("median of {} interleaved passes: {}", cost.ratios.len(), listed.join(", "))
            };
            println!(
                "  ratio coupled / LAMMPS alone: {:.3} ({runs}); the callback alone: {:.3}",
                peribridge::bench::coupling::median(&mut cost.ratios),
                cost.callback / alone.seconds_per_step
            );
            if let Some(full) = &cost.full {
                println!("{:<72} {:>9.2} µs/step", full.label, full.seconds_per_step * 1e6);
                println!(
                    "  speed-up full MD / coupled: {:.2}× (one pass, the three interleaved; at equal cost per atom the ceiling is {:.2}×)",
                    full.seconds_per_step / coupled.seconds_per_step,
                    cost.atoms[1] as f64 / cost.atoms[0] as f64
                );
            }
            let (without, with, inside) = peribridge::bench::coupling::callback_cost(steps)?;
            println!("{:<72} {:>9.2} µs/step", without.label, without.seconds_per_step * 1e6);
            println!("{:<72} {:>9.2} µs/step", with.label, with.seconds_per_step * 1e6);
            println!(
                "  difference: {:.1} µs/step ({:+.1} %); inside the callback: {:.1} µs/step ({:.2} %)",
                (with.seconds_per_step - without.seconds_per_step) * 1e6,
                100.0 * (with.seconds_per_step / without.seconds_per_step - 1.0),
                inside * 1e6,
                100.0 * inside / without.seconds_per_step
            );
            Ok(())
        }
        Command::Bench { what: BenchKind::Scaling { scene, ranks, out, mpirun, reuse } } => {
            let s = load(&scene)?;
            s.check_runnable().map_err(InputError::from)?;
            let ranks = ranks
                .split(',')
                .map(|r| r.trim().parse::<usize>().map_err(|_| InputError(format!("--ranks: {r:?} is not a rank count: give e.g. 1,2"))))
                .collect::<Result<Vec<_>, _>>()?;
            // Its runs' directories go under it, where LAMMPS writes their logs: refused now.
            peribridge::output::lammps_file_arg(&out.join("run").join("log.lammps"))?;
            let mpirun = mpirun.unwrap_or_else(peribridge::bench::scaling::default_mpirun);
            let measured = peribridge::bench::scaling::measure(&s, &scene, &ranks, &out, &mpirun, reuse)?;
            peribridge::bench::scaling::report(&measured, &out)
        }
        Command::Material { scene } => {
            let s = load(&scene)?;
            if let Some(warning) = peribridge::material::equilibrium::check_spacing(&s)? {
                eprintln!("warning: {warning}");
            }
            let r = peribridge::material::table::report(&s)?;
            let units = ["eV/Å", "eV/Å²", "eV/Å³"][r.table.len().min(6) / 3];
            println!(
                "{}: Cauchy–Born table of `pair_style {}` on the {} lattice{}, a0 = {} Å ({}; {} LAMMPS cells, held-out stress error {:.1e})",
                scene.display(),
                s.material.pair_style,
                s.lattice.kind,
                match (s.lattice.ordering, &s.material.elements) {
                    (Some(o), Some(e)) => format!(" ordered {} ({})", format!("{o:?}").to_lowercase(), e.join(", ")),
                    _ => String::new(),
                },
                s.lattice.a0,
                if r.from_cache { "from the cache".to_string() } else { format!("built in {:.2} s", r.build_seconds) },
                r.samples,
                r.stress_error
            );
            // Voigt indices: 1 = xx, 2 = yy, 3 = zz, 4 = yz, 5 = xz, 6 = xy (C11, C12, C44 …).
            let names = match r.table.len() {
                1 => vec!["1"],
                3 => vec!["1", "2", "6"],
                _ => vec!["1", "2", "3", "4", "5", "6"],
            };
            // Differences relative to the largest constant (the tests' bound); entries that
            // vanish by symmetry (below 1e-4 of it in the fit's noise) are left out.
            let scale = r.direct.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
            let gpa = if r.table.len() == 6 { " = GPa / 160.2177" } else { "" };
            println!("elastic constants C_IJ ({units}{gpa}; Voigt): table | LAMMPS directly | difference, % of the largest");
            for (a, (rt, rd)) in r.table.iter().zip(&r.direct).enumerate() {
                for b in a..rt.len() {
                    if rd[b].abs() > 1e-4 * scale || rt[b].abs() > 1e-4 * scale {
                        let in_gpa = if gpa.is_empty() { String::new() } else { format!("  [{:.2} GPa]", rd[b] * 160.217_66) };
                        println!(
                            "  C{}{}  {:>14.6e}  {:>14.6e}  ({:+.3} %){in_gpa}",
                            names[a],
                            names[b],
                            rt[b],
                            rd[b],
                            100.0 * (rt[b] - rd[b]) / scale
                        );
                    }
                }
            }
            println!("residual stress at F = I: {:?}", r.residual_stress);
            match r.equilibrium_a0 {
                Some(a) => {
                    let c = s.lattice.kind.lammps_constant(a);
                    println!(
                        "the lattice is in equilibrium at a0 = {a:.9} Å (nearest-neighbour distance; LAMMPS's lattice constant {c:.9} Å)"
                    )
                }
                None => println!("no equilibrium of the lattice under dilation within a0 × [0.6, 1.6]"),
            }
            Ok(())
        }
        Command::Check { scene } => {
            let s = load(&scene)?;
            if let Some(warning) = peribridge::material::equilibrium::check_spacing(&s)? {
                eprintln!("warning: {warning}");
            }
            match peribridge::material::check::check_against_lammps(&s).map_err(InputError::from)? {
                Some(rows) => {
                    println!("{}: analytic potential agrees with LAMMPS on {} deformed cells", scene.display(), rows.len());
                    for r in rows {
                        println!("  F = {:?}: {:.12e} eV (LAMMPS) {:.12e} eV (analytic)", r.f, r.lammps, r.analytic);
                    }
                }
                None => println!("{}: valid (no analytic potential to check)", scene.display()),
            }
            // Each mode set up as it would be: refused if both refuse it, reported otherwise.
            let run = if s.is_pure_pd() { "pure PD" } else { "coupled run" };
            let verdicts = peribridge::check::judge(&s)?;
            match (&verdicts.run, &verdicts.baseline) {
                (Err(_), Err(_)) => return Err(verdicts.refusal().expect("both refused")),
                (r, b) => {
                    match r {
                        Ok(()) => println!("{run}: accepted (`peribridge run`)"),
                        Err(e) => println!("{run}: `peribridge run` refuses it ({e:#})"),
                    }
                    match b {
                        Ok(()) => println!("pure-MD baseline: accepted (`peribridge baseline`)"),
                        Err(e) => println!("pure-MD baseline: `peribridge baseline` refuses it ({e:#})"),
                    }
                }
            }
            if let Some(limit) = peribridge::md::check_md_step(&s, true)? {
                let verdict = if s.time.md_step > limit { "above it: baseline and run refuse it without --force" } else { "below it" };
                println!("MD stable limit 2/ω_max = {limit:.6} ps; time.md_step = {} ps is {verdict}", s.time.md_step);
            }
            Ok(())
        }
    }
}

fn main() -> ExitCode {
    // A closed standard output or error (`peribridge … | head -1`) ends the program as it ends
    // Unix tools, with SIGPIPE's exit code 141, instead of a panic's backtrace.
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let message = info.payload().downcast_ref::<String>().map(String::as_str).unwrap_or("");
        if message.starts_with("failed printing to std") {
            std::process::exit(141);
        }
        default_hook(info)
    }));
    let (rank, size) = peribridge::parallel::launcher();
    if size > 1 && rank != 0 {
        // Rank 0 speaks for the job (src/parallel.rs), for the command line too.
        let _ = peribridge::parallel::silence();
    }
    let cli = Cli::parse();
    if size > 1 {
        if let Err(e) = peribridge::lammps::start_mpi(rank, size) {
            eprintln!("peribridge: error: {e}");
            peribridge::lammps::finalize_mpi();
            return ExitCode::from(1);
        }
        peribridge::parallel::share_cores();
    }
    let (code, message) = match run(cli) {
        Ok(()) => (0, None),
        // "Another rank ended" is no failure of this rank's own: that rank's code and message
        // stand for it. Rank 0, the writer, has failed then all the same.
        Err(e)
            if matches!(e.downcast_ref::<peribridge::lammps::LammpsError>(), Some(peribridge::lammps::LammpsError::OtherRankStopped)) =>
        {
            (if rank == 0 { 1 } else { 0 }, None)
        }
        Err(e) => {
            let code = if e.downcast_ref::<InputError>().is_some() {
                2
            } else if e.downcast_ref::<peribridge::interrupt::Interrupted>().is_some() {
                130
            } else {
                1
            };
            (code, Some(format!("{e:#}")))
        }
    };
    let line = |m: &str| if rank == 0 { format!("peribridge: error: {m}") } else { format!("peribridge: error (rank {rank}): {m}") };
    if let (0, Some(m)) = (rank, &message) {
        eprintln!("{}", line(m));
    }
    // Under mpirun every rank ends with the job's code; a rank other than 0 says why it failed
    // where rank 0 has nothing to say, or before it ends a job it stopped alone.
    let say_own = || {
        if let (true, Some(m)) = (rank != 0, &message) {
            peribridge::parallel::say(&line(m));
        }
    };
    let ending = peribridge::lammps::finish_mpi_job(code, message.is_some(), say_own);
    if !ending.rank0_speaks {
        say_own();
    }
    if rank == 0 && message.is_none() && ending.code != 0 && !ending.others_speak {
        eprintln!(
            "peribridge: error: another rank failed or ended early (exit {}); its output went to /dev/null: run without mpirun to see it",
            ending.code
        );
    }
    // Every LAMMPS instance is closed by now: end MPI, which removes MPICH's shared-memory
    // segment (left in /dev/shm by every process otherwise).
    peribridge::lammps::finalize_mpi();
    ExitCode::from(ending.code)
}
