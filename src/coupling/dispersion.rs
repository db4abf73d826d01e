//! M's dispersion put back along the lattice's lines (`docs/join2d.md` section 14).
//!
//! For a nearest-neighbour pair potential the atoms' dynamical matrix is a sum over the
//! lattice's three bond lines l, m D(q) = Σ_l K_l w(q·a0 e_l), w(x) = 2(1 − cos x), with the
//! bond stiffness K_l = φ''(a0) e_l⊗e_l + φ'(a0)/a0 (I − e_l⊗e_l). M's mesh on the super-lattice
//! of spacing h = n a0 is that lattice n times coarser with n² times the mass
//! (`coupling::network`): along each line it carries w(X), X = q·h e_l, where the atoms, seen
//! through M's points, carry T(X) = n² w(X/n). Both are sums over the same lines with the same
//! K_l, so one correction per line restores the atoms' dispersion in every direction and for
//! both polarisations at once: if each line carries T to within a relative ε, every eigenvalue of
//! M's Σ_l K_l g(X_l) lies within ε of the atoms' (K_l ⪰ 0, Courant–Fischer).
//!
//! T is algebraic in w (cos X = 4c³ − 3c with c = cos(X/n) for n = 3), with its branch point at
//! the zone edge w = 4, so polynomials in w converge slowly; a rational function does not. The
//! line carries
//!
//!   g(w) = w + w² (α + β w) / (1 + b₁ w + b₂ w²),
//!
//! fitted to T by linearised least squares over X ∈ (0, X_FIT]: the mesh's own bonds give the w,
//! and the correction is the energy
//!
//!   E_l = ½ (Δ²u)ᵀ (K_l ⊗ R) (Δ²u),  R = Q(L)⁻¹ (α + β L),  Q = 1 + b₁ L + b₂ L²,
//!
//! Δ²u the second differences u_j − 2u_{j+1} + u_{j+2} along the line (symbol −w) and L the
//! second-difference matrix of their own index (tridiag(−1, 2, −1), symbol w). R is symmetric
//! (a rational function of one symmetric matrix) and positive semidefinite where Q > 0 and
//! α + βw ≥ 0 on [0, 4] (checked when the fit is made), so E_l only adds stiffness and Verlet
//! conserves the total. Δ²u vanishes on every affine field: the patch test and the Cauchy–Born
//! stress are untouched; the correction acts on waves, never on uniform strain. It is the linear
//! stiffness about the reference (K_l at a0), as a dispersion correction is. Q is pentadiagonal:
//! factored once per line, one banded solve per line per force evaluation.

use super::seam::{lattice_lines, wrap, CbTriangles, SeamError};
use crate::linalg::ProfileCholesky;
use crate::peridynamics::CauchyBorn;
use crate::tensor::V3;
use std::collections::HashMap;

/// Upper end of the fitted band in X = q·h e_l (the zone edge is π).
pub const X_FIT: f64 = 3.0;

/// The rational line symbol of [module](self): α, β, b₁, b₂.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineSymbol {
    pub alpha: f64,
    pub beta: f64,
    pub b1: f64,
    pub b2: f64,
}

impl LineSymbol {
    /// g(w) = w + w²(α + βw)/Q(w).
    pub fn g(&self, w: f64) -> f64 {
        w + w * w * (self.alpha + self.beta * w) / (1.0 + self.b1 * w + self.b2 * w * w)
    }

    /// The fit for cells of `n` × `n` atoms: (w + a₂w² + a₃w³)/(1 + b₁w + b₂w²) against
    /// T = n² w(X/n), as T (1 + b₁w + b₂w²) − a₂w² − a₃w³ = w in least squares relative to T, over
    /// 800 points of (0, X_FIT]. None if R would not be positive semidefinite on [0, 4].
    pub fn fit(n: usize) -> Option<Self> {
        let nf = n as f64;
        let w = |x: f64| 2.0 * (1.0 - x.cos());
        let mut a = [[0.0f64; 5]; 4];
        for i in 1..=800 {
            let x = X_FIT * i as f64 / 800.0;
            let (wx, t) = (w(x), nf * nf * w(x / nf));
            // Unknowns (a₂, a₃, b₁, b₂); the row divided by T.
            let row = [wx * wx / t, wx.powi(3) / t, -wx, -wx * wx];
            let rhs = 1.0 - wx / t;
            for r in 0..4 {
                for c in 0..4 {
                    a[r][c] += row[r] * row[c];
                }
                a[r][4] += row[r] * rhs;
            }
        }
        let scale = (0..4).map(|r| a[r][r]).fold(0.0, f64::max);
        if scale < 1e-300 {
            return Some(LineSymbol { alpha: 0.0, beta: 0.0, b1: 0.0, b2: 0.0 });
        }
        for col in 0..4 {
            let piv = (col..4).max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs()))?;
            a.swap(col, piv);
            if a[col][col].abs() < 1e-14 * scale {
                // n = 1: T = w, nothing to correct.
                return Some(LineSymbol { alpha: 0.0, beta: 0.0, b1: 0.0, b2: 0.0 });
            }
            for r in 0..4 {
                if r != col {
                    let f = a[r][col] / a[col][col];
                    for c in col..5 {
                        a[r][c] -= f * a[col][c];
                    }
                }
            }
        }
        let [a2, a3, b1, b2] = std::array::from_fn(|r| a[r][4] / a[r][r]);
        let s = LineSymbol { alpha: a2 - b1, beta: a3 - b2, b1, b2 };
        let ok = (0..=400).map(|i| 4.0 * i as f64 / 400.0).all(|w| 1.0 + b1 * w + b2 * w * w > 0.0 && s.alpha + s.beta * w >= 0.0);
        ok.then_some(s)
    }

    /// max over w ∈ [0, 4] of (α + βw)/Q(w): R's largest eigenvalue.
    fn r_max(&self) -> f64 {
        (0..=400)
            .map(|i| 4.0 * i as f64 / 400.0)
            .map(|w| (self.alpha + self.beta * w) / (1.0 + self.b1 * w + self.b2 * w * w))
            .fold(0.0, f64::max)
    }
}

/// One line's part: its points, the weights s_j of its second differences (√ of the least share
/// of a bulk bond among the difference's two bonds: 1 inside and along a free edge with its rim,
/// √½ along an edge without), K_l, and Q factored (banded for an open line, dense for a closed
/// one).
///
/// An open line's end is *cut* (at the seam: the differences stop at the last point but one, and
/// L's end entry is 2, as if d were 0 beyond) or *free* (at a free edge: mirrored about the half
/// point beyond its last point, u₋₁ = u₀, so the end's own difference is u₁ − u₀, d₋₁ = d₀ and
/// L's end entry is 1). The atoms' free chain is mirror-symmetric about its last atom's half
/// spacing, so its cell means are about the same half point h/2 beyond M's last point; mirrored,
/// a free-ended line carries exactly the infinite line's operator on even fields, with the same
/// reflection phase. The mirror of an affine field has a kink, though, which would load a free edge
/// under a uniform strain that leaves the atoms' surface force-free; so the end's difference is
/// u₁ − u₀ − F·(x₁ − x₀), F the gradient of a least-squares affine fit over the points near the
/// end ([`END_FIT_RADIUS`]): zero on every affine field (the patch test), and the mirror's for
/// waves short against the fit (docs/join2d.md section 16).
struct Line {
    /// The line's points in order (a closed line's first two repeated at its end, a free end's
    /// point repeated beyond it).
    points: Vec<usize>,
    closed: bool,
    /// Each end: cut (None) or free, with the smooth gradient's share of the end's difference:
    /// points and weights c_p, Σ c_p u_p = F·(x₁ − x₀) of the least-squares affine fit near it.
    ends: [Option<Vec<(usize, f64)>>; 2],
    weight: Vec<f64>,
    k: [[f64; 2]; 2],
    q: ProfileCholesky,
}

impl Line {
    /// The line through `points` (a free end's point already repeated beyond it) with one weight
    /// per difference: Q = I + b₁L + b₂L² factored, L = tridiag(−1, l_i, −1), l_i 2 or 1 at a
    /// free end (cyclic on a closed line).
    fn new(
        mut points: Vec<usize>,
        closed: bool,
        ends: [Option<Vec<(usize, f64)>>; 2],
        weight: Vec<f64>,
        k: [[f64; 2]; 2],
        symbol: &LineSymbol,
    ) -> Self {
        let m = weight.len();
        let (b1, b2) = (symbol.b1, symbol.b2);
        let free = ends.each_ref().map(Option::is_some);
        let l = |i: usize| if (i == 0 && free[0]) || (i + 1 == m && free[1]) { 1.0 } else { 2.0 };
        let q_entry = |i: usize, j: usize| {
            let d = if closed { (i + m - j) % m } else { i - j };
            let d = if closed { d.min(m - d) } else { d };
            // L²: l_i² plus one per neighbour on the diagonal, −(l_i + l_j) beside it, 1 two away.
            let neighbours = if closed { 2 } else { usize::from(i > 0) + usize::from(i + 1 < m) };
            match d {
                0 => 1.0 + b1 * l(i) + b2 * (l(i) * l(i) + neighbours as f64),
                1 => -b1 - b2 * (l(i) + l(j)),
                2 => b2,
                _ => 0.0,
            }
        };
        let first = (0..m).map(|i| if closed { 0 } else { i.saturating_sub(2) }).collect();
        let q = ProfileCholesky::factor(first, q_entry, 0.0);
        if closed {
            points.extend_from_slice(&[points[0], points[1]]);
        }
        Line { points, closed, ends, weight, k, q }
    }

    /// The largest absolute row sum of the line's differences into `row`, and each point's
    /// absolute column sums added to `col` (rows: 1, 2, 1 times the weight, a free end's 1, 1 and
    /// its fit's |c_p|), for ‖D‖₂² ≤ ‖D‖₁‖D‖∞.
    fn sum_entries(&self, row: &mut f64, col: &mut [f64]) {
        let m = self.weight.len();
        for (j, &w) in self.weight.iter().enumerate() {
            let at_end = [j == 0, j + 1 == m];
            let fit = || (0..2).filter(move |&e| at_end[e]).flat_map(|e| self.ends[e].iter().flatten());
            let p = &self.points;
            let stencil = [(p[j], w), (p[j + 1], 2.0 * w), (p[j + 2], w)];
            let entries = || stencil.into_iter().chain(fit().map(|&(q, c)| (q, w * c.abs())));
            *row = row.max(entries().map(|(_, v)| v).sum());
            entries().for_each(|(q, v)| col[q] += v);
        }
    }

    /// Adds the line's forces −∂E_l/∂u to `force` (when given) and returns E_l (eV); `d` and `y`
    /// are scratch.
    fn accumulate(&self, symbol: &LineSymbol, u: &[V3], force: Option<&mut [V3]>, d: &mut Vec<[f64; 2]>, y: &mut Vec<[f64; 2]>) -> f64 {
        // Difference j spans points j, j + 1, j + 2 of `points`.
        let (p, m, w) = (&self.points, self.weight.len(), &self.weight);
        d.clear();
        d.extend((0..m).map(|j| {
            let (a, b, c) = (u[p[j]], u[p[j + 1]], u[p[j + 2]]);
            [w[j] * (a[0] - 2.0 * b[0] + c[0]), w[j] * (a[1] - 2.0 * b[1] + c[1])]
        }));
        for (e, j) in [(0, 0), (1, m - 1)] {
            for &(q, c) in self.ends[e].iter().flatten() {
                for k in 0..2 {
                    d[j][k] -= w[j] * c * u[q][k];
                }
            }
        }
        // y = Q⁻¹ (α + βL) d; beyond an end, d is the closed line's other end, a free end's
        // mirror (d₋₁ = d₀), or 0 at a cut end.
        let beyond = |j: usize, other: usize, free: bool| {
            if self.closed {
                d[other]
            } else if free {
                d[j]
            } else {
                [0.0; 2]
            }
        };
        y.clear();
        y.extend((0..m).map(|j| {
            let prev = if j > 0 { d[j - 1] } else { beyond(j, m - 1, self.ends[0].is_some()) };
            let next = if j + 1 < m { d[j + 1] } else { beyond(j, 0, self.ends[1].is_some()) };
            std::array::from_fn(|c| symbol.alpha * d[j][c] + symbol.beta * (2.0 * d[j][c] - prev[c] - next[c]))
        }));
        self.q.solve(y);
        let k = self.k;
        let g = |j: usize| [k[0][0] * y[j][0] + k[0][1] * y[j][1], k[1][0] * y[j][0] + k[1][1] * y[j][1]];
        let (mut energy, mut force) = (0.0, force);
        for j in 0..m {
            let (s, g) = (w[j], g(j));
            energy += 0.5 * (d[j][0] * g[0] + d[j][1] * g[1]);
            if let Some(f) = force.as_deref_mut() {
                for c in 0..2 {
                    f[p[j]][c] -= s * g[c];
                    f[p[j + 1]][c] += 2.0 * s * g[c];
                    f[p[j + 2]][c] -= s * g[c];
                }
                // A free end's difference also holds its fit's points.
                for e in (0..2).filter(|&e| j == [0, m - 1][e]) {
                    for &(q, c) in self.ends[e].iter().flatten() {
                        for k in 0..2 {
                            f[q][k] += s * c * g[k];
                        }
                    }
                }
            }
        }
        energy
    }
}

/// Radius of a free end's affine fit, in super-lattice spacings h ([`Line`]): the fit then holds
/// about 30 points and, least squares over a disc of radius r, is blind to a wave near kr ≈ 5
/// (its gradient response 8J₂(kr)/(kr)² first vanishes at kr = 5.14), wave2d's modulation at
/// r = 4h. In M alone e_M(10 ps) is 3.31 / 3.30 / 3.28 / 3.28 % at r = 3 / 4 / 5 / 6 h (the
/// mirror without the fit: 3.24 %; cut ends: 3.74 %).
const END_FIT_RADIUS: f64 = 4.0;

/// The free end's gradient share: weights c_p over the points within [`END_FIT_RADIUS`] h of
/// point `at` such that Σ_p c_p u_p = F·`step`, F the gradient of the least-squares affine fit
/// u ≈ a + F y there (y the nearest-image offsets from `at`): c_p = y'_pᵀ M⁻¹ step, y' = y − ȳ,
/// M = Σ y' y'ᵀ. Σ c_p = 0 and Σ c_p y_p = step, so every affine field gives F·step exactly.
/// None if the points near `at` lie on one line (M singular): that end stays cut.
fn end_fit(x: &[V3], near: &[usize], at: usize, step: [f64; 2], periodic: [f64; 2]) -> Option<Vec<(usize, f64)>> {
    let y: Vec<[f64; 2]> = near
        .iter()
        .map(|&p| {
            let d = wrap(periodic, [x[p][0] - x[at][0], x[p][1] - x[at][1], 0.0]);
            [d[0], d[1]]
        })
        .collect();
    let n = y.len() as f64;
    let mean = [0, 1].map(|k| y.iter().map(|v| v[k]).sum::<f64>() / n);
    let centred: Vec<[f64; 2]> = y.iter().map(|v| [v[0] - mean[0], v[1] - mean[1]]).collect();
    let mut m = [[0.0; 2]; 2];
    for v in &centred {
        for i in 0..2 {
            for j in 0..2 {
                m[i][j] += v[i] * v[j];
            }
        }
    }
    let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    let trace = m[0][0] + m[1][1];
    // Negated, so that a NaN refuses too.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if !(det > 1e-9 * trace * trace) {
        return None;
    }
    let t = [(m[1][1] * step[0] - m[0][1] * step[1]) / det, (m[0][0] * step[1] - m[1][0] * step[0]) / det];
    Some(near.iter().zip(&centred).map(|(&p, v)| (p, v[0] * t[0] + v[1] * t[1])).collect())
}

/// The per-line corrections of one mesh.
pub struct LineCorrection {
    pub symbol: LineSymbol,
    lines: Vec<Line>,
    /// A bound on the correction's stiffness norm (eV/Å²): ‖D‖₁‖D‖∞ r_max max ‖K_l‖ per direction,
    /// summed over the three directions.
    norm: f64,
}

impl LineCorrection {
    /// The corrections of `mesh` over its points `x` (the super-lattice of spacing `spacing`,
    /// periodic along `periodic` where that is non-zero) for cells of `n` × `n` atoms of
    /// `material`, whose nearest-neighbour bonds give K_l; None if the fit for `n` fails. A
    /// bond between two `rim` nodes counts whole (the rim's bonds complete it,
    /// `EdgeNetwork::rim`).
    pub fn new(
        x: &[V3],
        mesh: &CbTriangles,
        spacing: f64,
        periodic: [f64; 2],
        n: usize,
        material: &CauchyBorn,
        rim: &[bool],
    ) -> Result<Option<Self>, SeamError> {
        let Some(symbol) = LineSymbol::fit(n) else { return Ok(None) };
        let (pot, bonds, _) = material.parts();
        let a0 = bonds.iter().map(|b| (b[0] * b[0] + b[1] * b[1]).sqrt()).fold(f64::INFINITY, f64::min);
        let (k_par, k_perp) = (pot.d2(a0), pot.d1(a0) / a0);
        let stiffness: [[[f64; 2]; 2]; 3] = [0.0f64, 60.0, 120.0].map(|deg| {
            let e = [deg.to_radians().cos(), deg.to_radians().sin()];
            std::array::from_fn(|i| std::array::from_fn(|j| k_par * e[i] * e[j] + k_perp * (if i == j { 1.0 } else { 0.0 } - e[i] * e[j])))
        });
        // Each bond's share of the triangles beside it relative to a bulk bond's two.
        let edges = mesh.edges();
        let bulk = 2.0 * mesh.simplices.iter().map(|t| t.volume).fold(0.0, f64::max);
        let bond = |a: usize, b: usize| match edges.get(&(a.min(b), a.max(b))) {
            // A free end's mirror step: no bond of its own, the difference's other bond decides.
            _ if a == b => 1.0,
            Some(_) if rim[a] && rim[b] => 1.0,
            Some(&(_, area)) => area / bulk,
            None => 0.0,
        };
        // The points within END_FIT_RADIUS h of a point, by buckets of that size (nearest images).
        let radius = END_FIT_RADIUS * spacing;
        let key = |v: &V3| ((v[0] / radius).floor() as i64, (v[1] / radius).floor() as i64);
        let mut buckets: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
        x.iter().enumerate().for_each(|(p, v)| buckets.entry(key(v)).or_default().push(p));
        let span = [0, 1].map(|k| if periodic[k] > 0.0 { (periodic[k] / radius).ceil() as i64 + 1 } else { 1 });
        let near = |a: usize| -> Vec<usize> {
            let (i, j) = key(&x[a]);
            let mut out: Vec<usize> = (-span[0]..=span[0])
                .flat_map(|di| (-span[1]..=span[1]).map(move |dj| (i + di, j + dj)))
                .filter_map(|k| buckets.get(&k))
                .flatten()
                .copied()
                .filter(|&p| {
                    let d = wrap(periodic, [x[p][0] - x[a][0], x[p][1] - x[a][1], 0.0]);
                    d[0].hypot(d[1]) <= radius * (1.0 + 1e-9)
                })
                .collect();
            out.sort_unstable();
            out.dedup();
            out
        };
        let mut lines = Vec::new();
        let (mut rows, mut cols) = ([0.0f64; 3], [vec![0.0f64; x.len()], vec![0.0; x.len()], vec![0.0; x.len()]]);
        for line in lattice_lines(x, spacing, periodic)? {
            let np = line.points.len();
            // A free end (a rim node: a free edge or corner) mirrors the line, its difference
            // u₁ − u₀ less the affine fit's F·(x₁ − x₀); a cut end (at the seam, or where the
            // points near the end lie on one line: no 2-D fit) stops it ([`Line`]).
            let fit = |e: usize| {
                let p = &line.points;
                let (a, b) = if e == 0 { (p[0], p[1]) } else { (p[np - 1], p[np - 2]) };
                let step = wrap(periodic, [x[b][0] - x[a][0], x[b][1] - x[a][1], 0.0]);
                end_fit(x, &near(a), a, [step[0], step[1]], periodic)
            };
            let ends = [0, 1].map(|e| {
                let at = if e == 0 { line.points[0] } else { line.points[np - 1] };
                if line.closed || np < 2 || !rim[at] {
                    return None;
                }
                fit(e)
            });
            let mut points = line.points;
            if ends[0].is_some() {
                points.insert(0, points[0]);
            }
            if ends[1].is_some() {
                points.push(points[points.len() - 1]);
            }
            let m = if line.closed { np } else { points.len().saturating_sub(2) };
            if m == 0 || (line.closed && np < 5) {
                continue;
            }
            let at = |j: usize| points[j % points.len()];
            let weight = (0..m).map(|j| bond(at(j), at(j + 1)).min(bond(at(j + 1), at(j + 2))).sqrt()).collect();
            let line_part = Line::new(points, line.closed, ends, weight, stiffness[line.direction], &symbol);
            line_part.sum_entries(&mut rows[line.direction], &mut cols[line.direction]);
            lines.push(line_part);
        }
        let k_norm = stiffness.iter().map(|k| (0..2).map(|i| k[i][0].abs() + k[i][1].abs()).fold(0.0, f64::max)).fold(0.0, f64::max);
        // ‖D‖₂² ≤ ‖D‖₁ ‖D‖∞ for each direction's differences D: 16 without free ends.
        let norm = (0..3).map(|dir| rows[dir] * cols[dir].iter().fold(0.0f64, |a, &b| a.max(b))).sum::<f64>() * symbol.r_max() * k_norm;
        Ok(Some(LineCorrection { symbol, lines, norm }))
    }

    /// Adds the forces −∂E/∂u to `force` (when given) and returns E = Σ_l E_l (eV).
    pub fn accumulate(&self, u: &[V3], mut force: Option<&mut [V3]>) -> f64 {
        let (mut d, mut y) = (Vec::new(), Vec::new());
        self.lines.iter().map(|line| line.accumulate(&self.symbol, u, force.as_deref_mut(), &mut d, &mut y)).sum()
    }

    /// A bound on the correction's stiffness norm (eV/Å²): ‖D‖² ≤ ‖D‖₁‖D‖∞ (16 without free
    /// ends), R ≤ r_max, and the three directions' lines summed.
    pub fn norm_bound(&self) -> f64 {
        self.norm
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fit for 3 × 3 cells against T = 9 w(X/3) along a line: the relative error in ω²
    /// is 1.2e-3 at most up to X = 2.5 and 3e-4 up to 1.5 (wave2d's modulation sits at X = 1.36;
    /// the lumped line errs by 11 % there); R is positive semidefinite (`fit` checks it). Cells
    /// of one atom need no correction.
    #[test]
    fn the_fit_follows_the_atoms_along_a_line() {
        let s = LineSymbol::fit(3).expect("a positive correction");
        let w = |x: f64| 2.0 * (1.0 - x.cos());
        let worst = |upto: f64| {
            (1..=1000).map(|i| upto * i as f64 / 1000.0).map(|x| (s.g(w(x)) / (9.0 * w(x / 3.0)) - 1.0).abs()).fold(0.0, f64::max)
        };
        let (band, low) = (worst(2.5), worst(1.5));
        eprintln!("{s:?}; ω² error ≤ {band:.2e} up to X = 2.5, ≤ {low:.2e} up to 1.5");
        assert!(band < 1.5e-3 && low < 5e-4, "{band:e} {low:e}");
        assert_eq!(LineSymbol::fit(1).map(|s| s.g(1.0)), Some(1.0));
    }

    /// A line with both ends free carries the infinite line's operator on its mirror-even fields
    /// ([`Line`]): the atoms' free chain's modes, seen through the cell means, u_j =
    /// cos(πq(j + ½)/N), are eigenvectors of the correction with the symbol's own eigenvalue
    /// K w²(α + βw)/Q(w), w = 2(1 − cos(πq/N)), to rounding (1e-9 of the eigenvalue: the
    /// longest mode's is 1e-5 of the shortest's, and its differences 1e-3 of the field). Cut
    /// ends (the seam's closure) are not: there the modes are off by a share of the eigenvalue
    /// near the ends, which is what a free edge used to reflect.
    #[test]
    fn a_free_line_has_the_free_chains_modes() {
        let symbol = LineSymbol::fit(3).expect("a positive correction");
        let n = 40;
        let k = [[1.0, 0.0], [0.0, 0.0]];
        let line = |free: bool| {
            let mut points: Vec<usize> = (0..n).collect();
            if free {
                points.insert(0, 0);
                points.push(n - 1);
            }
            let m = points.len() - 2;
            // Free ends without a fit: the plain mirror.
            let ends = [0, 1].map(|_| free.then(Vec::new));
            Line::new(points, false, ends, vec![1.0; m], k, &symbol)
        };
        let worst = |line: &Line| {
            (1..n)
                .map(|q| {
                    let theta = std::f64::consts::PI * q as f64 / n as f64;
                    let w = 2.0 * (1.0 - theta.cos());
                    let lambda = w * w * (symbol.alpha + symbol.beta * w) / (1.0 + symbol.b1 * w + symbol.b2 * w * w);
                    let u: Vec<V3> = (0..n).map(|j| [(theta * (j as f64 + 0.5)).cos(), 0.0, 0.0]).collect();
                    let mut f = vec![[0.0; 3]; n];
                    line.accumulate(&symbol, &u, Some(&mut f), &mut Vec::new(), &mut Vec::new());
                    (0..n).map(|j| (f[j][0] + lambda * u[j][0]).abs() / lambda).fold(0.0, f64::max)
                })
                .fold(0.0, f64::max)
        };
        let (free, cut) = (worst(&line(true)), worst(&line(false)));
        eprintln!("largest error relative to the mode's eigenvalue: free ends {free:.1e}, cut ends {cut:.1e}");
        assert!(free < 1e-9, "{free:e}");
        assert!(cut > 0.1, "the cut ends should not have the free chain's modes: {cut:e}");
    }
}
