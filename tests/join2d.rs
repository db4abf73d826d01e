//! The 2-D join (src/coupling/seam.rs, docs/join2d.md) on the macro side alone: no LAMMPS.
//! The atoms' full-weight forces, which LAMMPS computes in a coupled run, are computed here
//! from the analytic Morse potential of configs/wave2d.toml (D = 0.0965 eV, a = 2.71 /Å,
//! r0 = a0 = 2.878 Å, cutoff 1.5 a0: nearest neighbours), over every pair within the cutoff
//! found by a cell search of their own (as LAMMPS's neighbour list does), not through the
//! module's lattice index. M is the Cauchy–Born triangle mesh of the PD super-lattice.
//!
//! The layouts are the product's: `scene::Geometry` of the rectangle layout, from the text of
//! configs/wave2d-small.toml with its `regions` resized (A ∪ T its atomistic and transition
//! sites, M the centres of its macro cells), as a coupled run builds them.
//!
//! Everything is compared with physics: zero force under uniform strain, finite differences
//! of the total energy, Verlet's energy error bound, the analytic dispersion of the
//! linearised lattice.

use std::collections::HashMap;
use std::f64::consts::PI;

use peribridge::coupling::seam::{macro_mesh, CbTriangles, Node, Seam, SeamSpec};
use peribridge::lattice::{Lattice, LatticeKind};
use peribridge::material::{AnalyticPotential, Morse, PairPotential};
use peribridge::peridynamics::{CauchyBorn, Influence, PdBody, PdOptions};
use peribridge::scene::{Geometry, Region, Scene};
use peribridge::tensor::{M3, V3, ZERO};
use peribridge::units::FTM2V;

const A0: f64 = 2.878;
const MASS: f64 = 26.98;
const CUTOFF: f64 = 1.5 * A0;
const H: f64 = 3.0 * A0;
const SQRT3: f64 = 1.732_050_807_568_877_2;

fn morse() -> Morse {
    Morse { d: 0.0965, a: 2.71, r0: A0, cutoff: CUTOFF }
}

fn analytic() -> AnalyticPotential {
    AnalyticPotential::Morse { d: 0.0965, a: 2.71, r0: A0, cutoff: CUTOFF }
}

/// φ''(a0) = 2 D a² (eV/Å²), the nearest-neighbour bond stiffness.
fn k_bond() -> f64 {
    2.0 * 0.0965 * 2.71 * 2.71
}

fn cb() -> CauchyBorn {
    CauchyBorn::new(Box::new(morse()), &Lattice::new(LatticeKind::Triangular, A0))
}

/// A small deterministic generator (xorshift64*), uniform in [−1, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let v = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (v >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// Every pair of `x` closer than the cutoff (a cell search, optionally periodic along x),
/// with its reference vector: LAMMPS's full pair list of the atoms it holds.
fn pairs_within_cutoff(x: &[V3], periodic_x: f64) -> Vec<(usize, usize, V3)> {
    let key = |p: &V3| ((p[0] / CUTOFF).floor() as i64, (p[1] / CUTOFF).floor() as i64);
    let mut bins: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    for (i, p) in x.iter().enumerate() {
        bins.entry(key(p)).or_default().push(i);
    }
    let nbx = if periodic_x > 0.0 { (periodic_x / CUTOFF).floor() as i64 } else { 0 };
    let mut out = Vec::new();
    for (i, p) in x.iter().enumerate() {
        let (kx, ky) = key(p);
        let mut seen = Vec::new();
        for dx in -1..=1 {
            for dy in -1..=1 {
                let mut bx = kx + dx;
                let cands: Vec<i64> = if nbx > 0 { vec![bx - nbx, bx, bx + nbx] } else { vec![bx] };
                for c in cands {
                    bx = c;
                    if let Some(list) = bins.get(&(bx, ky + dy)) {
                        for &j in list {
                            if j <= i || seen.contains(&j) {
                                continue;
                            }
                            let mut d = [x[j][0] - p[0], x[j][1] - p[1], 0.0];
                            if periodic_x > 0.0 {
                                d[0] -= periodic_x * (d[0] / periodic_x).round();
                            }
                            if (d[0] * d[0] + d[1] * d[1]).sqrt() < CUTOFF {
                                seen.push(j);
                                out.push((i, j, d));
                            }
                        }
                    }
                }
            }
        }
    }
    out
}

/// The whole Rust-assembled system: atoms (A ∪ T, full-weight pairs as LAMMPS has them),
/// the seam, and M as the Cauchy–Born mesh of its points.
struct System {
    xa: Vec<V3>,
    xp: Vec<V3>,
    pairs: Vec<(usize, usize, V3)>,
    seam: Seam,
    mesh: CbTriangles,
    material: CauchyBorn,
    pot: Morse,
    ma: Vec<f64>,
    mp: Vec<f64>,
    /// Points on M's own free outer edge (they carry the traction P n a uniform F needs).
    free: Vec<bool>,
    seam_atom: Vec<bool>,
    seam_point: Vec<bool>,
    /// Apply the seam's subtraction of LAMMPS's outer bonds (false: a negative control).
    subtract: bool,
}

impl System {
    fn new(xa: Vec<V3>, xp: Vec<V3>, periodic: [f64; 2]) -> System {
        let seam =
            Seam::build(&SeamSpec { atoms: &xa, points: &xp, a0: A0, spacing: H, potential: analytic(), mass: MASS, periodic }).unwrap();
        let mesh = macro_mesh(&xp, H, periodic).unwrap();
        let pairs = pairs_within_cutoff(&xa, periodic[0]);
        let rho = MASS / (0.5 * SQRT3 * A0 * A0);
        let own = mesh.lumped_volumes(xp.len());
        let mut ma = vec![MASS; xa.len()];
        let mut mp: Vec<f64> = own.iter().map(|a| rho * a).collect();
        let (mut seam_atom, mut seam_point) = (vec![false; xa.len()], vec![false; xp.len()]);
        for (k, n) in seam.nodes.iter().enumerate() {
            match *n {
                Node::Atom(i) => {
                    ma[i] = seam.lumped_mass(k);
                    seam_atom[i] = true;
                }
                Node::Point(p) => {
                    // The seam's own area of a point is M's lumped area there: the same triangles.
                    assert!((seam.own_area[k] - own[p]).abs() < 1e-9 * own[p], "own area of point {p}");
                    mp[p] = seam.lumped_mass(k);
                    seam_point[p] = true;
                }
            }
        }
        let full = 0.5 * SQRT3 * H * H;
        let free = (0..xp.len()).map(|p| !seam_point[p] && own[p] < full * (1.0 - 1e-9)).collect();
        System { xa, xp, pairs, seam, mesh, material: cb(), pot: morse(), ma, mp, free, seam_atom, seam_point, subtract: true }
    }

    fn from_layout(l: &Layout) -> System {
        System::new(l.atoms.clone(), l.points.clone(), [0.0; 2])
    }

    /// Total energy above the perfect lattice, and the forces (overwritten).
    fn forces(&self, ua: &[V3], up: &[V3], fa: &mut [V3], fp: &mut [V3]) -> f64 {
        fa.iter_mut().for_each(|f| *f = [0.0; 3]);
        fp.iter_mut().for_each(|f| *f = [0.0; 3]);
        let mut e = 0.0;
        // "LAMMPS": every pair at full weight.
        for &(i, j, r0) in &self.pairs {
            let du = [ua[j][0] - ua[i][0], ua[j][1] - ua[i][1]];
            let r = [r0[0] + du[0], r0[1] + du[1]];
            let len = (r[0] * r[0] + r[1] * r[1]).sqrt();
            let len0 = (r0[0] * r0[0] + r0[1] * r0[1]).sqrt();
            let dr = (2.0 * (r0[0] * du[0] + r0[1] * du[1]) + du[0] * du[0] + du[1] * du[1]) / (len + len0);
            e += self.pot.energy_delta(len0, dr);
            let t = self.pot.d1(len) / len;
            for k in 0..2 {
                fa[i][k] += t * r[k];
                fa[j][k] -= t * r[k];
            }
        }
        e += self.seam.element_forces(ua, up, fa, fp);
        if self.subtract {
            e += self.seam.subtract_forces(ua, fa);
        }
        e += self.mesh.energy_forces(&self.material, up, fp);
        e
    }

    fn energy(&self, ua: &[V3], up: &[V3]) -> f64 {
        let (mut fa, mut fp) = (vec![[0.0; 3]; ua.len()], vec![[0.0; 3]; up.len()]);
        self.forces(ua, up, &mut fa, &mut fp)
    }

    fn kinetic(&self, va: &[V3], vp: &[V3]) -> f64 {
        let ke = |m: &[f64], v: &[V3]| m.iter().zip(v).map(|(m, v)| 0.5 * m * (v[0] * v[0] + v[1] * v[1]) / FTM2V).sum::<f64>();
        ke(&self.ma, va) + ke(&self.mp, vp)
    }

    /// Largest ω (rad/ps) of the linearised system, by power iteration on M⁻¹K with K v from
    /// central differences of the forces about the reference (exact for the linear part).
    fn omega_max(&self) -> f64 {
        let (na, np) = (self.xa.len(), self.xp.len());
        let mut rng = Rng(7);
        let mut va: Vec<V3> = (0..na).map(|_| [rng.next(), rng.next(), 0.0]).collect();
        let mut vp: Vec<V3> = (0..np).map(|_| [rng.next(), rng.next(), 0.0]).collect();
        let (mut fa, mut fp, mut ga, mut gp) = (vec![[0.0; 3]; na], vec![[0.0; 3]; np], vec![[0.0; 3]; na], vec![[0.0; 3]; np]);
        let mut lambda = 0.0;
        let eps = 1e-7;
        for _ in 0..400 {
            let norm =
                (va.iter().zip(&self.ma).chain(vp.iter().zip(&self.mp)).map(|(v, m)| m * (v[0] * v[0] + v[1] * v[1])).sum::<f64>()).sqrt();
            va.iter_mut().chain(vp.iter_mut()).for_each(|v| v.iter_mut().for_each(|c| *c /= norm));
            let scale = |v: &[V3], s: f64| v.iter().map(|c| [s * c[0], s * c[1], 0.0]).collect::<Vec<V3>>();
            self.forces(&scale(&va, eps), &scale(&vp, eps), &mut fa, &mut fp);
            self.forces(&scale(&va, -eps), &scale(&vp, -eps), &mut ga, &mut gp);
            // K v = −(f(εv) − f(−εv)) / 2ε; λ = vᵀKv / vᵀMv (vᵀMv = 1); next v = M⁻¹ K v.
            let kv_a: Vec<V3> =
                fa.iter().zip(&ga).map(|(f, g)| [-(f[0] - g[0]) / (2.0 * eps), -(f[1] - g[1]) / (2.0 * eps), 0.0]).collect();
            let kv_p: Vec<V3> =
                fp.iter().zip(&gp).map(|(f, g)| [-(f[0] - g[0]) / (2.0 * eps), -(f[1] - g[1]) / (2.0 * eps), 0.0]).collect();
            lambda = va.iter().zip(&kv_a).chain(vp.iter().zip(&kv_p)).map(|(v, k)| v[0] * k[0] + v[1] * k[1]).sum::<f64>();
            va = kv_a.iter().zip(&self.ma).map(|(k, m)| [k[0] / m, k[1] / m, 0.0]).collect();
            vp = kv_p.iter().zip(&self.mp).map(|(k, m)| [k[0] / m, k[1] / m, 0.0]).collect();
        }
        (lambda * FTM2V).sqrt()
    }
}

/// A rectangle layout as a coupled run builds it: configs/wave2d-small.toml with
/// `regions.atomistic`, `regions.macro_points` and `regions.transition_cells` replaced,
/// parsed and validated as a scene, and partitioned by `scene::Geometry`.
struct Layout {
    geometry: Geometry,
    /// A ∪ T: reference positions, regions and cells (indices into `geometry.cell_centres`).
    atoms: Vec<V3>,
    region: Vec<Region>,
    cell: Vec<usize>,
    /// M's points: the centres of the macro cells.
    points: Vec<V3>,
    /// Centres of the cells holding atoms of T (the whole cells of T and those cut by A).
    t_cells: Vec<V3>,
}

fn scene_text(atomistic: [usize; 2], macro_points: [usize; 2], transition_cells: usize) -> String {
    let mut replaced = 0;
    let text: Vec<String> = include_str!("../configs/wave2d-small.toml")
        .lines()
        .map(|line| {
            let new = match line.split('=').next().unwrap_or("").trim() {
                "atomistic" => format!("atomistic = [{}, {}]", atomistic[0], atomistic[1]),
                "macro_points" => format!("macro_points = [{}, {}]", macro_points[0], macro_points[1]),
                "transition_cells" => format!("transition_cells = {transition_cells}"),
                _ => return line.to_string(),
            };
            replaced += 1;
            new
        })
        .collect();
    assert_eq!(replaced, 3, "configs/wave2d-small.toml: regions.atomistic, macro_points, transition_cells once each");
    text.join("\n")
}

fn layout(atomistic: [usize; 2], macro_points: [usize; 2], transition_cells: usize) -> Layout {
    let scene = Scene::parse(&scene_text(atomistic, macro_points, transition_cells)).unwrap();
    let geometry = scene.geometry();
    let (mut atoms, mut region, mut cell) = (Vec::new(), Vec::new(), Vec::new());
    for s in geometry.sites.iter().filter(|s| s.region != Region::Macro) {
        atoms.push(s.x);
        region.push(s.region);
        cell.push(s.cell);
    }
    let of = |r: Region| -> Vec<V3> {
        geometry.cell_centres.iter().zip(&geometry.cell_regions).filter(|(_, &cr)| cr == r).map(|(x, _)| *x).collect()
    };
    let (points, t_cells) = (of(Region::Macro), of(Region::Transition));
    Layout { geometry, atoms, region, cell, points, t_cells }
}

/// A small layout: A of `size` atoms × rows (multiples of 3, as a scene's cells of 3 × 3 need),
/// T 2 cells, and `rings` cells of M above and below A ∪ T (3 beside it). The scene centres A,
/// and validation puts its corners on cell corners (A's rows start at a band of cells, its
/// atoms at a multiple of 3 along the row), so A's offset against the rhombus cells is not
/// free: what a size and `rings` vary is the parity of the bands of cells at A's bottom
/// (2 + rings) and top (2 + rings + size[1]/3 − 1) edges — successive bands are h/2 apart
/// along x, so these set how the rhombi cross A's and A ∪ T's vertical edges (where the jag
/// and the staircase are) — and the numbers of cells per band and of bands.
fn small_scene(size: [usize; 2], rings: usize) -> Layout {
    layout(size, [size[0] / 3 + 2 * (2 + 3), size[1] / 3 + 2 * (2 + rings)], 2)
}

/// The small layouts the patch test and the seam-from-outer-rows test run on: A of 12, 15 or
/// 18 atoms along each axis and 3 or 4 rings of M below it (both band parities at A's bottom,
/// and through size[1]/3 both at its top): 18 distinct layouts (distinct shapes of A ∪ T and
/// M: 9, 10 or 11 cells per band, 8, 9 or 10 bands, bottom band even or odd), as many as the
/// 2 sizes × 9 super-lattice offsets of the layout builder these tests had before.
fn small_layouts() -> Vec<([usize; 2], usize)> {
    let mut out = Vec::new();
    for nx in [12, 15, 18] {
        for ny in [12, 15, 18] {
            for rings in [3, 4] {
                out.push(([nx, ny], rings));
            }
        }
    }
    out
}

fn affine(x: &[V3], h: &M3) -> Vec<V3> {
    x.iter().map(|p| [h[0][0] * p[0] + h[0][1] * p[1], h[1][0] * p[0] + h[1][1] * p[1], 0.0]).collect()
}

fn norm(v: &V3) -> f64 {
    (v[0] * v[0] + v[1] * v[1]).sqrt()
}

/// The strains of the patch test: xx, yy, xy (symmetric shear) at 1e-3, and a general
/// (non-symmetric, so with rotation) H at |H| ≈ 1e-3 and 1e-2.
fn strains() -> Vec<(&'static str, M3)> {
    let mut out = Vec::new();
    let mut h = ZERO;
    h[0][0] = 1e-3;
    out.push(("xx 1e-3", h));
    let mut h = ZERO;
    h[1][1] = 1e-3;
    out.push(("yy 1e-3", h));
    let mut h = ZERO;
    h[0][1] = 1e-3;
    h[1][0] = 1e-3;
    out.push(("xy 1e-3", h));
    for s in [1e-3, 1e-2] {
        let mut h = ZERO;
        h[0][0] = 0.9 * s;
        h[0][1] = -0.6 * s;
        h[1][0] = 0.35 * s;
        h[1][1] = -0.75 * s;
        out.push((if s < 5e-3 { "general 1e-3" } else { "general 1e-2" }, h));
    }
    out
}

/// Largest force (eV/Å) under the uniform displacement gradient `h` on atoms, seam points
/// and the other points off M's free edge.
fn patch_forces(sys: &System, h: &M3) -> (f64, f64, f64, f64) {
    patch_forces_above(sys, h, None)
}

/// [`patch_forces`] less the forces `reference` of the undeformed configuration (if given).
fn patch_forces_above(sys: &System, h: &M3, reference: Option<&(Vec<V3>, Vec<V3>)>) -> (f64, f64, f64, f64) {
    let (ua, up) = (affine(&sys.xa, h), affine(&sys.xp, h));
    let (mut fa, mut fp) = (vec![[0.0; 3]; ua.len()], vec![[0.0; 3]; up.len()]);
    sys.forces(&ua, &up, &mut fa, &mut fp);
    if let Some((ra, rp)) = reference {
        for (f, r) in fa.iter_mut().zip(ra).chain(fp.iter_mut().zip(rp)) {
            for k in 0..2 {
                f[k] -= r[k];
            }
        }
    }
    let max = |it: &mut dyn Iterator<Item = f64>| it.fold(0.0f64, f64::max);
    let atoms_inner = max(&mut (0..ua.len()).filter(|&i| !sys.seam_atom[i]).map(|i| norm(&fa[i])));
    let atoms_seam = max(&mut (0..ua.len()).filter(|&i| sys.seam_atom[i]).map(|i| norm(&fa[i])));
    let points_seam = max(&mut (0..up.len()).filter(|&p| sys.seam_point[p]).map(|p| norm(&fp[p])));
    let points_inner = max(&mut (0..up.len()).filter(|&p| !sys.seam_point[p] && !sys.free[p]).map(|p| norm(&fp[p])));
    (atoms_inner, atoms_seam, points_seam, points_inner)
}

fn frobenius(h: &M3) -> f64 {
    h.iter().flatten().map(|v| v * v).sum::<f64>().sqrt()
}

/// Patch test. Under a uniform F every element of the one mesh (atoms' triangles, seam, M)
/// has F_e = F, so the force on a node is −P Σ_e A_e ∇N_a^e = 0 wherever the mesh surrounds
/// it (docs/join2d.md). The bond-force scale is the tension of a nearest-neighbour bond at
/// strain |H|: φ''(a0) a0 |H| (φ'(a0) = 0 for r0 = a0, so the φ'(a0)|H| of a pre-stressed
/// lattice is zero here); at |H| = 1e-3 it is 4.1e-3 eV/Å. The PD points' element forces are
/// up to ~10× that (|P| h), the bond list's ~6 terms per atom cancel at round-off ~1e-16 of
/// their size, so 1e-10 of the scale leaves four digits of margin. Every atom, seam node and
/// PD point is checked, corners and the steps of A ∪ T's sides included, on the 18 layouts of
/// [`small_layouts`], except M's own free outer edge, whose points carry
/// the traction P n that a uniform F needs on a free surface (not part of the join).
#[test]
fn patch_test_every_layout_edges_and_corners() {
    let mut worst: f64 = 0.0;
    let layouts = small_layouts();
    for &(size, rings) in &layouts {
        let sys = System::from_layout(&small_scene(size, rings));
        for (name, h) in strains() {
            let scale = k_bond() * A0 * frobenius(&h);
            let (ai, asm, ps, pi) = patch_forces(&sys, &h);
            let m = ai.max(asm).max(ps).max(pi) / scale;
            worst = worst.max(m);
            assert!(m <= 1e-10, "A {size:?}, {rings} rings of M, {name}: largest force / scale = {m:e} (atoms {ai:e}, seam atoms {asm:e}, seam points {ps:e}, points {pi:e})");
        }
    }
    eprintln!("patch test, {} layouts (A 12–18 × 12–18, both band parities at A's bottom) × 5 strains: largest |f| / (φ''(a0) a0 |H|) = {worst:.2e}", layouts.len());
}

/// The same test with LAMMPS's full weight left on the outer bonds (no subtraction): the
/// outer atoms then carry ghost forces of the order of the bond scale, so the test above
/// can see a wrong weight.
#[test]
fn full_weight_outer_bonds_leave_ghost_forces() {
    let mut sys = System::from_layout(&small_scene([12, 12], 3));
    sys.subtract = false;
    for (name, h) in strains() {
        let scale = k_bond() * A0 * frobenius(&h);
        let (_, asm, _, _) = patch_forces(&sys, &h);
        eprintln!("without the subtraction, {name}: largest seam-atom force / scale = {:.3}", asm / scale);
        assert!(asm > 0.1 * scale, "{name}: {asm:e}");
    }
}

/// The paper's rectangle itself (configs/wave2d.toml's regions: 480 × 480 atoms, A 150 × 150,
/// 9-atom cells, T 5 cells, 160 × 160 cells): the layout's counts and the patch test over its
/// 33 thousand atoms and 22 thousand points, as the force added by the strain to the unstrained
/// configuration's round-off floor.
#[test]
fn papers_rectangle_layout_and_patch_test() {
    let l = layout([150, 150], [160, 160], 5);
    let g = &l.geometry;
    let n_a = l.region.iter().filter(|&&r| r == Region::Atomistic).count();
    let n_t = l.atoms.len() - n_a;
    assert_eq!(n_a, 150 * 150);
    // A is the exact rectangle of columns and rows 165..315 (row j at y = j (√3/2) a0, column m
    // at x = (m + (j mod 2)/2) a0).
    for (x, _) in l.atoms.iter().zip(&l.region).filter(|(_, &r)| r == Region::Atomistic) {
        let j = (x[1] / (0.5 * SQRT3 * A0)).round() as i64;
        let m = (x[0] / A0 - 0.5 * j.rem_euclid(2) as f64).round() as i64;
        assert!((165..315).contains(&m) && (165..315).contains(&j), "A atom at column {m}, row {j}");
    }
    // The cells cut by A's edge: their atoms outside A are the jag, which a coupled run adds to
    // the nearest whole cell of T (src/run/coupled.rs); the cell sizes that gives.
    let full = g.cell_size.iter().product::<usize>();
    let mut has_a = vec![false; g.cell_centres.len()];
    for (&c, &r) in l.cell.iter().zip(&l.region) {
        has_a[c] |= r == Region::Atomistic;
    }
    let whole: Vec<usize> = (0..g.cell_centres.len()).filter(|&c| g.cell_regions[c] == Region::Transition && !has_a[c]).collect();
    let mut cell_atoms = vec![full; whole.len()];
    let mut jag = 0;
    for (k, (&c, &r)) in l.cell.iter().zip(&l.region).enumerate() {
        if r == Region::Transition && has_a[c] {
            let d2 = |w: &usize| (0..2).map(|d| (g.cell_centres[*w][d] - l.atoms[k][d]).powi(2)).sum::<f64>();
            let nearest = (0..whole.len()).min_by(|&a, &b| d2(&whole[a]).total_cmp(&d2(&whole[b]))).unwrap();
            cell_atoms[nearest] += 1;
            jag += 1;
        }
    }
    let mut sizes = cell_atoms.clone();
    sizes.sort_unstable();
    sizes.dedup();
    let sys = System::new(l.atoms.clone(), l.points.clone(), [0.0; 2]);
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [0.0f64; 2]);
    for (k, n) in sys.seam.nodes.iter().enumerate() {
        let (m, s) =
            if matches!(n, Node::Atom(_)) { (sys.seam.lumped_mass(k) / MASS, 0) } else { (sys.seam.lumped_mass(k) / (9.0 * MASS), 1) };
        lo[s] = lo[s].min(m);
        hi[s] = hi[s].max(m);
    }
    eprintln!(
        "paper's rectangle: A {n_a} atoms, T {n_t} atoms ({jag} of them the jag) in {} cells of {sizes:?} atoms, A ∪ T {} atoms; M {} points (of 160 × 160 = 25600 tiles, {} in T or cut by A); seam {} triangles on {} atoms and {} points, min angle {:.1}°, {} outer bonds at weight ½; lumped masses of the seam's atoms {:.3}–{:.3} m, of its points {:.3}–{:.3} × 9m",
        whole.len(),
        l.atoms.len(),
        l.points.len(),
        25600 - l.points.len(),
        sys.seam.elements.len(),
        sys.seam.nodes.iter().filter(|n| matches!(n, Node::Atom(_))).count(),
        sys.seam.nodes.iter().filter(|n| matches!(n, Node::Point(_))).count(),
        sys.seam.min_angle(),
        sys.seam.bonds.len(),
        lo[0],
        hi[0],
        lo[1],
        hi[1]
    );
    // Every tile of the domain is a point of M, a cell of T or cut by A (those hold A's 22500
    // atoms and the jag).
    assert_eq!((n_a + jag) % 9, 0, "the cut tiles are whole tiles");
    assert_eq!(l.points.len() + whole.len() + (n_a + jag) / 9, 25600);
    // The reference configuration's own forces: its coordinates reach 1400 Å, so reference
    // bond vectors X_j − X_i carry ~1e-13 Å of round-off and the unstrained lattice ~1e-13
    // eV/Å of force (as in LAMMPS). Uniform strain must add nothing to them.
    let zero = vec![[0.0; 3]; sys.xa.len()];
    let zero_p = vec![[0.0; 3]; sys.xp.len()];
    let (mut ra, mut rp) = (zero.clone(), zero_p.clone());
    sys.forces(&zero, &zero_p, &mut ra, &mut rp);
    let floor = ra.iter().chain(&rp).map(norm).fold(0.0, f64::max);
    eprintln!("paper's rectangle, unstrained: largest force {floor:.1e} eV/Å (round-off of the reference bonds)");
    let reference = (ra, rp);
    for (name, h) in strains() {
        let scale = k_bond() * A0 * frobenius(&h);
        let (ai, asm, ps, pi) = patch_forces_above(&sys, &h, Some(&reference));
        let m = ai.max(asm).max(ps).max(pi) / scale;
        eprintln!(
            "paper's rectangle, {name}: largest |f| / scale: atoms {:.1e}, seam atoms {:.1e}, seam points {:.1e}, points {:.1e}",
            ai / scale,
            asm / scale,
            ps / scale,
            pi / scale
        );
        assert!(m <= 1e-10, "{name}: {m:e}");
    }
}

/// Forces are −∂E/∂u. At a random state (|u| ≤ 0.02 Å, strains ~1e-2), every DOF of the
/// scene's atoms and points (the seam's and all others) against central differences of the
/// total energy with step ε = 1e-5 Å. The truncation error is ε²/6 |∂³E/∂u³|: with
/// |φ'''(a0)| = 6 D a³ = 11.5 eV/Å³ and ≤ 6 bonds (or element terms of that size) per DOF it is
/// ≤ 1.2e-9 eV/Å; round-off in E (≈ 1 eV, 1e-16 relative) adds ~1e-16 eV / ε ≈ 1e-11 eV/Å.
/// Tolerance 1e-8 eV/Å, against forces of ~3e-2 eV/Å. Also Σ f = 0 (translation invariance).
#[test]
fn forces_are_minus_the_energy_gradient() {
    let sys = System::from_layout(&small_scene([12, 12], 4));
    let mut rng = Rng(0x1234_5678);
    let ua: Vec<V3> = sys.xa.iter().map(|_| [0.02 * rng.next(), 0.02 * rng.next(), 0.0]).collect();
    let up: Vec<V3> = sys.xp.iter().map(|_| [0.02 * rng.next(), 0.02 * rng.next(), 0.0]).collect();
    let (mut fa, mut fp) = (vec![[0.0; 3]; ua.len()], vec![[0.0; 3]; up.len()]);
    sys.forces(&ua, &up, &mut fa, &mut fp);
    let eps = 1e-5;
    let (mut worst, mut worst_seam, mut fmax) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..ua.len() {
        for k in 0..2 {
            let (mut plus, mut minus) = (ua.clone(), ua.clone());
            plus[i][k] += eps;
            minus[i][k] -= eps;
            let fd = -(sys.energy(&plus, &up) - sys.energy(&minus, &up)) / (2.0 * eps);
            let err = (fd - fa[i][k]).abs();
            worst = worst.max(err);
            if sys.seam_atom[i] {
                worst_seam = worst_seam.max(err);
            }
            fmax = fmax.max(fa[i][k].abs());
        }
    }
    for p in 0..up.len() {
        for k in 0..2 {
            let (mut plus, mut minus) = (up.clone(), up.clone());
            plus[p][k] += eps;
            minus[p][k] -= eps;
            let fd = -(sys.energy(&ua, &plus) - sys.energy(&ua, &minus)) / (2.0 * eps);
            let err = (fd - fp[p][k]).abs();
            worst = worst.max(err);
            if sys.seam_point[p] {
                worst_seam = worst_seam.max(err);
            }
            fmax = fmax.max(fp[p][k].abs());
        }
    }
    let total: Vec<f64> = (0..2).map(|k| fa.iter().chain(&fp).map(|f| f[k]).sum()).collect();
    eprintln!(
        "−∂E/∂u by central differences (ε = 1e-5 Å) at {} DOFs: largest error {worst:.2e} eV/Å (seam nodes {worst_seam:.2e}), largest force {fmax:.2e}; Σ f = ({:.1e}, {:.1e})",
        2 * (ua.len() + up.len()),
        total[0],
        total[1]
    );
    assert!(worst < 1e-8, "largest FD error {worst:e} eV/Å");
    assert!(total.iter().all(|t| t.abs() < 1e-12), "Σ f = {total:?}");
}

/// Velocity Verlet of the whole system from a small random displacement (1e-4 Å, so the
/// system is linear to ~1e-4), lumped masses. For a linear system Verlet conserves
/// ½vᵀMv + ½uᵀKu − (Δt²/8)(Ku)ᵀM⁻¹(Ku) exactly, so each mode's energy error stays within
/// (ωΔt)²/4 of its energy: |E(t) − E(0)|/E(0) ≤ (ω_max Δt)²/4, ω_max measured by power
/// iteration. A non-conservative join would drift instead; the error being Verlet's own is
/// checked by halving Δt (it must fall ≈ 4×).
#[test]
fn verlet_conserves_the_energy_of_the_joined_system() {
    let sys = System::from_layout(&small_scene([12, 12], 3));
    let w = sys.omega_max();
    let run = |dt: f64, steps: usize| {
        let mut rng = Rng(99);
        let mut ua: Vec<V3> = sys.xa.iter().map(|_| [1e-4 * rng.next(), 1e-4 * rng.next(), 0.0]).collect();
        let mut up: Vec<V3> = sys.xp.iter().map(|_| [1e-4 * rng.next(), 1e-4 * rng.next(), 0.0]).collect();
        let (mut va, mut vp) = (vec![[0.0; 3]; ua.len()], vec![[0.0; 3]; up.len()]);
        let (mut fa, mut fp) = (vec![[0.0; 3]; ua.len()], vec![[0.0; 3]; up.len()]);
        let e0 = sys.forces(&ua, &up, &mut fa, &mut fp);
        let mut worst = 0.0f64;
        let kick = |v: &mut [V3], f: &[V3], m: &[f64]| {
            for ((v, f), m) in v.iter_mut().zip(f).zip(m) {
                for k in 0..2 {
                    v[k] += 0.5 * dt * FTM2V * f[k] / m;
                }
            }
        };
        for _ in 0..steps {
            kick(&mut va, &fa, &sys.ma);
            kick(&mut vp, &fp, &sys.mp);
            for (u, v) in ua.iter_mut().zip(&va).chain(up.iter_mut().zip(&vp)) {
                for k in 0..2 {
                    u[k] += dt * v[k];
                }
            }
            let pe = sys.forces(&ua, &up, &mut fa, &mut fp);
            kick(&mut va, &fa, &sys.ma);
            kick(&mut vp, &fp, &sys.mp);
            worst = worst.max((pe + sys.kinetic(&va, &vp) - e0).abs() / e0);
        }
        worst
    };
    let (d1, d2) = (run(1e-3, 2000), run(5e-4, 4000));
    let bound = (w * 1e-3).powi(2) / 4.0;
    eprintln!(
        "Verlet, 2 ps: ω_max = {w:.2} rad/ps (bulk lattice √(6φ''/m) = {:.2}); max |E − E0|/E0 = {d1:.2e} at 1 fs (bound (ω_max Δt)²/4 = {bound:.2e}), {d2:.2e} at 0.5 fs: ratio {:.2}",
        (6.0 * k_bond() * FTM2V / MASS).sqrt(),
        d1 / d2
    );
    assert!(d1 <= bound, "energy error {d1:e} above Verlet's bound {bound:e}");
    assert!((3.0..5.0).contains(&(d1 / d2)), "error ratio at Δt and Δt/2: {}", d1 / d2);
}

/// The linearised M mesh against its analytic dispersion. For a nearest-neighbour pair
/// potential the Cauchy–Born triangles of the super-lattice are the super-lattice's own bond
/// network (a triangle's energy is (A_T/Ω₀) Σ_3 φ(ℓ_e h/a0 … ) = (9/2) Σ_edges φ(ℓ_e/3), so a
/// super-bond carries 9 φ(ℓ/3), stiffness φ''(a0), and no tension at r0 = a0), with mass 9m:
///   M ω² U = D(k) U,   D(k) = φ''(a0) Σ_{j=1..3} 2 (1 − cos k·ξ_j) n_j ⊗ n_j,
/// the atoms' dynamical matrix with a0 → h and m → 9m. Checked on a periodic 28 × 56 mesh for
/// plane waves along 0°, 30° and 90° to the rows at every commensurate kh < 2π/√3, both
/// polarisations: f = −D(k) u to 1e-6 of |f|. The linear part is (f(u) − f(−u))/2 at amplitude
/// 1e-5 Å: the cubic terms left are ~(φ''''/φ'') δr² ≲ 1e-8 of it, and the round-off of a bond
/// length from |R + HR| (φ'' ulp(a0) ≈ 6e-16 eV/Å per bond) ~1e-8.
/// The linear part of the mesh's force, (f(u) − f(−u))/2.
fn linear_forces(mesh: &CbTriangles, mat: &CauchyBorn, u: &[V3]) -> Vec<V3> {
    let minus: Vec<V3> = u.iter().map(|v| [-v[0], -v[1], 0.0]).collect();
    let (mut f, mut g) = (vec![[0.0; 3]; u.len()], vec![[0.0; 3]; u.len()]);
    mesh.energy_forces(mat, u, &mut f);
    mesh.energy_forces(mat, &minus, &mut g);
    f.iter().zip(&g).map(|(f, g)| [0.5 * (f[0] - g[0]), 0.5 * (f[1] - g[1]), 0.0]).collect()
}

#[test]
fn macro_mesh_carries_the_analytic_dispersion() {
    let (nx, ny) = (28usize, 56usize);
    let per = [nx as f64 * H, ny as f64 * 0.5 * SQRT3 * H];
    let xp: Vec<V3> =
        (0..ny).flat_map(|j| (0..nx).map(move |i| [(i as f64 + 0.5 * (j % 2) as f64) * H, j as f64 * 0.5 * SQRT3 * H, 0.0])).collect();
    let mesh = macro_mesh(&xp, H, per).unwrap();
    assert_eq!(mesh.len(), 2 * nx * ny);
    let mat = cb();
    let dyn_matrix = |k: [f64; 2], s: f64| {
        let mut d = [[0.0; 2]; 2];
        for th in [0.0, PI / 3.0, 2.0 * PI / 3.0] {
            let n = [f64::cos(th), f64::sin(th)];
            let c = 2.0 * k_bond() * (1.0 - (s * (k[0] * n[0] + k[1] * n[1])).cos());
            for a in 0..2 {
                for b in 0..2 {
                    d[a][b] += c * n[a] * n[b];
                }
            }
        }
        d
    };
    let eig = |d: [[f64; 2]; 2]| {
        let (tr, det) = (d[0][0] + d[1][1], d[0][0] * d[1][1] - d[0][1] * d[1][0]);
        let disc = (0.25 * tr * tr - det).max(0.0).sqrt();
        let mut out = Vec::new();
        for l in [0.5 * tr + disc, 0.5 * tr - disc] {
            // Eigenvector of the symmetric 2×2.
            let v = if d[0][1].abs() > 1e-14 * tr {
                [d[0][1], l - d[0][0]]
            } else if (d[0][0] - l).abs() < (d[1][1] - l).abs() {
                [1.0, 0.0]
            } else {
                [0.0, 1.0]
            };
            let nv = (v[0] * v[0] + v[1] * v[1]).sqrt();
            out.push((l, [v[0] / nv, v[1] / nv]));
        }
        out
    };
    let mut checked = 0;
    let mut worst: f64 = 0.0;
    for (deg, nvec) in [(0.0, [1i64, 0i64]), (30.0, [1, 1]), (90.0, [0, 1])] {
        for n in 1..nx as i64 {
            let k = [2.0 * PI * (nvec[0] * n) as f64 / per[0], 2.0 * PI * (nvec[1] * n) as f64 / per[1]];
            let kh = (k[0] * k[0] + k[1] * k[1]).sqrt() * H;
            if kh >= 2.0 * PI / SQRT3 {
                break;
            }
            for (lambda, pol) in eig(dyn_matrix(k, H)) {
                let amp = 1e-5;
                let u: Vec<V3> = xp
                    .iter()
                    .map(|x| {
                        let c = amp * (k[0] * x[0] + k[1] * x[1]).cos();
                        [c * pol[0], c * pol[1], 0.0]
                    })
                    .collect();
                let f = linear_forces(&mesh, &mat, &u);
                let fmax = f.iter().map(norm).fold(0.0, f64::max).max(1e-300);
                let err = f
                    .iter()
                    .zip(&u)
                    .map(|(f, u)| ((f[0] + lambda * u[0]).powi(2) + (f[1] + lambda * u[1]).powi(2)).sqrt())
                    .fold(0.0, f64::max);
                let expect = lambda * amp;
                worst = worst.max(err / fmax.max(expect));
                assert!(err <= 1e-6 * expect, "{deg}°, kh = {kh:.3}, pol {pol:?}: |f + D u| = {err:e} vs |D u| = {expect:e}");
                checked += 1;
            }
        }
    }
    // Phase speeds at kh ≈ 0.9 along the rows against the atoms' (the same D at k a0 = kh/3,
    // mass m): what M carries of the atoms' waves.
    let kh = 2.0 * PI * 4.0 / nx as f64;
    let k = [kh / H, 0.0];
    let c_mesh: Vec<f64> = eig(dyn_matrix(k, H)).iter().map(|(l, _)| (l * FTM2V / (9.0 * MASS)).sqrt() / k[0]).collect();
    let c_atoms: Vec<f64> = eig(dyn_matrix(k, A0)).iter().map(|(l, _)| (l * FTM2V / MASS).sqrt() / k[0]).collect();
    let c_l = (9.0 / 8.0 * k_bond() * A0 * A0 * FTM2V / MASS).sqrt();
    eprintln!(
        "M mesh: {checked} plane waves (0°, 30°, 90°, both polarisations) match D(k) to {worst:.1e}; at kh = {kh:.4} along the rows: c_L = {:.3}, c_T = {:.3} Å/ps (mesh) vs {:.3}, {:.3} (atoms), long-wave c_L = {c_l:.3}, c_T = {:.3}: phase speed ratios {:.4}, {:.4}",
        c_mesh[0],
        c_mesh[1],
        c_atoms[0],
        c_atoms[1],
        c_l / SQRT3,
        c_mesh[0] / c_atoms[0],
        c_mesh[1] / c_atoms[1]
    );
}

/// Why M is not the project's δ = h correspondence body (docs/join2d.md, "Which macro
/// model"). Linearised on the triangular super-lattice (constant ω, K = 3 V h² I), for a
/// plane wave along the rows, x = kh:
///   ρω²h² = C (4/9)(sin x + sin x/2)² + G (C₁₁/6) Σ_β |ζ_β|²,
///   Σ_β |ζ_β|² = 2[(1 − cos x)² + (sin x − c)²] + 4[(1 − cos x/2)² + (sin x/2 − c/2)²],
///   c = (2/3)(sin x + sin x/2), C = C₁₁ (longitudinal) or μ = C₁₁/3 (transverse),
/// against the mesh's ρω²h² = C₁₁ (8/9)[2(1 − cos x) + 1 − cos x/2] and
/// μ · 8 (1 − cos x/2). The body (src/peridynamics/body.rs) is checked against the formula
/// (which also validates the reading of its code), and it differs from the mesh for every G:
/// matching the longitudinal branch needs G ≈ 1.84, the transverse one G ≈ 0.83. Without
/// stabilisation, the mode k·ξ₁ = k·ξ₂ = π (the zone's M point) has zero energy.
/// The linear part of a PD body's force, (f(u) − f(−u))/2.
fn body_linear_forces(b: &mut PdBody, u: &[V3]) -> Vec<V3> {
    b.u = u.to_vec();
    b.compute_forces();
    let f = b.force.clone();
    b.u = u.iter().map(|v| [-v[0], -v[1], 0.0]).collect();
    b.compute_forces();
    f.iter().zip(&b.force).map(|(f, g)| [0.5 * (f[0] - g[0]), 0.5 * (f[1] - g[1]), 0.0]).collect()
}

#[test]
fn correspondence_body_is_not_the_mesh() {
    let (nx, ny) = (28usize, 56usize);
    let per = [nx as f64 * H, ny as f64 * 0.5 * SQRT3 * H];
    let xp: Vec<V3> =
        (0..ny).flat_map(|j| (0..nx).map(move |i| [(i as f64 + 0.5 * (j % 2) as f64) * H, j as f64 * 0.5 * SQRT3 * H, 0.0])).collect();
    let vol = 0.5 * SQRT3 * H * H;
    let mesh = macro_mesh(&xp, H, per).unwrap();
    let mat = cb();
    let c11 = mat.modulus_xx();
    let rho = MASS / (0.5 * SQRT3 * A0 * A0);
    // ρω² of the mode u = U cos(k·X) by its Rayleigh quotient −f·u / (V u·u).
    let quotient = |f: &[V3], u: &[V3]| {
        -f.iter().zip(u).map(|(f, u)| f[0] * u[0] + f[1] * u[1]).sum::<f64>()
            / (vol * u.iter().map(|u| u[0] * u[0] + u[1] * u[1]).sum::<f64>())
    };
    let mode = |k: [f64; 2], pol: [f64; 2]| -> Vec<V3> {
        xp.iter()
            .map(|x| {
                let c = 1e-5 * (k[0] * x[0] + k[1] * x[1]).cos();
                [c * pol[0], c * pol[1], 0.0]
            })
            .collect()
    };
    let x = 2.0 * PI * 4.0 / nx as f64;
    let k = [x / H, 0.0];
    let c = 2.0 / 3.0 * (x.sin() + (0.5 * x).sin());
    let zeta = 2.0 * ((1.0 - x.cos()).powi(2) + (x.sin() - c).powi(2))
        + 4.0 * ((1.0 - (0.5 * x).cos()).powi(2) + ((0.5 * x).sin() - 0.5 * c).powi(2));
    let g2 = 4.0 / 9.0 * (x.sin() + (0.5 * x).sin()).powi(2);
    let mesh_l = c11 * 8.0 / 9.0 * (2.0 * (1.0 - x.cos()) + 1.0 - (0.5 * x).cos());
    let mesh_t = c11 / 3.0 * 8.0 * (1.0 - (0.5 * x).cos());
    for (pol, expect) in [([1.0, 0.0], mesh_l), ([0.0, 1.0], mesh_t)] {
        let u = mode(k, pol);
        let q = quotient(&linear_forces(&mesh, &mat, &u), &u) * H * H;
        assert!((q - expect).abs() < 1e-6 * expect, "mesh {pol:?}: {q} vs {expect}");
    }
    let body = |g: f64| {
        let opts = PdOptions { horizon: H, influence: Influence::Constant, stabilization: g, periodic: [per[0], per[1], 0.0] };
        PdBody::new(2, xp.clone(), vec![9.0 * MASS; xp.len()], vec![vol; xp.len()], cb(), &opts).unwrap()
    };
    for g in [0.0, 1.0, 4.0 / 3.0] {
        let mut b = body(g);
        let mut rows = Vec::new();
        for (pol, modulus, mesh_value) in [([1.0, 0.0], c11, mesh_l), ([0.0, 1.0], c11 / 3.0, mesh_t)] {
            let q = quotient(&body_linear_forces(&mut b, &mode(k, pol)), &mode(k, pol)) * H * H;
            let formula = modulus * g2 + g * c11 / 6.0 * zeta;
            assert!((q - formula).abs() < 1e-6 * formula, "G = {g}, {pol:?}: body {q} vs formula {formula}");
            assert!((q - mesh_value).abs() > 0.03 * mesh_value, "G = {g}, {pol:?}: body {q} ≈ mesh {mesh_value}");
            rows.push(format!("{}: ω/ω_mesh = {:.4}", if pol[0] == 1.0 { "L" } else { "T" }, (q / mesh_value).sqrt()));
        }
        eprintln!("correspondence δ = h, G = {g:.3}, kh = {x:.4} along the rows: {}", rows.join(", "));
    }
    eprintln!(
        "G matching the mesh: longitudinal {:.3}, transverse {:.3}",
        (mesh_l - c11 * g2) / (c11 / 6.0 * zeta),
        (mesh_t - c11 / 3.0 * g2) / (c11 / 6.0 * zeta)
    );
    // The M point: zero energy for the unstabilised body, not for the mesh.
    let km = [PI / H, PI / (SQRT3 * H)];
    let mut b = body(0.0);
    let u = mode(km, [1.0, 0.0]);
    let q_body = quotient(&body_linear_forces(&mut b, &u), &u);
    let q_mesh = quotient(&linear_forces(&mesh, &mat, &u), &u);
    eprintln!("M-point mode: ρω² = {q_body:.2e} (correspondence, G = 0), {q_mesh:.4e} (mesh) eV/Å⁴; ρ = {rho:.4} g/mol/Å²");
    assert!(q_body.abs() < 1e-9 * q_mesh, "correspondence M-point mode {q_body:e}");
    assert!(q_mesh > 0.0);
}

/// The seam needs only T's outer atom rows and M's first two rings (the module's inputs):
/// built from those it is the same seam — the same triangles at the same places, the same
/// weighted bonds, the same lumped areas — as built from all of A ∪ T and M.
#[test]
fn outer_rows_and_first_rings_give_the_same_seam() {
    for (size, rings) in small_layouts() {
        same_seam_from_outer_rows(size, rings);
    }
}

fn same_seam_from_outer_rows(size: [usize; 2], rings: usize) {
    let l = small_scene(size, rings);
    let all_atoms: Vec<V3> = l.atoms.clone();
    let near = |x: &V3, set: &[V3], d: f64| set.iter().any(|p| ((p[0] - x[0]).powi(2) + (p[1] - x[1]).powi(2)).sqrt() < d);
    // M's first two rings: points within two spacings of a T cell centre.
    let points: Vec<V3> = l.points.iter().filter(|p| near(p, &l.t_cells, 2.01 * H)).copied().collect();
    // T's outer rows: atoms within 1.6 h of those points (the boundary atoms are 0.6–0.7 h from
    // the first ring, so about three atom rows). T's outer cells alone would not do: at the
    // staircase sides the outermost tiles of neighbouring bands touch at a corner only.
    let atoms: Vec<V3> = all_atoms.iter().filter(|x| near(x, &points, 1.6 * H)).copied().collect();
    let spec = |atoms: &[V3], points: &[V3]| {
        Seam::build(&SeamSpec { atoms, points, a0: A0, spacing: H, potential: analytic(), mass: MASS, periodic: [0.0; 2] }).unwrap()
    };
    let (full, part) = (spec(&all_atoms, &l.points), spec(&atoms, &points));
    // The parts are a real subset: the outer rows are 44–52 % of A ∪ T here (52 % at the
    // smallest A, 12 × 12, where the guard was "below half" for the 13 × 14 of before).
    assert!(atoms.len() * 100 < all_atoms.len() * 55 && points.len() < l.points.len());
    // Compare by position (the two index sets differ).
    let key = |x: V3| ((x[0] * 1e6).round() as i64, (x[1] * 1e6).round() as i64);
    let summary = |s: &Seam, xa: &[V3], xp: &[V3]| {
        let pos = |n: &Node| match *n {
            Node::Atom(i) => key(xa[i]),
            Node::Point(p) => key(xp[p]),
        };
        let mut tris: Vec<_> = s
            .elements
            .simplices
            .iter()
            .map(|t| {
                let mut v: Vec<_> = t.nodes.iter().map(|&k| pos(&s.nodes[k])).collect();
                v.sort_unstable();
                (v, (t.volume * 1e9).round() as i64)
            })
            .collect();
        tris.sort_unstable();
        let mut bonds: Vec<_> = s
            .bonds
            .iter()
            .map(|b| {
                let (p, q) = (key(xa[b.i]), key(xa[b.j]));
                (p.min(q), p.max(q), (b.weight * 2.0) as i64)
            })
            .collect();
        bonds.sort_unstable();
        let mut areas: Vec<_> = s
            .nodes
            .iter()
            .enumerate()
            .map(|(k, n)| (pos(n), (s.own_area[k] * 1e9).round() as i64, (s.seam_area[k] * 1e9).round() as i64))
            .collect();
        areas.sort_unstable();
        (tris, bonds, areas)
    };
    let (a, b) = (summary(&full, &all_atoms, &l.points), summary(&part, &atoms, &points));
    assert_eq!(a.0, b.0, "seam triangles");
    assert_eq!(a.1, b.1, "weighted bonds");
    assert_eq!(a.2, b.2, "lumped areas");
    eprintln!(
        "A {size:?}, {rings} rings of M: seam from {} of {} atoms and {} of {} points: the same {} triangles, {} bonds, {} nodes",
        atoms.len(),
        all_atoms.len(),
        points.len(),
        l.points.len(),
        a.0.len(),
        a.1.len(),
        a.2.len()
    );
}

/// A strip periodic along x: `rows` atom rows of `3 n_tiles` atoms (free bottom edge), a
/// two-row gap, then `pd_rows` rows of the PD super-lattice (free top edge).
fn strip(n_tiles: usize, rows: usize, pd_rows: usize) -> (Vec<V3>, Vec<V3>, f64) {
    let nx = 3 * n_tiles;
    let lx = nx as f64 * A0;
    let xa =
        (0..rows).flat_map(|j| (0..nx).map(move |m| [(m as f64 + 0.5 * (j % 2) as f64) * A0, j as f64 * 0.5 * SQRT3 * A0, 0.0])).collect();
    let xp = (0..pd_rows)
        .flat_map(|r| {
            let j = rows + 1 + 3 * r;
            (0..n_tiles).map(move |p| [((3 * p) as f64 + 0.5 * j as f64) * A0 % lx, j as f64 * 0.5 * SQRT3 * A0, 0.0])
        })
        .collect();
    (xa, xp, lx)
}

/// The atoms' dynamical matrix D(k) (eV/Å²): φ''(a0) Σ_j 2(1 − cos k·a0 n_j) n_j ⊗ n_j, its
/// longitudinal branch λ and polarisation (U·k > 0).
fn atoms_longitudinal(k: [f64; 2]) -> (f64, [f64; 2]) {
    let mut d = [[0.0; 2]; 2];
    for th in [0.0, PI / 3.0, 2.0 * PI / 3.0] {
        let n = [f64::cos(th), f64::sin(th)];
        let c = 2.0 * k_bond() * (1.0 - (A0 * (k[0] * n[0] + k[1] * n[1])).cos());
        for a in 0..2 {
            for b in 0..2 {
                d[a][b] += c * n[a] * n[b];
            }
        }
    }
    let (tr, det) = (d[0][0] + d[1][1], d[0][0] * d[1][1] - d[0][1] * d[1][0]);
    let l = 0.5 * tr + (0.25 * tr * tr - det).max(0.0).sqrt();
    let mut v = if d[0][1].abs() > 1e-12 * tr {
        [d[0][1], l - d[0][0]]
    } else if d[0][0] >= d[1][1] {
        [1.0, 0.0]
    } else {
        [0.0, 1.0]
    };
    let nv = (v[0] * v[0] + v[1] * v[1]).sqrt();
    v = [v[0] / nv, v[1] / nv];
    if v[0] * k[0] + v[1] * k[1] < 0.0 {
        v = [-v[0], -v[1]];
    }
    (l, v)
}

/// Energies of the atoms' side and M's side (eV): kinetic, bonds (at their weights), M's
/// mesh, and each seam triangle's energy split a third to each of its nodes.
fn region_energies(sys: &System, ua: &[V3], up: &[V3], va: &[V3], vp: &[V3]) -> (f64, f64) {
    let ke = |m: &[f64], v: &[V3]| m.iter().zip(v).map(|(m, v)| 0.5 * m * (v[0] * v[0] + v[1] * v[1]) / FTM2V).sum::<f64>();
    let mut e_a = ke(&sys.ma, va);
    let mut e_p = ke(&sys.mp, vp) + sys.mesh.energy(&sys.material, up);
    let mut scratch = vec![[0.0; 3]; ua.len()];
    for &(i, j, r0) in &sys.pairs {
        let du = [ua[j][0] - ua[i][0], ua[j][1] - ua[i][1]];
        let len0 = (r0[0] * r0[0] + r0[1] * r0[1]).sqrt();
        let len = ((r0[0] + du[0]).powi(2) + (r0[1] + du[1]).powi(2)).sqrt();
        e_a += sys.pot.energy_delta(len0, len - len0);
    }
    e_a += sys.seam.subtract_forces(ua, &mut scratch);
    let u: Vec<V3> = sys
        .seam
        .nodes
        .iter()
        .map(|n| match *n {
            Node::Atom(i) => ua[i],
            Node::Point(p) => up[p],
        })
        .collect();
    for (t, tri) in sys.seam.elements.simplices.iter().enumerate() {
        let e = tri.volume * sys.material.energy(&sys.seam.elements.gradient(t, &u));
        for &k in &tri.nodes {
            if matches!(sys.seam.nodes[k], Node::Atom(_)) {
                e_a += e / 3.0;
            } else {
                e_p += e / 3.0;
            }
        }
    }
    (e_a, e_p)
}

struct Packet {
    kh: f64,
    angle: f64,
    reflected: f64,
    transmitted: f64,
    drift: f64,
}

/// A longitudinal plane packet in the atoms, incident on the seam at `theta` (degrees from the
/// normal; the interface runs along the rows), kh as close to `kh` as the period allows.
/// The initial state is a Gaussian superposition (width s in k_y) of the atoms' own forward
/// longitudinal plane waves — exact eigenmodes of the linear lattice, so no part of it starts
/// backwards. Run until the packet's rear (4 s behind) has crossed, before anything reflected
/// by M's free top can come back; R = the atoms' energy then over E(0).
fn packet(kh: f64, theta: f64, native_masses: bool) -> Packet {
    let th = theta.to_radians();
    // Period along x: a whole number of tiles with k_x = 2π/L_x (or any, at normal incidence).
    let n_tiles = if th == 0.0 { 4 } else { (2.0 * PI / (kh * th.sin())).round() as usize };
    let kx = if th == 0.0 { 0.0 } else { 2.0 * PI / (n_tiles as f64 * H) };
    let k = if th == 0.0 { kh / H } else { kx / th.sin() };
    let q0 = (k * k - kx * kx).sqrt();
    let s = 0.7 * 2.0 * PI / k;
    let c_l = (9.0 / 8.0 * k_bond() * A0 * A0 * FTM2V / MASS).sqrt();
    let row = 0.5 * SQRT3 * A0;
    let rows = ((8.0 * s) / row).ceil() as usize + 2;
    let y0 = 4.0 * s;
    let t_end = 1.1 * (rows as f64 * row - y0 + 4.0 * s) / (c_l * th.cos());
    let pd_rows = (0.6 * c_l * t_end / (0.5 * SQRT3 * H)).ceil() as usize + 2;
    let (xa, xp, lx) = strip(n_tiles, rows, pd_rows);
    let mut sys = System::new(xa, xp, [lx, 0.0]);
    if native_masses {
        sys.ma = vec![MASS; sys.xa.len()];
        sys.mp = vec![9.0 * MASS; sys.xp.len()];
    }
    // The packet: u = Σ_q w_q U_q cos(k_x x + q (y − y0)), v = Σ_q w_q ω_q U_q sin(…).
    let amp = 1e-4;
    let nq = 161;
    let dq = 10.0 / s / (nq - 1) as f64;
    let modes: Vec<(f64, f64, [f64; 2], f64)> = (0..nq)
        .map(|n| {
            let q = q0 - 5.0 / s + n as f64 * dq;
            let (l, pol) = atoms_longitudinal([kx, q]);
            let w = amp * (-0.5 * ((q - q0) * s).powi(2)).exp() * dq * s / (2.0 * PI).sqrt();
            (q, w, pol, (l * FTM2V / MASS).sqrt())
        })
        .collect();
    let mut ua = vec![[0.0; 3]; sys.xa.len()];
    let mut va = vec![[0.0; 3]; sys.xa.len()];
    for (x, (u, v)) in sys.xa.iter().zip(ua.iter_mut().zip(va.iter_mut())) {
        for &(q, w, pol, om) in &modes {
            let ph = kx * x[0] + q * (x[1] - y0);
            let (c, sn) = (ph.cos(), ph.sin());
            for d in 0..2 {
                u[d] += w * pol[d] * c;
                v[d] += w * pol[d] * om * sn;
            }
        }
    }
    let mut up = vec![[0.0; 3]; sys.xp.len()];
    let mut vp = vec![[0.0; 3]; sys.xp.len()];
    let (mut fa, mut fp) = (vec![[0.0; 3]; ua.len()], vec![[0.0; 3]; up.len()]);
    let dt = 2e-3;
    let mut pe = sys.forces(&ua, &up, &mut fa, &mut fp);
    let e0 = pe + sys.kinetic(&va, &vp);
    let mut drift = 0.0f64;
    let steps = (t_end / dt).ceil() as usize;
    for _ in 0..steps {
        for (v, (f, m)) in va.iter_mut().zip(fa.iter().zip(&sys.ma)).chain(vp.iter_mut().zip(fp.iter().zip(&sys.mp))) {
            for d in 0..2 {
                v[d] += 0.5 * dt * FTM2V * f[d] / m;
            }
        }
        for (u, v) in ua.iter_mut().zip(&va).chain(up.iter_mut().zip(&vp)) {
            for d in 0..2 {
                u[d] += dt * v[d];
            }
        }
        pe = sys.forces(&ua, &up, &mut fa, &mut fp);
        for (v, (f, m)) in va.iter_mut().zip(fa.iter().zip(&sys.ma)).chain(vp.iter_mut().zip(fp.iter().zip(&sys.mp))) {
            for d in 0..2 {
                v[d] += 0.5 * dt * FTM2V * f[d] / m;
            }
        }
        drift = drift.max((pe + sys.kinetic(&va, &vp) - e0).abs() / e0);
    }
    let (e_a, e_p) = region_energies(&sys, &ua, &up, &va, &vp);
    Packet { kh: k * H, angle: theta, reflected: e_a / e0, transmitted: e_p / e0, drift }
}

/// Reflection of plane packets crossing the join (the rows' interface) at normal incidence
/// and at 30°. The atoms and M are both nearest-neighbour Cauchy–Born lattices (spacings a0
/// and 3a0): at kh = 0.5 their longitudinal phase speeds differ by ~0.8 %, whose impedance
/// step alone reflects ~2e-5, and the 1-D junction (docs/coupling.md) reflects 2.9e-4. The
/// bound, 1 % at kh ≈ 0.5, is 30× that: generous, yet a join with ghost forces or wrong
/// weights (R ~ (kh)² of its ghost stress, docs/design.md section 2) would exceed it. kh ≈ 0.9 is reported.
/// Native masses (m, 9m) instead of lumped ones are reported for comparison.
#[test]
fn plane_packets_cross_the_join() {
    let mut rows = Vec::new();
    for (kh, angle) in [(0.5, 0.0), (0.5, 30.0), (0.9, 0.0), (0.9, 30.0)] {
        let p = packet(kh, angle, false);
        // Native masses at kh ≈ 0.9 only (the kh ≈ 0.5, 30° strip is the expensive run).
        let native = if kh > 0.6 { format!("{:.2e}", packet(kh, angle, true).reflected) } else { "not run".into() };
        eprintln!(
            "packet kh = {:.4} at {:>4.1}°: reflected {:.2e}, transmitted {:.6}, energy drift {:.1e}; native masses (m, 9m): reflected {native}",
            p.kh, p.angle, p.reflected, p.transmitted, p.drift
        );
        if kh < 0.6 {
            assert!(p.reflected < 1e-2, "kh = {}, {}°: R = {}", p.kh, p.angle, p.reflected);
        }
        assert!((p.reflected + p.transmitted - 1.0).abs() < 1e-3, "energy balance {} + {}", p.reflected, p.transmitted);
        rows.push(p);
    }
}

/// The patch test on the periodic strip of the packet test (the zipper on loops that wrap):
/// u = H X with H_xx = H_yx = 0 depends on y only, so it is periodic along x.
#[test]
fn patch_test_on_a_periodic_strip() {
    let (xa, xp, lx) = strip(7, 30, 6);
    let sys = System::new(xa, xp, [lx, 0.0]);
    for (gxy, eyy) in [(1e-3, 0.0), (0.0, 1e-3), (-4e-3, 7e-3)] {
        let mut h = ZERO;
        h[0][1] = gxy;
        h[1][1] = eyy;
        let scale = k_bond() * A0 * frobenius(&h);
        let (ai, asm, ps, pi) = patch_forces(&sys, &h);
        // The strip's bottom row is a free surface of the atoms: leave it out.
        let (ua, up) = (affine(&sys.xa, &h), affine(&sys.xp, &h));
        let (mut fa, mut fp) = (vec![[0.0; 3]; ua.len()], vec![[0.0; 3]; up.len()]);
        sys.forces(&ua, &up, &mut fa, &mut fp);
        let inner = (0..ua.len()).filter(|&i| sys.xa[i][1] > 1.0).map(|i| norm(&fa[i])).fold(0.0, f64::max);
        let m = inner.max(asm).max(ps).max(pi) / scale;
        eprintln!(
            "periodic strip, H_xy = {gxy:e}, H_yy = {eyy:e}: largest |f| / scale {m:.1e} (atoms off the free bottom row; with it {:.2})",
            ai / scale
        );
        assert!(m <= 1e-10, "{m:e}");
    }
}
