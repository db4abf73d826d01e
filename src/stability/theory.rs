//! The linearised theory every measured point of the stability map is set against: the phonon
//! spectrum of a stretched lattice, the periodic PD chain's dispersion relation with its
//! stabilisation, and the strong ellipticity of the Cauchy–Born acoustic tensor.

use crate::lattice::Lattice;
use crate::material::PairPotential;
use crate::md::stability::{spectrum, spectrum_on, Spectrum};
use crate::peridynamics::CauchyBorn;
use crate::tensor::{M3, ZERO};
use crate::units::FTM2V;

/// The axis of a uniaxial stretch F = I + ε e ⊗ e: along x (a row of the triangular lattice,
/// the chain's axis) or along y (across the rows).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    X,
    Y,
}

impl Axis {
    pub fn index(self) -> usize {
        self as usize
    }

    pub fn name(self) -> &'static str {
        match self {
            Axis::X => "along x",
            Axis::Y => "along y",
        }
    }
}

/// `lattice` under the uniaxial stretch ε along `axis`: its basis times F.
pub fn stretched(lattice: &Lattice, axis: Axis, eps: f64) -> Lattice {
    let mut l = lattice.clone();
    for row in l.basis.iter_mut() {
        row[axis.index()] *= 1.0 + eps;
    }
    l
}

/// The phonon spectrum (ω², ps⁻²) of `lattice` held at the stretch ε along `axis`.
pub fn phonons(lattice: &Lattice, pot: &dyn PairPotential, mass: f64, axis: Axis, eps: f64) -> Spectrum {
    spectrum(&stretched(lattice, axis, eps), pot, mass)
}

/// [`phonons`] over the modes `phases` of a periodic cell only ([`super::md_cell::phases`]).
pub fn cell_phonons(lattice: &Lattice, pot: &dyn PairPotential, mass: f64, axis: Axis, eps: f64, phases: &[[f64; 3]]) -> Spectrum {
    spectrum_on(&stretched(lattice, axis, eps), pot, mass, phases.iter().copied())
}

/// The chain's Cauchy–Born tangent modulus (eV/Å) at strain ε: W(ε) = (1/a0) Σ_n φ(n a0 (1 + ε))
/// over the bonds n ≥ 1 of one side (Eq. 21 on the chain), so E_t = W'' a0 = Σ_n n² a0 φ''(n a0 (1 + ε)).
/// Bonds that the stretch keeps beyond the cutoff add nothing.
pub fn chain_modulus(pot: &dyn PairPotential, a0: f64, eps: f64) -> f64 {
    (1..).map(|n| n as f64).take_while(|n| n * a0 < 2.0 * pot.cutoff()).map(|n| n * n * a0 * pot.d2(n * a0 * (1.0 + eps))).sum()
}

/// The linearised periodic PD chain of `points` points at spacing `h` (Å), horizon m h with
/// constant influence, point mass `mass` (g/mol), stabilisation G, reference modulus E0 (eV/Å).
#[derive(Debug, Clone, Copy)]
pub struct PdChain {
    pub points: usize,
    pub horizon: usize,
    pub h: f64,
    pub mass: f64,
    pub e0: f64,
    pub g: f64,
}

impl PdChain {
    /// ω² (ps⁻²) of the mode x = kh about a held strain of tangent modulus `e_t`:
    /// ρω²h² = E_t g(x)² + G E0 Σ_n |ζ_n|² / Σ_n n², g = Σ_n n sin(nx) / Σ_n n²,
    /// ζ_n = e^{inx} − 1 − i g n (docs/peridynamics.md; derived in tests/peridynamics.rs), with
    /// ρ = M/h. The Cauchy–Born part takes the tangent at the strain, the stabilisation keeps
    /// the reference modulus: it is what the body does (src/peridynamics/body.rs).
    pub fn omega2(&self, x: f64, e_t: f64) -> f64 {
        let ns = || (1..=self.horizon).map(|n| n as f64);
        let s2: f64 = ns().map(|n| n * n).sum();
        let g = ns().map(|n| n * (n * x).sin()).sum::<f64>() / s2;
        let zeta: f64 = ns().map(|n| ((n * x).cos() - 1.0).powi(2) + ((n * x).sin() - g * n).powi(2)).sum();
        FTM2V * (e_t * g * g + self.g * self.e0 * zeta / s2) / (self.mass * self.h)
    }

    /// The extremes of ω² over the body's modes x = 2πj/N, j = 1..=N/2 (j = 0 is the
    /// translation).
    pub fn spectrum(&self, e_t: f64) -> Spectrum {
        let modes = (1..=self.points / 2).map(|j| self.omega2(std::f64::consts::TAU * j as f64 / self.points as f64, e_t));
        modes.fold(Spectrum { min: f64::INFINITY, max: f64::NEG_INFINITY }, |s, w| Spectrum { min: s.min.min(w), max: s.max.max(w) })
    }

    /// Velocity Verlet's stable step 2/ω_max (ps) about the reference state.
    pub fn stable_step(&self) -> f64 {
        2.0 / self.spectrum(self.e0).max.sqrt()
    }
}

/// The smallest eigenvalue, over directions N in the plane (in-line for a chain), of the
/// Cauchy–Born acoustic tensor Q_ik(N) = A_iJkL N_J N_L at the displacement gradient `h`
/// (A = ∂P/∂F): the material is strongly elliptic while it is positive. 720 directions over
/// half a turn (Q(−N) = Q(N)).
pub fn acoustic_min(cb: &CauchyBorn, h: &M3, dim: usize) -> f64 {
    let a = cb.tangent(h);
    let directions = if dim == 1 { 1 } else { 720 };
    (0..directions)
        .map(|k| {
            let t = std::f64::consts::PI * k as f64 / directions as f64;
            let n = [t.cos(), t.sin(), 0.0];
            let mut q = ZERO;
            for i in 0..dim {
                for kk in 0..dim {
                    q[i][kk] = (0..dim).flat_map(|j| (0..dim).map(move |l| (j, l))).map(|(j, l)| a[i][j][kk][l] * n[j] * n[l]).sum();
                }
            }
            if dim == 1 {
                q[0][0]
            } else {
                let (m, d) = (0.5 * (q[0][0] + q[1][1]), (0.25 * (q[0][0] - q[1][1]).powi(2) + q[0][1] * q[1][0]).sqrt());
                m - d
            }
        })
        .fold(f64::INFINITY, f64::min)
}

/// The displacement gradient of the uniaxial stretch ε along `axis`.
pub fn uniaxial(axis: Axis, eps: f64) -> M3 {
    let mut h = ZERO;
    h[axis.index()][axis.index()] = eps;
    h
}

/// The first strain in (0, `hi`] at which `stable` turns false: a scan in steps of `hi`/400,
/// then bisection to 1e-9; `None` if it holds throughout.
pub fn onset(hi: f64, stable: impl Fn(f64) -> bool) -> Option<f64> {
    first_failure(1..=400, hi / 400.0, 1e-9, stable)
}

/// The first x at which `holds` fails: a scan over x = k `step` for k in `ks`, then bisection
/// between the scan's last holding point and its first failing one to a width `tol`; `None` if
/// it holds throughout.
pub fn first_failure(ks: std::ops::RangeInclusive<usize>, step: f64, tol: f64, holds: impl Fn(f64) -> bool) -> Option<f64> {
    let k = ks.into_iter().find(|&k| !holds(k as f64 * step))?;
    let (mut lo, mut up) = ((k - 1) as f64 * step, k as f64 * step);
    while up - lo > tol {
        let mid = 0.5 * (lo + up);
        if holds(mid) {
            lo = mid;
        } else {
            up = mid;
        }
    }
    Some(0.5 * (lo + up))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::LatticeKind;
    use crate::material::AnalyticPotential;

    fn morse() -> Box<dyn PairPotential> {
        AnalyticPotential::Morse { d: 0.0965, a: 2.71, r0: 2.878, cutoff: 4.317 }.build()
    }

    /// The nearest-neighbour Morse chain loses stability at its inflection, ε_c = ln 2/(a r0):
    /// φ'' = 2Da²e^{−aΔ}(2e^{−aΔ} − 1) changes sign at Δ = ln 2/a.
    #[test]
    fn the_chain_loses_stability_at_the_morse_inflection() {
        let (pot, chain) = (morse(), Lattice::new(LatticeKind::Chain, 2.878));
        let exact = 2f64.ln() / (2.71 * 2.878);
        let phonon = onset(0.2, |e| phonons(&chain, pot.as_ref(), 26.98, Axis::X, e).growth_rate() == 0.0).unwrap();
        let cb = CauchyBorn::new(morse(), &chain);
        let elliptic = onset(0.2, |e| acoustic_min(&cb, &uniaxial(Axis::X, e), 1) > 0.0).unwrap();
        assert!((phonon - exact).abs() < 1e-8 && (elliptic - exact).abs() < 1e-8, "{phonon} {elliptic} against {exact}");
    }

    /// The PD chain's top frequency at h = a0, δ = h, G = 1 is the atomic chain's, 4k/m
    /// (docs/peridynamics.md: G = 1 is the local Cauchy–Born chain), and at G = 0 a quarter.
    #[test]
    fn pd_chain_spectrum_closed_forms() {
        let pot = morse();
        let k = pot.d2(2.878);
        let e0 = chain_modulus(pot.as_ref(), 2.878, 0.0);
        assert!((e0 - k * 2.878).abs() < 1e-12 * e0);
        let body = |g| PdChain { points: 64, horizon: 1, h: 2.878, mass: 26.98, e0, g };
        let top = 4.0 * k * FTM2V / 26.98;
        assert!((body(1.0).spectrum(e0).max / top - 1.0).abs() < 1e-12);
        assert!((body(0.0).spectrum(e0).max / (top / 4.0) - 1.0).abs() < 1e-12);
    }
}
