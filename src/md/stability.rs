//! The MD time step's stable limit for a scene's lattice and analytic potential: velocity
//! Verlet is stable for Δt < 2/ω_max, ω_max the top of the harmonic lattice's phonon spectrum.
//! A step above it blows up within a few steps, and LAMMPS then stops with words of its own
//! ("Too many neighbor bins", "Lost atoms") that name no atom or cause: refused first.
//! The same spectrum of a deformed lattice (a [`Lattice`] whose basis is F times the reference
//! one) gives its phonon stability: a negative ω² is a mode growing at rate √(−ω²).

use crate::lattice::Lattice;
use crate::material::PairPotential;
use crate::tensor::{inverse, M3, V3};
use crate::units::FTM2V;

/// Points per reciprocal axis of the sampling grid: divisible by 2 and 3, so that the zone-edge
/// points where the triangular and fcc spectra peak (M, K; X, L) lie on it.
const GRID: usize = 48;

/// ω_max (rad/ps) of the perfect lattice: the top of its [`spectrum`].
pub fn omega_max(lattice: &Lattice, pot: &dyn PairPotential, mass: f64) -> f64 {
    spectrum(lattice, pot, mass).max.max(0.0).sqrt()
}

/// The extremes of ω² (ps⁻²) over the Brillouin zone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spectrum {
    /// The smallest eigenvalue of D(k): 0 at k = 0, negative when a mode is unstable.
    pub min: f64,
    pub max: f64,
}

impl Spectrum {
    /// The growth rate √(−ω²_min) (ps⁻¹) of the most unstable phonon, 0 for a stable lattice.
    /// ω² within 1e-12 ω²_max of zero (round-off near k = 0) counts as zero.
    pub fn growth_rate(&self) -> f64 {
        if self.min < -1e-12 * self.max.abs() {
            (-self.min).sqrt()
        } else {
            0.0
        }
    }
}

/// The eigenvalues of the dynamical matrix D(k) = (1/m) Σ_R K_R (1 − cos k·R),
/// K_R = φ''(|R|) R̂R̂ᵀ + φ'(|R|)/|R| (I − R̂R̂ᵀ), over k on a grid of the Brillouin zone (in
/// the lattice's own coordinates): their largest and smallest. R are the lattice's bonds as its
/// basis places them, so a deformed basis gives the spectrum about that homogeneous strain.
pub fn spectrum(lattice: &Lattice, pot: &dyn PairPotential, mass: f64) -> Spectrum {
    let dim = lattice.dim();
    let axes: [usize; 3] = std::array::from_fn(|d| if d < dim { GRID } else { 1 });
    let grid = (0..axes[0])
        .flat_map(move |a| (0..axes[1]).flat_map(move |b| (0..axes[2]).map(move |c| [a, b, c].map(|j| j as f64 / GRID as f64))));
    spectrum_on(lattice, pot, mass, grid)
}

/// The extremes of ω² over the wave vectors `phases`, each given as θ_d = k·a_d / 2π on the
/// lattice's basis vectors a_d (a periodic cell's own modes).
pub fn spectrum_on(lattice: &Lattice, pot: &dyn PairPotential, mass: f64, phases: impl IntoIterator<Item = [f64; 3]>) -> Spectrum {
    let dim = lattice.dim();
    let bonds = lattice.bonds(pot.cutoff());
    let binv = inverse(&lattice.basis, dim).expect("a lattice's basis is invertible");
    // Each bond as (integer coordinates n with R = Σ n_d a_d, its stiffness K_R in ps⁻² · m).
    let stiff: Vec<([f64; 3], M3)> = bonds
        .iter()
        .map(|r| {
            let k = bond_stiffness(pot, *r, dim).map(|row| row.map(|v| v * FTM2V / mass));
            let n: [f64; 3] = std::array::from_fn(|d| (0..dim).map(|e| r[e] * binv[e][d]).sum());
            (n, k)
        })
        .collect();
    let mut out = Spectrum { min: f64::INFINITY, max: f64::NEG_INFINITY };
    for theta in phases {
        let mut d: M3 = [[0.0; 3]; 3];
        for (n, k) in &stiff {
            let w = 1.0 - (std::f64::consts::TAU * (n[0] * theta[0] + n[1] * theta[1] + n[2] * theta[2])).cos();
            for i in 0..3 {
                for j in 0..3 {
                    d[i][j] += w * k[i][j];
                }
            }
        }
        let (lo, hi) = extreme_eigenvalues(&d, dim);
        out = Spectrum { min: out.min.min(lo), max: out.max.max(hi) };
    }
    out
}

/// The stiffness K_R = φ''(|R|) R̂R̂ᵀ + φ'(|R|)/|R| (I − R̂R̂ᵀ) (eV/Å²) of the bond R of a pair
/// potential, on the lattice's `dim` axes: the force constant between two atoms R apart is −K_R.
pub fn bond_stiffness(pot: &dyn PairPotential, r: V3, dim: usize) -> M3 {
    let len = crate::lattice::norm(r);
    let (k_par, k_perp) = (pot.d2(len), pot.d1(len) / len);
    let rh = r.map(|c| c / len);
    std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            let id = if i == j && i < dim { 1.0 } else { 0.0 };
            k_par * rh[i] * rh[j] + k_perp * (id - rh[i] * rh[j])
        })
    })
}

/// The smallest and largest eigenvalues of the leading `dim` × `dim` block of a symmetric
/// matrix (the other rows are zero for a chain or a plane lattice).
fn extreme_eigenvalues(a: &M3, dim: usize) -> (f64, f64) {
    match dim {
        1 => (a[0][0], a[0][0]),
        2 => {
            let (m, d) = (0.5 * (a[0][0] + a[1][1]), (0.25 * (a[0][0] - a[1][1]).powi(2) + a[0][1] * a[1][0]).sqrt());
            (m - d, m + d)
        }
        _ => {
            let top = largest_eigenvalue(a);
            let neg: M3 = std::array::from_fn(|i| std::array::from_fn(|j| -a[i][j]));
            (-largest_eigenvalue(&neg), top)
        }
    }
}

/// The largest eigenvalue of a symmetric 3×3 matrix (the trigonometric closed form).
fn largest_eigenvalue(a: &M3) -> f64 {
    let p1 = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
    let q = (a[0][0] + a[1][1] + a[2][2]) / 3.0;
    if p1 == 0.0 {
        return a[0][0].max(a[1][1]).max(a[2][2]);
    }
    let p2 = (a[0][0] - q).powi(2) + (a[1][1] - q).powi(2) + (a[2][2] - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    let b: M3 = std::array::from_fn(|i| std::array::from_fn(|j| (a[i][j] - if i == j { q } else { 0.0 }) / p));
    let det = b[0][0] * (b[1][1] * b[2][2] - b[1][2] * b[2][1]) - b[0][1] * (b[1][0] * b[2][2] - b[1][2] * b[2][0])
        + b[0][2] * (b[1][0] * b[2][1] - b[1][1] * b[2][0]);
    let phi = (det / 2.0).clamp(-1.0, 1.0).acos() / 3.0;
    q + 2.0 * p * phi.cos()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::LatticeKind;
    use crate::material::AnalyticPotential;

    /// wave1d's Morse, nearest neighbours only.
    fn morse() -> Box<dyn PairPotential> {
        AnalyticPotential::Morse { d: 0.0965, a: 2.71, r0: 2.878, cutoff: 4.317 }.build()
    }

    /// Against the closed forms of nearest-neighbour central springs k = φ''(a0) at φ' = 0:
    /// chain ω_max² = 4k/m (k = π/a0); triangular 6k/m (the M point, where four bonds have
    /// k·R = π; 4.5k/m at K); fcc 8k/m (longitudinal at X, where eight bonds have k·R = π);
    /// sc 4k/m (each axis's pair of bonds at k·R = π, as the chain); bcc 16k/(3m) (at H, where
    /// all eight bonds have k·R = π and Σ R̂R̂ᵀ = 8/3 I).
    #[test]
    fn omega_max_matches_the_nearest_neighbour_closed_forms() {
        let (m, pot) = (26.98, morse());
        let k = pot.d2(2.878) * FTM2V / m;
        let cases = [
            (LatticeKind::Chain, 4.0),
            (LatticeKind::Triangular, 6.0),
            (LatticeKind::Fcc, 8.0),
            (LatticeKind::Sc, 4.0),
            (LatticeKind::Bcc, 16.0 / 3.0),
        ];
        for (kind, factor) in cases {
            let w = omega_max(&Lattice::new(kind, 2.878), pot.as_ref(), m);
            let exact = (factor * k).sqrt();
            assert!((w / exact - 1.0).abs() < 1e-12, "{kind:?}: {w} against {exact}");
        }
    }

    #[test]
    fn largest_eigenvalue_of_known_matrices() {
        let a = [[2.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 1.0]];
        assert!((largest_eigenvalue(&a) - 3.0).abs() < 1e-12);
        assert_eq!(largest_eigenvalue(&[[1.0, 0.0, 0.0], [0.0, 5.0, 0.0], [0.0, 0.0, 2.0]]), 5.0);
    }
}
