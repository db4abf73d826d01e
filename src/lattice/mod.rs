//! Lattices of the scenes: the chain (1-D), the triangular lattice (2-D, the basal plane of hcp)
//! and the cubic crystals of LAMMPS's `lattice` command, sc, bcc and fcc (3-D), each a Bravais
//! lattice with nearest-neighbour distance `a0`. Sites are given by integer coordinates n in the
//! primitive basis: X = Σ_d n_d a_d. Diamond (fcc with a two-atom motif) is for the Cauchy–Born
//! table only (`peribridge material`): a scene's sites and PD grids are Bravais. An [`Ordering`]
//! puts several species on the sites of a Bravais lattice (L1₂ on fcc, B2 on bcc): the positions
//! stay the lattice's, each site gets an atom type.

use serde::{Deserialize, Serialize};

/// The kind of lattice of a scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LatticeKind {
    Chain,
    Triangular,
    /// Simple cubic: a0 is the cube edge.
    Sc,
    /// Body-centred cubic (Fe, W, Mo): a0 = √3/2 of the cube edge.
    Bcc,
    /// Face-centred cubic (Al, Cu, Ni): a0 = 1/√2 of the cube edge.
    Fcc,
    /// Diamond cubic (Si, C, Ge): fcc with a motif of two atoms, a0 = √3/4 of the cube edge.
    Diamond,
}

/// The scene's own word for the lattice (`kind = "fcc"`), for messages.
impl std::fmt::Display for LatticeKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            LatticeKind::Chain => "chain",
            LatticeKind::Triangular => "triangular",
            LatticeKind::Sc => "sc",
            LatticeKind::Bcc => "bcc",
            LatticeKind::Fcc => "fcc",
            LatticeKind::Diamond => "diamond",
        })
    }
}

impl LatticeKind {
    /// Every kind, in the order messages list them.
    pub const ALL: [LatticeKind; 6] =
        [LatticeKind::Chain, LatticeKind::Triangular, LatticeKind::Sc, LatticeKind::Bcc, LatticeKind::Fcc, LatticeKind::Diamond];

    /// Whether every site is a lattice point (no motif, so no internal relaxation).
    pub fn is_bravais(self) -> bool {
        self != LatticeKind::Diamond
    }

    /// The Bravais kinds, for messages: `chain, triangular, sc, bcc, fcc`.
    pub fn bravais_names() -> String {
        Self::ALL.iter().filter(|k| k.is_bravais()).map(ToString::to_string).collect::<Vec<_>>().join(", ")
    }

    /// Whether LAMMPS's `lattice` scale of the kind is the edge of its conventional cube.
    pub fn is_cubic(self) -> bool {
        !matches!(self, LatticeKind::Chain | LatticeKind::Triangular)
    }

    /// LAMMPS's `lattice` scale over the nearest-neighbour distance: the cube edge of sc (1),
    /// bcc (2/√3), fcc (√2) and diamond (4/√3); the spacing itself for the chain and the
    /// triangular lattice (`hex`).
    pub fn constant_per_a0(self) -> f64 {
        match self {
            LatticeKind::Chain | LatticeKind::Triangular | LatticeKind::Sc => 1.0,
            LatticeKind::Bcc => 2.0 / 3f64.sqrt(),
            LatticeKind::Fcc => std::f64::consts::SQRT_2,
            LatticeKind::Diamond => 4.0 / 3f64.sqrt(),
        }
    }

    /// The LAMMPS `lattice` constant of the lattice with nearest-neighbour distance `a0`.
    pub fn lammps_constant(self, a0: f64) -> f64 {
        a0 * self.constant_per_a0()
    }
}

/// How the species of an ordered alloy sit on a lattice's sites (`lattice.ordering`). The site
/// at the origin is a cube corner; the atom types are those of `pair_coeff`'s element list, in
/// order (`Co Al`: type 1 Co, type 2 Al).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Ordering {
    /// L1₂ (Cu₃Au, Ni₃Al) on fcc: type 1, the majority, on the cube's face centres, and type 2
    /// on its corners (every cube coordinate an even multiple of half the cube edge).
    L12,
    /// B2 (CsCl: CoAl, NiAl, FeAl) on bcc: type 1 on the cube's corners (the site at the
    /// origin among them), type 2 on its body centres. LAMMPS's `lattice bcc` with
    /// `create_atoms 1 box basis 2 2` builds the same.
    B2,
}

/// The scene's own word for the ordering (`ordering = "b2"`), for messages.
impl std::fmt::Display for Ordering {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Ordering::L12 => "l12",
            Ordering::B2 => "b2",
        })
    }
}

impl Ordering {
    /// Every ordering, in the order messages list them.
    pub const ALL: [Ordering; 2] = [Ordering::L12, Ordering::B2];

    /// The lattice the ordering is defined on.
    pub fn lattice(self) -> LatticeKind {
        match self {
            Ordering::L12 => LatticeKind::Fcc,
            Ordering::B2 => LatticeKind::Bcc,
        }
    }

    /// Where its species sit, in words: `fcc: type 1 on the cube's face centres, …`.
    pub fn placement(self) -> String {
        let sites = match self {
            Ordering::L12 => "type 1 on the cube's face centres, type 2 on its corners",
            Ordering::B2 => "type 1 on the cube's corners, type 2 on its body centres",
        };
        format!("{}: {sites}", self.lattice())
    }

    /// How many species (atom types) it places.
    pub fn species(self) -> usize {
        match self {
            Ordering::L12 | Ordering::B2 => 2,
        }
    }

    /// The fraction of the sites that each type takes, by type.
    pub fn fractions(self) -> Vec<f64> {
        match self {
            Ordering::L12 => vec![0.75, 0.25],
            Ordering::B2 => vec![0.5, 0.5],
        }
    }

    /// Period of the pattern along every primitive axis, in primitive vectors.
    pub fn period(self) -> i64 {
        match self {
            Ordering::L12 | Ordering::B2 => 2,
        }
    }

    /// The atom type (1-based) of the site with primitive coordinates `n`. On fcc the cube
    /// coordinates in half cube edges are (n₂ + n₃, n₁ + n₃, n₁ + n₂): all even, a corner,
    /// exactly when n₁, n₂ and n₃ have one parity. On bcc they are (−n₁ + n₂ + n₃,
    /// n₁ − n₂ + n₃, n₁ + n₂ − n₃), each of the parity of n₁ + n₂ + n₃: a corner when it is even.
    pub fn site_type(self, n: [i64; 3]) -> i32 {
        match self {
            Ordering::L12 => {
                let p = n.map(|k| k.rem_euclid(2));
                if p[0] == p[1] && p[1] == p[2] {
                    2
                } else {
                    1
                }
            }
            Ordering::B2 => 1 + (n[0] + n[1] + n[2]).rem_euclid(2) as i32,
        }
    }
}

/// A Bravais lattice: its dimension and primitive vectors.
#[derive(Debug, Clone, PartialEq)]
pub struct Lattice {
    pub kind: LatticeKind,
    pub a0: f64,
    /// Primitive vectors a_1..a_dim (unused rows are zero).
    pub basis: [[f64; 3]; 3],
}

impl Lattice {
    pub fn new(kind: LatticeKind, a0: f64) -> Self {
        let h = 3f64.sqrt() / 2.0;
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let basis = match kind {
            LatticeKind::Chain => [[a0, 0.0, 0.0], [0.0; 3], [0.0; 3]],
            LatticeKind::Triangular => [[a0, 0.0, 0.0], [0.5 * a0, h * a0, 0.0], [0.0; 3]],
            LatticeKind::Sc => [[a0, 0.0, 0.0], [0.0, a0, 0.0], [0.0, 0.0, a0]],
            // Primitive bcc vectors (c/2)(−1, 1, 1) and its permutations, c = 2 a0/√3 the cube
            // edge: |a_d| = a0, each a nearest-neighbour bond.
            LatticeKind::Bcc => {
                let b = a0 / 3f64.sqrt();
                [[-b, b, b], [b, -b, b], [b, b, -b]]
            }
            // Primitive fcc vectors with |a_d| = a0 (the nearest-neighbour distance).
            LatticeKind::Fcc => [[0.0, s * a0, s * a0], [s * a0, 0.0, s * a0], [s * a0, s * a0, 0.0]],
            // The fcc vectors of the cube edge 4 a0/√3: |a_d| = (4/√6) a0.
            LatticeKind::Diamond => {
                let c = 2.0 * a0 / 3f64.sqrt();
                [[0.0, c, c], [c, 0.0, c], [c, c, 0.0]]
            }
        };
        Lattice { kind, a0, basis }
    }

    /// The chain's witness, for a 1-D lattice only.
    pub fn chain(&self) -> Option<Chain> {
        (self.dim() == 1).then_some(Chain(()))
    }

    /// The lattice's dimension as a type, the witness that a dimension's code takes.
    pub fn dimension(&self) -> Dimension {
        match self.dim() {
            1 => Dimension::Chain(Chain(())),
            2 => Dimension::Plane(Plane(())),
            _ => Dimension::Solid(Solid(())),
        }
    }

    /// Spatial dimension of the lattice.
    pub fn dim(&self) -> usize {
        match self.kind {
            LatticeKind::Chain => 1,
            LatticeKind::Triangular => 2,
            LatticeKind::Sc | LatticeKind::Bcc | LatticeKind::Fcc | LatticeKind::Diamond => 3,
        }
    }

    /// The atoms of one primitive cell, in primitive coordinates: the origin, and for diamond
    /// the second atom at (a₁ + a₂ + a₃)/4, i.e. (1, 1, 1) a/4.
    pub fn motif(&self) -> Vec<[f64; 3]> {
        match self.kind {
            LatticeKind::Diamond => vec![[0.0; 3], [0.25; 3]],
            _ => vec![[0.0; 3]],
        }
    }

    /// Volume (length in 1-D, area in 2-D) per site (atom).
    pub fn site_volume(&self) -> f64 {
        let [a, b, c] = self.basis;
        let cell = match self.dim() {
            1 => a[0],
            2 => (a[0] * b[1] - a[1] * b[0]).abs(),
            _ => (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0])).abs(),
        };
        cell / self.motif().len() as f64
    }

    /// Reference position of the site with integer coordinates `n`.
    pub fn position(&self, n: [i64; 3]) -> [f64; 3] {
        let mut x = [0.0; 3];
        for d in 0..self.dim() {
            for (k, xk) in x.iter_mut().enumerate() {
                *xk += n[d] as f64 * self.basis[d][k];
            }
        }
        x
    }

    /// All lattice vectors R ≠ 0 with |R| < `cutoff`: the bonds of one site (Eq. 21).
    pub fn bonds(&self, cutoff: f64) -> Vec<[f64; 3]> {
        let reach = (cutoff / self.a0 * 2.0).ceil() as i64 + 1;
        let range = |d: usize| if d < self.dim() { -reach..=reach } else { 0..=0 };
        let mut out = Vec::new();
        for i in range(0) {
            for j in range(1) {
                for k in range(2) {
                    let r = self.position([i, j, k]);
                    let len = norm(r);
                    if len > 0.0 && len < cutoff {
                        out.push(r);
                    }
                }
            }
        }
        out
    }
}

/// A lattice's dimension ([`Lattice::dimension`]): a match on it names every dimension, so a
/// solid cannot fall into the plane's code as "not a chain".
#[derive(Debug, Clone, Copy)]
pub enum Dimension {
    Chain(Chain),
    Plane(Plane),
    Solid(Solid),
}

/// A 2-D lattice in the xy plane (z is LAMMPS's periodic dummy axis), as a type: made only by
/// [`Lattice::dimension`]. The 2-D coupled run's set-up (the seam, M's triangle mesh, the
/// stadium absorber, the fields) takes it.
#[derive(Debug, Clone, Copy)]
pub struct Plane(());

impl Plane {
    /// The number of components a plane's vectors carry.
    pub fn dim(self) -> usize {
        2
    }
}

/// A 3-D lattice, as a type: made only by [`Lattice::dimension`].
#[derive(Debug, Clone, Copy)]
pub struct Solid(());

/// A 1-D lattice, the chain along x, as a type: made only by [`Lattice::chain`]. Code that
/// reads vectors by their one component along the chain (the T ↔ M interface bond, the 1-D
/// absorber, the chain's pads and profiles) takes it, so that no path for a 2-D or 3-D lattice
/// can reach that code.
#[derive(Debug, Clone, Copy)]
pub struct Chain(());

impl Chain {
    /// The component of `v` along the chain.
    pub fn along(self, v: [f64; 3]) -> f64 {
        v[0]
    }

    /// Sets the component of `v` along the chain.
    pub fn set_along(self, v: &mut [f64; 3], c: f64) {
        v[0] = c;
    }

    /// The displacement gradient H = e e_x ⊗ e_x of a uniform stretch `e` along the chain.
    pub fn stretch(self, e: f64) -> [[f64; 3]; 3] {
        let mut h = [[0.0; 3]; 3];
        h[0][0] = e;
        h
    }
}

pub fn norm(r: [f64; 3]) -> f64 {
    (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coordination_numbers() {
        // Nearest neighbours only (cutoff between the first and second shells).
        assert_eq!(Lattice::new(LatticeKind::Chain, 2.0).bonds(3.0).len(), 2);
        assert_eq!(Lattice::new(LatticeKind::Triangular, 2.0).bonds(3.0).len(), 6);
        assert_eq!(Lattice::new(LatticeKind::Fcc, 2.0).bonds(2.5).len(), 12);
        // Second shell of fcc at √2 a0 (6 sites), of the triangular lattice at √3 a0 (6).
        assert_eq!(Lattice::new(LatticeKind::Fcc, 2.0).bonds(3.0).len(), 18);
        assert_eq!(Lattice::new(LatticeKind::Triangular, 2.0).bonds(3.6).len(), 12);
        // sc: 6 at a0, 12 at √2 a0. bcc: 8 at a0, 6 at the cube edge 2a0/√3, 12 at √2 of it
        // (1.633 a0), 24 at √11/2 of it (1.915 a0).
        let (sc, bcc) = (Lattice::new(LatticeKind::Sc, 2.0), Lattice::new(LatticeKind::Bcc, 2.0));
        assert_eq!([2.1, 3.0].map(|c| sc.bonds(c).len()), [6, 18]);
        assert_eq!([2.1, 2.5, 3.5, 3.9].map(|c| bcc.bonds(c).len()), [8, 14, 26, 50]);
    }

    #[test]
    fn b2_puts_type_2_on_the_body_centres() {
        // Half the sites of a period are type 2, exactly those off the cube-corner grid (cube
        // edge 2 a0/√3), and every nearest neighbour of a site is of the other type.
        let lat = Lattice::new(LatticeKind::Bcc, 1.0);
        let edge = 2.0 / 3f64.sqrt();
        let mut count = [0; 2];
        for i in -2..2 {
            for j in -2..2 {
                for k in -2..2 {
                    let t = Ordering::B2.site_type([i, j, k]);
                    count[t as usize - 1] += 1;
                    let x = lat.position([i, j, k]);
                    let corner = x.iter().all(|c| ((c / edge).round() - c / edge).abs() < 1e-9);
                    assert_eq!(corner, t == 1, "{:?}", [i, j, k]);
                    for d in 0..3 {
                        let mut n = [i, j, k];
                        n[d] += 1;
                        assert_ne!(Ordering::B2.site_type(n), t, "the bond along a_{d} from {:?}", [i, j, k]);
                    }
                }
            }
        }
        assert_eq!(count, [32, 32]);
        assert_eq!(Ordering::B2.fractions().iter().sum::<f64>(), 1.0);
        assert_eq!(Ordering::ALL.map(|o| o.to_string()), ["l12", "b2"]);
    }

    #[test]
    fn l12_puts_the_minority_on_the_cube_corners() {
        // Over one period (8 sites) a quarter are type 2, and exactly those at cube corners:
        // positions whose cube coordinates are whole multiples of the cube edge √2 a0.
        let lat = Lattice::new(LatticeKind::Fcc, 1.0);
        let edge = 2f64.sqrt();
        let mut count = [0; 2];
        for i in -2..2 {
            for j in -2..2 {
                for k in -2..2 {
                    let t = Ordering::L12.site_type([i, j, k]);
                    count[t as usize - 1] += 1;
                    let x = lat.position([i, j, k]);
                    let corner = x.iter().all(|c| ((c / edge).round() - c / edge).abs() < 1e-9);
                    assert_eq!(corner, t == 2, "{:?}", [i, j, k]);
                }
            }
        }
        assert_eq!(count, [48, 16]);
        assert_eq!(Ordering::L12.fractions().iter().sum::<f64>(), 1.0);
    }

    #[test]
    fn site_volumes() {
        let a = 2.0f64;
        assert!((Lattice::new(LatticeKind::Triangular, a).site_volume() - a * a * 3f64.sqrt() / 2.0).abs() < 1e-12);
        // fcc: cubic constant √2 a0, 4 sites per cube.
        let cube = (2f64.sqrt() * a).powi(3);
        assert!((Lattice::new(LatticeKind::Fcc, a).site_volume() - cube / 4.0).abs() < 1e-12);
        // Atoms per cube of LAMMPS's scale (the cube edge): sc 1, bcc 2, fcc 4, diamond 8.
        for (kind, atoms) in [(LatticeKind::Sc, 1.0), (LatticeKind::Bcc, 2.0), (LatticeKind::Fcc, 4.0), (LatticeKind::Diamond, 8.0)] {
            assert!(kind.is_cubic());
            let per_cube = kind.lammps_constant(a).powi(3) / Lattice::new(kind, a).site_volume();
            assert!((per_cube - atoms).abs() < 1e-12, "{kind}: {per_cube}");
        }
        // Diamond: cube edge 4 a0/√3, 8 atoms per cube; the motif's two atoms are a0 apart.
        let d = Lattice::new(LatticeKind::Diamond, a);
        assert!((d.site_volume() - (4.0 * a / 3f64.sqrt()).powi(3) / 8.0).abs() < 1e-12);
        let m = d.motif()[1];
        let x: Vec<f64> = (0..3).map(|k| (0..3).map(|i| m[i] * d.basis[i][k]).sum()).collect();
        assert!((norm([x[0], x[1], x[2]]) - a).abs() < 1e-12);
    }
}
