//! Whether a scene's lattice spacing is the potential's own, said in the key the scene wrote
//! it in (`lattice.a0` or `lattice.constant`): a perfect lattice off its equilibrium starts with
//! a stress that swamps a small pulse, and a constant written in another convention (fcc's cube
//! edge 4.05 Å given as `a0`) is a lattice 41 % off. Measured by [`crate::material::equilibrium`].

use crate::error::InputError;
use crate::material::equilibrium::{equilibrium_stretch, residual, REFUSE_STRAIN, SEARCH, WARN_STRAIN};
use crate::material::lammps_cell::LammpsCell;
use crate::scene::{LatticeSpec, Scene};

/// What a run's start says of the scene's spacing: nothing within [`WARN_STRAIN`], a warning
/// (returned) up to [`REFUSE_STRAIN`], an [`InputError`] beyond it or where the lattice is
/// unstable under dilation, naming the spacing as the scene wrote it and the equilibrium found.
pub fn check_spacing(scene: &Scene) -> anyhow::Result<Option<String>> {
    let lattice = crate::lattice::Lattice::new(scene.lattice.kind, scene.lattice.a0);
    let dim = lattice.dim();
    // LAMMPS refusing the potential here is bad input, said in LAMMPS's words.
    let crystal = scene.crystal();
    let mut cell = LammpsCell::new(&crystal, LammpsCell::reach(&crystal)).map_err(InputError::from)?;
    let r = residual(&mut cell, dim).map_err(InputError::from)?;
    let strain = r.strain();
    if r.modulus > 0.0 && strain.abs() <= WARN_STRAIN {
        return Ok(None);
    }
    // Refusal and warning are judged by how far the equilibrium is, once found.
    let a0 = scene.lattice.a0;
    let stretch = equilibrium_stretch(&mut cell, dim).map_err(InputError::from)?;
    // Past the linear range p/K misjudges the distance: the equilibrium found says it.
    let off = stretch.map_or(strain.abs(), |l| (1.0 / l - 1.0).abs());
    let found = match stretch {
        Some(l) => equilibrium_named(&scene.lattice, l * a0),
        None => format!("no equilibrium found within a0 × [{}, {}]", SEARCH.0, SEARCH.1),
    };
    let state = if r.modulus <= 0.0 {
        format!("the lattice is unstable under dilation there (dp/dλ = {:.3e} eV/Å^{dim})", r.modulus)
    } else {
        format!("its residual stress at F = I puts it {:.2} % off the potential's equilibrium", 100.0 * off)
    };
    let message = format!("{}: {state}; {found}", scene.lattice.spacing_as_written());
    if r.modulus <= 0.0 || off > REFUSE_STRAIN {
        return Err(InputError(format!("{message} (refused beyond {} % of a0 or where unstable)", 100.0 * REFUSE_STRAIN)).into());
    }
    Ok(Some(message))
}

/// The equilibrium spacing `eq` (nearest-neighbour distance, Å) in the key the scene wrote its
/// spacing in, the other form beside it, and the hint when the scene's value is the equilibrium
/// in the other convention (fcc's cube edge written as `a0`, or its a0 written as `constant`).
fn equilibrium_named(lattice: &LatticeSpec, eq: f64) -> String {
    let kind = lattice.kind;
    let c = kind.lammps_constant(eq);
    if (c - eq).abs() <= 1e-9 * eq {
        return format!("the potential's equilibrium is {} = {eq:.9} Å", lattice.spacing_key());
    }
    let near = |given: f64, want: f64| (given / want - 1.0).abs() < REFUSE_STRAIN;
    if let Some(given) = lattice.constant {
        let hint = if near(given, eq) {
            format!("; {given} Å is that lattice's nearest-neighbour distance: lattice.constant is LAMMPS's `lattice {kind}` scale, write lattice.a0 = {given}")
        } else {
            String::new()
        };
        format!("the potential's equilibrium is lattice.constant = {c:.9} Å (a0 = {eq:.9} Å){hint}")
    } else {
        let hint = if near(lattice.a0, c) {
            format!(
                "; {} Å is that lattice's LAMMPS constant: lattice.a0 is the nearest-neighbour distance, write lattice.constant = {}",
                lattice.a0, lattice.a0
            )
        } else {
            String::new()
        };
        format!("the potential's equilibrium is a0 = {eq:.9} Å (lattice.constant = {c:.9}, LAMMPS's `lattice {kind}` scale){hint}")
    }
}
