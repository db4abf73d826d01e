//! The header every LAMMPS instance starts with (units, boundary, atom style), below both the MD
//! side (`md`) and the LAMMPS-fitted material (`material::lammps_cell`), which each open LAMMPS
//! with it and then the scene's potential lines ([`crate::material::Crystal::potential`]).

/// The header of every LAMMPS instance of a scene, up to (not including) `create_box`:
/// `metal` units and free (shrink-wrapped) boundaries on the lattice's axes, periodic on the
/// others (atoms lie at 0 there and the box is wider than the cutoff, so no atom sees an image).
pub fn header(dim: usize) -> Vec<String> {
    header_with(dim, &[])
}

/// [`header`] with the lattice axes `periodic` periodic too: a strip's axis along its
/// interface (`Scene::period`), or every axis of a periodic cell of the lattice, whose box
/// the caller sizes to a whole number of cells.
pub fn header_with(dim: usize, periodic: &[usize]) -> Vec<String> {
    let bound: Vec<&str> = (0..3).map(|d| if d < dim && !periodic.contains(&d) { "s" } else { "p" }).collect();
    vec![
        "units metal".into(),
        format!("dimension {}", if dim == 2 { 2 } else { 3 }),
        format!("boundary {}", bound.join(" ")),
        "atom_style atomic".into(),
        "atom_modify map array sort 0 0.0".into(),
    ]
}
