//! The `peribridge` command line.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use peribridge::error::InputError;
use peribridge::scene::{Scene, SceneError};

#[derive(Parser)]
#[command(name = "peribridge", version, about = "Concurrent MD–peridynamics coupling driven through LAMMPS (Tong & Li 2016)")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Pure-MD baseline: the whole scene atomistic in LAMMPS; writes runs/<scene>-baseline.
    Baseline {
        /// Scene file (TOML), e.g. configs/wave1d.toml.
        scene: PathBuf,
        /// Run directory (default runs/<scene name>-baseline).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace an existing run directory.
        #[arg(long)]
        force: bool,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Validate a scene and check its analytic potential against LAMMPS; writes nothing.
    Check { scene: PathBuf },
}

fn load(path: &PathBuf) -> anyhow::Result<Scene> {
    Scene::load(path).map_err(|e: SceneError| InputError(format!("{}: {e}", path.display())).into())
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Baseline { scene, out, force, quiet } => {
            let s = load(&scene)?;
            let opts = peribridge::baseline::Options { out, force, progress: !quiet };
            let outcome = peribridge::baseline::run(&s, &opts)?;
            let m = &outcome.summary["metrics"];
            println!("baseline of {} written to {}", s.name, outcome.dir.display());
            for key in ["residual_energy", "energy_drift", "wave_speed", "wave_speed_analytic", "wall_seconds", "seconds_per_md_step"] {
                if !m[key].is_null() {
                    println!("  {key:<22} {}", m[key]);
                }
            }
            println!(
                "  plots: {0}/energy.png{1}",
                outcome.dir.display(),
                if s.lattice.kind == peribridge::lattice::LatticeKind::Chain {
                    format!(", {}/profiles.png", outcome.dir.display())
                } else {
                    String::new()
                }
            );
            Ok(())
        }
        Command::Check { scene } => {
            let s = load(&scene)?;
            match peribridge::material::check::check_against_lammps(&s).map_err(InputError::from)? {
                Some(rows) => {
                    println!("{}: analytic potential agrees with LAMMPS on {} deformed cells", scene.display(), rows.len());
                    for r in rows {
                        println!("  F = {:?}: {:.12e} eV (LAMMPS) {:.12e} eV (analytic)", r.f, r.lammps, r.analytic);
                    }
                }
                None => println!("{}: valid (no analytic potential to check)", scene.display()),
            }
            Ok(())
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("peribridge: error: {e:#}");
            if e.downcast_ref::<InputError>().is_some() {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}
