//! The `peribridge` command line: parsed (src/cli/), run on this rank, its error said and its
//! exit code set (0, 1 a failed run, 2 bad input, 130 interrupted), alike under `mpirun`.

use std::process::ExitCode;

use anyhow::Context as _;
use clap::Parser;
use peribridge::error::InputError;

mod cli;

use cli::{BenchKind, Cli, Command, Context};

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
    let ctx = Context { scratch };
    match cli.command {
        Command::Export { scene, out, force } => cli::runs::export(scene, out, force, &ctx),
        Command::Baseline { scene, args } => cli::runs::baseline(scene, args, &ctx),
        Command::Run { scene, resume, args } => cli::runs::run(scene, resume, args, &ctx),
        Command::Compare { run, baseline } => cli::runs::compare(run, baseline),
        Command::Rk(args) => cli::sweeps::rk(args, &ctx),
        Command::Bench { what: BenchKind::Pd { scale, json } } => cli::bench::pd(scale, json),
        Command::Stability { scene, out, quiet } => cli::inspect::stability(scene, out, quiet, &ctx),
        Command::Overlay { out, force, runs } => cli::runs::overlay(out, force, runs),
        Command::Sweep(args) => cli::sweeps::sweep(args, &ctx),
        Command::Bench { what: BenchKind::Material } => cli::bench::material(),
        Command::Bench { what: BenchKind::Coupling { scene, steps, full_md } } => cli::bench::coupling(scene, steps, full_md),
        Command::Bench { what: BenchKind::Scaling { scene, ranks, out, mpirun, reuse } } => {
            cli::bench::scaling(scene, ranks, out, mpirun, reuse)
        }
        Command::Material { scene } => cli::inspect::material(scene),
        Command::Check { scene } => cli::inspect::check(scene),
        Command::Dispersion { scene, out, cells, quiet } => cli::inspect::dispersion(scene, out, cells, quiet, &ctx),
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
