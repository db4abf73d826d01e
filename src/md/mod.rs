//! The LAMMPS side of a scene: the set-up commands (units, box, potential verbatim), atoms
//! created from the scene's sites, and per-atom energies relative to the perfect lattice.

pub mod load;
pub mod reduced;
pub mod spacing;
pub mod stability;
pub mod structure;
pub mod user;

use std::path::Path;

use crate::error::InputError;
use crate::lammps::{validate_in_child, Lammps, Result, Tag};
use crate::lammps_input::{header, header_with};
use crate::material::check::check_against_lammps;
use crate::scene::Scene;

/// Per-atom energy computes every sampler reads.
pub const PE_COMPUTE: &str = "pe_atom";
pub const KE_COMPUTE: &str = "ke_atom";

/// Opens LAMMPS with the scene's sites (reference positions) as atoms 1..=N in an open box
/// (shrink-wrapped on the lattice axes), the potential and the time step.
pub fn open_scene(scene: &Scene, sites: &[[f64; 3]], dim: usize) -> Result<Lammps> {
    open_scene_typed(scene, sites, dim, &vec![1; sites.len()], &scene.type_masses())
}

/// [`open_scene`] with atom types `types` (1-based) whose masses are `masses[type − 1]`: the
/// scene's own types keep their masses (`material.mass` or `material.masses`), and types
/// beyond them (the 2-D seam's atoms, with their lumped masses) are set here, so that `fix
/// nve` and `ke/atom` use them. The potential's `pair_coeff` lines must cover every type
/// (`* *`).
pub fn open_scene_typed(scene: &Scene, sites: &[[f64; 3]], dim: usize, types: &[i32], masses: &[f64]) -> Result<Lammps> {
    let mut lmp = Lammps::open_quiet()?;
    let (lo, hi) = scene_box(scene, sites, dim);
    lmp.commands(header_with(dim, &scene.period().map(|p| vec![p.axis]).unwrap_or_default()).iter().map(String::as_str))?;
    lmp.command(&format!("region domain block {} {} {} {} {} {} units box", lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]))?;
    lmp.command(&format!("create_box {} domain", masses.len().max(1)))?;
    lmp.commands(scene.lammps_potential().iter().map(String::as_str))?;
    for (t, m) in masses.iter().enumerate().skip(scene.type_count()) {
        lmp.command(&format!("mass {} {m:.17e}", t + 1))?;
    }
    lmp.command(&format!("timestep {}", scene.time.md_step))?;
    lmp.command("neigh_modify every 1 delay 0 check yes")?;
    let ids: Vec<Tag> = (1..=sites.len() as Tag).collect();
    lmp.create_atoms(&ids, types, sites, None)?;
    lmp.command(&format!("compute {PE_COMPUTE} all pe/atom"))?;
    lmp.command(&format!("compute {KE_COMPUTE} all ke/atom"))?;
    Ok(lmp)
}

/// The box of a scene's atoms at `sites`: 1 Å beyond them on the lattice's (shrink-wrapped)
/// axes, and on the periodic others wider than the potential's reach (2-D: a unit slab); a
/// strip's periodic axis exactly its period.
pub fn scene_box(scene: &Scene, sites: &[[f64; 3]], dim: usize) -> ([f64; 3], [f64; 3]) {
    let cut = 2.0 * scene.lattice.a0 + 10.0;
    let mut lo = [-cut; 3];
    let mut hi = [cut; 3];
    for x in sites {
        for d in 0..dim {
            lo[d] = lo[d].min(x[d] - 1.0);
            hi[d] = hi[d].max(x[d] + 1.0);
        }
    }
    if dim == 2 {
        (lo[2], hi[2]) = (-0.5, 0.5);
    }
    if let Some(p) = scene.period() {
        (lo[p.axis], hi[p.axis]) = (p.lo, p.lo + p.length);
    }
    (lo, hi)
}

/// Opens LAMMPS for a scene's atoms at `sites` after checking what can be checked before any
/// output exists: the potential against LAMMPS, and LAMMPS's acceptance of the set-up (in a
/// child `lmp` when this LAMMPS has no exceptions). Failures are [`InputError`]s. The atoms
/// are `geometry`'s sites, each of its type ([`Scene::site_types`]).
pub fn open_checked(scene: &Scene, geometry: &crate::scene::Geometry) -> anyhow::Result<Lammps> {
    let sites: Vec<[f64; 3]> = geometry.sites.iter().map(|s| s.x).collect();
    open_checked_typed(scene, &sites, geometry.lattice.dim(), &scene.site_types(geometry), &scene.type_masses())
}

/// [`open_checked`] with atom types and per-type masses ([`open_scene_typed`]).
pub fn open_checked_typed(scene: &Scene, sites: &[[f64; 3]], dim: usize, types: &[i32], masses: &[f64]) -> anyhow::Result<Lammps> {
    let probe = Lammps::open_quiet()?;
    if !probe.build_info().has_exceptions || std::env::var_os("PERIBRIDGE_VALIDATE_IN_CHILD").is_some() {
        let lmp = env!("PERIBRIDGE_LAMMPS_LMP");
        if lmp.is_empty() {
            anyhow::bail!("this LAMMPS has no exceptions and no lmp executable was found to validate the input with");
        }
        let mut script: Vec<String> = header(dim);
        script.push("region b block -10 10 -10 10 -10 10 units box".into());
        script.push(format!("create_box {} b", scene.type_count()));
        script.extend(scene.lammps_potential());
        script.push("create_atoms 1 single 0 0 0 units box".into());
        script.push("run 0".into());
        validate_in_child(Path::new(lmp), &script.join("\n")).map_err(InputError::from)?;
    }
    drop(probe);
    check_against_lammps(&scene.crystal()).map_err(InputError::from)?;
    if let Some(warning) = spacing::check_spacing(scene)? {
        eprintln!("warning: {warning}");
    }
    open_scene_typed(scene, sites, dim, types, masses).map_err(InputError::from)
}

/// Refuses a `time.md_step` above the lattice's stable limit 2/ω_max ([`stability`]) unless
/// `force`; returns the limit, or `None` for a potential without an analytic form (its
/// blow-ups are caught by [`run_guarded`]).
pub fn check_md_step(scene: &Scene, force: bool) -> anyhow::Result<Option<f64>> {
    let Some(spec) = scene.material.analytic else { return Ok(None) };
    let lattice = crate::lattice::Lattice::new(scene.lattice.kind, scene.lattice.a0);
    let omega = stability::omega_max(&lattice, spec.build().as_ref(), scene.mass());
    let limit = 2.0 / omega;
    if scene.time.md_step > limit && !force {
        return Err(InputError(format!(
            "scene: `time.md_step`: {} ps is above the MD stable limit 2/ω_max = {limit:.6} ps of this lattice and material (ω_max = {omega:.4} rad/ps, the top of the phonon spectrum of material.analytic with material.mass = {} g/mol); lower it, or pass --force to run anyway",
            scene.time.md_step, scene.mass()
        ))
        .into());
    }
    Ok(Some(limit))
}

/// `run N pre no post no` from MD step `step`, with the blow-up guard's diagnosis when LAMMPS
/// stops with an error: an unstable run ends in LAMMPS's "Lost atoms" or "Too many neighbor
/// bins", which name no atom; the guard, given the positions LAMMPS still holds, names the
/// atom, its region and its displacement. `sites` are the scene's sites of LAMMPS's atoms, by id.
pub fn run_guarded(lmp: &mut Lammps, step: u64, n: u64, geometry: &crate::scene::Geometry, sites: &[usize]) -> anyhow::Result<()> {
    let diagnose = |x: &[f64], v: &[f64]| crate::diagnostics::runaway_atom(geometry, sites, x, v);
    run_diagnosed(lmp, &format!("run {n} pre no post no"), step, n, sites.len(), diagnose)
}

/// The LAMMPS `run` command `cmd` (N = `n` steps from MD step `step`, `atoms` atoms), with the
/// diagnosis `diagnose(x, v)` of the positions and velocities LAMMPS holds when it stops with
/// an error ([`run_guarded`] for a scene's atoms; any other set of atoms with its own guard).
pub fn run_diagnosed(
    lmp: &mut Lammps,
    cmd: &str,
    step: u64,
    n: u64,
    atoms: usize,
    diagnose: impl Fn(&[f64], &[f64]) -> Option<String>,
) -> anyhow::Result<()> {
    let Err(failure) = lmp.command(cmd) else { return Ok(()) };
    let (x, v) = match (lmp.gather("x", 3), lmp.gather("v", 3)) {
        (Ok(x), Ok(v)) if x.len() == 3 * atoms => (x, v),
        _ => return Err(failure.into()),
    };
    match diagnose(&x, &v) {
        Some(atom) => {
            Err(anyhow::anyhow!("blow-up between MD steps {step} and {}: {atom}; LAMMPS stopped there with: {failure}", step + n))
        }
        None => Err(failure.into()),
    }
}

/// Largest force (eV/Å) LAMMPS may leave on an atom of a relaxed reference: far below the
/// pulses' forces (1e-4 eV/Å for wave1d's 0.01 Å), and reachable by `minimize` in double
/// precision.
pub const RELAX_FTOL: f64 = 1e-9;

/// Depth of the relaxed surface layer, in nearest-neighbour distances. EAM aluminium's chain
/// relaxation falls tenfold every ~10 atoms (0.14 Å at the end atom): at 150 atoms it is far
/// below round-off.
pub const RELAX_DEPTH: f64 = 150.0;

/// The scene's partition with reference positions as the runs use them: the perfect lattice
/// less the sites of A's defects (`[defects]`, [`crate::scene::defects`]), the user's own
/// structure (`lattice.read_data`, [`structure`]), or with `lattice.relax` its free surfaces
/// and defects relaxed by LAMMPS (`minimize`), so that the baseline and a coupled run of the
/// scene start from the same reference. Only atoms within [`RELAX_DEPTH`] a0 of a free end, and
/// with defects every atom of A, move; the bulk stays on the perfect lattice, like the PD
/// points (cell centres) and, exactly, the transition zone's atoms (held on their sites when A
/// has defects): a free `minimize` of the whole domain instead leaves a long-wavelength residue
/// (1e-5 Å, strain 1e-8) that CG cannot take out within its force tolerance, and that would be
/// a ghost force against M.
pub fn reference_geometry(scene: &Scene) -> anyhow::Result<crate::scene::Geometry> {
    use crate::scene::Region;
    let mut geometry = scene.geometry();
    geometry.remove_sites(&crate::scene::defects::removed_sites(scene, &geometry).map_err(InputError::from)?);
    structure::read_into(scene, &mut geometry)?;
    if !scene.lattice.relax {
        return Ok(geometry);
    }
    let dim = geometry.lattice.dim();
    let sites: Vec<[f64; 3]> = geometry.sites.iter().map(|s| s.x).collect();
    let mut lmp = open_checked(scene, &geometry)?;
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for x in &sites {
        for d in 0..dim {
            (lo[d], hi[d]) = (lo[d].min(x[d]), hi[d].max(x[d]));
        }
    }
    let depth = RELAX_DEPTH * scene.lattice.a0;
    let defected = !scene.defects.is_empty();
    let held = |i: usize| match geometry.sites[i].region {
        Region::Transition if defected => true,
        Region::Atomistic if defected => false,
        _ => (0..dim).all(|d| sites[i][d] - lo[d] > depth && hi[d] - sites[i][d] > depth),
    };
    let bulk: Vec<crate::lammps::Tag> = (0..sites.len()).filter(|&i| held(i)).map(|i| i as crate::lammps::Tag + 1).collect();
    if !bulk.is_empty() {
        lmp.command(&format!("group bulk id {}", id_ranges(&bulk)))?;
        lmp.command("fix hold bulk setforce 0.0 0.0 0.0")?;
    }
    lmp.command("min_style cg")?;
    lmp.command(&format!("minimize 0.0 {RELAX_FTOL:e} 100000 1000000"))?;
    let f = lmp.gather("f", 3)?;
    let worst = f.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if worst.is_nan() || worst > 10.0 * RELAX_FTOL {
        anyhow::bail!("LAMMPS's minimize left {worst:.3e} eV/Å on an atom of the relaxed reference (lattice.relax = true needs ≤ {:.0e}): the lattice is not near a minimum of this potential (check lattice.a0 with `peribridge material`)", 10.0 * RELAX_FTOL);
    }
    let x = lmp.gather("x", 3)?;
    for (i, s) in geometry.sites.iter_mut().enumerate() {
        s.x.copy_from_slice(&x[3 * i..3 * i + 3]);
    }
    Ok(geometry)
}

/// Ids as LAMMPS `group … id` ranges: `1:475 501:510`.
pub fn id_ranges(ids: &[Tag]) -> String {
    let mut sorted = ids.to_vec();
    sorted.sort_unstable();
    sorted.dedup();
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < sorted.len() {
        let start = sorted[i];
        while i + 1 < sorted.len() && sorted[i + 1] == sorted[i] + 1 {
            i += 1;
        }
        out.push(if sorted[i] == start { start.to_string() } else { format!("{start}:{}", sorted[i]) });
        i += 1;
    }
    out.join(" ")
}

#[cfg(test)]
mod tests {
    #[test]
    fn id_ranges_compress_runs() {
        assert_eq!(super::id_ranges(&[5, 1, 2, 3, 7, 8, 10]), "1:3 5 7:8 10");
    }
}
