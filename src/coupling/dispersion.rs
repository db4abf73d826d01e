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

use super::seam::{lattice_lines, CbTriangles, SeamError};
use crate::linalg::ProfileCholesky;
use crate::peridynamics::CauchyBorn;
use crate::tensor::V3;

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
/// √½ along an edge without), K_l, and Q
/// factored (banded for an open line, dense for a closed one).
struct Line {
    /// The line's points in order (a closed line's first two repeated at its end).
    points: Vec<usize>,
    closed: bool,
    weight: Vec<f64>,
    k: [[f64; 2]; 2],
    q: ProfileCholesky,
}

/// The per-line corrections of one mesh.
pub struct LineCorrection {
    pub symbol: LineSymbol,
    lines: Vec<Line>,
    /// A bound on the correction's stiffness norm (eV/Å²): 16 r_max max ‖K_l‖ per direction, three
    /// directions.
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
        let bulk = 2.0 * mesh.triangles.iter().map(|t| t.area).fold(0.0, f64::max);
        let bond = |a: usize, b: usize| match edges.get(&(a.min(b), a.max(b))) {
            Some(_) if rim[a] && rim[b] => 1.0,
            Some(&(_, area)) => area / bulk,
            None => 0.0,
        };
        let (b1, b2) = (symbol.b1, symbol.b2);
        // Q = I + b₁L + b₂L² with L = tridiag(−1, 2, −1) (cyclic on a closed line): L² has
        // 6, −4, 1 on its diagonals (less at an open line's ends).
        let mut lines = Vec::new();
        for line in lattice_lines(x, spacing, periodic)? {
            let np = line.points.len();
            let m = if line.closed { np } else { np.saturating_sub(2) };
            if m == 0 || (line.closed && np < 5) {
                continue;
            }
            let at = |j: usize| line.points[j % np];
            let weight: Vec<f64> = (0..m).map(|j| bond(at(j), at(j + 1)).min(bond(at(j + 1), at(j + 2))).sqrt()).collect();
            let q_entry = |i: usize, j: usize| {
                let d = if line.closed { (i + m - j) % m } else { i - j };
                let d = if line.closed { d.min(m - d) } else { d };
                // L²'s diagonal: 6, less one per missing neighbour at an open line's ends.
                let missing = if line.closed { 0 } else { usize::from(i == 0) + usize::from(i == m - 1) };
                match d {
                    0 => 1.0 + 2.0 * b1 + b2 * (6 - missing) as f64,
                    1 => -b1 - 4.0 * b2,
                    2 => b2,
                    _ => 0.0,
                }
            };
            let first = (0..m).map(|i| if line.closed { 0 } else { i.saturating_sub(2) }).collect();
            let q = ProfileCholesky::factor(first, q_entry, 0.0);
            let mut points = line.points;
            if line.closed {
                points.extend_from_slice(&[points[0], points[1]]);
            }
            lines.push(Line { points, closed: line.closed, weight, k: stiffness[line.direction], q });
        }
        let k_norm = stiffness.iter().map(|k| (0..2).map(|i| k[i][0].abs() + k[i][1].abs()).fold(0.0, f64::max)).fold(0.0, f64::max);
        let norm = 3.0 * 16.0 * symbol.r_max() * k_norm;
        Ok(Some(LineCorrection { symbol, lines, norm }))
    }

    /// Adds the forces −∂E/∂u to `force` (when given) and returns E = Σ_l E_l (eV).
    pub fn accumulate(&self, u: &[V3], mut force: Option<&mut [V3]>) -> f64 {
        let (alpha, beta) = (self.symbol.alpha, self.symbol.beta);
        let mut energy = 0.0;
        let (mut d, mut y): (Vec<[f64; 2]>, Vec<[f64; 2]>) = (Vec::new(), Vec::new());
        for line in &self.lines {
            // Difference j spans points j, j + 1, j + 2 of `points` (a closed line's first two
            // points repeated at its end).
            let (p, m, w) = (&line.points, line.weight.len(), &line.weight);
            d.clear();
            d.extend((0..m).map(|j| {
                let (a, b, c) = (u[p[j]], u[p[j + 1]], u[p[j + 2]]);
                [w[j] * (a[0] - 2.0 * b[0] + c[0]), w[j] * (a[1] - 2.0 * b[1] + c[1])]
            }));
            // y = Q⁻¹ (α + βL) d.
            y.clear();
            y.extend((0..m).map(|j| {
                let prev = if j > 0 {
                    d[j - 1]
                } else if line.closed {
                    d[m - 1]
                } else {
                    [0.0; 2]
                };
                let next = if j + 1 < m {
                    d[j + 1]
                } else if line.closed {
                    d[0]
                } else {
                    [0.0; 2]
                };
                std::array::from_fn(|c| alpha * d[j][c] + beta * (2.0 * d[j][c] - prev[c] - next[c]))
            }));
            line.q.solve(&mut y);
            let k = line.k;
            for j in 0..m {
                let g = [k[0][0] * y[j][0] + k[0][1] * y[j][1], k[1][0] * y[j][0] + k[1][1] * y[j][1]];
                energy += 0.5 * (d[j][0] * g[0] + d[j][1] * g[1]);
                if let Some(f) = force.as_deref_mut() {
                    let s = w[j];
                    for c in 0..2 {
                        f[p[j]][c] -= s * g[c];
                        f[p[j + 1]][c] += 2.0 * s * g[c];
                        f[p[j + 2]][c] -= s * g[c];
                    }
                }
            }
        }
        energy
    }

    /// A bound on the correction's stiffness norm (eV/Å²): ‖Δ²‖² = 16, R ≤ r_max, the weights
    /// ≤ 1, and the three directions' lines summed.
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
}
