//! The periodic PD chain held at a homogeneous strain, as a [`Probe`]: the scene's PD spacing,
//! horizon, influence and Cauchy–Born material, stepped by the engine's own velocity Verlet and
//! checked by its own guard.

use anyhow::Result;

use super::probe::Probe;
use crate::diagnostics::MAX_DISPLACEMENT;
use crate::lattice::Lattice;
use crate::peridynamics::{guard, verlet_step, CauchyBorn, Influence, Material, PdBody, PdOptions};
use crate::tensor::{M3, V3};

/// A material held at the displacement gradient H₀: the body's H is the periodic perturbation
/// about it. Under u = H₀X + w with w periodic, Δu = H₀ξ + Δw, and since Σ_β ω V_β ξ ⊗ ξ K⁻¹/V_α = I
/// the body's H is H₀ + H_w exactly, while the stabilisation's non-affine z = Δu − Hξ is w's
/// alone. So the body sees P(H₀ + H_w) and, as under any held strain, a stabilisation scaled by
/// the reference modulus.
struct Prestrained {
    inner: CauchyBorn,
    h0: M3,
}

impl Prestrained {
    fn total(&self, h: &M3) -> M3 {
        std::array::from_fn(|i| std::array::from_fn(|j| self.h0[i][j] + h[i][j]))
    }
}

impl Material for Prestrained {
    fn energy(&self, h: &M3) -> f64 {
        self.inner.energy(&self.total(h)) - self.inner.energy(&self.h0)
    }
    fn stress(&self, h: &M3) -> M3 {
        self.inner.stress(&self.total(h))
    }
    fn stress_xx(&self, h: f64) -> f64 {
        self.inner.stress_xx(self.h0[0][0] + h)
    }
    fn modulus_xx(&self) -> f64 {
        self.inner.modulus_xx()
    }
}

/// A periodic PD chain of `points` points, spacing h = `cell` a0, at strain ε.
pub struct PdChainCell {
    body: PdBody,
    /// k = 2πj/L, j = 1..=N/2.
    modes: Vec<V3>,
    dt: f64,
    step: u64,
    bound: f64,
}

/// The PD settings of the cell: horizon in spacings, influence, G.
#[derive(Debug, Clone, Copy)]
pub struct PdSettings {
    pub horizon: f64,
    pub influence: Influence,
    pub stabilization: f64,
}

impl PdChainCell {
    /// `chain` is the atomic lattice (a0), `cell` atoms per point of mass `mass` each.
    pub fn new(
        pot: Box<dyn crate::material::PairPotential>,
        chain: &Lattice,
        mass: f64,
        cell: usize,
        points: usize,
        settings: PdSettings,
        eps: f64,
    ) -> Result<Self> {
        let h = cell as f64 * chain.a0;
        let x: Vec<V3> = (0..points).map(|i| [i as f64 * h, 0.0, 0.0]).collect();
        let opts = PdOptions {
            horizon: settings.horizon * h,
            influence: settings.influence,
            stabilization: settings.stabilization,
            periodic: [points as f64 * h, 0.0, 0.0],
        };
        let mut h0 = crate::tensor::ZERO;
        h0[0][0] = eps;
        let material = Prestrained { inner: CauchyBorn::new(pot, chain), h0 };
        let body = PdBody::new(1, x, vec![cell as f64 * mass; points], vec![h; points], material, &opts)?;
        let modes = (1..=points / 2).map(|j| [std::f64::consts::TAU * j as f64 / (points as f64 * h), 0.0, 0.0]).collect();
        Ok(PdChainCell { body, modes, dt: 0.0, step: 0, bound: MAX_DISPLACEMENT * chain.a0 })
    }
}

impl Probe for PdChainCell {
    fn reset(&mut self, dt: f64, seed: &[V3]) -> Result<()> {
        self.body.u = seed.to_vec();
        self.body.v = vec![[0.0; 3]; seed.len()];
        self.body.compute_forces();
        (self.dt, self.step) = (dt, 0);
        Ok(())
    }

    fn size(&self) -> (usize, usize) {
        (self.body.len(), 1)
    }

    fn advance(&mut self, steps: u64) -> Result<()> {
        for _ in 0..steps {
            verlet_step(&mut self.body, self.dt);
            self.step += 1;
        }
        Ok(guard(&self.body, self.step, self.bound)?)
    }

    fn kinetic_energy(&mut self) -> Result<f64> {
        Ok(self.body.kinetic_energy())
    }

    fn displacements(&mut self) -> Result<Vec<V3>> {
        Ok(self.body.u.clone())
    }

    fn modes(&self) -> (&[V3], &[V3]) {
        (&self.modes, &self.body.x)
    }

    fn guard(&mut self) -> Result<Option<String>> {
        Ok(guard(&self.body, self.step, self.bound).err().map(|e| e.to_string()))
    }
}
