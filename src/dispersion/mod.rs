//! M's dispersion in 3-D against the lattice's (issue 26, "M in 3-D"; docs/dispersion3d.md):
//! ω(k) along `[100]`, `[110]` and `[111]`, the longitudinal and both transverse branches, of the
//! lattice, of the Cauchy–Born PD body on a simple-cubic grid and of the Cauchy–Born Kuhn
//! tetrahedral mesh over the same grid.
//!
//! Every model here is translation invariant and centrosymmetric, so its linearised equations
//! are its force constants Φ(R) = −∂f_R/∂u_0 (the force on the site or point at R when the one
//! at 0 moves), Φ(R) = Φ(−R) = Φ(R)ᵀ, and a plane wave u_R = e cos(k·R − ωt) solves them when
//! m ω² e = D(k) e with the real symmetric
//!
//!   m D(k) = Σ_{R ≠ 0} Φ(R) (cos k·R − 1),
//!
//! the self term Φ(0) = −Σ_{R ≠ 0} Φ(R) written in (translation invariance), so that D(0) = 0
//! exactly and D at long waves keeps its digits (cos x − 1 = −2 sin²(x/2)). The lattice's Φ
//! comes from the pair potential ([`lattice::pair`]) or from LAMMPS's forces under finite
//! displacements of one atom ([`lattice::lammps`]); M's from finite differences of its own
//! forces on a periodic grid ([`continuum`]).

pub mod continuum;
pub mod lattice;
pub mod report;

use crate::tensor::{dot, symmetric_eigen, M3, V3, ZERO};
use crate::units::FTM2V;

/// A model's force constants: Φ(R) (eV/Å²) for every R ≠ 0 it couples, and the mass (g/mol)
/// and volume (Å³) of its site or point.
#[derive(Debug, Clone)]
pub struct ForceConstants {
    pub terms: Vec<(V3, M3)>,
    pub mass: f64,
    pub volume: f64,
}

impl ForceConstants {
    /// D(k) (ps⁻²) of the [module](self)'s formula.
    pub fn dynamical(&self, k: V3) -> M3 {
        let mut d = ZERO;
        for (r, phi) in &self.terms {
            let w = -2.0 * (0.5 * dot(k, *r)).sin().powi(2) * FTM2V / self.mass;
            for i in 0..3 {
                for j in 0..3 {
                    d[i][j] += w * phi[i][j];
                }
            }
        }
        d
    }

    /// ω (rad/ps) of the three branches at k ≠ 0, as [`BRANCHES`] orders them: the mode
    /// polarised closest to k̂ (longitudinal), then the other two ascending. An unstable mode
    /// (ω² < 0) is given as −√(−ω²).
    pub fn branches(&self, k: V3) -> [f64; 3] {
        let (w2, e) = symmetric_eigen(&self.dynamical(k));
        let khat = k.map(|c| c / dot(k, k).sqrt());
        let l = (0..3).max_by(|&a, &b| dot(e[a], khat).abs().total_cmp(&dot(e[b], khat).abs())).expect("three modes");
        let t: Vec<usize> = (0..3).filter(|&i| i != l).collect();
        let omega = |w2: f64| w2.signum() * w2.abs().sqrt();
        [omega(w2[l]), omega(w2[t[0]]), omega(w2[t[1]])]
    }
}

/// The branches' names: longitudinal, the slower and the faster transverse one. Along `[100]` and
/// `[111]` the cubic lattice's two transverse branches are one; along `[110]` T1 is polarised along
/// `[1̄10]` (ρc² = (C11 − C12)/2 at long waves) and T2 along `[001]` (C44) when C11 − C12 < 2 C44,
/// as for Cu and nearest-neighbour fcc.
pub const BRANCHES: [&str; 3] = ["L", "T1", "T2"];

/// A direction of propagation, given by its Miller indices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    X100,
    X110,
    X111,
}

impl Direction {
    pub const ALL: [Direction; 3] = [Direction::X100, Direction::X110, Direction::X111];

    pub fn name(self) -> &'static str {
        match self {
            Direction::X100 => "[100]",
            Direction::X110 => "[110]",
            Direction::X111 => "[111]",
        }
    }

    fn indices(self) -> V3 {
        match self {
            Direction::X100 => [1.0, 0.0, 0.0],
            Direction::X110 => [1.0, 1.0, 0.0],
            Direction::X111 => [1.0, 1.0, 1.0],
        }
    }

    /// The unit vector along the direction.
    pub fn unit(self) -> V3 {
        let n = self.indices();
        n.map(|c| c / dot(n, n).sqrt())
    }

    /// |k| h at the edge of a simple-cubic grid's Brillouin zone along the direction: the X,
    /// M and R points (π, 0, 0), (π, π, 0), (π, π, π)/h.
    pub fn zone_edge(self) -> f64 {
        std::f64::consts::PI * dot(self.indices(), self.indices()).sqrt()
    }

    /// ρc² at long waves of the branches (as [`BRANCHES`] orders them) of a cubic crystal of
    /// elastic constants C11, C12, C44 with the residual stress σ I: the acoustic tensor
    /// (C_ijkl + σ δ_ik δ_jl) n_j n_l's eigenvalues, the transverse two ascending.
    pub fn long_wave(self, [c11, c12, c44]: [f64; 3], sigma: f64) -> [f64; 3] {
        let (l, t1, t2) = match self {
            Direction::X100 => (c11, c44, c44),
            Direction::X110 => {
                let (a, b) = ((c11 - c12) / 2.0, c44);
                ((c11 + c12 + 2.0 * c44) / 2.0, a.min(b), a.max(b))
            }
            Direction::X111 => ((c11 + 2.0 * c12 + 4.0 * c44) / 3.0, (c11 - c12 + c44) / 3.0, (c11 - c12 + c44) / 3.0),
        };
        [l, t1, t2].map(|c| c + sigma)
    }
}

/// ρc² (eV/Å³) of each branch of `fc` at the long wave k = `k` n̂ along `direction`: ρ ω²/k²
/// with ρ the model's mass over its volume.
pub fn long_wave_moduli(fc: &ForceConstants, direction: Direction, k: f64) -> [f64; 3] {
    fc.branches(direction.unit().map(|c| c * k)).map(|w| w.signum() * w * w / (k * k) * fc.mass / fc.volume / FTM2V)
}

/// M's two models on one grid of spacing h = `cells` conventional cubes.
pub struct Grid {
    pub cells: usize,
    pub spacing: f64,
    pub pd: ForceConstants,
    pub mesh: ForceConstants,
}

/// Everything the report needs: the lattice's force constants from LAMMPS, the pair
/// potential's when the scene has an analytic one, M's on each grid, and LAMMPS's elastic
/// constants [C11, C12, C44] and residual stress σ (eV/Å³) on the scene's periodic cell, and the
/// cube edge a (Å).
pub struct Measured {
    pub scene: String,
    pub cube: f64,
    pub lattice: ForceConstants,
    pub analytic: Option<ForceConstants>,
    pub grids: Vec<Grid>,
    pub constants: [f64; 3],
    pub stress: f64,
}

/// Measures the scene's lattice and M on grids of `cells` conventional cubes per spacing (M's
/// PD body with the scene's `[peridynamics]`, the mesh, both of the scene's Cauchy–Born material).
pub fn measure(scene: &crate::scene::Scene, cells: &[usize]) -> anyhow::Result<Measured> {
    use crate::material::lammps_cell::LammpsCell;
    let crystal = scene.crystal();
    let lat = crate::lattice::Lattice::new(crystal.kind, crystal.a0);
    let mass = scene.mass();
    let lattice = lattice::lammps(&crystal, mass, lat.site_volume())?;
    let analytic = scene.material.analytic.map(|a| lattice::pair(&lat, a.build().as_ref(), mass));
    let mut cell = LammpsCell::new(&crystal, LammpsCell::reach(&crystal))?;
    let c = crate::material::table::direct_elastic_constants(&mut cell, 3, crate::material::table::DIRECT_STEP)?;
    let (_, p0) = cell.evaluate(&crate::tensor::IDENTITY)?;
    let density = mass / lat.site_volume();
    let cube = crystal.kind.lammps_constant(crystal.a0);
    let mut grids = Vec::new();
    for &n in cells {
        let h = n as f64 * cube;
        let material = || crate::run::macro_body::macro_material(scene, &lat);
        let pd = continuum::pd(material()?, &scene.peridynamics, h, density)?;
        let mesh = continuum::mesh(material()?.as_ref(), h, density);
        grids.push(Grid { cells: n, spacing: h, pd, mesh });
    }
    Ok(Measured {
        scene: scene.name.clone(),
        cube,
        lattice,
        analytic,
        grids,
        constants: [c[0][0], c[0][1], c[3][3]],
        stress: (p0[0][0] + p0[1][1] + p0[2][2]) / 3.0,
    })
}
