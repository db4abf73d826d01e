//! The coupled run's pieces against pure LAMMPS MD of the same chain.

use std::path::Path;

use peribridge::coupling::{self, TransitionZone};
use peribridge::initial::initial_state;
use peribridge::lammps::Tag;
use peribridge::scene::Scene;

fn wave1d() -> Scene {
    Scene::load(Path::new("configs/wave1d.toml")).unwrap()
}

/// Displacements of the whole wave1d chain at each of `stops` (MD steps), with the sites in
/// `block` (5-atom cells) moved by peribridge as MMMD supercells, or none.
fn chain_run(block: Option<std::ops::Range<usize>>, stops: &[u64]) -> Vec<Vec<f64>> {
    let s = wave1d();
    let g = s.geometry();
    let sites: Vec<[f64; 3]> = g.sites.iter().map(|s| s.x).collect();
    let mut lmp = peribridge::md::open_scene(&s, &sites, 1).unwrap();
    let (u0, v0) = initial_state(&s, &g);
    let n = sites.len();
    let ids: Vec<Tag> = (1..=n as Tag).collect();
    let x0: Vec<[f64; 3]> = sites.iter().zip(&u0).map(|(x, u)| [x[0] + u[0], 0.0, 0.0]).collect();
    lmp.scatter_subset("x", 3, &ids, &x0.concat()).unwrap();
    lmp.scatter_subset("v", 3, &ids, &v0.concat()).unwrap();
    let zone = match &block {
        None => {
            lmp.command("fix integrate all nve").unwrap();
            None
        }
        Some(r) => {
            let cells = r
                .clone()
                .step_by(5)
                .map(|c| {
                    let idx: Vec<usize> = (c..c + 5).collect();
                    (
                        idx.iter().map(|&i| i as Tag + 1).collect(),
                        idx.iter().map(|&i| sites[i]).collect(),
                        vec![s.material.mass; 5],
                        idx.iter().map(|&i| x0[i]).collect(),
                        idx.iter().map(|&i| v0[i]).collect(),
                    )
                })
                .collect();
            let zone = TransitionZone::new(1, cells, s.time.md_step);
            let a: Vec<Tag> = (0..n).filter(|i| !r.contains(i)).map(|i| i as Tag + 1).collect();
            Some(coupling::attach(&mut lmp, zone, &a).unwrap())
        }
    };
    lmp.command("run 0 post no").unwrap();
    let mut out = Vec::new();
    let mut step = 0;
    for &stop in stops {
        lmp.command(&format!("run {} pre no post no", stop - step)).unwrap();
        step = stop;
        let x = lmp.gather("x", 3).unwrap();
        let mut u: Vec<f64> = (0..n).map(|i| x[3 * i] - sites[i][0]).collect();
        if let (Some(z), Some(r)) = (&zone, &block) {
            let z = z.borrow();
            for (c, xs) in z.x_now.iter().enumerate() {
                for (k, x) in xs.iter().enumerate() {
                    let i = r.start + 5 * c + k;
                    u[i] = x[0] - sites[i][0];
                }
            }
        }
        out.push(u);
    }
    out
}

#[test]
fn a_free_mmmd_block_moves_as_the_atoms_would() {
    // Ten cells (atoms 600–649, x ≈ 1727–1868 Å) inside the wave1d chain; the pulse (x ≤ 800 Å
    // at t = 0, 65 Å/ps) runs through them between ~14 and ~30 ps. One time step for all.
    let stops = [10_000, 20_000, 30_000];
    let md = chain_run(None, &stops);
    let mmmd = chain_run(Some(600..650), &stops);
    for (k, (a, b)) in md.iter().zip(&mmmd).enumerate() {
        let umax = a.iter().fold(0.0f64, |m, u| m.max(u.abs()));
        let err = a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        eprintln!("t = {} ps: max |u − u_MD| / max |u| = {:.3e}", stops[k] / 1000, err / umax);
        // The cell variables are integrated by velocity Verlet like the atoms; they differ from
        // Cartesian Verlet by O(Δt³ φ̇ S̈) per step, and round-off of the decomposition.
        assert!(err <= 1e-6 * umax, "t = {} ps: {err:e} vs max |u| {umax:e}", stops[k] / 1000);
    }
}
