//! The commands that judge a scene or its material: `check`, `material`, `stability`, `dispersion`.

use std::path::PathBuf;

use peribridge::error::InputError;

use super::{load, Context};

/// `peribridge stability`: the stability map.
pub fn stability(scene: PathBuf, out: PathBuf, quiet: bool, ctx: &Context) -> anyhow::Result<()> {
    let s = load(&scene)?;
    let map = peribridge::stability::run(&s, &peribridge::stability::Options { out: ctx.stand_in(out.clone()), progress: !quiet })?;
    if !quiet {
        println!("{} rows: {}, {}", map.rows.len(), out.join("stability.csv").display(), out.join("stability.png").display());
    }
    Ok(())
}

/// `peribridge dispersion`: M's dispersion in 3-D against the lattice's.
pub fn dispersion(scene: PathBuf, out: Option<PathBuf>, cells: Vec<u64>, quiet: bool, ctx: &Context) -> anyhow::Result<()> {
    let s = load(&scene)?;
    let kind = s.lattice.kind;
    if !(kind.is_cubic() && kind.is_bravais()) || s.lattice.ordering.is_some() {
        return Err(InputError(format!(
            "{}: lattice.kind = \"{kind}\"{}: the 3-D dispersion takes one species on sc, bcc or fcc",
            scene.display(),
            s.lattice.ordering.map_or(String::new(), |o| format!(", ordering = \"{o}\""))
        ))
        .into());
    }
    let out = out.unwrap_or_else(|| PathBuf::from(format!("runs/{}-dispersion", s.name)));
    let cells: Vec<usize> = cells.into_iter().map(|n| n as usize).collect();
    let measured = peribridge::dispersion::measure(&s, &cells)?;
    peribridge::dispersion::report::write(&ctx.stand_in(out.clone()), &measured)?;
    if !quiet {
        println!("{}", peribridge::dispersion::report::long_wave_table(&measured));
        println!("{}", peribridge::dispersion::report::error_table(&measured));
        println!("written: {}, {}", out.join("dispersion.csv").display(), out.join("dispersion.png").display());
    }
    Ok(())
}

/// `peribridge material`: the elastic constants from the table and from LAMMPS.
pub fn material(scene: PathBuf) -> anyhow::Result<()> {
    let s = load(&scene)?;
    if let Some(warning) = peribridge::md::spacing::check_spacing(&s)? {
        eprintln!("warning: {warning}");
    }
    let r = peribridge::material::table::report(&s.crystal())?;
    let units = ["eV/Å", "eV/Å²", "eV/Å³"][r.table.len().min(6) / 3];
    println!(
        "{}: Cauchy–Born table of `pair_style {}` on the {} lattice{}, a0 = {} Å ({}; {} LAMMPS cells, held-out stress error {:.1e})",
        scene.display(),
        s.material.pair_style,
        s.lattice.kind,
        match (s.lattice.ordering, &s.material.elements) {
            (Some(o), Some(e)) => format!(" ordered {o} ({})", e.join(", ")),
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
            println!("the lattice is in equilibrium at a0 = {a:.9} Å (nearest-neighbour distance; LAMMPS's lattice constant {c:.9} Å)")
        }
        None => println!("no equilibrium of the lattice under dilation within a0 × [0.6, 1.6]"),
    }
    Ok(())
}

/// `peribridge check`: each mode's verdict on a scene, and its potential against LAMMPS.
pub fn check(scene: PathBuf) -> anyhow::Result<()> {
    let s = load(&scene)?;
    // The spacing is judged (and warned of) in each mode's set-up below, as the mode judges it.
    match peribridge::material::check::check_against_lammps(&s.crystal()).map_err(InputError::from)? {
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
    if let Some(load) = &s.load {
        print_load(&s, load);
    }
    Ok(())
}

/// What a `[load]` holds and how far it moves it: the outer cells and their sites, the
/// farthest site's reach at full load, and whether the ramp ends within the run.
fn print_load(s: &peribridge::scene::Scene, load: &peribridge::scene::LoadSpec) {
    let g = s.geometry();
    let outer = g.outer_cells(s.period(), s.pd_spacing());
    let sites = g.sites.iter().filter(|site| outer[site.cell]).count();
    let reach = g.displacement_bound() - peribridge::scene::MAX_DISPLACEMENT * s.lattice.a0;
    let ramp = if load.ramp <= s.time.duration {
        format!("ramped over {} ps, then held {} ps", load.ramp, s.time.duration - load.ramp)
    } else {
        format!(
            "ramped over {} ps, longer than the run's {} ps: it reaches s = {:.3} only",
            load.ramp,
            s.time.duration,
            load.factor(s.time.duration).0
        )
    };
    let damping = load.damping.map_or(String::new(), |g| format!("; damped at {g} ps⁻¹ toward the state at rest"));
    println!(
        "load: {} outer cells held ({sites} sites in the baseline), the farthest site moved {reach:.3} Å at full load; {ramp}{damping}",
        outer.iter().filter(|&&o| o).count()
    );
}
