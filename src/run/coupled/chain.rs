//! The chain's set-up: M the PD body, joined to T by the interface bond or by the paper's
//! ghost point (traction or displacement, with the displacement join's virtual atoms), T's
//! filter frozen (Eq. 26) or the 1-D absorber; and the chain's displacement profiles. All of it
//! reads positions by their one component along the chain, and takes the [`Chain`] witness.

use anyhow::Result;

use super::checks::input;
use super::setup::{check_macro, macro_side, open_lammps, zone_builder, Atoms, Coupled, Parts};
use crate::coupling::ghost::{Displacement, Ghost, Pad, Traction};
use crate::coupling::interface::{Bonds, InterfaceBond, Join};
use crate::coupling::zone::{Pads, ABSORB_EVERY};
use crate::error::InputError;
use crate::lattice::Chain;
use crate::mmmd::Absorber;
use crate::output::{report, RunDir};
use crate::peridynamics::PdBody;
use crate::run::checkpoint::Profile;
use crate::run::macro_body::macro_body;
use crate::scene::{FilterKind, Geometry, InterfaceKind, Region, Scene};
use crate::tensor::V3;

/// The chain's parts of a coupled run of `scene` (see [`Coupled::new`]).
pub(super) fn parts(chain: Chain, scene: &Scene, geometry: &Geometry, u0: &[V3], v0: &[V3], force: bool) -> Result<Parts> {
    // The displacement join's virtual atoms are M's first sites, held by LAMMPS.
    let join = scene.interface();
    let n_pads = match join {
        InterfaceKind::Displacement => scene.coupling.pad_atoms.unwrap_or(geometry.cell_size[0]),
        _ => 0,
    };
    let pad_sites: Vec<usize> = (0..geometry.sites.len()).filter(|&i| geometry.sites[i].region == Region::Macro).take(n_pads).collect();
    let atoms = Atoms::new(geometry, pad_sites, |_, _| {});
    let mut atom_mass = vec![scene.mass(); atoms.lmp_sites.len()];
    let (mut lmp, pe_ref) = open_lammps(scene, geometry, &atoms, &mut atom_mass)?;
    // M: the PD body with the cell means of the initial state; the paper's joins make T's last
    // cell centre a point of it (the ghost).
    let ghost_cell = *atoms.t_cells.last().expect("T has cells");
    let ghosts = if join == InterfaceKind::Bond { vec![] } else { vec![ghost_cell] };
    let (mut body, body_cells) = macro_body(scene, geometry, u0, v0, &ghosts).map_err(InputError::from)?;
    let stable_step = check_macro(scene, geometry, &atoms, &mut lmp, &mut body, force)?;
    let mut zone = zone_builder(scene, geometry, &atoms, &atom_mass, u0, v0);
    let zone_ref = zone.x_ref().to_vec();

    let nt = zone_ref.len();
    let filter_cells = scene.regions.filter_cells;
    match scene.filter.kind {
        FilterKind::None => {}
        FilterKind::Frozen => {
            for c in nt - filter_cells..nt {
                let s0 = zone.cells()[c].s.clone();
                zone = zone.freeze(c, s0);
            }
        }
        FilterKind::Absorber if filter_cells > 0 => {
            let xs: Vec<f64> = zone_ref.iter().flatten().map(|&x| chain.along(x)).collect();
            let masses = vec![scene.mass(); xs.len()];
            let start = chain.along(zone_ref[nt - filter_cells][0]);
            let end = *xs.last().expect("T has atoms");
            let absorber =
                Absorber::new(chain, &xs, &masses, start, end, scene.filter.gamma, scene.filter.knot_spacing * scene.pd_spacing());
            zone = zone.absorber(Box::new(absorber), ABSORB_EVERY, Vec::new());
        }
        FilterKind::Absorber => {}
    }

    // The join, on T's last cell. The bond: T's last atom to M's first point, that point's
    // energy at half weight. The paper's joins: the ghost (T's last cell centre) at half weight.
    let (tc, ta) = (nt - 1, zone_ref[nt - 1].len() - 1);
    let x = |a: usize| chain.along(body.x[a]);
    let link: Box<dyn Join> = if join == InterfaceKind::Bond {
        let p0 = (0..body.len()).min_by(|&a, &b| x(a).total_cmp(&x(b))).expect("M has points");
        let bond = InterfaceBond { cell: tc, atom: ta, point: p0, d: x(p0) - chain.along(zone_ref[tc][ta]) };
        // ½ on a uniform chain (docs/design.md section 2); on a graded one, its first points' weights.
        let weights = if scene.peridynamics.grading.is_empty() {
            vec![(p0, 0.5)]
        } else {
            body.chain_end_weights().map_err(|e| input("peridynamics.grading", e))?
        };
        for (a, w) in weights {
            body.set_energy_weight(a, w);
        }
        Box::new(Bonds::new(chain, vec![bond]))
    } else {
        let point = body_cells.iter().position(|&c| c == ghost_cell).expect("the ghost is a body point");
        body.set_energy_weight(point, 0.5);
        let cell = &zone.cells()[tc];
        let weights = cell.mass.iter().map(|m| m / cell.total_mass).collect();
        let ghost = Ghost { point, cell: tc, weights };
        if join == InterfaceKind::Traction {
            Box::new(Traction(ghost))
        } else {
            let pads = atoms.pad_sites.iter().map(|&i| pad_between(chain, &body, geometry.sites[i].x)).collect::<Result<_>>()?;
            Box::new(Displacement { ghost, pads })
        }
    };
    body.compute_forces();
    let side = macro_side(scene, geometry, Box::new(body), link);
    if n_pads > 0 {
        zone = zone.pads(Pads {
            tags: atoms.pad_sites.iter().map(|&i| atoms.tag(i)).collect(),
            x: atoms.pad_sites.iter().map(|&i| std::array::from_fn(|k| geometry.sites[i].x[k] + u0[i][k])).collect(),
        });
    }
    // A chain gathers at its stops on any number of ranks (its 1,250 atoms are no cost).
    Ok(Parts { lmp, pe_ref, reduced: None, atoms, atom_mass, zone, joined: vec![tc], side, stable_step, body_cells })
}

/// The virtual atom at reference `x` of the displacement join: between the two body points
/// (the ghost or M's) that enclose it along the chain.
fn pad_between(chain: Chain, body: &PdBody, x: V3) -> Result<Pad> {
    let along = |a: usize| chain.along(body.x[a]);
    let at = chain.along(x);
    let mut order: Vec<usize> = (0..body.len()).collect();
    order.sort_by(|&a, &b| along(a).total_cmp(&along(b)));
    let seg = order.windows(2).find(|w| along(w[0]) <= at && at <= along(w[1]));
    let Some(&[a, b]) = seg else {
        return Err(input("coupling.pad_atoms", format!("the virtual atom at x = {at:.3} Å lies beyond M's points")));
    };
    Ok(Pad { x_ref: x, a, b, w: (at - along(a)) / (along(b) - along(a)) })
}

impl Coupled {
    /// The displacement profile at macro step `step` (x, u of A's atoms, T's and M's free
    /// points), from LAMMPS's positions `x`.
    pub(super) fn profile(&self, chain: Chain, step: u64, x: &[f64]) -> Profile {
        let z = &self.zone;
        let sites = &self.geometry.sites;
        let mut atoms: Vec<(f64, f64)> = self
            .lmp_sites
            .iter()
            .enumerate()
            .filter(|(_, &i)| sites[i].region == Region::Atomistic)
            .map(|(k, &i)| (chain.along(sites[i].x), chain.along(std::array::from_fn(|d| x[3 * k + d])) - chain.along(sites[i].x)))
            .collect();
        for cell in 0..z.cells().len() {
            let along = |x: &V3| chain.along(*x);
            atoms.extend(z.positions(cell, x).iter().zip(&z.x_ref()[cell]).map(|(x, r)| (along(r), along(x) - along(r))));
        }
        let s = &self.side;
        let points = (0..s.body.len()).filter(|&a| s.own(a)).map(|a| (chain.along(s.body.x()[a]), chain.along(s.u_now[a]))).collect();
        (step, atoms, points)
    }

    /// `profile_<step>.csv` of each profile, `profile_<step>_macro.csv` of M's points on its
    /// grid of cells (a graded junction's points are not, for `compare`), and their plot.
    pub(super) fn write_profiles(&self, chain: Chain, scene: &Scene, dir: &RunDir, profiles: &[Profile]) -> Result<()> {
        let header = &crate::output::PROFILE_HEADER;
        for (step, atoms, points) in profiles {
            dir.write_csv(&format!("profile_{step}.csv"), header, atoms.iter().chain(points).map(|p| vec![p.0, p.1]))?;
            let centred = |x: f64| self.body_cells.iter().any(|&k| (chain.along(self.geometry.cell_centres[k]) - x).abs() < 1e-9);
            let on_grid = points.iter().filter(|p| centred(p.0));
            dir.write_csv(&format!("profile_{step}_macro.csv"), header, on_grid.map(|p| vec![p.0, p.1]))?;
        }
        let curves: Vec<(u64, Vec<(f64, f64)>)> = profiles.iter().map(|(s, a, p)| (*s, a.iter().chain(p).copied().collect())).collect();
        let title = format!("{}: displacement (coupled, filter {})", scene.name, scene.filter.kind);
        report::plot_profiles(dir, &title, &self.geometry, scene.time.macro_step, &curves)
    }
}
