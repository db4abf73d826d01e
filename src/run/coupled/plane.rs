//! The plane's set-up: M the Cauchy–Born triangle mesh of the super-lattice, joined to T by
//! the seam (docs/join2d.md), T's cells of the rectangle's jagged edge merged into whole ones,
//! and the 2-D stadium absorber over T and M's points near it; and the 2-D fields.

use anyhow::Result;

use super::checks::input;
use super::setup::{check_macro, macro_side, open_lammps, zone_builder, Atoms, Coupled, Parts};
use crate::coupling::body::{free_edge_masses, MacroBody, MassCorrection, MeshBody};
use crate::coupling::dispersion::LineCorrection;
use crate::coupling::handles::PointIx;
use crate::coupling::interface::{Join, SeamJoin};
use crate::coupling::macro_side::BoundaryLoad;
use crate::coupling::seam::{macro_mesh, Node, Seam, SeamError, SeamSpec};
use crate::coupling::stadium::plane_absorber;
use crate::coupling::zone::ABSORB_EVERY_2D;
use crate::diagnostics;
use crate::lattice::Plane;
use crate::output::RunDir;
use crate::peridynamics::CauchyBorn;
use crate::scene::{Dispersion, FilterKind, Geometry, LoadSpec, Region, Scene};
use crate::tensor::V3;

/// The plane's parts of a coupled run of `scene` (see [`Coupled::new`]); the [`Plane`] witness
/// keeps every other dimension out.
pub(super) fn parts(_plane: Plane, scene: &Scene, geometry: &Geometry, u0: &[V3], v0: &[V3], force: bool) -> Result<Parts> {
    let atoms = Atoms::new(geometry, Vec::new(), merge_jag);
    let SeamPlan { join, cells: body_cells, body: mut mesh, mut atom_mass } =
        SeamPlan::new(scene, geometry, &atoms.lmp_sites, &atoms.cell_atom())?;
    let (mut lmp, pe_ref) = open_lammps(scene, geometry, &atoms, &mut atom_mass)?;
    // Before T's `fix external`, which then reads the damped forces.
    if let Some(damp) = crate::md::load::damping(scene, &super::setup::mass_types(&mut atom_mass.clone(), scene.mass()).1) {
        lmp.command(&damp)?;
    }
    // On several ranks the stops reduce what one rank would gather (md::reduced), made here
    // at the reference state.
    let bound = geometry.displacement_bound();
    let reduced = if lmp.world()?.size() > 1 { Some(crate::md::reduced::Reduced::at_reference(&mut lmp, bound)?) } else { None };
    // M with the cell means of the initial state.
    let (uc, vc) = (diagnostics::coarse_grain(geometry, u0), diagnostics::coarse_grain(geometry, v0));
    for (a, &c) in body_cells.iter().enumerate() {
        (mesh.u[a], mesh.v[a]) = (uc[c], vc[c]);
    }
    mesh.compute_forces();
    let stable_step = check_macro(scene, geometry, &atoms, &mut lmp, &mut mesh, force)?;
    let mut zone = zone_builder(scene, geometry, &atoms, &atom_mass, u0, v0);
    // T's cells that hold the seam's atoms are read every step.
    let joined = join.cells();
    let seam_points = join.points().to_vec();
    let mut side = macro_side(scene, geometry, Box::new(mesh), Box::new(join));
    if let Some(load) = &scene.load {
        let load = boundary_load(load, scene, geometry, &body_cells, &seam_points, side.body.x())?;
        side = side.with_load(load);
    }
    let filter_cells = scene.regions.filter_cells;
    if scene.filter.kind == FilterKind::Absorber && filter_cells > 0 {
        let h = scene.pd_spacing();
        let x: Vec<V3> = zone.x_ref().iter().flatten().copied().collect();
        let mass: Vec<f64> = zone.cells().iter().flat_map(|c| c.mass.iter().copied()).collect();
        // At macro steps only, where M's velocities v^n are known (the body's own are then
        // half a macro step ahead, r-RESPA's slow kick): the fit takes M's points and T's
        // atoms at one time.
        let per_macro = scene.md_steps_per_macro() as i64;
        let every = per_macro * (ABSORB_EVERY_2D + per_macro - 1).div_euclid(per_macro);
        let (absorber, read) = {
            let s = &side;
            let band = filter_cells as f64 * h;
            plane_absorber(
                &x,
                &mass,
                s.body.x(),
                s.body.mass(),
                band,
                scene.filter.gamma,
                scene.filter.knot_spacing * h,
                scene.period().map_or([0.0; 2], |p| p.lengths()),
                every as f64 * scene.time.md_step,
            )
        };
        zone = zone.absorber(Box::new(absorber), every, read.into_iter().map(PointIx).collect());
    }
    Ok(Parts { lmp, pe_ref, reduced, atoms, atom_mass, zone, joined, side, stable_step, body_cells })
}

/// M's points on the domain's outer boundary ([`Geometry::outer_cells`]), held on the load's
/// path; refused where the boundary is not M's or touches the seam.
fn boundary_load(
    load: &LoadSpec,
    scene: &Scene,
    geometry: &Geometry,
    body_cells: &[usize],
    seam: &[usize],
    x: &[V3],
) -> Result<BoundaryLoad> {
    let outer = geometry.outer_cells(scene.period(), scene.pd_spacing());
    if let Some(c) = (0..outer.len()).find(|&c| outer[c] && geometry.cell_regions[c] != Region::Macro) {
        return Err(input(
            "load",
            format!(
                "the domain's boundary cell at {:.1?} Å is in {:?}, not M: the load acts on M's outer ring, so M must surround A ∪ T",
                geometry.cell_centres[c], geometry.cell_regions[c]
            ),
        ));
    }
    let points: Vec<usize> = (0..body_cells.len()).filter(|&a| outer[body_cells[a]]).collect();
    if let Some(&a) = points.iter().find(|a| seam.contains(a)) {
        return Err(input(
            "regions.macro_points",
            format!(
                "M's point at {:.1?} Å is both on the seam and on the loaded boundary: give M at least two rings of points between them",
                x[a]
            ),
        ));
    }
    let c = geometry.domain_centre();
    let x = points.iter().map(|&a| std::array::from_fn(|d| x[a][d] - c[d])).collect();
    Ok(BoundaryLoad { spec: load.clone(), points, x })
}

/// The 2-D join and M, built from the reference geometry before LAMMPS (the seam's lumped
/// masses type LAMMPS's atoms).
struct SeamPlan {
    join: SeamJoin,
    /// M's body points' cells, positions and masses, and its mesh.
    cells: Vec<usize>,
    body: MeshBody,
    /// Mass of each LAMMPS atom.
    atom_mass: Vec<f64>,
}

impl SeamPlan {
    /// `cell_atom[k]`: (T cell, atom) of LAMMPS atom k (None in A).
    fn new(scene: &Scene, geometry: &Geometry, lmp_sites: &[usize], cell_atom: &[Option<(usize, usize)>]) -> Result<Self> {
        let analytic = scene.material.analytic.expect("checked by check_scope");
        let h = scene.pd_spacing();
        let cells: Vec<usize> = (0..geometry.cell_centres.len()).filter(|&c| geometry.cell_regions[c] == Region::Macro).collect();
        let points: Vec<V3> = cells.iter().map(|&c| geometry.cell_centres[c]).collect();
        // The seam is built on the lattice's sites, not on a read_data structure's positions: A
        // may hold a defect; T's atoms must be at rest on their sites (the reference-force check).
        let atoms: Vec<V3> = lmp_sites.iter().map(|&i| geometry.lattice.position(geometry.sites[i].n)).collect();
        let periodic = scene.period().map_or([0.0; 2], |p| p.lengths());
        let layout = |e: SeamError| match e {
            SeamError::NotNearestNeighbour { .. } => input("material.pair_style", format!("{e}")),
            e => input("regions", format!("the seam between T and M cannot be built: {e}")),
        };
        let spec = SeamSpec {
            atoms: &atoms,
            points: &points,
            a0: scene.lattice.a0,
            spacing: h,
            potential: analytic,
            mass: scene.mass(),
            periodic,
        };
        let seam = Seam::build(&spec).map_err(layout)?;
        let mesh = macro_mesh(&points, h, periodic).map_err(layout)?;
        // Each point carries its cell's atoms: the lumped masses inside, and the half cell beyond
        // the domain's free edges put back on M's outer ring (docs/join2d.md section 13).
        let mut sites_in = vec![0usize; geometry.cell_centres.len()];
        geometry.sites.iter().for_each(|s| sites_in[s.cell] += 1);
        let cell_mass: Vec<f64> = cells.iter().map(|&c| sites_in[c] as f64 * scene.mass()).collect();
        let mut point_mass = free_edge_masses(&mesh, seam.density, &cell_mass);
        let mut atom_mass = vec![scene.mass(); atoms.len()];
        for (k, n) in seam.nodes.iter().enumerate() {
            match *n {
                Node::Atom(i) => atom_mass[i] = seam.lumped_mass(k),
                Node::Point(p) => point_mass[p] = seam.lumped_mass(k),
            }
        }
        let material = CauchyBorn::new(analytic.build(), &geometry.lattice);
        // M's free edges (the mesh's boundary less the seam's points) carry the rim: its mass
        // above, its bonds along the edge here (docs/join2d.md section 15).
        let mut rim = mesh.boundary_nodes(points.len());
        seam.nodes.iter().for_each(|n| {
            if let Node::Point(p) = *n {
                rim[p] = false
            }
        });
        let body = match scene.dispersion() {
            Dispersion::None => MeshBody::new(points, mesh, material, point_mass),
            Dispersion::Mass => {
                let mut fixed = vec![false; points.len()];
                seam.nodes.iter().for_each(|n| {
                    if let Node::Point(p) = *n {
                        fixed[p] = true
                    }
                });
                let c = MassCorrection::new(&mesh, seam.density, &point_mass, &fixed, MassCorrection::alpha(scene.regions.cell[0]));
                MeshBody::new(points, mesh, material, point_mass).with_correction(c)
            }
            Dispersion::Lines => {
                let n = scene.regions.cell[0];
                let lines = LineCorrection::new(&points, &mesh, h, periodic, n, &material, &rim).map_err(layout)?.ok_or_else(|| {
                    input("coupling.dispersion", format!("no positive line correction fits cells of {n} atoms: use \"mass\" or \"none\""))
                })?;
                MeshBody::new(points, mesh, material, point_mass).with_lines(lines)
            }
        }
        .with_rim(&rim);
        let join = SeamJoin::new(seam, cell_atom, cells.len()).map_err(|k| {
            input(
                "regions.transition_cells",
                format!("the seam reaches A's atom at {:?} Å: T must be at least two atom rows wider than the seam", atoms[k]),
            )
        })?;
        Ok(SeamPlan { join, cells, body, atom_mass })
    }
}

/// The rectangle's cells cut by A's edge hold a few T atoms (the jag), too few for a supercell:
/// each goes to the nearest whole cell of T (cells of 9–22 atoms on wave2d, `docs/join2d.md` section 8),
/// and the emptied cells are dropped. Outputs average over the scene's own cells, not these.
fn merge_jag(geometry: &Geometry, zone_sites: &mut Vec<Vec<usize>>) {
    let full = geometry.cell_size.iter().product::<usize>();
    let centre = |c: &[usize]| -> V3 { std::array::from_fn(|d| c.iter().map(|&i| geometry.sites[i].x[d]).sum::<f64>() / c.len() as f64) };
    let whole: Vec<(usize, V3)> =
        (0..zone_sites.len()).filter(|&c| zone_sites[c].len() >= full).map(|c| (c, centre(&zone_sites[c]))).collect();
    for c in 0..zone_sites.len() {
        if zone_sites[c].len() >= full || whole.is_empty() {
            continue;
        }
        for i in std::mem::take(&mut zone_sites[c]) {
            let x = geometry.sites[i].x;
            let d2 = |y: &V3| (0..3).map(|d| (x[d] - y[d]).powi(2)).sum::<f64>();
            let (to, _) = whole.iter().min_by(|a, b| d2(&a.1).total_cmp(&d2(&b.1))).expect("T has a whole cell");
            zone_sites[*to].push(i);
        }
    }
    zone_sites.retain(|c| !c.is_empty());
    for c in zone_sites.iter_mut() {
        c.sort_unstable();
    }
}

impl Coupled {
    /// The 2-D field at macro step `step` (`field_<step>.csv`, every cell centre in the
    /// baseline's order: A's and T's cells the mean displacement of their atoms, M's its
    /// point's; and `field_<step>_macro.csv`, M's points alone), from LAMMPS's positions `x`.
    pub(super) fn write_fields(&self, plane: Plane, dir: &RunDir, step: u64, x: &[f64]) -> Result<()> {
        let g = &self.geometry;
        let mut u = vec![[0.0; 3]; g.sites.len()];
        for (k, &i) in self.lmp_sites.iter().enumerate() {
            if g.sites[i].region == Region::Atomistic {
                u[i] = std::array::from_fn(|d| x[3 * k + d] - g.sites[i].x[d]);
            }
        }
        let z = &self.zone;
        for (cell, sites) in self.zone_sites.iter().enumerate() {
            for ((xa, r), &i) in z.positions(cell, x).iter().zip(&z.x_ref()[cell]).zip(sites) {
                u[i] = std::array::from_fn(|d| xa[d] - r[d]);
            }
        }
        let mut cells = diagnostics::coarse_grain(g, &u);
        let s = &self.side;
        for (a, &c) in self.body_cells.iter().enumerate() {
            cells[c] = s.u_now[a];
        }
        let dim = plane.dim();
        dir.write_field(&format!("field_{step}.csv"), dim, g.cell_centres.iter().zip(&cells))?;
        dir.write_field(&format!("field_{step}_macro.csv"), dim, self.body_cells.iter().map(|&c| (&g.cell_centres[c], &cells[c])))
    }
}
