//! The benchmarks, each against a yardstick run in the same pass: `bench pd`, `material`, `coupling`, `scaling`.

use std::path::{Path, PathBuf};

use peribridge::error::InputError;

use super::load;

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

/// `peribridge bench pd`: the PD engine against LAMMPS `peri/lps`.
pub fn pd(scale: f64, json: Option<PathBuf>) -> anyhow::Result<()> {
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
        peribridge::files::write_atomic(&path, &serde_json::to_string_pretty(&cases)?)?;
    }
    Ok(())
}

/// `peribridge bench material`: the fitted Cauchy–Born table against the analytic Morse.
pub fn material() -> anyhow::Result<()> {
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

/// `peribridge bench coupling`: the coupled run against LAMMPS alone (and full MD).
pub fn coupling(scene: PathBuf, steps: u64, full_md: bool) -> anyhow::Result<()> {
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

/// `peribridge bench scaling`: baseline and coupled run on 1, 2, … ranks.
pub fn scaling(scene: PathBuf, ranks: Vec<usize>, out: PathBuf, mpirun: Option<PathBuf>, reuse: bool) -> anyhow::Result<()> {
    let s = load(&scene)?;
    s.check_runnable().map_err(InputError::from)?;
    // Its runs' directories go under it, where LAMMPS writes their logs: refused now.
    peribridge::output::lammps_file_arg(&out.join("run").join("log.lammps"))?;
    let mpirun = mpirun.unwrap_or_else(peribridge::bench::scaling::default_mpirun);
    let measured = peribridge::bench::scaling::measure(&s, &scene, &ranks, &out, &mpirun, reuse)?;
    peribridge::bench::scaling::report(&measured, &out)
}
