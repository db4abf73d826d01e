//! The LAMMPS command lines every instance of a scene starts with: the header (units, boundary,
//! atom style) and the potential, verbatim from the scene. Below both the MD side (`md`) and the
//! LAMMPS-fitted material (`material::lammps_cell`), which each open LAMMPS with them.

use crate::scene::Scene;

/// The header of every LAMMPS instance of a scene, up to (not including) `create_box`:
/// `metal` units and free (shrink-wrapped) boundaries on the lattice's axes, periodic on the
/// others (atoms lie at 0 there and the box is wider than the cutoff, so no atom sees an image).
pub fn header(dim: usize) -> Vec<String> {
    header_with(dim, &[])
}

/// [`header`] with the lattice axes `periodic` periodic too: a strip's axis along its
/// interface ([`Scene::period`]), or every axis of a periodic cell of the lattice, whose box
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

/// The potential lines of the scene, verbatim, after `create_box`; a potential file found
/// among the linked LAMMPS's potentials is named by its full path.
pub fn potential(scene: &Scene) -> Vec<String> {
    potential_lines(scene, &scene.resolved_pair_coeff())
}

/// The same with the `pair_coeff` lines exactly as the scene gives them (for an input that must
/// run on another machine: LAMMPS finds the files there in its working directory or
/// `$LAMMPS_POTENTIALS`).
pub fn potential_verbatim(scene: &Scene) -> Vec<String> {
    potential_lines(scene, &scene.material.pair_coeff)
}

/// `mass * M` first for one species (as before the type map: an `eam/alloy` file's own mass
/// then wins, see docs/lammps.md); `material.masses` after `pair_coeff`, so that they win.
fn potential_lines(scene: &Scene, pair_coeff: &[String]) -> Vec<String> {
    let mut v = Vec::new();
    if let Some(m) = scene.material.mass {
        v.push(format!("mass * {m}"));
    }
    v.push(format!("pair_style {}", scene.material.pair_style));
    v.extend(pair_coeff.iter().map(|c| format!("pair_coeff {c}")));
    for (t, m) in scene.material.masses.iter().flatten().enumerate() {
        v.push(format!("mass {} {m}", t + 1));
    }
    v
}
