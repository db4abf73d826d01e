//! A `[load]` in pure MD (the baseline and its exported input): the atoms of the domain's outer
//! cells ([`Geometry::outer_cells`], the cells whose points a coupled run holds) moved on the
//! load's path u = s(t) H (X − C) by LAMMPS's `fix move variable`, the others integrated by
//! `fix nve`. The displacement is from the atoms' positions when the fix is made (their sites:
//! the initial condition is zero at the boundary), `time` LAMMPS's elapsed simulated time.

use super::id_ranges;
use crate::lammps::Tag;
use crate::scene::{Geometry, Scene};

/// The commands that integrate the scene's atoms: `fix integrate all nve`, or with a load the
/// outer atoms in group `pb_load` on its path and the rest (`pb_free`) under `fix nve`.
pub fn integration(scene: &Scene, geometry: &Geometry) -> Vec<String> {
    let Some(load) = &scene.load else { return vec!["fix integrate all nve".into()] };
    let outer = geometry.outer_cells(scene.period(), scene.pd_spacing());
    let ids: Vec<Tag> = (0..geometry.sites.len()).filter(|&i| outer[geometry.sites[i].cell]).map(|i| i as Tag + 1).collect();
    let (c, h, dim) = (geometry.domain_centre(), load.h(), geometry.lattice.dim());
    let tau = load.ramp;
    let mut lines = vec![
        format!("group pb_load id {}", id_ranges(&ids)),
        "group pb_free subtract all pb_load".into(),
        "fix integrate pb_free nve".into(),
        "fix pb_x0 pb_load store/state 0 x y z".into(),
        format!("variable pb_w equal 2*PI/{tau:e}"),
        format!("variable pb_s equal (time<{tau:e})*(time/{tau:e}-sin(v_pb_w*time)/(2*PI))+(time>={tau:e})"),
        format!("variable pb_sd equal (time<{tau:e})*(1-cos(v_pb_w*time))/{tau:e}"),
    ];
    let axis = ["x", "y", "z"];
    for i in 0..dim {
        let hx: Vec<String> = (0..dim).map(|j| format!("{:e}*(f_pb_x0[{}]-{:e})", h[i][j], j + 1, c[j])).collect();
        let hx = hx.join("+");
        lines.push(format!("variable pb_u{} atom v_pb_s*({hx})", axis[i]));
        lines.push(format!("variable pb_v{} atom v_pb_sd*({hx})", axis[i]));
    }
    let arg = |prefix: &str, i: usize| if i < dim { format!("v_pb_{prefix}{}", axis[i]) } else { "NULL".into() };
    let (d, v): (Vec<String>, Vec<String>) = (0..3).map(|i| (arg("u", i), arg("v", i))).unzip();
    lines.push(format!("fix pb_load pb_load move variable {} {}", d.join(" "), v.join(" ")));
    lines.extend(damping(scene, &scene.type_masses()));
    lines
}

/// A `[load]`'s damping as LAMMPS's `fix viscous` on every atom, f = −γ m v (in `metal` units
/// γ m / FTM2V eV·ps/Å²), for atom types of masses `masses` (g/mol; a coupled run's seam atoms
/// have types of their own).
pub fn damping(scene: &Scene, masses: &[f64]) -> Option<String> {
    let g = scene.load.as_ref()?.damping?;
    let scale: String = masses.iter().enumerate().skip(1).map(|(t, m)| format!(" scale {} {:e}", t + 1, m / masses[0])).collect();
    Some(format!("fix pb_damp all viscous {:e}{scale}", g * masses[0] / crate::units::FTM2V))
}

/// A dim × dim matrix as summary.json holds it, rows by component.
type Matrix = Vec<Vec<f64>>;

/// What a load left in A at the end: its fitted displacement gradient and its stress
/// ([`atomistic_stress`]), from LAMMPS's positions and per-atom virial (a `stress/atom`
/// compute for one `run 0`, which `run0` issues: a coupled run lends its step to it) of the
/// atoms at `sites` (LAMMPS id = index + 1).
pub fn measure(
    lmp: &mut crate::lammps::Lammps,
    geometry: &Geometry,
    sites: &[usize],
    run0: impl FnOnce(&mut crate::lammps::Lammps) -> crate::lammps::Result<()>,
) -> anyhow::Result<(Option<Matrix>, Option<Matrix>)> {
    let x = lmp.gather("x", 3)?;
    let Some(h) = crate::diagnostics::atomistic_gradient(geometry, sites, &x) else { return Ok((None, None)) };
    lmp.command("compute pb_stress atomistic stress/atom NULL")?;
    run0(lmp)?;
    let s = lmp.gather("c_pb_stress", 6)?;
    lmp.command("uncompute pb_stress")?;
    let a: Vec<usize> = (0..sites.len()).filter(|&k| geometry.sites[sites[k]].region == crate::scene::Region::Atomistic).collect();
    let virial = std::array::from_fn(|q| a.iter().map(|&k| s[6 * k + q]).sum());
    let hm = std::array::from_fn(|i| std::array::from_fn(|j| h.get(i).and_then(|r| r.get(j)).copied().unwrap_or(0.0)));
    let stress = atomistic_stress(geometry, virial, a.len(), &hm);
    Ok((Some(h), Some(stress)))
}

/// The Cauchy stress of A's atoms at rest under a load (eV/Å^dim, rows by component), from
/// LAMMPS's per-atom virial (`stress/atom`, ΣS/V: σ positive in tension) at the atoms'
/// current positions: `virial` is Σ S over A's atoms from LAMMPS (bar·Å^dim, 6 components in
/// LAMMPS's order xx yy zz xy xz yz), `atoms` their number and `h` their displacement gradient,
/// so that V = N Ω₀ det(I + H), Ω₀ the lattice's volume per site.
pub fn atomistic_stress(geometry: &Geometry, virial: [f64; 6], atoms: usize, h: &crate::tensor::M3) -> Matrix {
    let dim = geometry.lattice.dim();
    let det = |m: &crate::tensor::M3| match dim {
        1 => m[0][0],
        2 => m[0][0] * m[1][1] - m[0][1] * m[1][0],
        _ => {
            m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
        }
    };
    let f: crate::tensor::M3 = std::array::from_fn(|i| std::array::from_fn(|j| h[i][j] + if i == j { 1.0 } else { 0.0 }));
    let volume = atoms as f64 * det(&geometry.lattice.basis).abs() * det(&f);
    let [xx, yy, zz, xy, xz, yz] = virial;
    let s = [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]];
    (0..dim).map(|i| (0..dim).map(|j| s[i][j] / crate::units::NKTV2P / volume).collect()).collect()
}
