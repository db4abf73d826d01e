//! The absorber of the transition zone: it removes what the macro region cannot carry and
//! leaves what it can (docs/design.md section 2, "The filter"). The paper's filter (frozen S_i,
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
//!
//! In 2-D ([`Absorber2`]) the fit is a tensor product of the same quintic B-splines, fitted
//! to both velocity components, mass-weighted, over T's atoms *and* M's points near T (M's
//! points carry the smooth field by construction, so the fit is two-sided at the T | M
//! interface and needs no taper there); the damping rate ramps in the distance to M, which
//! makes the corners, where two sides' ramps meet, follow from the distance itself.

use crate::lattice::Chain;
use crate::linalg::ProfileCholesky;
use crate::tensor::V3;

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

/// The normal matrix's factor: A plus a ridge of 1e-9 of A's largest diagonal entry, which
/// keeps basis functions with little data solvable (their coefficients then stay near zero).
fn factor_normal(first: Vec<usize>, a: impl Fn(usize, usize) -> f64) -> ProfileCholesky {
    let ridge = 1e-9 * (0..first.len()).map(|i| a(i, i)).fold(0.0, f64::max);
    ProfileCholesky::factor(first, a, ridge)
}

/// The SPAN basis functions at knot coordinate `t` (positions over the knot spacing from
/// the grid's origin) on a grid of `nb` functions: the first one's index and the values.
fn basis_at(t: f64, nb: usize) -> (usize, [f64; SPAN]) {
    let j0 = (t.floor() as i64 - 2).clamp(0, (nb - SPAN) as i64) as usize;
    (j0, std::array::from_fn(|k| bspline(t - (j0 + k) as f64)))
}

/// A least-squares fit onto one knot grid: the basis at each atom and the band factor of the
/// normal matrix (bandwidth SPAN − 1: overlapping B-splines), built once from the reference
/// positions.
struct Grid {
    /// Per atom: index of its first basis function and the six values.
    basis: Vec<(usize, [f64; SPAN])>,
    band: ProfileCholesky,
}

impl Grid {
    fn new(x: &[f64], origin: f64, spacing: f64, nb: usize) -> Self {
        let basis: Vec<(usize, [f64; SPAN])> = x.iter().map(|&xi| basis_at((xi - origin) / spacing, nb)).collect();
        let mut a = vec![vec![0.0; nb]; nb];
        for (j0, b) in &basis {
            for p in 0..SPAN {
                for q in 0..SPAN {
                    a[j0 + p][j0 + q] += b[p] * b[q];
                }
            }
        }
        Grid { basis, band: factor_normal((0..nb).map(|i| i.saturating_sub(SPAN - 1)).collect(), |i, j| a[i][j]) }
    }

    /// The fit's coefficients of `v` into `c`.
    fn solve(&self, v: &[f64], c: &mut Vec<f64>) {
        c.clear();
        c.resize(self.band.len(), 0.0);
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
        self.band.solve_one(c);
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

/// What the zone needs of an absorber: velocities in, damped velocities out.
pub trait Damper {
    /// Damps the atoms' velocities `v` over `dt`, and those of the extra data points
    /// `points` the absorber was built with (none in 1-D); returns the energy taken out (eV).
    fn apply(&mut self, v: &mut [V3], points: &mut [V3], dt: f64) -> f64;
}

/// The damping rule of both absorbers, v ← v̄ + (v − v̄) e^{−γ Δt} atom by atom, and the
/// energy it takes.
struct Damping {
    /// Damping rate of each atom (ps⁻¹): 0 outside the absorbing cells.
    gamma: Vec<f64>,
    /// e^{−γ Δt} of each atom for the Δt of the last call.
    decay: Vec<f64>,
    decay_dt: f64,
    mass: Vec<f64>,
}

impl Damping {
    fn new(gamma: Vec<f64>, mass: &[f64]) -> Self {
        Damping { gamma, decay: Vec::new(), decay_dt: 0.0, mass: mass.to_vec() }
    }

    fn prepare(&mut self, dt: f64) {
        if self.decay.is_empty() || self.decay_dt != dt {
            self.decay = self.gamma.iter().map(|g| (-g * dt).exp()).collect();
            self.decay_dt = dt;
        }
    }

    /// Damps `v` (one component, by atom) towards the smooth field `smooth(i)` and returns
    /// Σ m (v_before² − v_after²).
    fn damp(&self, v: &mut [f64], smooth: impl Fn(usize) -> f64) -> f64 {
        let mut removed = 0.0;
        for i in 0..v.len() {
            if self.gamma[i] == 0.0 {
                continue;
            }
            let smooth = smooth(i);
            let before = v[i];
            v[i] = smooth + (before - smooth) * self.decay[i];
            removed += self.mass[i] * (before * before - v[i] * v[i]);
        }
        removed
    }
}

/// The stadium damper over the atoms of the transition zone (1-D).
pub struct Absorber {
    chain: Chain,
    grids: [Grid; 2],
    damping: Damping,
    /// Scratch: the two grids' coefficients, and one velocity component.
    coefficients: [Vec<f64>; 2],
    scratch: Vec<f64>,
}

impl Absorber {
    /// `x`: reference positions of the zone's atoms; the absorbing part is x ≥ `start`, ramping
    /// to `gamma_max` at `end` (the T | M interface).
    pub fn new(chain: Chain, x: &[f64], mass: &[f64], start: f64, end: f64, gamma_max: f64, knot_spacing: f64) -> Self {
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
            chain,
            grids: [grid(0.0), grid(0.5 * knot_spacing)],
            damping: Damping::new(gamma, mass),
            coefficients: [Vec::new(), Vec::new()],
            scratch: Vec::new(),
        }
    }

    /// Damps the velocities `v` (one component, by atom) over `dt`; returns the energy taken
    /// out (eV).
    pub fn apply_line(&mut self, v: &mut [f64], dt: f64) -> f64 {
        self.damping.prepare(dt);
        let [ca, cb] = &mut self.coefficients;
        self.grids[0].solve(v, ca);
        self.grids[1].solve(v, cb);
        let (g, ca, cb) = (&self.grids, &*ca, &*cb);
        // Σ m (v_before² − v_after²), turned into energy once.
        let removed = self.damping.damp(v, |i| 0.5 * (g[0].at(i, ca) + g[1].at(i, cb)));
        crate::units::kinetic_energy(1.0, removed)
    }
}

impl Damper for Absorber {
    /// The chain's velocities are along it.
    fn apply(&mut self, v: &mut [V3], _points: &mut [V3], dt: f64) -> f64 {
        let mut line = std::mem::take(&mut self.scratch);
        line.clear();
        line.extend(v.iter().map(|v| self.chain.along(*v)));
        let removed = self.apply_line(&mut line, dt);
        v.iter_mut().zip(&line).for_each(|(v, l)| self.chain.set_along(v, *l));
        self.scratch = line;
        removed
    }
}

/// A mass-weighted least-squares fit onto one tensor-product knot grid of `nx × ny`
/// functions, of which only those with data in their support are kept (T is a frame: most of
/// the grid over A has none), numbered row by row; each data point's 36 functions (their
/// indices and values) and the band factor of the normal matrix BᵀWB.
struct Grid2 {
    basis: Vec<([usize; SPAN * SPAN], [f64; SPAN * SPAN])>,
    weight: Vec<f64>,
    band: ProfileCholesky,
}

impl Grid2 {
    fn new(x: &[V3], weight: &[f64], origin: [f64; 2], spacing: f64, n: [usize; 2]) -> Self {
        let full: Vec<([usize; SPAN * SPAN], [f64; SPAN * SPAN])> = x
            .iter()
            .map(|p| {
                let (jx, bx) = basis_at((p[0] - origin[0]) / spacing, n[0]);
                let (jy, by) = basis_at((p[1] - origin[1]) / spacing, n[1]);
                (std::array::from_fn(|k| (jy + k / SPAN) * n[0] + jx + k % SPAN), std::array::from_fn(|k| bx[k % SPAN] * by[k / SPAN]))
            })
            .collect();
        // Keep the functions with data in their support, in grid order. (Dropping those that
        // see little data, below 5 % of the best-seen one's Σ w B², kept the fit from following
        // short waves along the data's edges but cost long ones 1 % of themselves there.)
        let mut seen = vec![0.0; n[0] * n[1]];
        for ((i, b), w) in full.iter().zip(weight) {
            i.iter().zip(b).for_each(|(&i, b)| seen[i] += w * b * b);
        }
        let mut index = vec![usize::MAX; n[0] * n[1]];
        let mut kept = 0;
        for (i, s) in seen.iter().enumerate() {
            if *s > 0.0 {
                index[i] = kept;
                kept += 1;
            }
        }
        // A dropped function's value goes nowhere: its column index is `kept` (a slot that
        // is never solved for and always zero) and its weight zero.
        let basis: Vec<_> = full
            .into_iter()
            .map(|(i, mut b)| {
                for k in 0..SPAN * SPAN {
                    if index[i[k]] == usize::MAX {
                        b[k] = 0.0;
                    }
                }
                (i.map(|i| index[i].min(kept)), b)
            })
            .collect();
        // Each function's row of the normal matrix starts at the lowest function it shares a
        // data point with.
        let mut first: Vec<usize> = (0..kept).collect();
        for (idx, _) in &basis {
            let lo = *idx.iter().min().expect("36 functions");
            idx.iter().filter(|&&i| i < kept).for_each(|&i| first[i] = first[i].min(lo));
        }
        let mut a: Vec<Vec<f64>> = (0..kept).map(|i| vec![0.0; i - first[i] + 1]).collect();
        for ((idx, b), w) in basis.iter().zip(weight) {
            for p in (0..SPAN * SPAN).filter(|&p| idx[p] < kept) {
                let wb = w * b[p];
                for q in 0..SPAN * SPAN {
                    if idx[q] <= idx[p] {
                        a[idx[p]][idx[q] - first[idx[p]]] += wb * b[q];
                    }
                }
            }
        }
        let band = factor_normal(first.clone(), |i, j| a[i][j - first[i]]);
        Grid2 { basis, weight: weight.to_vec(), band }
    }

    /// The coefficients of the fit to the data `v` (one component, by data point) into `c`.
    fn solve(&self, v: impl Iterator<Item = f64>, c: &mut Vec<f64>) {
        let kept = self.band.len();
        c.clear();
        c.resize(kept + 1, 0.0);
        for (((idx, b), w), vi) in self.basis.iter().zip(&self.weight).zip(v) {
            let wv = w * vi;
            for p in 0..SPAN * SPAN {
                c[idx[p]] += b[p] * wv;
            }
        }
        c[kept] = 0.0;
        self.band.solve_one(&mut c[..kept]);
    }

    /// The fitted field at data point `i`.
    #[inline]
    fn at(&self, i: usize, c: &[f64]) -> f64 {
        let (idx, b) = &self.basis[i];
        (0..SPAN * SPAN).map(|p| b[p] * c[idx[p]]).sum()
    }
}

/// The 2-D stadium damper: both velocity components of T's atoms and of M's points near T,
/// fitted together on one knot grid, each damped towards the fit at its own rate γ_i. The fit
/// is weighted by w_i = m_i (1 − e^{−γ_i Δt}), which makes the damper passive: with v̄ the
/// w-orthogonal projection of v and r = v − v̄, the update v ← v̄ + e r changes the kinetic
/// energy by −Σ w_i v̄_i·r_i − ½ Σ m_i (1 − e_i²) r_i², and the first sum vanishes by the
/// projection's orthogonality. (A fit weighted by mass over T's atoms and M's undamped points
/// has no such sign: it returns up to 1 % of E0 to plane waves at 30°, and takes 1.2 % of the
/// longest, which M carries; docs/coupling.md, "R(k, θ)".) M's points are damped too, at rates
/// that fall to 0 at the edge of the region the fit reads: the fit is two-sided at T | M, as
/// the smooth field needs. (A second grid offset by half a knot, averaged as in 1-D, costs
/// 1.8 s more on wave2d; docs/coupling.md, "2-D".)
pub struct Absorber2 {
    grid: Grid2,
    damping: Damping,
    atoms: usize,
    /// The Δt the weights were made for (s).
    dt: f64,
    coefficients: Vec<f64>,
    scratch: Vec<f64>,
}

impl Absorber2 {
    /// Atoms at reference positions `x` with masses `mass` and damping rates `gamma` (ps⁻¹),
    /// and the data points `points` with masses `point_mass` and rates `point_gamma`; knots
    /// `knot_spacing` apart; applied every `dt` ps.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        x: &[V3],
        mass: &[f64],
        gamma: Vec<f64>,
        points: &[V3],
        point_mass: &[f64],
        point_gamma: Vec<f64>,
        knot_spacing: f64,
        dt: f64,
    ) -> Self {
        let all: Vec<V3> = x.iter().chain(points).copied().collect();
        let masses: Vec<f64> = mass.iter().chain(point_mass).copied().collect();
        let rates: Vec<f64> = gamma.into_iter().chain(point_gamma).collect();
        let weight: Vec<f64> = masses.iter().zip(&rates).map(|(m, g)| m * (1.0 - (-g * dt).exp())).collect();
        let (lo, hi) = crate::tensor::bounding_box(&all);
        let n = [0, 1].map(|d| ((hi[d] - lo[d]) / knot_spacing).ceil() as usize + SPAN + 1);
        Absorber2 {
            grid: Grid2::new(&all, &weight, [0, 1].map(|d| lo[d] - 2.0 * knot_spacing), knot_spacing, n),
            damping: Damping::new(rates, &masses),
            atoms: x.len(),
            dt,
            coefficients: Vec::new(),
            scratch: Vec::new(),
        }
    }
}

impl Damper for Absorber2 {
    fn apply(&mut self, v: &mut [V3], points: &mut [V3], dt: f64) -> f64 {
        assert_eq!(v.len(), self.atoms, "one velocity per atom");
        assert!((dt - self.dt).abs() <= 1e-12 * self.dt, "the absorber's weights are for Δt = {} ps, not {dt}", self.dt);
        self.damping.prepare(dt);
        let mut removed = 0.0;
        let mut line = std::mem::take(&mut self.scratch);
        for d in 0..2 {
            line.clear();
            line.extend(v.iter().chain(points.iter()).map(|v| v[d]));
            self.grid.solve(line.iter().copied(), &mut self.coefficients);
            let (g, c) = (&self.grid, &self.coefficients);
            removed += self.damping.damp(&mut line, |i| g.at(i, c));
            v.iter_mut().chain(points.iter_mut()).zip(&line).for_each(|(v, l)| v[d] = *l);
        }
        self.scratch = line;
        crate::units::kinetic_energy(1.0, removed)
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
        let chain = crate::lattice::Lattice::new(crate::lattice::LatticeKind::Chain, 2.878).chain().expect("a chain");
        let mut abs = Absorber::new(chain, &x, &m, 0.0, x[199], 10.0, 1.75 * 5.0 * 2.878);
        let k = 0.5 / (5.0 * 2.878);
        let smooth: Vec<f64> = x.iter().map(|x| (k * x).sin()).collect();
        let fitted = 0.5 * (abs.grids[0].fit(&smooth)[100] + abs.grids[1].fit(&smooth)[100]);
        assert!((fitted - smooth[100]).abs() < 1e-3, "{fitted} vs {}", smooth[100]);
        let mut zig: Vec<f64> = (0..200).map(|i| if i % 2 == 0 { 1.0 } else { -1.0 }).collect();
        let removed = abs.apply_line(&mut zig, 1.0);
        // Three quarters along the ramp γ ≈ 5.6 ps⁻¹: after 1 ps the zig-zag is gone there.
        assert!(zig[150].abs() < 1e-2, "{}", zig[150]);
        assert!(removed > 0.0);
    }

    /// The 2-D damper never adds energy: on a frame of atoms and M's points (the layout of the
    /// next test), 40 velocity fields (a smooth wave of amplitude 1 plus noise of 1e-3: there the
    /// fit's cross term Σ w v̄·r, which a mass-weighted fit leaves, outweighs Σ r², and the fit
    /// weighted by mass alone gains energy in most trials), the kinetic energy Σ m v²/2 computed here from the velocities before and after each
    /// application falls or stays, to round-off (1e-12 of it), and equals the damper's own
    /// account of what it took to 1e-9.
    #[test]
    fn the_plane_damper_is_passive() {
        let (a0, h) = (2.878, 3.0 * 2.878);
        let (row, half, thick) = (a0 * 3f64.sqrt() / 2.0, 60.0, 25.0);
        let x: Vec<V3> = (-40i64..=40)
            .flat_map(|j| (-40i64..=40).map(move |i| [a0 * (i as f64 + 0.5 * j.rem_euclid(2) as f64), row * j as f64, 0.0]))
            .filter(|p| (half - thick..=half).contains(&p[0].abs().max(p[1].abs())))
            .collect();
        let points: Vec<V3> = (-14i64..=14)
            .flat_map(|j| {
                (-14i64..=14).map(move |i| [h * (i as f64 + 0.5 * j.rem_euclid(2) as f64), h * 3f64.sqrt() / 2.0 * j as f64, 0.0])
            })
            .filter(|p| (half + 3.0..half + 50.0).contains(&p[0].abs().max(p[1].abs())))
            .collect();
        let depth = |p: &V3| (half - p[0].abs().max(p[1].abs())) / thick;
        let gamma: Vec<f64> = x.iter().map(|p| 20.0 * (1.0 - depth(p)).powi(2)).collect();
        let point_gamma: Vec<f64> = points.iter().map(|p| 20.0 * (1.0 - (p[0].abs().max(p[1].abs()) - half) / 50.0).powi(2)).collect();
        let (m, pm) = (vec![26.98; x.len()], vec![9.0 * 26.98; points.len()]);
        let dt = 0.032;
        let mut abs = Absorber2::new(&x, &m, gamma, &points, &pm, point_gamma, 1.75 * h, dt);
        let kinetic = |v: &[V3], pv: &[V3]| {
            let e: f64 = v.iter().zip(&m).chain(pv.iter().zip(&pm)).map(|(v, m)| m * (v[0] * v[0] + v[1] * v[1])).sum();
            crate::units::kinetic_energy(1.0, e)
        };
        let mut seed = 11u64;
        let mut rand = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            2.0 * ((seed >> 11) as f64 / (1u64 << 53) as f64) - 1.0
        };
        for trial in 0..40 {
            let k = 0.02 * trial as f64;
            let wave = |p: &V3| (k * p[0] + 0.5 * k * p[1]).sin();
            let mut v: Vec<V3> = x.iter().map(|p| [wave(p) + 1e-3 * rand(), 1e-3 * rand(), 0.0]).collect();
            let mut pv: Vec<V3> = points.iter().map(|p| [wave(p) + 1e-3 * rand(), 1e-3 * rand(), 0.0]).collect();
            let before = kinetic(&v, &pv);
            let account = abs.apply(&mut v, &mut pv, dt);
            let after = kinetic(&v, &pv);
            assert!(after <= before * (1.0 + 1e-12), "trial {trial}: {before} → {after}");
            assert!(
                (account - (before - after)).abs() <= 1e-9 * before,
                "trial {trial}: took {account}, the energy fell by {}",
                before - after
            );
        }
    }

    /// The 2-D fit on a frame of triangular-lattice atoms 25 Å thick (a0 = 2.878 Å, h = 3 a0,
    /// knots 1.75 h) with M's points outside it, the damping ramped as in T (0 at the frame's
    /// inner edge, γ = 10 ps⁻¹ at its outer one, quadratically): over 1 ps a plane wave of
    /// kh = 0.5 in both components changes by less than 1e-4 of itself, and the lattice's
    /// zig-zag between rows (λ = √3 a0, beyond any knot grid) keeps less than 2 % of its
    /// energy in the outer half.
    #[test]
    fn plane_fit_passes_long_waves_and_damps_short_ones() {
        let (a0, h) = (2.878, 3.0 * 2.878);
        let (row, half, thick) = (a0 * 3f64.sqrt() / 2.0, 60.0, 25.0);
        let mut x = Vec::new();
        for j in -40i64..=40 {
            for i in -40i64..=40 {
                let p = [a0 * (i as f64 + 0.5 * j.rem_euclid(2) as f64), row * j as f64, 0.0];
                let r = p[0].abs().max(p[1].abs());
                if (half - thick..=half).contains(&r) {
                    x.push(p);
                }
            }
        }
        let mut points = Vec::new();
        for j in -14i64..=14 {
            for i in -14i64..=14 {
                let p = [h * (i as f64 + 0.5 * j.rem_euclid(2) as f64), h * 3f64.sqrt() / 2.0 * j as f64, 0.0];
                let r = p[0].abs().max(p[1].abs());
                if r > half + 3.0 && r < half + 50.0 {
                    points.push(p);
                }
            }
        }
        let depth = |p: &V3| (half - p[0].abs().max(p[1].abs())) / thick;
        let gamma: Vec<f64> = x.iter().map(|p| 10.0 * (1.0 - depth(p)).powi(2)).collect();
        let m = vec![26.98; x.len()];
        let pm = vec![9.0 * 26.98; points.len()];
        let mut abs = Absorber2::new(&x, &m, gamma, &points, &pm, vec![10.0; points.len()], 1.75 * h, 1.0);
        let k = [0.5 / h * 0.6, 0.5 / h * 0.8];
        let wave = |p: &V3| -> V3 {
            let s = (k[0] * p[0] + k[1] * p[1]).sin();
            [s, -0.5 * s, 0.0]
        };
        let (mut v, mut pv): (Vec<V3>, Vec<V3>) = (x.iter().map(wave).collect(), points.iter().map(wave).collect());
        let before = v.clone();
        abs.apply(&mut v, &mut pv, 1.0);
        let change = v.iter().zip(&before).map(|(a, b)| (a[0] - b[0]).abs().max((a[1] - b[1]).abs())).fold(0.0, f64::max);
        assert!(change < 1e-4, "a kh = 0.5 wave changed by {change} (amplitude 1)");
        let zig = |p: &V3| -> V3 {
            let s = if ((p[1] / row).round() as i64).rem_euclid(2) == 0 { 1.0 } else { -1.0 };
            [s, s, 0.0]
        };
        let mut v: Vec<V3> = x.iter().map(zig).collect();
        let removed = abs.apply(&mut v, &mut vec![[0.0; 3]; points.len()], 1.0);
        // Its energy in the outer half (the fit follows it a little along the outermost two
        // rows, to 0.25 of it, where M's points end the data).
        let outer = x.iter().zip(&v).filter(|(p, _)| depth(p) < 0.5);
        let (left, all) = outer.fold((0.0, 0.0), |(l, a), (_, v)| (l + v[0] * v[0] + v[1] * v[1], a + 2.0));
        assert!(left < 0.02 * all, "zig-zag energy left in the outer half: {:.3e} of it", left / all);
        assert!(removed > 0.0);
    }
}
