//! Gear's predictor–corrector for the cells' φ_α and S_i (Sec. 2.4: "the predictor–corrector
//! method (Gear, 1971) is used to update φ_α and s_i"), as an option beside the default
//! symplectic impulse scheme of [`crate::coupling::zone`].
//!
//! The 5-value Nordsieck form for q̈ = a(q, q̇) with step h: y_k = h^k q^(k) / k!, k = 0..4.
//! A step predicts by the Taylor (Pascal) matrix, y_j ← Σ_{k≥j} C(k, j) y_k; the acceleration
//! a is evaluated at the prediction; the corrector adds α_k Δ with Δ = h² a / 2 − y₂ and
//! Gear's coefficients for second-order equations α = (19/120, 3/4, 1, 1/2, 1/12) (Allen &
//! Tildesley, Computer Simulation of Liquids, appendix E). A variable whose step is k MD steps is
//! corrected every k-th MD step; between, its value and rate come from the corrected polynomial
//! at the fraction of the step reached (the paper's sub-steps). The scheme is of high order
//! but not symplectic: its energy drifts (tests below; docs/coupling.md measures it against
//! the impulse scheme in the coupled run).

use super::cell::{Accelerations, Supercell};
use crate::tensor::V3;

/// Gear's corrector coefficients for second-order equations, 5 values.
const ALPHA: [f64; 5] = [19.0 / 120.0, 3.0 / 4.0, 1.0, 1.0 / 2.0, 1.0 / 12.0];

/// One variable's Nordsieck vector (any number of components) and step.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Gear {
    /// Step h (ps).
    pub h: f64,
    /// y_k = h^k q^(k) / k! at the last corrected point, component-wise.
    y: [Vec<f64>; 5],
}

impl Gear {
    /// Starts from value `q`, rate `v` and acceleration `a` (higher derivatives zero).
    pub fn new(q: &[f64], v: &[f64], a: &[f64], h: f64) -> Self {
        let n = q.len();
        let y = [q.to_vec(), v.iter().map(|v| h * v).collect(), a.iter().map(|a| 0.5 * h * h * a).collect(), vec![0.0; n], vec![0.0; n]];
        Gear { h, y }
    }

    /// One step: predicts to t + h, and corrects with the acceleration `a` there.
    pub fn step(&mut self, a: &[f64]) {
        for i in 0..self.y[0].len() {
            let [y0, y1, y2, y3, y4] = [0, 1, 2, 3, 4].map(|k| self.y[k][i]);
            let p = [y0 + y1 + y2 + y3 + y4, y1 + 2.0 * y2 + 3.0 * y3 + 4.0 * y4, y2 + 3.0 * y3 + 6.0 * y4, y3 + 4.0 * y4, y4];
            let delta = 0.5 * self.h * self.h * a[i] - p[2];
            for k in 0..5 {
                self.y[k][i] = p[k] + ALPHA[k] * delta;
            }
        }
    }

    /// Value and rate at the fraction `s` ∈ [0, 1] of the step after the last correction.
    pub fn at(&self, s: f64, q: &mut [f64], v: &mut [f64]) {
        for i in 0..q.len() {
            let y = [0, 1, 2, 3, 4].map(|k| self.y[k][i]);
            q[i] = y[0] + s * (y[1] + s * (y[2] + s * (y[3] + s * y[4])));
            v[i] = (y[1] + s * (2.0 * y[2] + s * (3.0 * y[3] + s * 4.0 * y[4]))) / self.h;
        }
    }

    /// Whether this holds `n` components and a usable step (a checkpoint's gear is checked so).
    pub fn fits(&self, n: usize) -> bool {
        self.y.iter().all(|y| y.len() == n) && self.h.is_finite() && self.h > 0.0
    }

    /// Replaces value and rate at the last corrected point (after a projection onto the
    /// constraints or the absorber's damping), keeping the higher derivatives.
    pub fn reset(&mut self, q: &[f64], v: &[f64]) {
        self.y[0].copy_from_slice(q);
        for (y, v) in self.y[1].iter_mut().zip(v) {
            *y = self.h * v;
        }
    }
}

/// A cell's φ (9 components) and S (3 per atom) under Gear's predictor–corrector.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct CellGear {
    phi: Gear,
    s: Gear,
    /// Scratch for S's values and rates (the per-step path allocates nothing).
    #[serde(skip)]
    q: Vec<f64>,
    #[serde(skip)]
    v: Vec<f64>,
}

fn flat_m3(m: &crate::tensor::M3) -> [f64; 9] {
    std::array::from_fn(|k| m[k / 3][k % 3])
}

fn m3_of(v: &[f64]) -> crate::tensor::M3 {
    std::array::from_fn(|i| std::array::from_fn(|j| v[3 * i + j]))
}

/// `v` as 3 n components, into `out`.
fn flat_v3<'a>(v: &[V3], out: &'a mut Vec<f64>) -> &'a [f64] {
    out.clear();
    out.extend(v.iter().flatten());
    out
}

impl CellGear {
    /// Whether this is the gear of a cell of `atoms` atoms (φ's 9 components, S's 3 per atom).
    pub fn fits(&self, atoms: usize) -> bool {
        self.phi.fits(9) && self.s.fits(3 * atoms)
    }

    /// Starts from the cell's state and its accelerations, with steps h_φ and h_S.
    pub fn new(cell: &Supercell, acc: &Accelerations, h: [f64; 2]) -> Self {
        let (mut a, mut b, mut c) = (Vec::new(), Vec::new(), Vec::new());
        let s = Gear::new(flat_v3(&cell.s, &mut a), flat_v3(&cell.s_dot, &mut b), flat_v3(&acc.s, &mut c), h[1]);
        let phi = Gear::new(&flat_m3(&cell.phi), &flat_m3(&cell.phi_dot), &flat_m3(&acc.phi), h[0]);
        CellGear { phi, s, q: a, v: b }
    }

    /// Corrects φ and/or S (`due`) with the accelerations at their predicted values.
    pub fn correct(&mut self, acc: &Accelerations, due: [bool; 2]) {
        if due[0] {
            self.phi.step(&flat_m3(&acc.phi));
        }
        if due[1] {
            let mut a = std::mem::take(&mut self.q);
            self.s.step(flat_v3(&acc.s, &mut a));
            self.q = a;
        }
    }

    /// Puts the cell at fractions `f` of the two variables' current steps.
    pub fn place(&mut self, cell: &mut Supercell, f: [f64; 2]) {
        let (mut q, mut v) = ([0.0; 9], [0.0; 9]);
        self.phi.at(f[0], &mut q, &mut v);
        cell.set_phi(&m3_of(&q), &m3_of(&v));
        let n = 3 * cell.len();
        self.q.resize(n, 0.0);
        self.v.resize(n, 0.0);
        self.s.at(f[1], &mut self.q, &mut self.v);
        for i in 0..cell.len() {
            cell.s[i] = [self.q[3 * i], self.q[3 * i + 1], self.q[3 * i + 2]];
            cell.s_dot[i] = [self.v[3 * i], self.v[3 * i + 1], self.v[3 * i + 2]];
        }
    }

    /// Takes the cell's φ, S and rates as the corrected point (after a projection, the frozen
    /// filter or the absorber).
    pub fn reset(&mut self, cell: &Supercell) {
        self.phi.reset(&flat_m3(&cell.phi), &flat_m3(&cell.phi_dot));
        let (mut q, mut v) = (std::mem::take(&mut self.q), std::mem::take(&mut self.v));
        self.s.reset(flat_v3(&cell.s, &mut q), flat_v3(&cell.s_dot, &mut v));
        (self.q, self.v) = (q, v);
    }
}

#[cfg(test)]
mod tests {
    use super::Gear;

    /// The harmonic oscillator q̈ = −ω² q over `periods` with step ω h = `wh`: the largest error
    /// against cos ωt, and the relative energy change at the end.
    fn oscillator(wh: f64, periods: f64) -> (f64, f64) {
        let (w, h) = (1.0, wh);
        let mut g = Gear::new(&[1.0], &[0.0], &[-1.0], h);
        let steps = (periods * 2.0 * std::f64::consts::PI / h).round() as usize;
        let (mut q, mut v) = ([1.0], [0.0]);
        let mut err = 0.0f64;
        for n in 1..=steps {
            // The acceleration at the prediction, as the zone gets it from LAMMPS's forces there.
            let mut qp = [0.0];
            g.at(1.0, &mut qp, &mut v);
            g.step(&[-w * w * qp[0]]);
            g.at(0.0, &mut q, &mut v);
            err = err.max((q[0] - (w * n as f64 * h).cos()).abs());
        }
        (err, (0.5 * v[0] * v[0] + 0.5 * w * w * q[0] * q[0] - 0.5) / 0.5)
    }

    #[test]
    fn gear_integrates_the_oscillator_to_its_order() {
        // Halving h divides the error over 10 periods by 2⁵ for this linear problem (measured:
        // 2.26e-5 at ω h = 0.1, 7.07e-7 at 0.05, order 5.00).
        let (e1, _) = oscillator(0.1, 10.0);
        let (e2, _) = oscillator(0.05, 10.0);
        assert!(e1 < 1e-3 && e2 < e1, "errors {e1:e}, {e2:e}");
        let order = (e1 / e2).log2();
        assert!((4.5..5.5).contains(&order), "order {order} ({e1:e} → {e2:e})");
    }

    #[test]
    fn gear_is_not_symplectic_its_energy_drifts() {
        // At ω h = 0.16 (the fastest wave1d mode at 1 fs) Gear's energy drifts steadily instead
        // of oscillating like Verlet's (whose error stays (ωh)²/8 = 3e-3): measured 2.4 % after
        // 500 periods and 4.9 % after 1000.
        let (_, d1) = oscillator(0.16, 500.0);
        let (_, d2) = oscillator(0.16, 1000.0);
        assert!(d1.abs() > 1e-2 && d2.abs() > 1.8 * d1.abs(), "drifts {d1:e}, {d2:e}");
    }
}
