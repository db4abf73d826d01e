//! What a coupled run refuses: scenes outside what it builds, before anything is built, and a
//! reference lattice that loads T's atoms, once LAMMPS has it.

use anyhow::Result;

use crate::error::InputError;
use crate::lattice::Dimension;
use crate::md;
use crate::scene::{CauchyBornSource, FilterKind, Geometry, InterfaceKind, Layout, Region, Scene, TransitionIntegrator};

pub(super) fn input(field: &str, message: String) -> anyhow::Error {
    InputError(format!("scene: `{field}`: {message}")).into()
}

/// What a coupled run of `scene` refuses before anything is built (exit 2, naming the field):
/// `check_scope` and the settings a coupled run takes otherwise than the baseline and pure
/// PD. `peribridge check` and the sweep's up-front check call it too, so that they refuse
/// what `run` would.
pub fn check_coupled(scene: &Scene) -> Result<()> {
    scene.check_one_species("run", crate::scene::ONE_SPECIES_RUN).map_err(InputError::from)?;
    check_scope(scene)?;
    if let Some(c) = scene.regions.cell.iter().find(|&&c| c < 2) {
        return Err(input(
            "regions.cell",
            format!("{c} is not accepted in a coupled scene: a supercell needs at least 2 atoms along each axis (its deformation φ is fitted to them); the baseline and pure PD take any cell"),
        ));
    }
    if let Some(k) = scene.output.dump_every.filter(|k| k % scene.md_steps_per_macro() != 0) {
        return Err(input(
            "output.dump_every",
            format!(
                "{k} is not a multiple of the {} MD steps of a macro step: a coupled run's dump holds M's points too, which are at a macro step only",
                scene.md_steps_per_macro()
            ),
        ));
    }
    let every = scene.energy_every();
    if !every.is_multiple_of(scene.md_steps_per_macro()) {
        return Err(input(
            "output.energy_interval",
            format!(
                "{} ps is not a multiple of time.macro_step = {} ps: a coupled run samples M's energy at macro steps",
                every as f64 * scene.time.md_step,
                scene.time.macro_step
            ),
        ));
    }
    if scene.peridynamics.horizon != 1.0 {
        return Err(input(
            "peridynamics.horizon",
            format!(
                "{} is not accepted in a coupled scene: the T ↔ M interface bond has no ghost forces for δ = h only (docs/coupling.md); pure-PD scenes take any horizon ≥ 1",
                scene.peridynamics.horizon
            ),
        ));
    }
    Ok(())
}

/// The refusal of a 3-D lattice, which no coupled set-up builds.
pub(super) fn solid_refused(scene: &Scene) -> anyhow::Error {
    input(
        "lattice.kind",
        format!(
            "{}: coupled runs are built for the chain and the triangular lattice so far; `peribridge baseline` runs this scene as pure MD",
            scene.lattice.kind
        ),
    )
}

/// Refuses what the coupled run does not build: 3-D; in 2-D anything but the rectangle or the strip, the
/// seam, the absorber or no filter, M's mesh without [peridynamics] settings, single-rate T and the analytic nearest-neighbour pair potential on every
/// atom type; the seam in 1-D.
fn check_scope(scene: &Scene) -> Result<()> {
    let join = scene.interface();
    match crate::lattice::Lattice::new(scene.lattice.kind, scene.lattice.a0).dimension() {
        Dimension::Chain(_) if join == InterfaceKind::Seam => {
            return Err(input(
                "coupling.interface",
                "\"seam\" is the 2-D join; the chain takes \"bond\", \"traction\" or \"displacement\"".into(),
            ));
        }
        Dimension::Chain(_) if scene.load.is_some() => {
            return Err(input("load", "a coupled chain takes no load (2-D coupled runs and the baseline do): leave [load] out".into()));
        }
        Dimension::Chain(_) => return Ok(()),
        Dimension::Solid(_) => return Err(solid_refused(scene)),
        Dimension::Plane(_) => {}
    }
    if !matches!(scene.layout(), Layout::Rectangle | Layout::Strip) {
        return Err(input(
            "regions.layout",
            format!(
                "\"{}\": 2-D coupled runs are built for the paper's rectangle (layout = \"rectangle\") and the periodic strip (\"strip\")",
                serde_json::to_value(scene.layout()).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default()
            ),
        ));
    }
    if join != InterfaceKind::Seam {
        return Err(input(
            "coupling.interface",
            format!(
                "\"{}\" is a 1-D join (one bond or ghost point at the chain's end); 2-D couples through the seam (\"seam\", the default)",
                join.name()
            ),
        ));
    }
    let pd = &scene.peridynamics;
    if pd.stabilization != 1.0 || pd.influence != crate::peridynamics::Influence::Constant {
        let field = if pd.stabilization != 1.0 { "peridynamics.stabilization" } else { "peridynamics.influence" };
        return Err(input(
            field,
            "2-D M is the Cauchy–Born triangle mesh (docs/join2d.md section 6), the local δ = h limit, with no influence function or stabilisation to set: leave the [peridynamics] table out (its dispersion is corrected by coupling.dispersion)".into(),
        ));
    }
    if scene.filter.kind == FilterKind::Frozen {
        return Err(input(
            "filter.kind",
            "\"frozen\": the paper's frozen filter is built in 1-D only (it releases no energy there either, docs/design.md section 2); use \"absorber\" or \"none\"".into(),
        ));
    }
    if let Some(t) = &scene.time.transition {
        let single = [t.r, t.phi, t.s].iter().all(|&dt| (dt / scene.time.md_step).round() as i64 == 1);
        if !single || t.integrator == TransitionIntegrator::Gear {
            return Err(input(
                "time.transition",
                "multi-rate (or Gear) transition cells are not built in 2-D yet: give r = phi = s = time.md_step with the impulse integrator".into(),
            ));
        }
    }
    let Some(analytic) = scene.material.analytic.filter(|_| scene.cauchy_born_source() == CauchyBornSource::Analytic) else {
        return Err(input(
            "material.analytic",
            "the 2-D seam and M's mesh need the pair potential in analytic form (and material.cauchy_born = \"analytic\")".into(),
        ));
    };
    let (cutoff, a0) = (analytic.build().cutoff(), scene.lattice.a0);
    if !(cutoff > a0 * (1.0 + 1e-9) && cutoff < 3f64.sqrt() * a0) {
        return Err(input(
            "material.pair_style",
            format!("{}", crate::coupling::seam::SeamError::NotNearestNeighbour { cutoff, ratio: cutoff / a0 }),
        ));
    }
    if scene.regions.cell[0] != scene.regions.cell[1] {
        return Err(input(
            "regions.cell",
            format!(
                "{:?}: 2-D cells must be n × n atoms, since M's points form the triangular super-lattice of spacing n a0 that the seam and M's mesh are built on",
                scene.regions.cell
            ),
        ));
    }
    if let Some(c) = scene.resolved_pair_coeff().iter().find(|c| !c.trim_start().starts_with("* *")) {
        return Err(input(
            "material.pair_coeff",
            format!("\"{c}\": a 2-D coupled run gives the seam's atoms types of their own (their lumped masses), so the coefficients must cover every type (\"* * …\")"),
        ));
    }
    Ok(())
}

/// The transition atoms' forces in the reference state, before anything is written: each join
/// stands for what T's atoms lack in LAMMPS, which is exact only if the reference puts no force
/// on them. The bond and the traction stand for the missing bonds of a nearest-neighbour pair
/// potential; a many-body potential (EAM) or a longer cutoff loads T's end atoms with a surface
/// force (a ghost force). The displacement join's virtual atoms give every T atom a bulk
/// environment if there are enough of them. Tolerance: the tension of a 1e-9 strain, far above
/// round-off (1e-16 eV/Å for Morse), or a relaxed reference's residual.
pub(super) fn check_reference_forces(
    scene: &Scene,
    geometry: &Geometry,
    lmp_sites: &[usize],
    f: &[f64],
    modulus: f64,
    pads: usize,
) -> Result<()> {
    let tol = (1e-9 * modulus).max(if scene.lattice.relax { 10.0 * md::RELAX_FTOL } else { 0.0 });
    let dim = geometry.lattice.dim();
    let worst = (0..lmp_sites.len())
        .filter(|&k| geometry.sites[lmp_sites[k]].region == Region::Transition)
        .map(|k| (k, f[3 * k..3 * k + dim].iter().map(|c| c * c).sum::<f64>().sqrt()))
        .max_by(|a, b| a.1.total_cmp(&b.1));
    let Some((k, norm)) = worst.filter(|w| w.1 > tol) else { return Ok(()) };
    let (fk, xk) = (&f[3 * k..3 * k + dim], &geometry.sites[lmp_sites[k]].x[..dim]);
    let what = if dim == 1 {
        format!("LAMMPS puts {:.3e} eV/Å on T's atom {} (x = {:.2} Å) in the reference lattice", fk[0], k + 1, xk[0])
    } else {
        format!("LAMMPS puts |f| = {norm:.3e} eV/Å (f = {fk:.3?}) on T's atom {} (x = {xk:.2?} Å) in the reference lattice", k + 1)
    };
    if let Some(file) = &scene.lattice.read_data {
        return Err(input(
            "lattice.read_data",
            format!(
                "{file:?}: {what}: T's atoms are what the continuum is joined to, and must sit where the forces on them balance; keep the structure's changes within A, a cutoff or more from T (relaxed with T held on its sites)"
            ),
        ));
    }
    if scene.lattice.relax && !scene.defects.is_empty() {
        return Err(input(
            "defects",
            format!(
                "{what}: the relaxation field of A's defects (lattice.relax relaxes A with T held on its sites) reaches T, whose atoms must sit at rest to {tol:.1e} eV/Å for the continuum to be joined to them; move the defects further from T, or enlarge regions.atomistic"
            ),
        ));
    }
    if !scene.lattice.relax {
        if let Some(eq) =
            crate::material::equilibrium::equilibrium_a0(&scene.crystal())?.filter(|eq| (eq / scene.lattice.a0 - 1.0).abs() > 1e-10)
        {
            let want = if scene.lattice.constant.is_some() { scene.lattice.kind.lammps_constant(eq) } else { eq };
            return Err(input(
                scene.lattice.spacing_key(),
                format!(
                    "{}: {what}: the lattice is {:.1e} off the potential's equilibrium, whose stress the free surfaces carry, and the join needs T's atoms at rest to the force of a 1e-9 strain: give the equilibrium to 10 significant digits or more, {} = {want:.12} Å",
                    scene.lattice.spacing_as_written(),
                    eq / scene.lattice.a0 - 1.0,
                    scene.lattice.spacing_key(),
                ),
            ));
        }
    }
    Err(match scene.interface() {
        InterfaceKind::Displacement => input(
            "coupling.pad_atoms",
            format!("{pads}: {what}, so the virtual atoms do not cover the potential's reach: add more (two cutoffs' worth for EAM)"),
        ),
        kind if dim == 1 => input(
            "material.pair_style",
            format!(
                "{:?}: {what}, so the {} join (exact for nearest-neighbour pair potentials only) would carry a ghost force; use coupling.interface = \"displacement\", whose pad atoms give T's end a bulk environment, or run the scene as pure MD (`peribridge baseline`) or pure PD",
                scene.material.pair_style,
                kind.name()
            ),
        ),
        _ => input(
            "lattice.a0",
            format!(
                "{}: {what}: the seam joins M to T's atoms at rest in the potential's equilibrium lattice; give the equilibrium spacing (`peribridge material` names it), or run the scene as pure MD (`peribridge baseline`)",
                scene.lattice.a0
            ),
        ),
    })
}
