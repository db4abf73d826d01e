//! The 2-D join of the atoms (A ∪ T) and the macro region M: a seam of linear Cauchy–Born
//! triangles (derivation: `docs/join2d.md`; docs/design.md section 2, "The T ↔ M join").
//!
//! For a nearest-neighbour pair potential on the triangular lattice, a lattice triangle whose
//! three bonds count at half weight has the energy A_tri W(F) of the Cauchy–Born density
//! W = (1/2Ω₀) Σ_k φ(|F R_k|) (Eq. 21) at its own, exactly affine, F. The atoms are therefore a
//! mesh of linear Cauchy–Born triangles, and so is M when it is taken as the linear Cauchy–Born
//! triangles of the PD super-lattice (the local limit of Cauchy–Born PD, Eqs. 20–25 with P of
//! Eq. 22; `docs/join2d.md` shows why the δ = h correspondence body is not that mesh). This
//! module fills the gap between the two meshes with seam triangles, each at its true reference
//! area, so that atoms, seam and M form one conforming mesh with energy
//!
//!   E = Σ_bonds w_b φ(r_b) + Σ_seam A_e W(F_e) + Σ_M A_e W(F_e),
//!
//! w_b = ½ × (number of the atoms' lattice triangles next to bond b): ½ along the atoms' outer
//! boundary, 1 inside. Under any uniform F every element has F_e = F, and the force on a node is
//! −P(F) Σ_e A_e ∇N_a^e, which vanishes at every node the mesh surrounds (corners included):
//! no ghost forces. The forces are −∂E/∂u by construction. Masses are lumped, ρ Σ_e A_e / 3.
//!
//! What the module gives (LAMMPS computes the atoms' full-weight forces):
//! - the seam elements' energy and forces on atoms and PD points ([`Seam::element_forces`]);
//! - the bonds whose weight is below 1 and the force of the part LAMMPS must not count,
//!   computed in Rust from the same analytic potential ([`Seam::subtract_forces`]);
//! - lumped areas and masses of the seam's nodes ([`Seam::own_area`], [`Seam::seam_area`],
//!   [`Seam::lumped_mass`]);
//! - the M mesh of a PD point set ([`macro_mesh`]).
//!
//! The layout (which atoms are A ∪ T, which PD points are M) is the scene's
//! (`scene::Geometry`); the seam takes any such sets.
//!
//! Vectors are `[f64; 3]` with z unused (dimension 2); periodic axes (x, y) are optional.

use std::collections::{HashMap, HashSet};

use crate::lattice::{Lattice, LatticeKind};
use crate::material::{AnalyticPotential, PairPotential};
use crate::peridynamics::CauchyBorn;
use crate::tensor::{dot, V3};

pub use super::simplex::{CbTriangles, Inverted, Triangle};

const SQRT3: f64 = 1.732_050_807_568_877_2;

/// Why a seam or mesh cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum SeamError {
    #[error("site {index} at {x:?} is not on the triangular lattice of spacing {spacing} Å through the first site")]
    OffLattice { index: usize, x: V3, spacing: f64 },
    #[error("sites {0} and {1} coincide")]
    Duplicate(usize, usize),
    #[error("periodic length {length} Å along axis {axis} is not a whole (even, along y) number of the lattice's periods")]
    Period { axis: usize, length: f64 },
    #[error(transparent)]
    Inverted(#[from] Inverted),
    #[error("the boundary of the {side} touches itself at {x:?}: the region must be bounded by simple loops")]
    Pinched { side: &'static str, x: V3 },
    #[error("no boundary of the atoms faces the PD points across a gap narrower than the super-lattice spacing")]
    NoFacingBoundary,
    #[error("the seam cannot be zipped near {x:?}: neither candidate triangle is counter-clockwise")]
    Zip { x: V3 },
    #[error("the mesh does not close around the node at {x:?}: its angles sum to {turns} turns (a gap, an overlap, or a node on a free edge; give at least two atom rows and two PD rings)")]
    NotClosed { x: V3, turns: f64 },
    #[error("the mesh is not conforming at the edge {a:?} – {b:?} (used {count} times in one direction)")]
    NotConforming { a: V3, b: V3, count: usize },
    #[error("the pair potential reaches {cutoff} Å = {ratio:.3} a0: the seam is exact for nearest neighbours only (a0 < cutoff < √3 a0)")]
    NotNearestNeighbour { cutoff: f64, ratio: f64 },
}

/// Nearest image of `d` on the periodic axes (`periodic[k]` = 0: free).
#[inline]
pub(crate) fn wrap(periodic: [f64; 2], mut d: V3) -> V3 {
    for k in 0..2 {
        let l = periodic[k];
        if l > 0.0 {
            d[k] -= l * (d[k] / l).round();
        }
    }
    d
}

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross2(a: V3, b: V3) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// Sites of a triangular lattice (rows along x, spacing `s`) indexed by integer keys
/// (2x/s, 2y/(√3 s)) relative to the first site: nearest neighbours are the key offsets
/// (±2, 0), (±1, ±1).
struct SiteIndex {
    keys: Vec<(i64, i64)>,
    map: HashMap<(i64, i64), usize>,
    /// Key periods (0: free).
    period: [i64; 2],
}

/// Key offsets of the three bond directions e1 = (s, 0), e2 = (s/2, √3 s/2), e2 − e1.
const E1: (i64, i64) = (2, 0);
const E2: (i64, i64) = (1, 1);
const E3: (i64, i64) = (-1, 1);

impl SiteIndex {
    fn new(x: &[V3], s: f64, periodic: [f64; 2]) -> Result<Self, SeamError> {
        let mut period = [0i64; 2];
        for (axis, unit) in [(0, 0.5 * s), (1, 0.5 * SQRT3 * s)] {
            let l = periodic[axis];
            if l > 0.0 {
                let p = l / unit;
                let r = p.round();
                if (p - r).abs() > 1e-6 || r < 6.0 || (axis == 0 && r as i64 % 2 != 0) || (axis == 1 && r as i64 % 2 != 0) {
                    return Err(SeamError::Period { axis, length: l });
                }
                period[axis] = r as i64;
            }
        }
        let origin = x.first().copied().unwrap_or([0.0; 3]);
        let (mut keys, mut map) = (Vec::with_capacity(x.len()), HashMap::with_capacity(x.len()));
        for (index, p) in x.iter().enumerate() {
            let d = sub(*p, origin);
            let (fx, fy) = (2.0 * d[0] / s, 2.0 * d[1] / (SQRT3 * s));
            let (kx, ky) = (fx.round(), fy.round());
            if (fx - kx).abs() > 1e-6 || (fy - ky).abs() > 1e-6 || (kx as i64 - ky as i64).rem_euclid(2) != 0 {
                return Err(SeamError::OffLattice { index, x: *p, spacing: s });
            }
            let key = Self::wrap_key(period, (kx as i64, ky as i64));
            if let Some(&other) = map.get(&key) {
                return Err(SeamError::Duplicate(other, index));
            }
            map.insert(key, index);
            keys.push(key);
        }
        Ok(SiteIndex { keys, map, period })
    }

    fn wrap_key(period: [i64; 2], (mut kx, mut ky): (i64, i64)) -> (i64, i64) {
        if period[1] > 0 {
            // Shifting by a y-period of an even number of rows keeps the x-key's parity.
            ky = ky.rem_euclid(period[1]);
        }
        if period[0] > 0 {
            kx = kx.rem_euclid(period[0]);
        }
        (kx, ky)
    }

    fn get(&self, a: usize, off: (i64, i64)) -> Option<usize> {
        let k = self.keys[a];
        self.map.get(&Self::wrap_key(self.period, (k.0 + off.0, k.1 + off.1))).copied()
    }

    /// Every elementary triangle with all three vertices present, counter-clockwise, once:
    /// "up" (X, X + e1, X + e2) and "down" (X, X + e2, X + e2 − e1).
    fn triangles(&self) -> Vec<[usize; 3]> {
        let mut out = Vec::new();
        for a in 0..self.keys.len() {
            if let (Some(b), Some(c)) = (self.get(a, E1), self.get(a, E2)) {
                out.push([a, b, c]);
            }
            if let (Some(b), Some(c)) = (self.get(a, E2), self.get(a, E3)) {
                out.push([a, b, c]);
            }
        }
        out
    }

    /// Every nearest-neighbour pair, once.
    fn bonds(&self) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for a in 0..self.keys.len() {
            for off in [E1, E2, E3] {
                if let Some(b) = self.get(a, off) {
                    out.push((a, b));
                }
            }
        }
        out
    }
}

/// A lattice line among a set of sites: its sites in order along bond direction `direction`
/// (0: e1, 1: e2, 2: e2 − e1), maximal (no site of the set just before the first or after the
/// last), or `closed` around a periodic axis (the last site's successor is the first).
pub struct LatticeLine {
    pub points: Vec<usize>,
    pub direction: usize,
    pub closed: bool,
}

/// The lattice lines among the sites `x` (spacing `spacing`, rows along x; `periodic` as for
/// [`macro_mesh`]): every site lies on one line per direction.
pub fn lattice_lines(x: &[V3], spacing: f64, periodic: [f64; 2]) -> Result<Vec<LatticeLine>, SeamError> {
    let index = SiteIndex::new(x, spacing, periodic)?;
    let mut out = Vec::new();
    for (direction, off) in [E1, E2, E3].into_iter().enumerate() {
        let back = (-off.0, -off.1);
        let mut seen = vec![false; x.len()];
        // Open lines from their first sites, then what is left: closed loops.
        let starts: Vec<usize> = (0..x.len()).filter(|&a| index.get(a, back).is_none()).chain(0..x.len()).collect();
        for a in starts {
            if seen[a] {
                continue;
            }
            let (mut points, mut closed) = (vec![a], false);
            seen[a] = true;
            while let Some(b) = index.get(*points.last().unwrap(), off) {
                if b == a {
                    closed = true;
                    break;
                }
                seen[b] = true;
                points.push(b);
            }
            out.push(LatticeLine { points, direction, closed });
        }
    }
    Ok(out)
}

/// Counter-clockwise elementary triangles of a triangular lattice of spacing `spacing` (rows
/// along x) among the sites `x`, each once.
pub fn lattice_triangles(x: &[V3], spacing: f64, periodic: [f64; 2]) -> Result<Vec<[usize; 3]>, SeamError> {
    Ok(SiteIndex::new(x, spacing, periodic)?.triangles())
}

/// The M mesh: every elementary triangle of the PD super-lattice (spacing `spacing`) among
/// `points`, at its reference area (√3/4) h².
pub fn macro_mesh(points: &[V3], spacing: f64, periodic: [f64; 2]) -> Result<CbTriangles, SeamError> {
    let mut mesh = CbTriangles::default();
    for t in lattice_triangles(points, spacing, periodic)? {
        let e1 = wrap(periodic, sub(points[t[1]], points[t[0]]));
        let e2 = wrap(periodic, sub(points[t[2]], points[t[0]]));
        mesh.push(t, [e1, e2])?;
    }
    Ok(mesh)
}

/// A node of the seam: atom `i` of the caller's atom array or PD point `p` of its point array.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Node {
    Atom(usize),
    Point(usize),
}

/// A bond between two outer atoms whose weight w is below 1: LAMMPS counts it fully, so the
/// part (1 − w) φ(r) is subtracted.
#[derive(Debug, Clone, Copy)]
pub struct WeightedBond {
    pub i: usize,
    pub j: usize,
    /// w = ½ × (number of the atoms' lattice triangles next to the bond): ½ or 0.
    pub weight: f64,
    /// Reference bond R = X_j − X_i.
    pub r0: V3,
}

/// What a seam is built from.
pub struct SeamSpec<'a> {
    /// Reference positions of the atoms of T's outer rows: every atom within about three
    /// atom rows of the boundary (e.g. within 1.6 h of M's points; the atoms' boundary sits
    /// 0.6–0.7 h from M's first ring). All of A ∪ T works too. T's outer *cells* alone do not
    /// suffice where T's edge is a staircase of tiles (the sides of the paper's rectangle).
    pub atoms: &'a [V3],
    /// PD points of M's first rings (at least two rings; all of M works too).
    pub points: &'a [V3],
    /// Lattice constant (nearest-neighbour distance) and PD super-lattice spacing (Å).
    pub a0: f64,
    pub spacing: f64,
    /// The pair potential LAMMPS uses (nearest neighbours only).
    pub potential: AnalyticPotential,
    /// Mass of one atom (g/mol): the density is m / Ω₀.
    pub mass: f64,
    /// Periodic lengths along x and y (0: free).
    pub periodic: [f64; 2],
}

/// The built join.
pub struct Seam {
    /// Seam nodes (local index → caller's atom or point).
    pub nodes: Vec<Node>,
    /// The seam triangles over the local node indices.
    pub elements: CbTriangles,
    /// Bonds between outer atoms with weight below 1.
    pub bonds: Vec<WeightedBond>,
    /// Per seam node: lumped area from its own region's triangles (the atoms' lattice
    /// triangles or M's super-lattice triangles), and from the seam's (Å²).
    pub own_area: Vec<f64>,
    pub seam_area: Vec<f64>,
    /// Mass per reference area, m/Ω₀ (g/mol/Å²).
    pub density: f64,
    /// Each zipped pair of loops: the atoms' boundary (atoms) and M's facing boundary (points).
    pub loops: Vec<(Vec<usize>, Vec<usize>)>,
    material: CauchyBorn,
    potential: Box<dyn PairPotential>,
    periodic: [f64; 2],
}

/// Boundary loops (vertex lists), and the number of triangles at each edge (min, max).
type Loops = (Vec<Vec<usize>>, HashMap<(usize, usize), usize>);

/// Oriented boundary loops of a set of counter-clockwise triangles (region on the left).
fn boundary_loops(triangles: &[[usize; 3]], x: &[V3], side: &'static str) -> Result<Loops, SeamError> {
    let mut count: HashMap<(usize, usize), usize> = HashMap::new();
    for t in triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            *count.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    let mut next: HashMap<usize, usize> = HashMap::new();
    for t in triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            if count[&(a.min(b), a.max(b))] == 1 && next.insert(a, b).is_some() {
                return Err(SeamError::Pinched { side, x: x[a] });
            }
        }
    }
    let mut starts: Vec<usize> = next.keys().copied().collect();
    starts.sort_unstable();
    let mut seen = HashSet::new();
    let mut loops = Vec::new();
    for s in starts {
        if seen.contains(&s) {
            continue;
        }
        let mut lp = vec![s];
        seen.insert(s);
        let mut a = next[&s];
        while a != s {
            if !seen.insert(a) {
                return Err(SeamError::Pinched { side, x: x[a] });
            }
            lp.push(a);
            a = *next.get(&a).ok_or(SeamError::Pinched { side, x: x[a] })?;
        }
        loops.push(lp);
    }
    Ok((loops, count))
}

impl Seam {
    /// Builds the join: the atoms' lattice triangles and M's super-lattice triangles, their
    /// boundary loops, each atom loop zipped to the M loop facing it, the weights of the outer
    /// bonds, and the lumped areas. Every seam node is checked to be closed (its angles in the
    /// own and seam triangles sum to one turn) and every seam edge to be shared conformingly.
    pub fn build(spec: &SeamSpec) -> Result<Seam, SeamError> {
        let (a0, h, per) = (spec.a0, spec.spacing, spec.periodic);
        let potential = spec.potential.build();
        let cutoff = potential.cutoff();
        if !(cutoff > a0 * (1.0 + 1e-9) && cutoff < SQRT3 * a0) {
            return Err(SeamError::NotNearestNeighbour { cutoff, ratio: cutoff / a0 });
        }
        let lattice = Lattice::new(LatticeKind::Triangular, a0);
        let material = CauchyBorn::new(spec.potential.build(), &lattice);
        let density = spec.mass / lattice.site_volume();
        let (xa, xp) = (spec.atoms, spec.points);
        let atoms = SiteIndex::new(xa, a0, per)?;
        let points = SiteIndex::new(xp, h, per)?;
        let (ta, tp) = (atoms.triangles(), points.triangles());
        let (atom_loops, atom_edges) = boundary_loops(&ta, xa, "atoms' triangles")?;
        let (point_loops, _) = boundary_loops(&tp, xp, "PD super-lattice triangles")?;

        // Pair each atom loop with the M loop facing it: mutual nearest (mean distance of one
        // loop's vertices to the other's nearest vertex), across a gap narrower than h.
        let dist = |la: &[usize], lp: &[usize]| {
            la.iter()
                .map(|&i| {
                    lp.iter().map(|&p| dot(wrap(per, sub(xp[p], xa[i])), wrap(per, sub(xp[p], xa[i])))).fold(f64::INFINITY, f64::min).sqrt()
                })
                .sum::<f64>()
                / la.len() as f64
        };
        let d: Vec<Vec<f64>> = atom_loops.iter().map(|la| point_loops.iter().map(|lp| dist(la, lp)).collect()).collect();
        let argmin = |v: &mut dyn Iterator<Item = (usize, f64)>| v.min_by(|a, b| a.1.total_cmp(&b.1)).map(|(k, _)| k);
        let mut pairs = Vec::new();
        for (ia, row) in d.iter().enumerate() {
            let Some(ip) = argmin(&mut row.iter().copied().enumerate()) else { continue };
            let back = argmin(&mut d.iter().map(|r| r[ip]).enumerate());
            if back == Some(ia) && row[ip] < h {
                pairs.push((ia, ip));
            }
        }
        if pairs.is_empty() {
            return Err(SeamError::NoFacingBoundary);
        }

        // Zip each pair. The atom loop has the atoms on its left; M's loop, reversed, runs the
        // same way round with M on its right, so (a_i, b_j, a_{i+1}) and (b_j, b_{j+1}, a_i)
        // are counter-clockwise.
        let pos = |n: Node| match n {
            Node::Atom(i) => xa[i],
            Node::Point(p) => xp[p],
        };
        let area = |t: &[Node; 3]| 0.5 * cross2(wrap(per, sub(pos(t[1]), pos(t[0]))), wrap(per, sub(pos(t[2]), pos(t[0]))));
        let len2 = |p: Node, q: Node| {
            let d = wrap(per, sub(pos(q), pos(p)));
            dot(d, d)
        };
        let mut tris: Vec<[Node; 3]> = Vec::new();
        let mut loops = Vec::new();
        for &(ia, ip) in &pairs {
            let a: Vec<Node> = atom_loops[ia].iter().map(|&i| Node::Atom(i)).collect();
            let b: Vec<Node> = point_loops[ip].iter().rev().map(|&p| Node::Point(p)).collect();
            let (n, m) = (a.len(), b.len());
            let j0 = (0..m).min_by(|&x, &y| len2(a[0], b[x]).total_cmp(&len2(a[0], b[y]))).unwrap_or(0);
            let (mut i, mut j) = (0, 0);
            let tiny = 1e-3 * a0 * a0;
            while i < n || j < m {
                let (ai, ai1) = (a[i % n], a[(i + 1) % n]);
                let (bj, bj1) = (b[(j0 + j) % m], b[(j0 + j + 1) % m]);
                let ta = (i < n).then_some([ai, bj, ai1]).filter(|t| area(t) > tiny);
                let tb = (j < m).then_some([bj, bj1, ai]).filter(|t| area(t) > tiny);
                let advance_a = match (ta, tb) {
                    (Some(_), Some(_)) => len2(ai1, bj) <= len2(ai, bj1),
                    (Some(_), None) => true,
                    (None, Some(_)) => false,
                    (None, None) => return Err(SeamError::Zip { x: pos(ai) }),
                };
                if advance_a {
                    tris.push(ta.unwrap());
                    i += 1;
                } else {
                    tris.push(tb.unwrap());
                    j += 1;
                }
            }
            loops.push((atom_loops[ia].clone(), point_loops[ip].clone()));
        }

        // Local numbering and elements.
        let mut nodes: Vec<Node> = tris.iter().flatten().copied().collect();
        nodes.sort_unstable();
        nodes.dedup();
        let local: HashMap<Node, usize> = nodes.iter().enumerate().map(|(k, n)| (*n, k)).collect();
        let mut elements = CbTriangles::default();
        for t in &tris {
            let x0 = pos(t[0]);
            elements.push(t.map(|n| local[&n]), [wrap(per, sub(pos(t[1]), x0)), wrap(per, sub(pos(t[2]), x0))])?;
        }

        // Conformity: every oriented seam edge appears once, and its reverse once, in a seam
        // triangle or as a boundary edge of the zipped loops.
        let mut oriented: HashMap<(Node, Node), usize> = HashMap::new();
        for t in &tris {
            for k in 0..3 {
                *oriented.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
            }
        }
        for (ia, ip) in &pairs {
            let la = &atom_loops[*ia];
            for k in 0..la.len() {
                *oriented.entry((Node::Atom(la[k]), Node::Atom(la[(k + 1) % la.len()]))).or_default() += 1;
            }
            let lp = &point_loops[*ip];
            for k in 0..lp.len() {
                *oriented.entry((Node::Point(lp[k]), Node::Point(lp[(k + 1) % lp.len()]))).or_default() += 1;
            }
        }
        for (&(p, q), &c) in &oriented {
            let back = oriented.get(&(q, p)).copied().unwrap_or(0);
            if c != 1 || back != 1 {
                return Err(SeamError::NotConforming { a: pos(p), b: pos(q), count: c.max(back) });
            }
        }

        // Own-region triangles per node, and closure (one full turn) at every seam node.
        let (mut own_a, mut own_p) = (vec![0usize; xa.len()], vec![0usize; xp.len()]);
        for t in &ta {
            for &k in t {
                own_a[k] += 1;
            }
        }
        for t in &tp {
            for &k in t {
                own_p[k] += 1;
            }
        }
        let (tri_a, tri_p) = (0.25 * SQRT3 * a0 * a0, 0.25 * SQRT3 * h * h);
        let mut angle = vec![0.0; nodes.len()];
        let mut seam_area = vec![0.0; nodes.len()];
        for (t, e) in tris.iter().zip(&elements.simplices) {
            for k in 0..3 {
                let (p, q, r) = (pos(t[k]), pos(t[(k + 1) % 3]), pos(t[(k + 2) % 3]));
                let (u, v) = (wrap(per, sub(q, p)), wrap(per, sub(r, p)));
                angle[local[&t[k]]] += cross2(u, v).atan2(dot(u, v));
                seam_area[local[&t[k]]] += e.volume / 3.0;
            }
        }
        let mut own_area = vec![0.0; nodes.len()];
        for (k, n) in nodes.iter().enumerate() {
            let (count, a) = match *n {
                Node::Atom(i) => (own_a[i], tri_a),
                Node::Point(p) => (own_p[p], tri_p),
            };
            own_area[k] = count as f64 * a / 3.0;
            let turns = (angle[k] + count as f64 * std::f64::consts::FRAC_PI_3) / std::f64::consts::TAU;
            if (turns - 1.0).abs() > 1e-9 {
                return Err(SeamError::NotClosed { x: pos(*n), turns });
            }
        }

        // Weights of the bonds between atoms of the zipped loops: ½ × their lattice triangles.
        let on_loop: HashSet<usize> = pairs.iter().flat_map(|(ia, _)| atom_loops[*ia].iter().copied()).collect();
        let mut bonds = Vec::new();
        for (i, j) in atoms.bonds() {
            if on_loop.contains(&i) && on_loop.contains(&j) {
                let n = atom_edges.get(&(i.min(j), i.max(j))).copied().unwrap_or(0);
                if n < 2 {
                    bonds.push(WeightedBond { i, j, weight: 0.5 * n as f64, r0: wrap(per, sub(xa[j], xa[i])) });
                }
            }
        }

        Ok(Seam { nodes, elements, bonds, own_area, seam_area, density, loops, material, potential, periodic: per })
    }

    /// The Cauchy–Born material of the seam (and of the M mesh): W, P of Eqs. 21, 22.
    pub fn material(&self) -> &CauchyBorn {
        &self.material
    }

    /// The pair potential (the analytic form of LAMMPS's).
    pub fn potential(&self) -> &dyn PairPotential {
        self.potential.as_ref()
    }

    /// Periodic lengths the seam was built with.
    pub fn periodic(&self) -> [f64; 2] {
        self.periodic
    }

    /// Lumped mass of seam node `k`: ρ (own + seam area), i.e. ρ Σ_e A_e / 3 over every
    /// triangle at the node (m for an atom inside the atoms' mesh, 9m for a point inside M's).
    pub fn lumped_mass(&self, k: usize) -> f64 {
        self.density * (self.own_area[k] + self.seam_area[k])
    }

    /// The seam nodes' displacements gathered from the caller's arrays.
    fn gather(&self, u_atoms: &[V3], u_points: &[V3]) -> Vec<V3> {
        self.nodes
            .iter()
            .map(|n| match *n {
                Node::Atom(i) => u_atoms[i],
                Node::Point(p) => u_points[p],
            })
            .collect()
    }

    /// Energy of the seam triangles, Σ A_e (W(F_e) − W(I)), and their forces added to
    /// `f_atoms` (on top of LAMMPS's) and `f_points` (on top of M's).
    pub fn element_forces(&self, u_atoms: &[V3], u_points: &[V3], f_atoms: &mut [V3], f_points: &mut [V3]) -> f64 {
        self.element_part(u_atoms, u_points, f_atoms, f_points, true)
    }

    fn element_part(&self, u_atoms: &[V3], u_points: &[V3], f_atoms: &mut [V3], f_points: &mut [V3], with_energy: bool) -> f64 {
        let u = self.gather(u_atoms, u_points);
        let mut f = vec![[0.0; 3]; u.len()];
        let e = self.elements.accumulate(&self.material, &u, &mut f, with_energy);
        for (n, fk) in self.nodes.iter().zip(&f) {
            let dst = match *n {
                Node::Atom(i) => &mut f_atoms[i],
                Node::Point(p) => &mut f_points[p],
            };
            for k in 0..2 {
                dst[k] += fk[k];
            }
        }
        e
    }

    /// The part of LAMMPS's full-weight bonds that the join does not count:
    /// energy −Σ (1 − w_b)(φ(r_b) − φ(|R_b|)), and its forces added to `f_atoms`
    /// (f_i = −(1 − w) φ'(r) r̂, r̂ from i to j).
    pub fn subtract_forces(&self, u_atoms: &[V3], f_atoms: &mut [V3]) -> f64 {
        self.subtract_part(u_atoms, f_atoms, true)
    }

    fn subtract_part(&self, u_atoms: &[V3], f_atoms: &mut [V3], with_energy: bool) -> f64 {
        let mut e = 0.0;
        for b in &self.bonds {
            let c = 1.0 - b.weight;
            let du = sub(u_atoms[b.j], u_atoms[b.i]);
            let r = [b.r0[0] + du[0], b.r0[1] + du[1], 0.0];
            let (len, len0) = (dot(r, r).sqrt(), dot(b.r0, b.r0).sqrt());
            let dr = (2.0 * dot(b.r0, du) + dot(du, du)) / (len + len0);
            if with_energy {
                e -= c * self.potential.energy_delta(len0, dr);
            }
            let t = c * self.potential.d1(len) / len;
            for k in 0..2 {
                f_atoms[b.i][k] -= t * r[k];
                f_atoms[b.j][k] += t * r[k];
            }
        }
        e
    }

    /// Both: the join's whole energy and forces on top of LAMMPS's (atoms) and M's (points).
    pub fn energy_forces(&self, u_atoms: &[V3], u_points: &[V3], f_atoms: &mut [V3], f_points: &mut [V3]) -> f64 {
        self.forces(u_atoms, u_points, f_atoms, f_points, true)
    }

    /// The join's forces, and its energy only `with_energy` (else 0): the step's path.
    pub fn forces(&self, u_atoms: &[V3], u_points: &[V3], f_atoms: &mut [V3], f_points: &mut [V3], with_energy: bool) -> f64 {
        self.element_part(u_atoms, u_points, f_atoms, f_points, with_energy) + self.subtract_part(u_atoms, f_atoms, with_energy)
    }

    /// The join's energy alone (a diagnostic; also what the forces are the derivative of).
    pub fn energy(&self, u_atoms: &[V3], u_points: &[V3]) -> f64 {
        let mut scratch_a = vec![[0.0; 3]; u_atoms.len()];
        let mut scratch_p = vec![[0.0; 3]; u_points.len()];
        self.energy_forces(u_atoms, u_points, &mut scratch_a, &mut scratch_p)
    }

    /// Smallest interior angle of the seam triangles (degrees): its quality.
    pub fn min_angle(&self) -> f64 {
        let mut min = f64::INFINITY;
        for t in &self.elements.simplices {
            for k in 0..3 {
                let (g1, g2) = (t.grad[(k + 1) % 3], t.grad[(k + 2) % 3]);
                // The angle at node k is π minus the angle between the gradients of the other two
                // shape functions (each is normal to the opposite edge, pointing inwards).
                let c = (g1[0] * g2[0] + g1[1] * g2[1]) / ((g1[0] * g1[0] + g1[1] * g1[1]) * (g2[0] * g2[0] + g2[1] * g2[1])).sqrt();
                min = min.min(180.0 - c.clamp(-1.0, 1.0).acos().to_degrees());
            }
        }
        min
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::Morse;

    const A0: f64 = 2.878;

    fn morse() -> AnalyticPotential {
        AnalyticPotential::Morse { d: 0.0965, a: 2.71, r0: A0, cutoff: 1.5 * A0 }
    }

    /// Section 1 of docs/join2d.md: a lattice triangle's A W(F) is half the energy of its three
    /// bonds, for any displacement of its vertices (strains up to a few %), up and down.
    #[test]
    fn a_lattice_triangle_is_its_half_weight_bonds() {
        let pot = Morse { d: 0.0965, a: 2.71, r0: A0, cutoff: 1.5 * A0 };
        let cb = CauchyBorn::new(morse().build(), &Lattice::new(LatticeKind::Triangular, A0));
        let s3 = 0.5 * SQRT3 * A0;
        for x in [[[0.0, 0.0, 0.0], [A0, 0.0, 0.0], [0.5 * A0, s3, 0.0]], [[0.0, 0.0, 0.0], [0.5 * A0, s3, 0.0], [-0.5 * A0, s3, 0.0]]] {
            for u in [[[0.01, -0.02, 0.0], [-0.03, 0.05, 0.0], [0.02, 0.04, 0.0]], [[0.1, 0.0, 0.0], [0.0, -0.08, 0.0], [-0.05, 0.03, 0.0]]]
            {
                let mut t = CbTriangles::default();
                t.push([0, 1, 2], [sub(x[1], x[0]), sub(x[2], x[0])]).unwrap();
                let e = t.energy(&cb, &u);
                let half: f64 = (0..3)
                    .map(|k| {
                        let (i, j) = (k, (k + 1) % 3);
                        let r = [x[j][0] + u[j][0] - x[i][0] - u[i][0], x[j][1] + u[j][1] - x[i][1] - u[i][1], 0.0];
                        0.5 * (pot.energy(dot(r, r).sqrt()) - pot.energy(A0))
                    })
                    .sum();
                assert!((e - half).abs() < 1e-13 * half.abs().max(1e-6), "{e:e} vs {half:e}");
            }
        }
    }

    #[test]
    fn refuses_clockwise_triangles_and_longer_range_potentials() {
        let mut t = CbTriangles::default();
        assert!(t.push([0, 1, 2], [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]).is_err());
        let x = [[0.0; 3]];
        let spec = SeamSpec {
            atoms: &x,
            points: &x,
            a0: A0,
            spacing: 3.0 * A0,
            potential: AnalyticPotential::Morse { d: 0.0965, a: 2.71, r0: A0, cutoff: 2.0 * A0 },
            mass: 26.98,
            periodic: [0.0; 2],
        };
        assert!(matches!(Seam::build(&spec), Err(SeamError::NotNearestNeighbour { .. })));
    }
}
