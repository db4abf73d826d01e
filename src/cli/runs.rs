//! The commands that run a scene or read runs: `export`, `baseline`, `run`, `compare`, `overlay`.

use std::path::PathBuf;

use peribridge::error::InputError;

use super::{load, report, Context, RunArgs};

/// `peribridge export`: the baseline as a plain LAMMPS input.
pub fn export(scene: PathBuf, out: Option<PathBuf>, force: bool, ctx: &Context) -> anyhow::Result<()> {
    let s = load(&scene)?;
    let out = out.or_else(|| ctx.other_rank().then(|| peribridge::export::default_out(&s))).map(|o| ctx.stand_in(o));
    let dir = peribridge::export::export(&s, out, force)?;
    println!("{}: LAMMPS input written to {} (run it there with `lmp -in in.lammps`)", scene.display(), dir.display());
    Ok(())
}

/// `peribridge baseline`: the pure-MD run of a scene.
pub fn baseline(scene: PathBuf, args: RunArgs, ctx: &Context) -> anyhow::Result<()> {
    let s = load(&scene)?;
    let mut opts = args.options();
    if ctx.other_rank() {
        opts.out = Some(ctx.stand_in(opts.out.unwrap_or_else(|| peribridge::baseline::default_out(&s))));
    }
    let outcome = peribridge::baseline::run(&s, &opts)?;
    if !args.quiet {
        report(&outcome.dir, outcome.summary()?);
    }
    Ok(())
}

/// `peribridge run`: a coupled or pure-PD run, or `--resume` of one.
pub fn run(scene: Option<PathBuf>, resume: Option<PathBuf>, args: RunArgs, ctx: &Context) -> anyhow::Result<()> {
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
            if ctx.other_rank() {
                // Another rank than 0: alongside rank 0, into its scratch directory.
                peribridge::run::coupled::resume_alongside(&target, &ctx.stand_in(target.clone()), &opts)?;
                return Ok(());
            }
            peribridge::run::coupled::resume(&target, &opts)?
        }
        (Some(scene), None) => {
            let s = load(&scene)?;
            let mut opts = opts;
            if ctx.other_rank() {
                opts.out = Some(ctx.stand_in(opts.out.unwrap_or_else(|| peribridge::run::default_out(&s))));
            }
            peribridge::run::run_from(&s, &opts, peribridge::run::checkpoint::SceneSource::of_file(&scene))?
        }
        (None, None) => unreachable!("clap requires a scene or --resume"),
    };
    if !args.quiet {
        report(&outcome.dir, outcome.summary()?);
    }
    Ok(())
}

/// `peribridge compare`: the macro error of a run against its baseline.
pub fn compare(run: PathBuf, baseline: PathBuf) -> anyhow::Result<()> {
    for (step, e) in peribridge::compare::compare(&run, &baseline)? {
        println!("macro_error at macro step {step}: {e}");
    }
    println!("recorded in {}/summary.json", run.display());
    Ok(())
}

/// `peribridge overlay`: figures over several runs of one scene.
pub fn overlay(out: PathBuf, force: bool, runs: Vec<PathBuf>) -> anyhow::Result<()> {
    for f in peribridge::compare::overlay(&out, &runs, force)? {
        println!("{}", f.display());
    }
    Ok(())
}
