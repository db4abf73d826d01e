//! The coupled run (DESIGN.md sections 1 and 6): A in LAMMPS under `fix nve`, T as MMMD
//! supercells and M as the PD body, both advanced by peribridge inside LAMMPS's
//! `fix external` callback every MD step; the T ↔ M join is the interface bond
//! ([`crate::coupling::interface`]). Region energies use the half-bond split: LAMMPS's per-atom
//! energies for A and T, the PD body's own energy for M, and the interface bond half to T, half
//! to M.

use std::cell::RefCell;
use std::rc::Rc;
use std::time::Instant;

use anyhow::{Context, Result};
use serde_json::json;

use super::checkpoint::{Checkpoint, Expected, SceneSource, CHECKPOINT_VERSION};
use super::{check_stable_step, Outcome};
use crate::coupling::body::{free_edge_masses, MacroBody, MassCorrection, MeshBody};
use crate::coupling::dispersion::LineCorrection;
use crate::coupling::interface::{Bonds, InterfaceBond, Join, SeamJoin};
use crate::coupling::macro_side::{Ghost, MacroSide, Pad};
use crate::coupling::seam::{macro_mesh, Node, Seam, SeamError, SeamSpec};
use crate::coupling::zone::{CellInit, Pads, ZoneJoin};
use crate::coupling::{self, TransitionZone};
use crate::diagnostics::{self, EnergySample};
use crate::error::InputError;
use crate::initial::initial_state;
use crate::interrupt::Interrupted;
use crate::lammps::{Lammps, Tag};
use crate::md::{self, KE_COMPUTE, PE_COMPUTE};
use crate::mmmd::Absorber;
use crate::output::{report, Claim, Reopened, RunDir, RunOptions};
use crate::peridynamics::grid::{macro_body, spacing};
use crate::peridynamics::CauchyBorn;
use crate::peridynamics::PdBody;
use crate::scene::{CauchyBornSource, Dispersion, FilterKind, Geometry, InterfaceKind, Layout, Region, Scene, TransitionIntegrator};
use crate::tensor::V3;

fn input(field: &str, message: String) -> anyhow::Error {
    InputError(format!("scene: `{field}`: {message}")).into()
}

/// A coupled scene set up and ready to run: LAMMPS with A ∪ T, the transition zone behind its
/// callback, the macro side, and what the diagnostics need.
pub struct Coupled {
    pub lmp: Lammps,
    pub zone: Rc<RefCell<TransitionZone>>,
    pub side: Rc<RefCell<MacroSide>>,
    pub geometry: Geometry,
    /// The scene's site of each LAMMPS atom (LAMMPS id = index + 1).
    pub lmp_sites: Vec<usize>,
    /// Per-atom energies of the perfect lattice (LAMMPS order).
    pub pe_ref: Vec<f64>,
    /// Reference positions of T's atoms, by cell.
    pub zone_ref: Vec<Vec<V3>>,
    /// M's stable step 2/ω_max.
    pub stable_step: f64,
    /// Mass of each LAMMPS atom (g/mol): `material.mass`, or a seam atom's lumped mass.
    pub atom_mass: Vec<f64>,
    /// The scene's cell of each of M's body points (the ghost's included).
    pub body_cells: Vec<usize>,
    /// The scene's site of each of T's atoms, by cell.
    pub zone_sites: Vec<Vec<usize>>,
}

/// What a coupled run of `scene` refuses before anything is built (exit 2, naming the field):
/// [`check_scope`] and the settings a coupled run takes otherwise than the baseline and pure
/// PD. `peribridge check` and the sweep's up-front check call it too, so that they refuse
/// what `run` would.
pub fn check_coupled(scene: &Scene) -> Result<()> {
    scene.check_one_species("run", crate::scene::ONE_SPECIES_RUN).map_err(InputError::from)?;
    let dim = crate::lattice::Lattice::new(scene.lattice.kind, scene.lattice.a0).dim();
    check_scope(scene, dim)?;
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

/// Refuses what the coupled run does not build: 3-D; in 2-D anything but the rectangle or the strip, the
/// seam, the absorber or no filter, M's mesh without [peridynamics] settings, single-rate T and the analytic nearest-neighbour pair potential on every
/// atom type; the seam in 1-D.
fn check_scope(scene: &Scene, dim: usize) -> Result<()> {
    let join = scene.interface();
    if dim == 1 {
        if join == InterfaceKind::Seam {
            return Err(input(
                "coupling.interface",
                "\"seam\" is the 2-D join; the chain takes \"bond\", \"traction\" or \"displacement\"".into(),
            ));
        }
        return Ok(());
    }
    if dim != 2 {
        return Err(input(
            "lattice.kind",
            format!("{}: coupled runs are built for the chain and the triangular lattice so far; `peribridge baseline` runs this scene as pure MD", scene.lattice.kind),
        ));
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
            "\"frozen\": the paper's frozen filter is built in 1-D only (it releases no energy there either, DESIGN.md); use \"absorber\" or \"none\"".into(),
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
        let h = spacing(scene);
        let cells: Vec<usize> = (0..geometry.cell_centres.len()).filter(|&c| geometry.cell_regions[c] == Region::Macro).collect();
        let points: Vec<V3> = cells.iter().map(|&c| geometry.cell_centres[c]).collect();
        let atoms: Vec<V3> = lmp_sites.iter().map(|&i| geometry.sites[i].x).collect();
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

/// M's points the 2-D absorber reads and damps: their v^n at a macro step (`MacroSide::v_now`),
/// and the damping's change added to the body's velocities too, which r-RESPA's slow kick has
/// already moved half a macro step on.
struct MeshPoints {
    side: Rc<RefCell<MacroSide>>,
    read: Vec<usize>,
}

impl coupling::zone::PointVelocities for MeshPoints {
    fn read(&mut self, out: &mut Vec<V3>) {
        let s = self.side.borrow();
        out.extend(self.read.iter().map(|&a| s.v_now[a]));
    }
    fn write(&mut self, v: &[V3]) {
        let mut s = self.side.borrow_mut();
        let s = &mut *s;
        for (&a, new) in self.read.iter().zip(v) {
            let change: V3 = std::array::from_fn(|k| new[k] - s.v_now[a][k]);
            s.v_now[a] = *new;
            let body_v = &mut s.body.state_mut().1[a];
            for k in 0..3 {
                body_v[k] += change[k];
            }
        }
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

/// LAMMPS atom types for per-atom masses `mass`: type 1 for `m`, one more per distinct other
/// mass (equal to 1e-12 relative); the masses are snapped to their type's.
fn mass_types(mass: &mut [f64], m: f64) -> (Vec<i32>, Vec<f64>) {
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
    /// Sets up `scene` with the initial displacements and velocities `u0`, `v0` of every site
    /// (LAMMPS's `run 0` has not run yet: the first call of the callback starts the step).
    /// `force` accepts a macro step above the PD's stable limit.
    pub fn new(scene: &Scene, geometry: Geometry, u0: &[V3], v0: &[V3], force: bool) -> Result<Self> {
        let dim = geometry.lattice.dim();
        check_coupled(scene)?;
        md::check_md_step(scene, force)?;
        let per_macro = scene.md_steps_per_macro();
        let every = scene.energy_every();
        if !every.is_multiple_of(per_macro) {
            return Err(input(
                "output.energy_interval",
                format!(
                    "{} ps is not a multiple of time.macro_step = {} ps: a coupled run samples M's energy at macro steps",
                    every as f64 * scene.time.md_step,
                    scene.time.macro_step
                ),
            ));
        }

        // LAMMPS holds A ∪ T and the displacement join's virtual atoms (M's first sites); its ids
        // follow the sites' order.
        let join = scene.interface();
        let n_pads = match join {
            InterfaceKind::Displacement => scene.coupling.pad_atoms.unwrap_or(geometry.cell_size[0]),
            _ => 0,
        };
        let pad_sites: Vec<usize> = (0..geometry.sites.len()).filter(|&i| geometry.sites[i].region == Region::Macro).take(n_pads).collect();
        let lmp_sites: Vec<usize> =
            (0..geometry.sites.len()).filter(|&i| geometry.sites[i].region != Region::Macro || pad_sites.contains(&i)).collect();
        let mut lmp_index = vec![usize::MAX; geometry.sites.len()];
        for (k, &i) in lmp_sites.iter().enumerate() {
            lmp_index[i] = k;
        }
        let x_ref: Vec<V3> = lmp_sites.iter().map(|&i| geometry.sites[i].x).collect();
        let t_cells: Vec<usize> = (0..geometry.cell_centres.len()).filter(|&c| geometry.cell_regions[c] == Region::Transition).collect();
        // T's atoms by cell (cells in order, atoms in site order).
        let mut zone_sites: Vec<Vec<usize>> = vec![Vec::new(); t_cells.len()];
        let mut cell_atom: Vec<Option<(usize, usize)>> = vec![None; lmp_sites.len()];
        {
            let mut t_index = vec![usize::MAX; geometry.cell_centres.len()];
            for (k, &c) in t_cells.iter().enumerate() {
                t_index[c] = k;
            }
            for &i in &lmp_sites {
                let c = t_index[geometry.sites[i].cell];
                if geometry.sites[i].region == Region::Transition && c != usize::MAX {
                    zone_sites[c].push(i);
                }
            }
            if dim == 2 {
                merge_jag(&geometry, &mut zone_sites);
            }
            for (c, sites) in zone_sites.iter().enumerate() {
                for (a, &i) in sites.iter().enumerate() {
                    cell_atom[lmp_index[i]] = Some((c, a));
                }
            }
        }
        let mut plan = if join == InterfaceKind::Seam { Some(SeamPlan::new(scene, &geometry, &lmp_sites, &cell_atom)?) } else { None };
        let mut atom_mass = plan.as_ref().map_or_else(|| vec![scene.mass(); lmp_sites.len()], |p| p.atom_mass.clone());
        let (types, masses) = mass_types(&mut atom_mass, scene.mass());
        let mut lmp = md::open_checked_typed(scene, &x_ref, dim, &types, &masses)?;
        lmp.command(&format!("thermo {every}"))?;
        lmp.command("thermo_style custom step pe ke etotal")?;
        lmp.command("run 0 post no")?;
        let pe_ref = lmp.gather(&format!("c_{PE_COMPUTE}"), 1)?;
        let ghost_cell = *t_cells.last().expect("T has cells");
        let ghosts = if matches!(join, InterfaceKind::Bond | InterfaceKind::Seam) { vec![] } else { vec![ghost_cell] };
        // M: the PD body (1-D) or the mesh (2-D), with the cell means of the initial state.
        let (mut pd, mut mesh, body_cells) = match plan.as_mut() {
            None => {
                let (b, cells) = macro_body(scene, &geometry, u0, v0, &ghosts).map_err(InputError::from)?;
                (Some(b), None, cells)
            }
            Some(p) => {
                let (uc, vc) = (diagnostics::coarse_grain(&geometry, u0), diagnostics::coarse_grain(&geometry, v0));
                let mut m = std::mem::replace(
                    &mut p.body,
                    MeshBody::new(
                        Vec::new(),
                        Default::default(),
                        CauchyBorn::new(scene.material.analytic.expect("checked").build(), &geometry.lattice),
                        Vec::new(),
                    ),
                );
                for (a, &c) in p.cells.iter().enumerate() {
                    (m.u[a], m.v[a]) = (uc[c], vc[c]);
                }
                m.compute_forces();
                (None, Some(m), p.cells.clone())
            }
        };
        let body: &mut dyn MacroBody = match (pd.as_mut(), mesh.as_mut()) {
            (Some(b), _) => b,
            (None, Some(m)) => m,
            (None, None) => unreachable!("M is the PD body or the mesh"),
        };
        let stable_step = check_stable_step(scene, body, force)?;
        check_reference_forces(scene, &geometry, &lmp_sites, &lmp.gather("f", 3)?, body.material().modulus_xx(), n_pads)?;

        // T: its cells in order, atoms in site order (the chain: both in order of x).
        let mut init: Vec<CellInit> = Vec::new();
        for sites in &zone_sites {
            init.push((
                sites.iter().map(|&i| lmp_index[i] as Tag + 1).collect(),
                sites.iter().map(|&i| geometry.sites[i].x).collect(),
                sites.iter().map(|&i| atom_mass[lmp_index[i]]).collect(),
                sites.iter().map(|&i| [0, 1, 2].map(|k| geometry.sites[i].x[k] + u0[i][k])).collect(),
                sites.iter().map(|&i| v0[i]).collect(),
            ));
        }
        let zone_ref: Vec<Vec<V3>> = init.iter().map(|c| c.1.clone()).collect();
        let mut zone = TransitionZone::builder(dim, init, scene.time.md_step);
        if let Some(t) = &scene.time.transition {
            zone = zone
                .steps([t.r, t.phi, t.s].map(|dt| (dt / scene.time.md_step).round() as i64))
                .gear(t.integrator == TransitionIntegrator::Gear);
        }
        let nt = zone.cells().len();
        let filter_cells = scene.regions.filter_cells;
        match scene.filter.kind {
            FilterKind::None => {}
            FilterKind::Frozen => {
                for c in nt - filter_cells..nt {
                    let s0 = zone.cells()[c].s.clone();
                    zone = zone.freeze(c, s0);
                }
            }
            FilterKind::Absorber if filter_cells > 0 && dim == 1 => {
                let xs: Vec<f64> = zone_ref.iter().flatten().map(|x| x[0]).collect();
                let masses = vec![scene.mass(); xs.len()];
                let start = zone_ref[nt - filter_cells][0][0];
                let end = *xs.last().expect("T has atoms");
                let absorber = Absorber::new(&xs, &masses, start, end, scene.filter.gamma, scene.filter.knot_spacing * spacing(scene));
                zone = zone.absorber(Box::new(absorber), coupling::zone::ABSORB_EVERY, None);
            }
            FilterKind::Absorber => {}
        }

        // The join. The bond: T's last atom to M's first point, that point's energy at half
        // weight. The paper's joins: the ghost (T's last cell centre) at half weight. The seam:
        // T's cells that hold its atoms are read every step.
        let (tc, ta) = (nt - 1, zone_ref[nt - 1].len() - 1);
        let mut bonds: Option<Box<dyn Join>> = None;
        let mut ghost = None;
        let mut joined = vec![tc];
        if let Some(p) = plan {
            joined = p.join.cells();
            bonds = Some(Box::new(p.join));
        } else if join == InterfaceKind::Bond {
            let body = pd.as_mut().expect("1-D: the PD body");
            let p0 = (0..body.len()).min_by(|&a, &b| body.x[a][0].total_cmp(&body.x[b][0])).expect("M has points");
            bonds =
                Some(Box::new(Bonds::new(vec![InterfaceBond { cell: tc, atom: ta, point: p0, d: body.x[p0][0] - zone_ref[tc][ta][0] }])));
            // ½ on a uniform chain (DESIGN.md); on a graded one, its first points' weights.
            let weights = if scene.peridynamics.grading.is_empty() {
                vec![(p0, 0.5)]
            } else {
                body.chain_end_weights().map_err(|e| input("peridynamics.grading", e))?
            };
            for (a, w) in weights {
                body.set_energy_weight(a, w);
            }
        } else {
            let body = pd.as_mut().expect("1-D: the PD body");
            let point = body_cells.iter().position(|&c| c == ghost_cell).expect("the ghost is a body point");
            body.set_energy_weight(point, 0.5);
            let cell = &zone.cells()[tc];
            let weights = cell.mass.iter().map(|m| m / cell.total_mass).collect();
            let pads = pad_sites.iter().map(|&i| pad_between(body, geometry.sites[i].x)).collect::<Result<_>>()?;
            ghost = Some(Ghost { point, cell: tc, weights, traction: join == InterfaceKind::Traction, pads });
        }
        let body: Box<dyn MacroBody> = match (pd, mesh) {
            (Some(mut b), _) => {
                b.compute_forces();
                Box::new(b)
            }
            (None, Some(m)) => Box::new(m),
            (None, None) => unreachable!("M is the PD body or the mesh"),
        };
        let mut side = MacroSide::new(body, bonds, ghost, scene.lattice.a0, scene.time.md_step, per_macro);
        side.energy_every = every;
        let side = Rc::new(RefCell::new(side));
        let hook = Rc::clone(&side);
        let refs = zone_ref.clone();
        zone = zone.join(ZoneJoin { force: Box::new(move |step, x, f| hook.borrow_mut().step(step, x, f, &refs)), cells: joined });
        if dim == 2 && scene.filter.kind == FilterKind::Absorber && filter_cells > 0 {
            let h = spacing(scene);
            let x: Vec<V3> = zone_ref.iter().flatten().copied().collect();
            let mass: Vec<f64> = zone.cells().iter().flat_map(|c| c.mass.iter().copied()).collect();
            // At macro steps only, where M's velocities v^n are known (the body's own are then
            // half a macro step ahead, r-RESPA's slow kick): the fit takes M's points and T's
            // atoms at one time.
            let per_macro = scene.md_steps_per_macro() as i64;
            let every = per_macro * (coupling::zone::ABSORB_EVERY_2D + per_macro - 1).div_euclid(per_macro);
            let (absorber, read) = {
                let s = side.borrow();
                let band = filter_cells as f64 * h;
                coupling::stadium::plane_absorber(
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
            zone = zone.absorber(Box::new(absorber), every, Some(Box::new(MeshPoints { side: Rc::clone(&side), read })));
        }
        if n_pads > 0 {
            let (hook, refs) = (Rc::clone(&side), zone_ref.clone());
            zone = zone.pads(Pads {
                tags: pad_sites.iter().map(|&i| lmp_index[i] as Tag + 1).collect(),
                x: pad_sites.iter().map(|&i| std::array::from_fn(|k| geometry.sites[i].x[k] + u0[i][k])).collect(),
                place: Box::new(move |x, out| hook.borrow().pad_positions(x, &refs, out)),
            });
        }

        // Initial state of LAMMPS's atoms, then T behind the callback and A under fix nve.
        let ids: Vec<Tag> = (1..=lmp_sites.len() as Tag).collect();
        let x0: Vec<f64> = lmp_sites.iter().flat_map(|&i| [0, 1, 2].map(|k| geometry.sites[i].x[k] + u0[i][k])).collect();
        let vv0: Vec<f64> = lmp_sites.iter().flat_map(|&i| if pad_sites.contains(&i) { [0.0; 3] } else { v0[i] }).collect();
        lmp.scatter_subset("x", 3, &ids, &x0)?;
        lmp.scatter_subset("v", 3, &ids, &vv0)?;
        let a_ids: Vec<Tag> =
            lmp_sites.iter().filter(|&&i| geometry.sites[i].region == Region::Atomistic).map(|&i| lmp_index[i] as Tag + 1).collect();
        let zone = coupling::attach(&mut lmp, zone.build()?, &a_ids)?;
        Ok(Coupled { lmp, zone, side, geometry, lmp_sites, pe_ref, zone_ref, stable_step, atom_mass, body_cells, zone_sites })
    }

    /// Region energies (A, T, M; eV above the perfect lattice) at the current step, which must
    /// be a multiple of `output.energy_interval`.
    pub fn energies(&mut self) -> Result<[f64; 3]> {
        let ke = self.lmp.gather(&format!("c_{KE_COMPUTE}"), 1)?;
        let pe = self.lmp.gather(&format!("c_{PE_COMPUTE}"), 1)?;
        let mut e = [0.0; 3];
        for (k, &i) in self.lmp_sites.iter().enumerate() {
            match self.geometry.sites[i].region {
                Region::Macro => {} // a virtual atom of the displacement join
                r => e[r as usize] += ke[k] + pe[k] - self.pe_ref[k],
            }
        }
        let s = self.side.borrow();
        e[Region::Transition as usize] += 0.5 * s.interface_energy;
        e[Region::Macro as usize] = s.energy() + 0.5 * s.interface_energy;
        Ok(e)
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
        let s = self.side.borrow();
        for (m, v) in s.body.mass().iter().zip(&s.v_now) {
            add(*m, v);
        }
        Ok((p, scale))
    }

    /// The 2-D field at macro step `step` (`field_<step>.csv`, every cell centre in the
    /// baseline's order: A's and T's cells the mean displacement of their atoms, M's its
    /// point's; and `field_<step>_macro.csv`, M's points alone), from LAMMPS's positions `x`.
    /// The frame of MD step `step` as LAMMPS dumps (`output::dump`): A ∪ T's atoms at x^n with
    /// LAMMPS's id and type (a seam atom's type is that of its lumped mass), region 1 (A) or 2
    /// (T), positions and velocities `v`; and M's points with their positions X + u,
    /// displacements and masses at the last macro step (`step` is one).
    fn write_dump(&self, scene: &Scene, dir: &RunDir, step: u64, x: &[f64], v: &[f64]) -> Result<()> {
        use crate::output::dump::{bounds, Frame};
        let g = &self.geometry;
        let dim = g.lattice.dim();
        let mut pos: Vec<V3> = (0..self.lmp_sites.len()).map(|k| [x[3 * k], x[3 * k + 1], x[3 * k + 2]]).collect();
        let z = self.zone.borrow();
        for (cell, idx) in z.tags.iter().enumerate() {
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
        let s = self.side.borrow();
        let body = &s.body;
        let moved: Vec<V3> = (0..body.len()).map(|a| std::array::from_fn(|d| body.x()[a][d] + s.u_now[a][d])).collect();
        let points: Vec<Vec<f64>> = (0..body.len())
            .filter(|&a| s.free(a))
            .map(|a| [(a + 1) as f64, 1.0].into_iter().chain(moved[a]).chain(s.u_now[a]).chain([body.mass()[a]]).collect())
            .collect();
        write("dump_macro", &moved, vec!["id", "type", "x", "y", "z", "ux", "uy", "uz", "mass"], 2, points, None)
    }

    fn write_fields(&self, dir: &RunDir, step: u64, x: &[f64]) -> Result<()> {
        let g = &self.geometry;
        let mut u = vec![[0.0; 3]; g.sites.len()];
        for (k, &i) in self.lmp_sites.iter().enumerate() {
            if g.sites[i].region == Region::Atomistic {
                u[i] = std::array::from_fn(|d| x[3 * k + d] - g.sites[i].x[d]);
            }
        }
        let z = self.zone.borrow();
        for (cell, sites) in self.zone_sites.iter().enumerate() {
            for ((xa, r), &i) in z.positions(cell, x).iter().zip(&self.zone_ref[cell]).zip(sites) {
                u[i] = std::array::from_fn(|d| xa[d] - r[d]);
            }
        }
        let mut cells = diagnostics::coarse_grain(g, &u);
        let s = self.side.borrow();
        for (a, &c) in self.body_cells.iter().enumerate() {
            cells[c] = s.u_now[a];
        }
        let dim = g.lattice.dim();
        dir.write_field(&format!("field_{step}.csv"), dim, g.cell_centres.iter().zip(&cells))?;
        dir.write_field(&format!("field_{step}_macro.csv"), dim, self.body_cells.iter().map(|&c| (&g.cell_centres[c], &cells[c])))
    }
}

/// The virtual atom at reference `x` of the displacement join: between the two body points
/// (the ghost or M's) that enclose it along the chain.
fn pad_between(body: &PdBody, x: V3) -> Result<Pad> {
    let mut order: Vec<usize> = (0..body.len()).collect();
    order.sort_by(|&a, &b| body.x[a][0].total_cmp(&body.x[b][0]));
    let seg = order.windows(2).find(|w| body.x[w[0]][0] <= x[0] && x[0] <= body.x[w[1]][0]);
    let Some(&[a, b]) = seg else {
        return Err(input("coupling.pad_atoms", format!("the virtual atom at x = {:.3} Å lies beyond M's points", x[0])));
    };
    Ok(Pad { x_ref: x, a, b, w: (x[0] - body.x[a][0]) / (body.x[b][0] - body.x[a][0]) })
}

/// The transition atoms' forces in the reference state, before anything is written: each join
/// stands for what T's atoms lack in LAMMPS, which is exact only if the reference puts no force
/// on them. The bond and the traction stand for the missing bonds of a nearest-neighbour pair
/// potential; a many-body potential (EAM) or a longer cutoff loads T's end atoms with a surface
/// force (a ghost force). The displacement join's virtual atoms give every T atom a bulk
/// environment if there are enough of them. Tolerance: the tension of a 1e-9 strain, far above
/// round-off (1e-16 eV/Å for Morse), or a relaxed reference's residual.
fn check_reference_forces(scene: &Scene, geometry: &Geometry, lmp_sites: &[usize], f: &[f64], modulus: f64, pads: usize) -> Result<()> {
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
                "{file:?}: {what}: T's atoms are what the continuum is joined to, and must sit where the forces on them balance; keep the structure's changes within A (relaxed with T held on its sites)"
            ),
        ));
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

/// Runs the coupled scene and writes its run directory (default `runs/<scene>-coupled`);
/// `source` is the scene file it came from, recorded in its checkpoints.
pub fn run(scene: &Scene, opts: &RunOptions, source: Option<SceneSource>) -> Result<Outcome> {
    let target = opts.out.clone().unwrap_or_else(|| format!("runs/{}-coupled", scene.name).into());
    // Claimed first: a second run of the target is refused before this one's set-up.
    let claim = Claim::new(&target, opts.force).map_err(InputError::from)?;
    let geometry = md::reference_geometry(scene)?;
    let (u0, v0) = crate::initial::checked_initial_state(scene, &geometry)?;
    let c = Coupled::new(scene, geometry, &u0, &v0, opts.force)?;
    let dir = RunDir::create_resumable(claim, source.as_ref().map(|s| s.path.as_path())).map_err(InputError::from)?;
    let opts = RunOptions { out: Some(target), ..opts.clone() };
    drive(scene, &opts, c, dir, None, source)
}

/// Continues the interrupted coupled run of `target` from its last checkpoint (or puts a run
/// killed after it had finished in place).
pub fn resume(target: &std::path::Path, opts: &RunOptions) -> Result<Outcome> {
    let dir = match RunDir::reopen(target).map_err(InputError::from)? {
        Reopened::Resume(dir) => dir,
        Reopened::Finished(dir) => {
            let path = dir.join("summary.json");
            let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
            let summary = serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
            return Ok(Outcome { dir, summary });
        }
    };
    let path = dir.path(super::checkpoint::FILE);
    let ck = Checkpoint::read(&dir.path(""), target)?;
    // A run started without --force replaces nothing: whatever is at the target now was put
    // there after the interruption.
    if std::fs::symlink_metadata(target).is_ok() && !ck.force {
        return Err(InputError(format!(
            "{} exists, and this run was started without --force, so it is not replaced: move it away, then `peribridge run --resume {}` again",
            target.display(),
            target.display()
        ))
        .into());
    }
    match ck.source.as_ref().map(|s| (s, s.changed())) {
        Some((s, Some(true))) => eprintln!(
            "warning: {} has changed since this run started; the run continues with the scene stored in {} (the edit does not apply): to run the edited scene, start over with `peribridge run {} --out {} --force`",
            s.path.display(),
            path.display(),
            s.path.display(),
            target.display()
        ),
        Some((s, None)) => {
            eprintln!("note: {} is gone or unreadable; the run continues with the scene stored in {}", s.path.display(), path.display())
        }
        _ => {}
    }
    let scene = ck.scene.clone();
    let stored = |e: anyhow::Error| match e.downcast_ref::<InputError>() {
        Some(_) => InputError(format!("{}: the scene it holds: {e:#}", path.display())).into(),
        None => e,
    };
    let geometry = md::reference_geometry(&scene).map_err(stored)?;
    let (u0, v0) = initial_state(&scene, &geometry);
    let mut c = Coupled::new(&scene, geometry, &u0, &v0, ck.force).map_err(stored)?;
    {
        let (zone, side) = (c.zone.borrow().state(), c.side.borrow().state());
        let sites = &c.geometry.sites;
        let a_atoms = c.lmp_sites.iter().filter(|&&i| sites[i].region == Region::Atomistic).count();
        let points = (0..side.u.len()).filter(|&a| c.side.borrow().free(a)).count();
        let profile_atoms = a_atoms + c.zone.borrow().atoms();
        let expected = Expected { zone: &zone, side: &side, atoms: c.lmp_sites.len(), profile_atoms, profile_points: points };
        ck.check(&path, target, &expected)?;
    }
    // LAMMPS's atoms as they were at step n: those LAMMPS integrates from LAMMPS, the zone's
    // own cells and the pads at the zone's x^n (LAMMPS had x^{n+1}; the first call of the
    // callback writes that again), so that the forces LAMMPS recomputes at the set-up are the
    // step's own (a run continued with `pre no` keeps them and does not recompute).
    let (mut x, mut v) = (ck.atom_x.clone(), ck.atom_v.clone());
    {
        let z = c.zone.borrow();
        // The pads too: LAMMPS's forces of step n saw them at x^n.
        for (t, xi) in z.pads().iter().zip(&ck.zone.pad_x_now) {
            let k = 3 * (*t as usize - 1);
            x[k..k + 3].copy_from_slice(xi);
        }
        let own = (0..z.cells.len()).filter(|&cell| !z.cartesian(cell));
        for (tags, (xs, vs)) in own.map(|cell| (&z.tags[cell], (&ck.zone.x_now[cell], &ck.zone.v_now[cell]))) {
            for (t, (xi, vi)) in tags.iter().zip(xs.iter().zip(vs)) {
                let k = 3 * (*t as usize - 1);
                x[k..k + 3].copy_from_slice(xi);
                v[k..k + 3].copy_from_slice(vi);
            }
        }
    }
    let ids: Vec<Tag> = (1..=c.lmp_sites.len() as Tag).collect();
    c.lmp.scatter_subset("x", 3, &ids, &x)?;
    c.lmp.scatter_subset("v", 3, &ids, &v)?;
    c.lmp.command(&format!("reset_timestep {}", ck.step))?;
    c.zone.borrow_mut().restore(ck.zone.clone());
    c.side.borrow_mut().restore(ck.side.clone());
    let opts = RunOptions { out: Some(target.to_path_buf()), force: ck.force, ..opts.clone() };
    let source = ck.source.clone();
    drive(&scene, &opts, c, dir, Some(ck), source)
}

/// The run loop of a fresh or resumed coupled run.
fn drive(
    scene: &Scene,
    opts: &RunOptions,
    mut c: Coupled,
    mut dir: RunDir,
    resumed: Option<Checkpoint>,
    source: Option<SceneSource>,
) -> Result<Outcome> {
    let wall = Instant::now();
    let per_macro = scene.md_steps_per_macro();
    let every = scene.energy_every();
    let checkpoint_every = scene.output.checkpoint_interval.map(|t| ((t / scene.time.md_step).round() as u64).max(1));
    crate::interrupt::install();
    // LAMMPS's own log (A ∪ T's thermo output) in the run directory; a resumed run appends.
    let append = if resumed.is_some() { " append" } else { "" };
    c.lmp.command(&format!("log {}{append}", crate::output::lammps_file_arg(&dir.path("log.lammps"))?))?;
    md::user::issue(&mut c.lmp, scene, &dir, resumed.is_some())?;
    c.lmp.command("run 0 post no")?;

    let total = scene.md_steps();
    let stops = scene.stops();
    let mut bar = report::progress_bar(total, opts.progress, format!("{} coupled", scene.name), "MD steps");
    let (mut samples, mut removed, mut profiles, mut loop_seconds, mut step) = (Vec::new(), Vec::new(), Vec::new(), 0.0, 0u64);
    let mut sample_now = true;
    if let Some(ck) = resumed {
        (samples, removed, profiles, loop_seconds, step) = (ck.samples, ck.removed, ck.profiles, ck.loop_seconds, ck.step);
        // The checkpoint was taken after this stop's samples.
        sample_now = false;
        bar.set_position(step);
    }
    let mut last_checkpoint = step;
    loop {
        let x = c.lmp.gather("x", 3)?;
        let v = c.lmp.gather("v", 3)?;
        // LAMMPS holds x^{n+1} for T's atoms; A's are at x^n. Both are guarded.
        diagnostics::guard_atoms(step, &c.geometry, &c.lmp_sites, &x, &v)?;
        if sample_now && (step % every == 0 || step == total) {
            samples.push(EnergySample { t: step as f64 * scene.time.md_step, regions: c.energies()? });
            removed.push(c.zone.borrow().absorbed().unwrap_or(0.0));
        }
        if sample_now && scene.output.dump_every.is_some_and(|k| step % k == 0) {
            c.write_dump(scene, &dir, step, &x, &v)?;
        }
        let dim = c.geometry.lattice.dim();
        if sample_now && step % per_macro == 0 && scene.output.profiles.contains(&(step / per_macro)) && dim != 1 {
            c.write_fields(&dir, step / per_macro, &x)?;
        } else if sample_now && step % per_macro == 0 && scene.output.profiles.contains(&(step / per_macro)) {
            let z = c.zone.borrow();
            let sites = &c.geometry.sites;
            let mut atoms: Vec<(f64, f64)> = c
                .lmp_sites
                .iter()
                .enumerate()
                .filter(|(_, &i)| sites[i].region == Region::Atomistic)
                .map(|(k, &i)| (sites[i].x[0], x[3 * k] - sites[i].x[0]))
                .collect();
            for cell in 0..z.cells.len() {
                atoms.extend(z.positions(cell, &x).iter().zip(&c.zone_ref[cell]).map(|(x, r)| (r[0], x[0] - r[0])));
            }
            let s = c.side.borrow();
            let points: Vec<(f64, f64)> = (0..s.body.len()).filter(|&a| s.free(a)).map(|a| (s.body.x()[a][0], s.u_now[a][0])).collect();
            profiles.push((step / per_macro, atoms, points));
        }
        sample_now = true;
        let stop_now = crate::interrupt::requested();
        let due = checkpoint_every.is_some_and(|k| step >= last_checkpoint + k);
        if (stop_now || due) && step < total && step % per_macro == 0 {
            let ck = Checkpoint {
                version: CHECKPOINT_VERSION,
                scene: scene.clone(),
                source: source.clone(),
                force: opts.force,
                step,
                atom_x: x,
                atom_v: v,
                zone: c.zone.borrow().state(),
                side: c.side.borrow().state(),
                samples: samples.clone(),
                removed: removed.clone(),
                profiles: profiles.clone(),
                loop_seconds,
                digest: String::new(),
            };
            let checkpointed = dir.path(super::checkpoint::FILE).is_file();
            ck.write(&dir.path("")).with_context(|| {
                if checkpointed {
                    format!(
                        "checkpoint at MD step {step} not written; the last good one (MD step {last_checkpoint}) is kept in {}",
                        dir.path("").display()
                    )
                } else {
                    format!("checkpoint at MD step {step} not written; the run has no other")
                }
            })?;
            dir.keep_on_failure();
            last_checkpoint = step;
            if stop_now {
                bar.finish_and_clear();
                let target = opts.out.clone().unwrap_or_default();
                return Err(Interrupted(format!(
                    "interrupted at MD step {step}; the run is checkpointed in {}: continue it with `peribridge run --resume {}`",
                    dir.path("").display(),
                    target.display()
                ))
                .into());
            }
        }
        let Some(&next) = stops.iter().find(|&&s| s > step) else { break };
        let t0 = Instant::now();
        let partial = dir.path("");
        let checkpointed = partial.join(super::checkpoint::FILE).is_file();
        md::run_guarded(&mut c.lmp, step, next - step, &c.geometry, &c.lmp_sites).with_context(|| {
            let kept = if checkpointed {
                format!("; the last good checkpoint (MD step {last_checkpoint}) is kept in {}", partial.display())
            } else {
                String::new()
            };
            format!("coupled run stopped between MD steps {step} and {next}{kept}")
        })?;
        loop_seconds += t0.elapsed().as_secs_f64();
        step = next;
        bar.set_position(step);
    }
    bar.finish_and_clear();
    let coupler_seconds = c.zone.borrow().seconds;
    let (p, p_scale) = c.momentum()?;

    for (step, atoms, points) in &profiles {
        dir.write_csv(&format!("profile_{step}.csv"), &crate::output::PROFILE_HEADER, atoms.iter().chain(points).map(|p| vec![p.0, p.1]))?;
        // M's points on its grid of cells (a graded junction's points are not), for `compare`.
        let centred = |x: f64| c.body_cells.iter().any(|&k| (c.geometry.cell_centres[k][0] - x).abs() < 1e-9);
        let on_grid = points.iter().filter(|p| centred(p.0));
        dir.write_csv(&format!("profile_{step}_macro.csv"), &crate::output::PROFILE_HEADER, on_grid.map(|p| vec![p.0, p.1]))?;
    }
    let filter = scene.filter.kind;
    let absorbed = c.zone.borrow().absorbed().is_some().then_some(removed.as_slice());
    report::write_energy(&dir, &format!("{}: region energies (coupled, filter {filter})", scene.name), &samples, absorbed)?;
    let curves: Vec<(u64, Vec<(f64, f64)>)> = profiles.iter().map(|(s, a, p)| (*s, a.iter().chain(p).copied().collect())).collect();
    if c.geometry.lattice.dim() == 1 {
        report::plot_profiles(
            &dir,
            &format!("{}: displacement (coupled, filter {filter})", scene.name),
            &c.geometry,
            scene.time.macro_step,
            &curves,
        )?;
    }

    let e0 = samples.first().map_or(1.0, EnergySample::total);
    let balance = samples.iter().zip(&removed).map(|(s, r)| ((s.total() + r - e0) / e0).abs()).fold(0.0, f64::max);
    let md_steps = total;
    let mut metrics = json!({
        "residual_energy": diagnostics::residual_at(&samples, scene.time.duration),
        "energy_drift": diagnostics::energy_drift(&samples),
        "energy_balance": balance,
        "absorbed_energy": removed.last().copied().unwrap_or(0.0) / e0,
        // LAMMPS's atom types 1, 2, … (the dumps' `type`): the 2-D seam's atoms carry their lumped masses.
        "type_masses_g_per_mol": mass_types(&mut c.atom_mass.clone(), scene.mass()).1,
        "final_energy_fractions": samples.last().map(|s| s.regions.map(|e| e / e0)),
        "initial_energy_ev": e0,
        "stable_macro_step": c.stable_step,
        "momentum_relative": if p_scale > 0.0 { p.iter().map(|c| c * c).sum::<f64>().sqrt() / p_scale } else { 0.0 },
        "wall_seconds": wall.elapsed().as_secs_f64(),
        "md_steps": md_steps,
        "seconds_per_md_step": loop_seconds / md_steps.max(1) as f64,
        "lammps_seconds": loop_seconds - coupler_seconds,
        "coupler_seconds": coupler_seconds,
    });
    let residuals: serde_json::Map<String, serde_json::Value> =
        scene.output.residual_times.iter().map(|&t| (format!("{t}"), json!(diagnostics::residual_at(&samples, t)))).collect();
    metrics["residual_energy_at"] = residuals.into();
    if c.geometry.lattice.dim() == 2 {
        // The model M ran with, default or not (the default changed in session 9).
        metrics["dispersion"] = json!(scene.dispersion());
    }
    let summary = report::summary("coupled", scene, &c.geometry, json!(c.lmp.build_info()), metrics);
    dir.write_json("summary.json", &summary)?;
    // Complete from here: a kill leaves a finished run that `run --resume` puts in place. The
    // checkpoint goes only then.
    dir.mark_complete()?;
    crate::output::remove_if_present(&dir.path(super::checkpoint::FILE))?;
    let dir = dir.finish()?;
    Ok(Outcome { dir, summary })
}
