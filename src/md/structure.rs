//! The user's own reference structure (`lattice.read_data`): a LAMMPS data file read by LAMMPS
//! itself (so that whatever its `read_data` accepts is accepted), each atom matched to the
//! scene's site it sits on. The scene's partition (A, T, M, cells) stays the lattice's; the file
//! moves the reference positions, as `lattice.relax` does with peribridge's own `minimize`.
//! A site without an atom is a vacancy, taken if it is A's and clear of T as `[defects]` are
//! ([`crate::scene::defects::clear_of_t`]); interstitials and another lattice are refused:
//! every region, cell and PD point is defined on the sites.

use std::collections::HashMap;

use crate::error::InputError;
use crate::lammps::Lammps;
use crate::scene::{Geometry, Scene};

/// Largest distance (in a0) of an atom from its site: surface relaxations are ~0.05 a0 (EAM
/// aluminium's chain end 0.14 Å); half of it would already be ambiguous between neighbours.
pub const MAX_OFFSET: f64 = 0.25;

/// Sets `geometry`'s reference positions to the atoms of `lattice.read_data`.
pub fn read_into(scene: &Scene, geometry: &mut Geometry) -> anyhow::Result<()> {
    let Some(file) = &scene.lattice.read_data else { return Ok(()) };
    let bad = |why: String| -> anyhow::Error { InputError(format!("lattice.read_data: {file:?} {why}")).into() };
    // Read once here for its digest, size and header; LAMMPS reads it again below, allocating
    // for the header's counts first: they must be the scene's.
    let scan = crate::scene::data_file::scan(file);
    let now = scan.as_ref().ok().map(|s| s.digest.clone());
    if scene.lattice.read_data_digest.is_some() && now != scene.lattice.read_data_digest {
        return Err(bad(format!(
            "has changed since the scene was read (digest {} then, {} now): a resumed run or a comparison continues from the structure it started with; restore the file, or start the run over",
            scene.lattice.read_data_digest.as_deref().unwrap_or("-"),
            now.as_deref().unwrap_or("unreadable")
        )));
    }
    let scan = scan.map_err(|why| bad(format!("is refused as a LAMMPS data file: {why}")))?;
    let sites = geometry.sites.len();
    let limit = crate::scene::data_file::bytes_for(sites);
    if scan.bytes > limit {
        return Err(bad(format!(
            "holds {} bytes, more than a structure of the scene's {sites} sites can ({limit}: 1 MiB and 512 bytes an atom)",
            scan.bytes
        )));
    }
    if scan.header.atoms > sites as u64 {
        return Err(bad(format!(
            "holds {} atoms; the scene's domain has {sites} sites, and the structure must put at most one atom on each (interstitials are not supported)",
            scan.header.atoms
        )));
    }
    if scan.header.atom_types != scene.type_count() as u64 {
        return Err(bad(format!(
            "declares {} atom types; the scene has {} (material.elements, lattice.ordering)",
            scan.header.atom_types,
            scene.type_count()
        )));
    }
    // LAMMPS reads the whole file; only the positions are the reference (the initial state is
    // the scene's [initial]): say so rather than drop velocities without a word.
    if scan.velocities {
        eprintln!(
            "warning: lattice.read_data: {file:?} has a Velocities section, which is not used: the initial state is the scene's [initial]"
        );
    }
    let dim = geometry.lattice.dim();
    let mut lmp = Lammps::open_quiet()?;
    lmp.commands(crate::lammps_input::header(dim).iter().map(String::as_str))?;
    lmp.command(&format!("read_data {file}")).map_err(|e| bad(format!("is not read by LAMMPS: {e}")))?;
    let types = scene.site_types(geometry);
    let index: HashMap<[i64; 3], usize> = geometry.sites.iter().enumerate().map(|(i, s)| (s.n, i)).collect();
    let binv = crate::tensor::inverse(&geometry.lattice.basis, dim).expect("a lattice's basis is invertible");
    let a0 = scene.lattice.a0;
    let n = lmp.natoms();
    if n > geometry.sites.len() {
        return Err(bad(format!(
            "holds {n} atoms; the scene's domain has {} sites, and the structure must put at most one atom on each (interstitials are not supported)",
            geometry.sites.len()
        )));
    }
    // Gathered in id order over every rank (`mpirun`): positions, and the types through a
    // per-atom compute (gathers are of doubles).
    let ids_needed = |e: crate::lammps::LammpsError| bad(format!("needs atom ids 1 to {n}, each once (LAMMPS's gather: {e})"));
    let xs = lmp.gather("x", 3).map_err(ids_needed)?;
    lmp.command("compute peribridge_type all property/atom type")?;
    let ts = lmp.gather("c_peribridge_type", 1).map_err(ids_needed)?;
    let mut taken: Vec<Option<i64>> = vec![None; geometry.sites.len()];
    let mut x_new = vec![[0.0; 3]; geometry.sites.len()];
    for k in 0..n {
        let (id, x) = (k + 1, [xs[3 * k], xs[3 * k + 1], xs[3 * k + 2]]);
        let n: [i64; 3] =
            std::array::from_fn(|d| if d < dim { (0..dim).map(|e| x[e] * binv[e][d]).sum::<f64>().round() as i64 } else { 0 });
        let site = index
            .get(&n)
            .copied()
            .filter(|&i| crate::lattice::norm(std::array::from_fn(|d| x[d] - geometry.sites[i].x[d])) <= MAX_OFFSET * a0);
        let Some(i) = site else {
            return Err(bad(format!("has atom {id} at {x:?} Å, more than {MAX_OFFSET} a0 from every site of the scene's lattice")));
        };
        if let Some(other) = taken[i] {
            return Err(bad(format!("has atoms {other} and {id} on one site ({:?} Å)", geometry.sites[i].x)));
        }
        if ts[k] != types[i] as f64 {
            return Err(bad(format!(
                "gives atom {id} type {}; its site has type {} (material.elements, lattice.ordering)",
                ts[k], types[i]
            )));
        }
        taken[i] = Some(id as i64);
        x_new[i] = x;
    }
    let vacant: Vec<usize> = (0..taken.len()).filter(|&i| taken[i].is_none()).collect();
    crate::scene::defects::clear_of_t(scene, geometry, &vacant).map_err(|why| bad(format!("has no atom on {why}")))?;
    for (s, x) in geometry.sites.iter_mut().zip(x_new) {
        s.x = x;
    }
    geometry.remove_sites(&vacant);
    Ok(())
}
