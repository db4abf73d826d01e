//! The absorber of the transition zone: it removes what the macro region cannot carry and
//! leaves what it can (DESIGN.md section 2, "The filter"). The paper's filter (frozen S_i,
//! Eq. 26) is a conservative constraint and releases nothing; damping Ṡ_i inside 5-atom cells
//! is not selective. This is a "stadium" damper on the velocity left over after projecting the
//! atom velocities onto a smooth coarse field: a least-squares quintic B-spline with knots
//! `knot_spacing` apart, on two knot grids offset by half a knot (averaged, against the grid's
//! own resonance). A quintic spline with knots Δ apart follows a wave of k Δ ≤ 1.6 to a relative
//! energy error below 1e-10 and cannot follow one of k Δ ≳ π, so with Δ = 1.75 h the waves the
//! PD carries well (kh ≤ 0.9) pass and those above its top frequency (kh ≳ 2) are damped. (The
//! cubic spline first tried lost 1.5 % of a kh = 0.9 packet.) The damping rate ramps
//! quadratically from 0 to γ over the absorbing cells, tapered off again over the last knots
//! before the interface, and is applied exactly, v ← v̄ + (v − v̄) e^{−γ Δt}, so short waves are
//! taken out over many cells without a reflecting step. Measured R(k): docs/coupling.md.

/// Knots between the end of the damping and the T | M interface.
const TAPER_GAP: f64 = 2.0;

/// Basis functions that overlap one point: the quintic B-spline spans six knot intervals.
const SPAN: usize = 6;

/// Quintic B-spline B(s), support |s| < 3: (1/120) Σ_j (−1)^j C(6, j) (3 − j − |s|)₊⁵.
fn bspline(s: f64) -> f64 {
    let a = s.abs();
    let p = |x: f64| if x > 0.0 { x.powi(5) } else { 0.0 };
    (p(3.0 - a) - 6.0 * p(2.0 - a) + 15.0 * p(1.0 - a)) / 120.0
}

/// A least-squares fit onto one knot grid: the basis at each atom and the Cholesky factor of
/// the normal matrix, built once from the reference positions. The normal matrix has bandwidth
/// SPAN − 1 (overlapping B-splines), and so has its factor, stored by rows as the SPAN entries
/// L[i][i − SPAN + 1 ..= i] with the diagonal's inverse apart (the per-step path divides
/// nothing).
struct Grid {
    /// Per atom: index of its first basis function and the six values.
    basis: Vec<(usize, [f64; SPAN])>,
    band: Vec<[f64; SPAN]>,
    inv_diag: Vec<f64>,
}

impl Grid {
    fn new(x: &[f64], origin: f64, spacing: f64, nb: usize) -> Self {
        let basis: Vec<(usize, [f64; SPAN])> = x
            .iter()
            .map(|&xi| {
                let t = (xi - origin) / spacing;
                let j0 = (t.floor() as i64 - 2).clamp(0, (nb - SPAN) as i64) as usize;
                (j0, std::array::from_fn(|k| bspline(t - (j0 + k) as f64)))
            })
            .collect();
        let mut a = vec![vec![0.0; nb]; nb];
        for (j0, b) in &basis {
            for p in 0..SPAN {
                for q in 0..SPAN {
                    a[j0 + p][j0 + q] += b[p] * b[q];
                }
            }
        }
        // A ridge of 1e-9 of the diagonal keeps end functions with little support solvable.
        let ridge = 1e-9 * (0..nb).map(|i| a[i][i]).fold(0.0, f64::max);
        for (i, row) in a.iter_mut().enumerate() {
            row[i] += ridge;
        }
        // Dense Cholesky (nb is a few dozen), then its band.
        let mut l = vec![vec![0.0; nb]; nb];
        for i in 0..nb {
            for j in 0..=i {
                let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
                l[i][j] = if i == j { (a[i][i] - s).sqrt() } else { (a[i][j] - s) / l[j][j] };
            }
        }
        let band = (0..nb).map(|i| std::array::from_fn(|k| (i + k + 1).checked_sub(SPAN).map_or(0.0, |j| l[i][j]))).collect();
        let inv_diag = (0..nb).map(|i| 1.0 / l[i][i]).collect();
        Grid { basis, band, inv_diag }
    }

    /// The fit's coefficients of `v` into `c`.
    fn solve(&self, v: &[f64], c: &mut Vec<f64>) {
        let nb = self.band.len();
        c.clear();
        c.resize(nb, 0.0);
        // Bᵀ v, summed in registers over the runs of atoms that share their first basis
        // function (through memory, each atom waited for the previous one's stores).
        let (mut first, mut acc) = (usize::MAX, [0.0; SPAN]);
        let flush = |c: &mut [f64], first: usize, acc: &[f64; SPAN]| {
            if first != usize::MAX {
                c[first..first + SPAN].iter_mut().zip(acc).for_each(|(c, a)| *c += a);
            }
        };
        for ((j0, b), vi) in self.basis.iter().zip(v) {
            if *j0 != first {
                flush(c, first, &acc);
                (first, acc) = (*j0, [0.0; SPAN]);
            }
            for p in 0..SPAN {
                acc[p] += b[p] * vi;
            }
        }
        flush(c, first, &acc);
        // L y = c, then Lᵀ c = y, within the band.
        for i in 0..nb {
            let row = &self.band[i];
            let mut s = c[i];
            for k in (SPAN - 1).saturating_sub(i)..SPAN - 1 {
                s -= row[k] * c[i + k + 1 - SPAN];
            }
            c[i] = s * self.inv_diag[i];
        }
        for i in (0..nb).rev() {
            c[i] *= self.inv_diag[i];
            let ci = c[i];
            let row = &self.band[i];
            for k in (SPAN - 1).saturating_sub(i)..SPAN - 1 {
                c[i + k + 1 - SPAN] -= row[k] * ci;
            }
        }
    }

    /// The fitted field at atom `i` from the coefficients `c`.
    #[inline]
    fn at(&self, i: usize, c: &[f64]) -> f64 {
        let (j0, b) = &self.basis[i];
        let cs = &c[*j0..*j0 + SPAN];
        (0..SPAN).map(|p| b[p] * cs[p]).sum()
    }

    /// The fitted field at every atom.
    #[cfg(test)]
    fn fit(&self, v: &[f64]) -> Vec<f64> {
        let mut c = Vec::new();
        self.solve(v, &mut c);
        (0..v.len()).map(|i| self.at(i, &c)).collect()
    }
}

/// The stadium damper over the atoms of the transition zone (1-D).
pub struct Absorber {
    grids: [Grid; 2],
    /// Damping rate of each atom (ps⁻¹): 0 outside the absorbing cells.
    gamma: Vec<f64>,
    /// e^{−γ Δt} of each atom for the Δt of the last call.
    decay: Vec<f64>,
    decay_dt: f64,
    mass: Vec<f64>,
    /// Energy taken out so far (eV).
    pub removed: f64,
    /// Scratch: the two grids' coefficients.
    coefficients: [Vec<f64>; 2],
}

impl Absorber {
    /// `x`: reference positions of the zone's atoms; the absorbing part is x ≥ `start`, ramping
    /// to `gamma_max` at `end` (the T | M interface).
    pub fn new(x: &[f64], mass: &[f64], start: f64, end: f64, gamma_max: f64, knot_spacing: f64) -> Self {
        let (lo, hi) = x.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        let nb = ((hi - lo) / knot_spacing).ceil() as usize + SPAN + 1;
        let grid = |shift: f64| Grid::new(x, lo - 2.0 * knot_spacing - shift, knot_spacing, nb);
        // Quadratic ramp up to the interface, tapered to zero over the last two knots, where the
        // fit has data on one side only and follows the wave least well.
        let gamma = x
            .iter()
            .map(|&xi| {
                let s = ((xi - start) / (end - start)).clamp(0.0, 1.0);
                let taper = ((end - xi - TAPER_GAP * knot_spacing) / (2.0 * knot_spacing)).clamp(0.0, 1.0);
                if xi < start {
                    0.0
                } else {
                    gamma_max * s * s * taper
                }
            })
            .collect();
        Absorber {
            grids: [grid(0.0), grid(0.5 * knot_spacing)],
            gamma,
            decay: Vec::new(),
            decay_dt: 0.0,
            mass: mass.to_vec(),
            removed: 0.0,
            coefficients: [Vec::new(), Vec::new()],
        }
    }

    /// Damps the velocities `v` (one component, by atom) over `dt`.
    pub fn apply(&mut self, v: &mut [f64], dt: f64) {
        if self.decay.is_empty() || self.decay_dt != dt {
            self.decay = self.gamma.iter().map(|g| (-g * dt).exp()).collect();
            self.decay_dt = dt;
        }
        let [ca, cb] = &mut self.coefficients;
        self.grids[0].solve(v, ca);
        self.grids[1].solve(v, cb);
        // Σ m (v_before² − v_after²), turned into energy once.
        let mut removed = 0.0;
        for i in 0..v.len() {
            if self.gamma[i] == 0.0 {
                continue;
            }
            let smooth = 0.5 * (self.grids[0].at(i, ca) + self.grids[1].at(i, cb));
            let before = v[i];
            v[i] = smooth + (before - smooth) * self.decay[i];
            removed += self.mass[i] * (before * before - v[i] * v[i]);
        }
        self.removed += crate::units::kinetic_energy(1.0, removed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smooth_fields_pass_and_short_waves_are_damped() {
        // 200 atoms of 2.878 Å, knots 1.75 h = 25 Å apart: a wave of kh = 0.5 (λ ≈ 181 Å) is
        // fitted almost exactly; the zone-edge zig-zag (λ = 2 a0) is not fitted at all.
        let x: Vec<f64> = (0..200).map(|i| i as f64 * 2.878).collect();
        let m = vec![26.98; 200];
        let mut abs = Absorber::new(&x, &m, 0.0, x[199], 10.0, 1.75 * 5.0 * 2.878);
        let k = 0.5 / (5.0 * 2.878);
        let smooth: Vec<f64> = x.iter().map(|x| (k * x).sin()).collect();
        let fitted = 0.5 * (abs.grids[0].fit(&smooth)[100] + abs.grids[1].fit(&smooth)[100]);
        assert!((fitted - smooth[100]).abs() < 1e-3, "{fitted} vs {}", smooth[100]);
        let mut zig: Vec<f64> = (0..200).map(|i| if i % 2 == 0 { 1.0 } else { -1.0 }).collect();
        abs.apply(&mut zig, 1.0);
        // Three quarters along the ramp γ ≈ 5.6 ps⁻¹: after 1 ps the zig-zag is gone there.
        assert!(zig[150].abs() < 1e-2, "{}", zig[150]);
        assert!(abs.removed > 0.0);
    }
}
