//! What the chain's and the plane's set-ups share: LAMMPS's atoms and T's cells, LAMMPS
//! opened on them, M's checks, T's zone and M's side, and the coupled scene put together from
//! them; and the coupled scene's diagnostics (region energies, momentum, dumps).

use anyhow::Result;

use super::checks::check_reference_forces;
use crate::coupling::body::MacroBody;
use crate::coupling::interface::Join;
use crate::coupling::macro_side::MacroSide;
use crate::coupling::zone::{CellInit, ZoneBuilder};
use crate::coupling::{Coupler, TransitionZone};
use crate::lammps::{Lammps, Tag};
use crate::md::reduced::Reduced;
use crate::md::{self, KE_COMPUTE, PE_COMPUTE};
use crate::output::report::EnergySample;
use crate::output::RunDir;
use crate::run::check_stable_step;
use crate::scene::{Geometry, Region, Scene, TransitionIntegrator};
use crate::tensor::V3;

/// A coupled scene set up and ready to run: LAMMPS with A ∪ T, the transition zone and the
/// macro side that its callback steps ([`Coupled::lammps`]), and what the diagnostics need.
pub struct Coupled {
    pub lmp: Lammps,
    pub zone: TransitionZone,
    pub side: MacroSide,
    pub coupler: Coupler,
    pub geometry: Geometry,
    /// The scene's site of each LAMMPS atom (LAMMPS id = index + 1).
    pub lmp_sites: Vec<usize>,
    /// Per-atom energies of the perfect lattice (LAMMPS order).
    pub pe_ref: Vec<f64>,
    /// The stops' energies and guard reduced inside LAMMPS (2-D on several ranks).
    pub reduced: Option<Reduced>,
    /// M's stable step 2/ω_max.
    pub stable_step: f64,
    /// Mass of each LAMMPS atom (g/mol): `material.mass`, or a seam atom's lumped mass.
    pub atom_mass: Vec<f64>,
    /// The scene's cell of each of M's body points (the ghost's included).
    pub body_cells: Vec<usize>,
    /// The scene's site of each of T's atoms, by cell.
    pub zone_sites: Vec<Vec<usize>>,
}

/// LAMMPS's atoms — A ∪ T and the displacement join's virtual atoms (M's first sites), ids in
/// the sites' order — and T's atoms by cell (cells in order, atoms in site order).
pub(super) struct Atoms {
    /// The scene's site of each LAMMPS atom.
    pub(super) lmp_sites: Vec<usize>,
    /// The LAMMPS index of each site (None for M's).
    pub(super) lmp_index: Vec<Option<usize>>,
    /// The virtual atoms' sites.
    pub(super) pad_sites: Vec<usize>,
    /// The scene's cells of T, in order.
    pub(super) t_cells: Vec<usize>,
    /// The sites of T's atoms, by zone cell.
    pub(super) zone_sites: Vec<Vec<usize>>,
}

impl Atoms {
    /// T's cells are the scene's T cells, their atoms regrouped by `regroup` (the plane's jag).
    pub(super) fn new(geometry: &Geometry, pad_sites: Vec<usize>, regroup: impl FnOnce(&Geometry, &mut Vec<Vec<usize>>)) -> Self {
        let sites = &geometry.sites;
        let lmp_sites: Vec<usize> = (0..sites.len()).filter(|&i| sites[i].region != Region::Macro || pad_sites.contains(&i)).collect();
        let mut lmp_index = vec![None; sites.len()];
        for (k, &i) in lmp_sites.iter().enumerate() {
            lmp_index[i] = Some(k);
        }
        let t_cells: Vec<usize> = (0..geometry.cell_centres.len()).filter(|&c| geometry.cell_regions[c] == Region::Transition).collect();
        let mut zone_sites: Vec<Vec<usize>> = vec![Vec::new(); t_cells.len()];
        let mut t_index = vec![None; geometry.cell_centres.len()];
        for (k, &c) in t_cells.iter().enumerate() {
            t_index[c] = Some(k);
        }
        for &i in &lmp_sites {
            if let (Region::Transition, Some(c)) = (sites[i].region, t_index[sites[i].cell]) {
                zone_sites[c].push(i);
            }
        }
        regroup(geometry, &mut zone_sites);
        Atoms { lmp_sites, lmp_index, pad_sites, t_cells, zone_sites }
    }

    /// The (zone cell, atom) of each LAMMPS atom of T (None for the others).
    pub(super) fn cell_atom(&self) -> Vec<Option<(usize, usize)>> {
        let mut out = vec![None; self.lmp_sites.len()];
        for (c, sites) in self.zone_sites.iter().enumerate() {
            for (a, &i) in sites.iter().enumerate() {
                out[self.index(i)] = Some((c, a));
            }
        }
        out
    }

    /// The LAMMPS index of site `i`, one of LAMMPS's atoms.
    fn index(&self, i: usize) -> usize {
        self.lmp_index[i].expect("a site LAMMPS holds")
    }

    /// The LAMMPS id of site `i`.
    pub(super) fn tag(&self, i: usize) -> Tag {
        self.index(i) as Tag + 1
    }
}

/// LAMMPS with `atoms` at their reference sites, typed by their masses `atom_mass` (snapped to
/// their types'), and the per-atom energies of that perfect lattice.
pub(super) fn open_lammps(scene: &Scene, geometry: &Geometry, atoms: &Atoms, atom_mass: &mut [f64]) -> Result<(Lammps, Vec<f64>)> {
    let x_ref: Vec<V3> = atoms.lmp_sites.iter().map(|&i| geometry.sites[i].x).collect();
    let (types, masses) = mass_types(atom_mass, scene.mass());
    let mut lmp = md::open_checked_typed(scene, &x_ref, geometry.lattice.dim(), &types, &masses)?;
    lmp.command(&format!("thermo {}", scene.energy_every()))?;
    lmp.command("thermo_style custom step pe ke etotal")?;
    lmp.command("run 0 post no")?;
    let pe_ref = lmp.gather(&format!("c_{PE_COMPUTE}"), 1)?;
    Ok((lmp, pe_ref))
}

/// M's stable step 2/ω_max (refused above it unless `force`), and the check that the reference
/// lattice puts no force on T's atoms.
pub(super) fn check_macro(
    scene: &Scene,
    geometry: &Geometry,
    atoms: &Atoms,
    lmp: &mut Lammps,
    body: &mut dyn MacroBody,
    force: bool,
) -> Result<f64> {
    let stable_step = check_stable_step(scene, body, force)?;
    let f = lmp.gather("f", 3)?;
    check_reference_forces(scene, geometry, &atoms.lmp_sites, &f, body.material().modulus_xx(), atoms.pad_sites.len())?;
    Ok(stable_step)
}

/// T's zone, to be configured, from the initial displacements and velocities `u0`, `v0`.
pub(super) fn zone_builder(scene: &Scene, geometry: &Geometry, atoms: &Atoms, atom_mass: &[f64], u0: &[V3], v0: &[V3]) -> ZoneBuilder {
    let site = |i: usize| &geometry.sites[i];
    let init: Vec<CellInit> = atoms
        .zone_sites
        .iter()
        .map(|sites| {
            (
                sites.iter().map(|&i| atoms.tag(i)).collect(),
                sites.iter().map(|&i| site(i).x).collect(),
                sites.iter().map(|&i| atom_mass[atoms.index(i)]).collect(),
                sites.iter().map(|&i| [0, 1, 2].map(|k| site(i).x[k] + u0[i][k])).collect(),
                sites.iter().map(|&i| v0[i]).collect(),
            )
        })
        .collect();
    let mut zone = TransitionZone::builder(geometry.lattice.dim(), init, scene.time.md_step);
    if let Some(t) = &scene.time.transition {
        zone = zone
            .steps([t.r, t.phi, t.s].map(|dt| (dt / scene.time.md_step).round() as i64))
            .gear(t.integrator == TransitionIntegrator::Gear);
    }
    zone
}

/// M's side: `body` joined to T by `join`, M's energy sampled with the scene's, its guard at the
/// geometry's bound.
pub(super) fn macro_side(scene: &Scene, geometry: &Geometry, body: Box<dyn MacroBody>, join: Box<dyn Join>) -> MacroSide {
    let mut side = MacroSide::new(body, join, scene.lattice.a0, scene.time.md_step, scene.md_steps_per_macro());
    side.energy_every = scene.energy_every();
    side.bound = geometry.displacement_bound();
    side
}

/// What a dimension's set-up hands to [`Parts::assemble`].
pub(super) struct Parts {
    pub(super) lmp: Lammps,
    pub(super) pe_ref: Vec<f64>,
    pub(super) reduced: Option<Reduced>,
    pub(super) atoms: Atoms,
    pub(super) atom_mass: Vec<f64>,
    /// The zone configured but for its join, which `side` makes; the join's cells.
    pub(super) zone: ZoneBuilder,
    pub(super) joined: Vec<usize>,
    pub(super) side: MacroSide,
    pub(super) stable_step: f64,
    pub(super) body_cells: Vec<usize>,
}

impl Parts {
    /// The zone joined to M, LAMMPS's atoms at their initial state (the virtual atoms at rest),
    /// and T behind the callback with A under `fix nve`.
    pub(super) fn assemble(self, geometry: Geometry, u0: &[V3], v0: &[V3]) -> Result<Coupled> {
        let Parts { mut lmp, pe_ref, mut reduced, atoms, atom_mass, zone, joined, side, stable_step, body_cells } = self;
        let zone = zone.join(joined).build()?;
        let sites = &atoms.lmp_sites;
        let ids: Vec<Tag> = (1..=sites.len() as Tag).collect();
        let x0: Vec<f64> = sites.iter().flat_map(|&i| [0, 1, 2].map(|k| geometry.sites[i].x[k] + u0[i][k])).collect();
        let vv0: Vec<f64> = sites.iter().flat_map(|&i| if atoms.pad_sites.contains(&i) { [0.0; 3] } else { v0[i] }).collect();
        lmp.scatter_subset("x", 3, &ids, &x0)?;
        lmp.scatter_subset("v", 3, &ids, &vv0)?;
        let a_ids: Vec<Tag> = sites.iter().filter(|&&i| geometry.sites[i].region == Region::Atomistic).map(|&i| atoms.tag(i)).collect();
        let coupler = Coupler::attach(&mut lmp, &zone, &a_ids)?;
        if let Some(r) = reduced.as_mut() {
            // attach made the groups.
            r.sum_over(&mut lmp, [Some("atomistic"), Some("transition"), None])?;
        }
        let Atoms { lmp_sites, zone_sites, .. } = atoms;
        Ok(Coupled { lmp, zone, side, coupler, geometry, lmp_sites, pe_ref, reduced, stable_step, atom_mass, body_cells, zone_sites })
    }
}

/// LAMMPS atom types for per-atom masses `mass`: type 1 for `m`, one more per distinct other
/// mass (equal to 1e-12 relative); the masses are snapped to their type's.
pub(super) fn mass_types(mass: &mut [f64], m: f64) -> (Vec<i32>, Vec<f64>) {
    let mut masses = vec![m];
    let mut types = Vec::with_capacity(mass.len());
    for x in mass.iter_mut() {
        let t = match masses.iter().position(|&y| (y - *x).abs() <= 1e-12 * m) {
            Some(t) => t,
            None => {
                masses.push(*x);
                masses.len() - 1
            }
        };
        *x = masses[t];
        types.push(t as i32 + 1);
    }
    (types, masses)
}

impl Coupled {
    /// Runs `body` on LAMMPS with the coupled step lent to T's callback: every MD step LAMMPS
    /// takes in it steps the zone and M.
    pub fn lammps<R>(&mut self, body: impl FnOnce(&mut Lammps) -> R) -> crate::lammps::Result<R> {
        self.coupler.lend(&mut self.lmp, &mut self.zone, Some(&mut self.side), body)
    }

    /// `steps` coupled MD steps from MD step `step`, guarded against blow-ups
    /// ([`md::run_guarded`]).
    pub fn run_guarded(&mut self, step: u64, steps: u64) -> Result<()> {
        let Coupled { lmp, zone, side, coupler, geometry, lmp_sites, .. } = self;
        coupler.lend(lmp, zone, Some(side), |lmp| md::run_guarded(lmp, step, steps, geometry, lmp_sites))?
    }

    /// The energy sample at the current step, which must be a multiple of
    /// `output.energy_interval`: region energies (A, T, M; eV above the perfect lattice) and KE_A.
    pub fn energies(&mut self, t: f64) -> Result<EnergySample> {
        let (mut e, mut ke_a) = ([0.0; 3], 0.0);
        if let Some(r) = &self.reduced {
            (e, ke_a) = r.energies(&mut self.lmp)?;
        } else {
            let ke = self.lmp.gather(&format!("c_{KE_COMPUTE}"), 1)?;
            let pe = self.lmp.gather(&format!("c_{PE_COMPUTE}"), 1)?;
            for (k, &i) in self.lmp_sites.iter().enumerate() {
                match self.geometry.sites[i].region {
                    Region::Macro => {} // a virtual atom of the displacement join
                    r => {
                        e[r as usize] += ke[k] + pe[k] - self.pe_ref[k];
                        if r == Region::Atomistic {
                            ke_a += ke[k];
                        }
                    }
                }
            }
        }
        let s = &self.side;
        e[Region::Transition as usize] += 0.5 * s.interface_energy;
        e[Region::Macro as usize] = s.energy() + 0.5 * s.interface_energy;
        Ok(EnergySample { t, regions: e, kinetic_atomistic: ke_a })
    }

    /// Total momentum of atoms and M's points (g/mol·Å/ps, every component of the lattice's
    /// dimension) and Σ m |v|, at a macro step.
    pub fn momentum(&mut self) -> Result<(V3, f64)> {
        let v = self.lmp.gather("v", 3)?;
        let dim = self.geometry.lattice.dim();
        let (mut p, mut scale) = ([0.0; 3], 0.0);
        let mut add = |m: f64, v: &[f64]| {
            for k in 0..dim {
                p[k] += m * v[k];
            }
            scale += m * v[..dim].iter().map(|c| c * c).sum::<f64>().sqrt();
        };
        for (k, m) in self.atom_mass.iter().enumerate() {
            // Virtual atoms are at rest: they add nothing.
            add(*m, &v[3 * k..3 * k + 3]);
        }
        let s = &self.side;
        for (m, v) in s.body.mass().iter().zip(&s.v_now) {
            add(*m, v);
        }
        Ok((p, scale))
    }

    /// The frame of MD step `step` as LAMMPS dumps (`output::dump`): A ∪ T's atoms at x^n with
    /// LAMMPS's id and type (a seam atom's type is that of its lumped mass), region 1 (A) or 2
    /// (T), positions and velocities `v`; and M's points with their positions X + u,
    /// displacements and masses at the last macro step (`step` is one).
    pub(super) fn write_dump(&self, scene: &Scene, dir: &RunDir, step: u64, x: &[f64], v: &[f64]) -> Result<()> {
        use crate::output::dump::{bounds, Frame};
        let g = &self.geometry;
        let dim = g.lattice.dim();
        let mut pos: Vec<V3> = (0..self.lmp_sites.len()).map(|k| [x[3 * k], x[3 * k + 1], x[3 * k + 2]]).collect();
        let z = &self.zone;
        for (cell, idx) in z.tags().iter().enumerate() {
            for (xa, &tag) in z.positions(cell, x).iter().zip(idx) {
                pos[tag as usize - 1] = *xa;
            }
        }
        let (types, _) = mass_types(&mut self.atom_mass.clone(), scene.mass());
        let boundary = std::array::from_fn(|d| if d < dim { "ss" } else { "pp" });
        let atoms: Vec<Vec<f64>> = self
            .lmp_sites
            .iter()
            .enumerate()
            .filter(|(_, &i)| g.sites[i].region != Region::Macro)
            .map(|(k, &i)| {
                let region = if g.sites[i].region == Region::Atomistic { 1.0 } else { 2.0 };
                [(k + 1) as f64, types[k] as f64, region].into_iter().chain(pos[k]).chain([v[3 * k], v[3 * k + 1], v[3 * k + 2]]).collect()
            })
            .collect();
        let write = |name: &str, at: &[V3], columns: Vec<&'static str>, integers: usize, rows: Vec<Vec<f64>>, element: Option<String>| {
            let frame = Frame { timestep: step, bounds: bounds(at, dim), boundary, columns, integers, rows, element };
            dir.write_text(&format!("{name}.{step}.lammpstrj"), &frame.text())
        };
        // One species (check_coupled): every atom, a seam atom of its own mass type too, is of
        // the scene's one element.
        let element = scene.material.elements.as_ref().map(|e| e[0].clone());
        write("dump_atoms", &pos, vec!["id", "type", "region", "x", "y", "z", "vx", "vy", "vz"], 3, atoms, element)?;
        let s = &self.side;
        let body = &s.body;
        let moved: Vec<V3> = (0..body.len()).map(|a| std::array::from_fn(|d| body.x()[a][d] + s.u_now[a][d])).collect();
        let points: Vec<Vec<f64>> = (0..body.len())
            .filter(|&a| s.own(a))
            .map(|a| [(a + 1) as f64, 1.0].into_iter().chain(moved[a]).chain(s.u_now[a]).chain([body.mass()[a]]).collect())
            .collect();
        write("dump_macro", &moved, vec!["id", "type", "x", "y", "z", "ux", "uy", "uz", "mass"], 2, points, None)
    }
}
