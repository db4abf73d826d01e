//! Defects in A (`[defects]`): vacancies, voids and slit cracks, each a set of the perfect
//! lattice's sites removed from A before anything is built on the sites, so that the baseline,
//! `export` and the coupled run hold the same defected A. T and M stay the perfect lattice:
//! every removed site must be A's and at least the potential's reach plus one spacing from T's
//! nearest site, so that no T atom loses a neighbour.

use serde::{Deserialize, Serialize};

use super::error::num;
use super::{Geometry, Region, Scene, SceneError};
use crate::lattice::LatticeKind;

/// The `[defects]` table. Positions are in Å, in the lattice's dimension.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DefectsSpec {
    /// Points: the site nearest each is removed (refused if none is within half a spacing).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub vacancies: Vec<Vec<f64>>,
    /// Every site within `radius` of `center` removed.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub voids: Vec<Void>,
    /// Slit cracks of the triangular lattice: one row of atoms removed.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub slits: Vec<Slit>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Void {
    pub center: Vec<f64>,
    /// Å.
    pub radius: f64,
}

/// The sites of the lattice row through the site nearest `center`, at `angle` degrees to x (a
/// multiple of 60: a row of the triangular lattice), within `half_length` Å of it. With a
/// nearest-neighbour potential no bond crosses the removed row: the slit cuts the crystal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Slit {
    pub center: Vec<f64>,
    pub half_length: f64,
    #[serde(default)]
    pub angle: f64,
}

impl DefectsSpec {
    pub fn is_empty(&self) -> bool {
        self.vacancies.is_empty() && self.voids.is_empty() && self.slits.is_empty()
    }

    /// Every position and size finite, in the lattice's dimension, slits on the triangular
    /// lattice along a row; no defect in a scene without atoms or with its own structure.
    pub(super) fn validate(&self, scene: &Scene) -> Result<(), SceneError> {
        if self.is_empty() {
            return Ok(());
        }
        if scene.is_pure_pd() {
            return Err(SceneError::new(
                "defects",
                "a scene with no atoms (regions.atomistic = 0) has no A to hold a defect: leave the table out",
            ));
        }
        if scene.lattice.read_data.is_some() {
            return Err(SceneError::new(
                "defects",
                "and lattice.read_data both make A's structure: give one (a structure read from a file holds its own vacancies)",
            ));
        }
        let dim = crate::lattice::Lattice::new(scene.lattice.kind, 1.0).dim();
        let point = |field: String, x: &[f64]| {
            if x.len() == dim && x.iter().all(|c| c.is_finite()) {
                Ok(())
            } else {
                Err(SceneError::new(&field, format!("{x:?} is not accepted: {dim} finite coordinates (Å)")))
            }
        };
        let length = |field: String, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(SceneError::new(&field, format!("{} is not accepted: a length > 0 (Å)", num(v))))
            }
        };
        for (k, x) in self.vacancies.iter().enumerate() {
            point(format!("defects.vacancies[{k}]"), x)?;
        }
        for (k, v) in self.voids.iter().enumerate() {
            point(format!("defects.voids[{k}].center"), &v.center)?;
            length(format!("defects.voids[{k}].radius"), v.radius)?;
        }
        for (k, s) in self.slits.iter().enumerate() {
            if scene.lattice.kind != LatticeKind::Triangular {
                return Err(SceneError::new(
                    &format!("defects.slits[{k}]"),
                    format!("a slit is a row of the triangular lattice; a {} lattice takes vacancies and voids", scene.lattice.kind),
                ));
            }
            point(format!("defects.slits[{k}].center"), &s.center)?;
            length(format!("defects.slits[{k}].half_length"), s.half_length)?;
            if !(s.angle.is_finite() && (s.angle / 60.0 - (s.angle / 60.0).round()).abs() < 1e-9) {
                return Err(SceneError::new(
                    &format!("defects.slits[{k}].angle"),
                    format!("{} is not accepted: the angle of a lattice row to x, a multiple of 60 degrees (0, 60, 120)", num(s.angle)),
                ));
            }
        }
        if !scene.lattice.kind.is_bravais() {
            return Err(SceneError::new(
                "defects",
                format!("a {} scene has no sites to remove (it is for `peribridge material`)", scene.lattice.kind),
            ));
        }
        Ok(())
    }
}

/// The smallest distance (Å) every removed site keeps from T: the potential's reach (its
/// `pair_style` cutoff, or 8 Å for one read from a file) plus one spacing.
pub fn margin(scene: &Scene) -> f64 {
    crate::material::lammps_cell::LammpsCell::reach(&scene.crystal()) + scene.lattice.a0
}

/// The sites of `geometry` (the scene's perfect partition) that the scene's defects remove, in
/// order, each defect checked to lie in A clear of T ([`clear_of_t`]).
pub fn removed_sites(scene: &Scene, geometry: &Geometry) -> Result<Vec<usize>, SceneError> {
    let d = &scene.defects;
    if d.is_empty() {
        return Ok(Vec::new());
    }
    let a0 = scene.lattice.a0;
    let mut removed = Vec::new();
    let mut take = |field: String, sites: Vec<usize>| -> Result<(), SceneError> {
        if sites.is_empty() {
            return Err(SceneError::new(&field, "removes no site: every site lies outside it"));
        }
        clear_of_t(scene, geometry, &sites).map_err(|why| SceneError::new(&field, format!("removes {why}")))?;
        removed.extend(sites);
        Ok(())
    };
    for (k, x) in d.vacancies.iter().enumerate() {
        let field = format!("defects.vacancies[{k}]");
        let i = nearest_site(geometry, x, a0).map_err(|why| SceneError::new(&field, why))?;
        take(field, vec![i])?;
    }
    for (k, v) in d.voids.iter().enumerate() {
        let inside = |i: usize| distance(&geometry.sites[i].x, &v.center) <= v.radius * (1.0 + 1e-12);
        take(format!("defects.voids[{k}]"), (0..geometry.sites.len()).filter(|&i| inside(i)).collect())?;
    }
    for (k, s) in d.slits.iter().enumerate() {
        let field = format!("defects.slits[{k}]");
        let c = geometry.sites[nearest_site(geometry, &s.center, a0).map_err(|why| SceneError::new(&format!("{field}.center"), why))?].x;
        let (sin, cos) = s.angle.to_radians().sin_cos();
        let on_row = |i: usize| {
            let r = [geometry.sites[i].x[0] - c[0], geometry.sites[i].x[1] - c[1]];
            let (along, across) = (r[0] * cos + r[1] * sin, r[1] * cos - r[0] * sin);
            across.abs() < 0.25 * a0 && along.abs() <= s.half_length * (1.0 + 1e-12)
        };
        take(field, (0..geometry.sites.len()).filter(|&i| on_row(i)).collect())?;
    }
    removed.sort_unstable();
    removed.dedup();
    Ok(removed)
}

/// Refuses sites (of `geometry`) that are not A's, or lie closer to T's nearest site than
/// [`margin`]: the message ("the site at … Å, …") says where and how far.
pub fn clear_of_t(scene: &Scene, geometry: &Geometry, sites: &[usize]) -> Result<(), String> {
    let at = |x: &[f64; 3]| position(x, geometry.lattice.dim());
    if let Some(&i) = sites.iter().find(|&&i| geometry.sites[i].region != Region::Atomistic) {
        let region = if geometry.sites[i].region == Region::Transition { "T" } else { "M" };
        return Err(format!(
            "the site at {} Å, which is in {region}: defects lie in A (T and M are the perfect lattice the continuum is joined to)",
            at(&geometry.sites[i].x)
        ));
    }
    let t: Vec<&[f64; 3]> = geometry.sites.iter().filter(|s| s.region == Region::Transition).map(|s| &s.x).collect();
    let closest = sites
        .iter()
        .flat_map(|&i| t.iter().map(move |x| (i, *x, distance(&geometry.sites[i].x, &x[..]))))
        .min_by(|a, b| a.2.total_cmp(&b.2));
    let margin = margin(scene);
    match closest {
        Some((i, x, d)) if d < margin => Err(format!(
            "the site at {} Å, {d:.3} Å from T's atom at {} Å: a defect must lie in A at least the potential's reach plus one spacing, {margin:.3} Å, from T, so that T's atoms keep a perfect neighbourhood; move it towards A's centre, make it smaller, or enlarge regions.atomistic",
            at(&geometry.sites[i].x),
            at(x)
        )),
        _ => Ok(()),
    }
}

/// The site of `geometry` nearest `x`, if it is within half a spacing.
fn nearest_site(geometry: &Geometry, x: &[f64], a0: f64) -> Result<usize, String> {
    let (i, d) = (0..geometry.sites.len())
        .map(|i| (i, distance(&geometry.sites[i].x, x)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .ok_or("the domain has no sites")?;
    if d > 0.5 * a0 {
        return Err(format!(
            "no site lies within half a spacing ({:.3} Å) of {x:?} Å: the nearest, at {} Å, is {d:.3} Å away",
            0.5 * a0,
            position(&geometry.sites[i].x, geometry.lattice.dim())
        ));
    }
    Ok(i)
}

/// The distance between a site's position and a point given in the lattice's dimension.
fn distance(x: &[f64; 3], y: &[f64]) -> f64 {
    y.iter().zip(x).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt()
}

/// `x`'s first `dim` coordinates, as messages show them.
fn position(x: &[f64; 3], dim: usize) -> String {
    format!("[{}]", x[..dim].iter().map(|c| format!("{c:.3}")).collect::<Vec<_>>().join(", "))
}
