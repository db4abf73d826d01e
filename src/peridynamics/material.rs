//! The Cauchy–Born material of a pair potential on a Bravais lattice (Eqs. 21, 22):
//! W(F) = (1/2Ω₀) Σ_k φ(|F R_k|), P = ∂W/∂F, and the tangent ∂P/∂F. F = I + H is passed as
//! the displacement gradient H, so that bond stretches of 1e-5 keep their digits.

use crate::lattice::Lattice;
use crate::material::PairPotential;
use crate::tensor::{add_outer, dot, mat_vec, M3, V3, ZERO};

/// What the PD body needs of a Cauchy–Born material, with F = I + H passed as H.
pub trait Material: Send + Sync {
    /// W(I + H) − W(I) per reference volume.
    fn energy(&self, h: &M3) -> f64;
    /// First Piola–Kirchhoff stress P(I + H).
    fn stress(&self, h: &M3) -> M3;
    /// P_xx under a uniaxial H = h e_x ⊗ e_x: the whole stress a 1-D body needs.
    fn stress_xx(&self, h: f64) -> f64 {
        let mut m = ZERO;
        m[0][0] = h;
        self.stress(&m)[0][0]
    }
    /// C_1111 at F = I (scales the stabilisation).
    fn modulus_xx(&self) -> f64;
    /// Whether a strain outside the material's validity was asked for since the last call.
    fn take_out_of_range(&self) -> bool {
        false
    }
}

impl<T: Material + ?Sized> Material for Box<T> {
    fn energy(&self, h: &M3) -> f64 {
        (**self).energy(h)
    }
    fn stress(&self, h: &M3) -> M3 {
        (**self).stress(h)
    }
    fn stress_xx(&self, h: f64) -> f64 {
        (**self).stress_xx(h)
    }
    fn modulus_xx(&self) -> f64 {
        (**self).modulus_xx()
    }
    fn take_out_of_range(&self) -> bool {
        (**self).take_out_of_range()
    }
}

impl Material for CauchyBorn {
    fn energy(&self, h: &M3) -> f64 {
        CauchyBorn::energy(self, h)
    }
    fn stress(&self, h: &M3) -> M3 {
        CauchyBorn::stress(self, h)
    }
    fn stress_xx(&self, h: f64) -> f64 {
        CauchyBorn::stress_xx(self, h)
    }
    fn modulus_xx(&self) -> f64 {
        CauchyBorn::modulus_xx(self)
    }
}

impl Material for crate::material::table::FittedMaterial {
    fn energy(&self, h: &M3) -> f64 {
        crate::material::table::FittedMaterial::energy(self, h)
    }
    fn stress(&self, h: &M3) -> M3 {
        crate::material::table::FittedMaterial::stress(self, h)
    }
    fn modulus_xx(&self) -> f64 {
        self.elastic_constants()[0][0]
    }
    fn take_out_of_range(&self) -> bool {
        crate::material::table::FittedMaterial::take_out_of_range(self)
    }
}

/// W, P and ∂P/∂F of one lattice site's bonds.
pub struct CauchyBorn {
    pot: Box<dyn PairPotential>,
    /// One bond of each pair ±R: a Bravais lattice's bonds come in such pairs, whose terms are
    /// equal (|F(−R)| = |F R|, and (−r) ⊗ (−R) = r ⊗ R), so the sums over half of them, with
    /// 1/Ω₀ in place of 1/2Ω₀, cost half the potential evaluations.
    bonds: Vec<V3>,
    /// Ω₀: reference volume per site (length in 1-D, area in 2-D).
    omega0: f64,
}

impl CauchyBorn {
    /// The pair potential, the candidate bonds (one of each ±R pair) and Ω₀.
    pub fn parts(&self) -> (&dyn PairPotential, &[V3], f64) {
        (self.pot.as_ref(), &self.bonds, self.omega0)
    }

    pub fn new(pot: Box<dyn PairPotential>, lattice: &Lattice) -> Self {
        // Bonds that may enter the cutoff under the strains a run can reach (|H| < 0.2).
        let positive = |b: &V3| b.iter().find(|c| **c != 0.0).is_some_and(|c| *c > 0.0);
        let bonds = lattice.bonds(pot.cutoff() * 1.25).into_iter().filter(positive).collect();
        CauchyBorn { pot, bonds, omega0: lattice.site_volume() }
    }

    /// Deformed bond r = R + H R and its stretch r − |R| (computed without cancellation).
    fn stretch(h: &M3, r0: V3) -> (V3, f64, f64) {
        let hr = mat_vec(h, r0);
        let r = [r0[0] + hr[0], r0[1] + hr[1], r0[2] + hr[2]];
        let len0 = dot(r0, r0).sqrt();
        let len = dot(r, r).sqrt();
        (r, len, (2.0 * dot(r0, hr) + dot(hr, hr)) / (len + len0))
    }

    /// W(I + H) − W(I): energy per reference volume above the undeformed lattice.
    pub fn energy(&self, h: &M3) -> f64 {
        let sum: f64 = self
            .bonds
            .iter()
            .map(|&b| {
                let (_, len, dr) = Self::stretch(h, b);
                let len0 = len - dr;
                if len >= self.pot.cutoff() || len0 >= self.pot.cutoff() {
                    self.pot.energy(len) - self.pot.energy(len0)
                } else {
                    self.pot.energy_delta(len0, dr)
                }
            })
            .sum();
        sum / self.omega0
    }

    /// First Piola–Kirchhoff stress P(I + H) = (1/2Ω₀) Σ_k φ'(r_k) r_k ⊗ R_k / r_k (Eq. 22).
    /// (The PD force loop's hot spot: bonds outside the cutoff are skipped before any sqrt.)
    pub fn stress(&self, h: &M3) -> M3 {
        // Chunks of bonds whose φ'/r is evaluated together (a potential may vectorise it); a
        // chain's one bond gets a buffer of its size (zeroing 12 slots cost more than its exp).
        if self.bonds.len() <= 2 {
            return self.stress_in::<2>(h);
        }
        self.stress_in::<12>(h)
    }

    fn stress_in<const CHUNK: usize>(&self, h: &M3) -> M3 {
        let mut p = ZERO;
        let rc2 = self.pot.cutoff() * self.pot.cutoff();
        let scale = 1.0 / self.omega0;
        let (mut r, mut len, mut from) = ([[0.0; 3]; CHUNK], [0.0; CHUNK], [0usize; CHUNK]);
        for (c, chunk) in self.bonds.chunks(CHUNK).enumerate() {
            let mut m = 0;
            for (k, &b) in chunk.iter().enumerate() {
                let hr = mat_vec(h, b);
                let rk = [b[0] + hr[0], b[1] + hr[1], b[2] + hr[2]];
                let len2 = dot(rk, rk);
                if len2 < rc2 {
                    (r[m], len[m], from[m]) = (rk, len2.sqrt(), c * CHUNK + k);
                    m += 1;
                }
            }
            self.pot.d1_over_r(&mut len[..m]);
            for k in 0..m {
                add_outer(&mut p, len[k] * scale, r[k], self.bonds[from[k]]);
            }
        }
        p
    }

    /// P_xx(I + h e_x ⊗ e_x) = (1/Ω₀) Σ_k φ'(r_k) (r_k)_x (R_k)_x / r_k over the half bonds,
    /// r_k = R_k + h (R_k)_x e_x: [`stress`](Self::stress)'s xx entry at a sixth of its cost
    /// for the chain, whose bonds lie along x (r_k = R_k (1 + h), so φ'/r · r_x = φ').
    pub fn stress_xx(&self, h: f64) -> f64 {
        let rc = self.pot.cutoff();
        let mut p = 0.0;
        for b in &self.bonds {
            let rx = b[0] + h * b[0];
            if b[1] == 0.0 && b[2] == 0.0 {
                if rx.abs() < rc {
                    p += self.pot.d1(rx.abs()) * rx.signum() * b[0];
                }
            } else {
                let r = (rx * rx + b[1] * b[1] + b[2] * b[2]).sqrt();
                if r < rc {
                    p += self.pot.d1(r) / r * rx * b[0];
                }
            }
        }
        p / self.omega0
    }

    /// Tangent A_iJkL = ∂P_iJ/∂F_kL = (1/2Ω₀) Σ [φ'' r̂_i r̂_k + φ'/r (δ_ik − r̂_i r̂_k)] R_J R_L.
    pub fn tangent(&self, h: &M3) -> [[[[f64; 3]; 3]; 3]; 3] {
        let mut a = [[[[0.0; 3]; 3]; 3]; 3];
        for &b in &self.bonds {
            let (r, len, _) = Self::stretch(h, b);
            if len >= self.pot.cutoff() {
                continue;
            }
            let n = r.map(|x| x / len);
            let (d1, d2) = (self.pot.d1(len), self.pot.d2(len));
            for i in 0..3 {
                for k in 0..3 {
                    let delta = if i == k { 1.0 } else { 0.0 };
                    let c = (d2 * n[i] * n[k] + d1 / len * (delta - n[i] * n[k])) / self.omega0;
                    for jj in 0..3 {
                        for l in 0..3 {
                            a[i][jj][k][l] += c * b[jj] * b[l];
                        }
                    }
                }
            }
        }
        a
    }

    /// The longitudinal modulus along x at F = I, C_1111 (the 1-D Young's modulus E).
    pub fn modulus_xx(&self) -> f64 {
        self.tangent(&ZERO)[0][0][0][0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::LatticeKind;
    use crate::material::Morse;

    fn morse() -> Box<dyn PairPotential> {
        Box::new(Morse { d: 0.0965, a: 2.71, r0: 2.878, cutoff: 4.317 })
    }

    /// P against central differences of W, and the tangent against differences of P: the
    /// errors are O(ε²) ≈ 1e-10 relative with ε = 1e-5.
    #[test]
    fn stress_and_tangent_are_derivatives() {
        for kind in [LatticeKind::Chain, LatticeKind::Triangular, LatticeKind::Sc, LatticeKind::Bcc, LatticeKind::Fcc] {
            let lat = Lattice::new(kind, 2.878);
            let cb = CauchyBorn::new(morse(), &lat);
            let dim = lat.dim();
            let mut h = ZERO;
            h[0][0] = 0.011;
            if dim > 1 {
                h[0][1] = -0.007;
                h[1][0] = 0.004;
                h[1][1] = -0.009;
            }
            let p = cb.stress(&h);
            let a = cb.tangent(&h);
            let eps = 1e-5;
            for i in 0..dim {
                for j in 0..dim {
                    let (mut hp, mut hm) = (h, h);
                    hp[i][j] += eps;
                    hm[i][j] -= eps;
                    let fd = (cb.energy(&hp) - cb.energy(&hm)) / (2.0 * eps);
                    assert!((fd - p[i][j]).abs() < 1e-7 * (1.0 + p[i][j].abs()), "{kind:?} P[{i}][{j}] {} vs {fd}", p[i][j]);
                    let (pp, pm) = (cb.stress(&hp), cb.stress(&hm));
                    for k in 0..dim {
                        for l in 0..dim {
                            let fd = (pp[k][l] - pm[k][l]) / (2.0 * eps);
                            assert!((fd - a[k][l][i][j]).abs() < 1e-6 * (1.0 + a[k][l][i][j].abs()), "{kind:?} A[{k}{l}{i}{j}]");
                        }
                    }
                }
            }
        }
    }

    /// The uniaxial shortcut is the full stress's xx entry, on lattices with bonds on and off
    /// the x axis (to round-off: the two sum the same terms in a different order).
    #[test]
    fn uniaxial_stress_is_the_xx_entry() {
        for kind in [LatticeKind::Chain, LatticeKind::Triangular, LatticeKind::Sc, LatticeKind::Bcc, LatticeKind::Fcc] {
            let cb = CauchyBorn::new(morse(), &Lattice::new(kind, 2.878));
            for h in [-0.03, -1e-5, 0.0, 2e-4, 0.02, 0.1] {
                let mut m = ZERO;
                m[0][0] = h;
                let (full, xx) = (cb.stress(&m)[0][0], cb.stress_xx(h));
                assert!((full - xx).abs() <= 1e-14 * full.abs().max(1e-3), "{kind:?} h = {h}: {full:e} vs {xx:e}");
            }
        }
    }

    /// The nearest-neighbour chain: E = φ''(a0) a0 (Ω₀ = a0, two bonds of length a0).
    #[test]
    fn chain_modulus() {
        let cb = CauchyBorn::new(morse(), &Lattice::new(LatticeKind::Chain, 2.878));
        let e = 2.0 * 0.0965 * 2.71 * 2.71 * 2.878;
        assert!((cb.modulus_xx() - e).abs() < 1e-12 * e);
        assert_eq!(cb.stress(&ZERO)[0][0], 0.0, "the chain at r0 is stress free");
    }
    /// The fitted Cauchy–Born table (`material::table`) against this analytic material.
    #[test]
    fn the_fit_reproduces_the_analytic_material() {
        use crate::lattice::{Lattice, LatticeKind};
        let lat = Lattice::new(LatticeKind::Fcc, 2.878);
        let cb = CauchyBorn::new(Box::new(crate::material::Morse { d: 0.0965, a: 2.71, r0: 2.878, cutoff: 3.4536 }), &lat);
        // A quartic in E over ±1 %: the held-out stress error is ~1.4e-3 in 3-D (and ~1e-9 over
        // ±1e-4: the truncation error, ~(a Δr)⁴ for Morse's stiff a = 2.71 Å⁻¹, not the solver).
        let fit = crate::material::table::FittedMaterial::fit(3, 0.01, |f| {
            let h: M3 = std::array::from_fn(|i| std::array::from_fn(|j| f[i][j] - if i == j { 1.0 } else { 0.0 }));
            Ok((cb.energy(&h), cb.stress(&h)))
        })
        .unwrap();
        eprintln!("held-out stress error {:.2e}", fit.stress_error);
        assert!(fit.stress_error < 3e-3);
    }

    #[test]
    fn the_stress_is_the_derivative_of_the_energy() {
        // P = ∂W/∂F of the fitted material, from the hot path's dense cubic, against central
        // differences of W in 1-, 2- and 3-D at a strain inside the range. Step 1e-7 of F: the
        // truncation, W''' h^2 / 6, was measured to scale as h^2 (1.8e-8 of P at 1e-6, so
        // 1.8e-10 at 1e-7), and round-off is eps W / h, about 5e-12 of P.
        use crate::lattice::{Lattice, LatticeKind};
        for (kind, dim) in [(LatticeKind::Chain, 1), (LatticeKind::Triangular, 2), (LatticeKind::Fcc, 3)] {
            let lat = Lattice::new(kind, 2.878);
            let morse = crate::material::Morse { d: 0.0965, a: 2.71, r0: 2.878, cutoff: 3.4536 };
            let cb = CauchyBorn::new(Box::new(morse), &lat);
            let fit = crate::material::table::FittedMaterial::fit(dim, 0.01, |f| {
                let h: M3 = std::array::from_fn(|i| std::array::from_fn(|j| f[i][j] - if i == j { 1.0 } else { 0.0 }));
                Ok((cb.energy(&h), cb.stress(&h)))
            })
            .unwrap();
            let mut h = ZERO;
            for i in 0..dim {
                for j in 0..dim {
                    h[i][j] = 0.002 * (1.0 + (3 * i + j) as f64) / 9.0 * if (i + j) % 2 == 0 { 1.0 } else { -1.0 };
                }
            }
            let p = fit.stress(&h);
            let scale = (0..dim).map(|i| p[i][i].abs()).fold(0.0, f64::max);
            for i in 0..dim {
                for j in 0..dim {
                    let step = 1e-7;
                    let (mut hp, mut hm) = (h, h);
                    hp[i][j] += step;
                    hm[i][j] -= step;
                    let fd = (fit.energy(&hp) - fit.energy(&hm)) / (2.0 * step);
                    assert!((fd - p[i][j]).abs() <= 1e-8 * scale, "{kind:?} P[{i}][{j}] = {:e}, ∂W/∂F = {fd:e}", p[i][j]);
                }
            }
            assert!(!fit.take_out_of_range());
        }
    }
}
