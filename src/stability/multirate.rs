//! The linear stability theory of the transition zone's multi-rate MMMD cells
//! ([`crate::coupling::zone`]): the amplification matrix of one period of the scheme, assembled
//! from the linearised cell equations, and the largest MD step Δt at which its spectral radius
//! stays ≤ 1.
//!
//! **The linearised cell.** A supercell of n atoms moves as x_i = r + φ S_i (Eq. 1) under the
//! constraints Σ m S = 0 and J = Σ m S ⊗ S = J⁰. Its equations of motion are Eq. (14),
//! M r̈ = Σ f; Eq. (15) with the stresses (17)–(18), φ̈ J⁰ = Σ f ⊗ S + φ Σ m Ṡ ⊗ Ṡ; and Eq. (16),
//! S̈_i = φ⁻¹ (f_i/m − r̈ − φ̈ S_i − 2 φ̇ Ṡ_i) (as implemented: [`crate::mmmd`]'s module doc and
//! [`crate::mmmd::cell`]). About the perfect lattice at rest (every total atom force zero,
//! φ = 1, S = S⁰) the rate terms are of second order, and with a = −D u the atom accelerations
//! f/m of the harmonic chain (springs ω_n² = φ''(n a0)/m):
//! r̈ = P_r a, φ̈ S⁰ = P_φ a, S̈ = P_S a, where P_r, P_φ and P_S = I − P_r − P_φ are the
//! mass-orthogonal projections of a cell's n atom values onto the translation 1, the affine
//! mode S⁰ and the rest (the internal modes S lives in: Σ m S = 0 and Σ m S S⁰ = 0 at first
//! order). The zone's projection onto the constraints (every 8 steps) is then the identity.
//!
//! **The schemes as matrices** (the paper's Sec. 2.4: velocity Verlet, Eqs. 27–29, for the
//! atoms of A and for r; its predictor–corrector or the impulse scheme for φ and S). Per MD
//! step n with forces f^n = f(x^n):
//! - *impulse* (the default): v^{n+½} = v^{n−½} + Δt W_n a^n, x^{n+1} = x^n + Δt v^{n+½}, with
//!   W_n = Σ_j [n ≡ 0 mod k_j] k_j P_j (variable j of step k_j Δt gets its two half kicks ½ k_j Δt
//!   a^n only when due, and every variable drifts every step);
//! - *Gear*: r as above; φ and the internal coordinates q of S (S = Q q, Q an orthonormal basis
//!   of the internal modes) each carry a 5-value Nordsieck vector y_k = h^k q^(k)/k! of step
//!   h = k_j Δt, corrected when due with the acceleration at the prediction,
//!   y ← Π y + α (h² q̈/2 − (Π y)₂) (Π the Pascal matrix, α = (19/120, 3/4, 1, 1/2, 1/12)), and
//!   between corrections placed at the fraction (n mod k_j)/k_j of the polynomial Σ y_k s^k (the
//!   prediction, s = 1, where it is due): x^n is assembled from r^n and these placements.
//!
//! Both are linear in the state, so one period (lcm of the k_j MD steps) is a matrix G. On an
//! infinite periodic chain of identical cells, u of cell c is U e^{iθc}; the projections act
//! cell by cell and D becomes the n × n Hermitian D(θ), so G(θ) is a small complex matrix
//! (2n for impulse, 2 + 5 + 5(n − 2) for Gear) and the scheme is stable while
//! max_θ ρ(G(θ)) ≤ 1. The eigenvalues come from a complex Hessenberg QR ([`eigenvalues`]). A
//! finite chain (atoms, cells, atoms, free ends) gives one real G ([`Scheme::finite`]).
//!
//! **Results** (docs/stability.md, "Multi-rate cells: the linear theory"): for r = φ = 2Δt,
//! S = Δt on the nearest-neighbour chain of 5-atom cells, impulse is stable up to
//! Δt = √(2/5) × 2/ω_max, where two eigenvalues of G(0) collide at −1: an eigenvalue −1 needs
//! 2 x = Δt² W_even D x, and on the cell's two odd modes W_even D = ω₀² [[4, −2], [−1, 3]] has
//! the top eigenvalue 5 ω₀². Gear grows weakly at every Δt (it is not symplectic) and goes
//! unstable by the same period doubling from 0.386795 × 2/ω_max.

use std::ops::{Add, Div, Mul, Neg, Sub};

use crate::material::PairPotential;
use crate::scene::TransitionIntegrator;
use crate::units::FTM2V;

/// A complex number (the Bloch matrices are complex).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct C {
    pub re: f64,
    pub im: f64,
}

impl C {
    pub const ZERO: C = C { re: 0.0, im: 0.0 };
    pub const ONE: C = C { re: 1.0, im: 0.0 };

    pub fn new(re: f64, im: f64) -> Self {
        C { re, im }
    }

    pub fn real(re: f64) -> Self {
        C { re, im: 0.0 }
    }

    /// e^{iθ}.
    pub fn cis(theta: f64) -> Self {
        C { re: theta.cos(), im: theta.sin() }
    }

    pub fn conj(self) -> Self {
        C { re: self.re, im: -self.im }
    }

    pub fn norm2(self) -> f64 {
        self.re * self.re + self.im * self.im
    }

    pub fn abs(self) -> f64 {
        self.re.hypot(self.im)
    }

    pub fn scale(self, a: f64) -> Self {
        C { re: a * self.re, im: a * self.im }
    }

    /// The principal square root.
    pub fn sqrt(self) -> Self {
        let r = self.abs();
        if r == 0.0 {
            return C::ZERO;
        }
        let re = (0.5 * (r + self.re)).sqrt();
        let im = (0.5 * (r - self.re)).sqrt();
        C { re, im: if self.im < 0.0 { -im } else { im } }
    }
}

impl Add for C {
    type Output = C;
    fn add(self, o: C) -> C {
        C { re: self.re + o.re, im: self.im + o.im }
    }
}

impl Sub for C {
    type Output = C;
    fn sub(self, o: C) -> C {
        C { re: self.re - o.re, im: self.im - o.im }
    }
}

impl Mul for C {
    type Output = C;
    fn mul(self, o: C) -> C {
        C { re: self.re * o.re - self.im * o.im, im: self.re * o.im + self.im * o.re }
    }
}

impl Div for C {
    type Output = C;
    fn div(self, o: C) -> C {
        let d = o.norm2();
        C { re: (self.re * o.re + self.im * o.im) / d, im: (self.im * o.re - self.re * o.im) / d }
    }
}

impl Neg for C {
    type Output = C;
    fn neg(self) -> C {
        C { re: -self.re, im: -self.im }
    }
}

/// A dense complex matrix, row-major.
pub type Matrix = Vec<Vec<C>>;

fn zeros(n: usize, m: usize) -> Matrix {
    vec![vec![C::ZERO; m]; n]
}

/// The eigenvalues of a square complex matrix: Householder reduction to upper Hessenberg form,
/// then the shifted QR algorithm (Givens rotations, Wilkinson's shift, an exceptional shift
/// after 10 and 20 fruitless sweeps), deflating at subdiagonals below ε (|h_kk| + |h_{k−1,k−1}|).
/// None if an eigenvalue has not converged within 60 sweeps.
pub fn eigenvalues(mut a: Matrix) -> Option<Vec<C>> {
    let n = a.len();
    if n == 0 {
        return Some(Vec::new());
    }
    // Hessenberg: H = I − 2 v v* on rows and columns k+1.., zeroing a[k+2..][k].
    for k in 0..n.saturating_sub(2) {
        let x: Vec<C> = (k + 1..n).map(|i| a[i][k]).collect();
        let norm = x.iter().map(|c| c.norm2()).sum::<f64>().sqrt();
        if norm == 0.0 {
            continue;
        }
        let phase = if x[0].abs() > 0.0 { x[0].scale(1.0 / x[0].abs()) } else { C::ONE };
        let mut v = x.clone();
        v[0] = v[0] + phase.scale(norm);
        let vn = v.iter().map(|c| c.norm2()).sum::<f64>().sqrt();
        v.iter_mut().for_each(|c| *c = c.scale(1.0 / vn));
        for j in 0..n {
            let s = (0..v.len()).fold(C::ZERO, |s, i| s + v[i].conj() * a[k + 1 + i][j]);
            for i in 0..v.len() {
                a[k + 1 + i][j] = a[k + 1 + i][j] - (v[i] * s).scale(2.0);
            }
        }
        for row in a.iter_mut() {
            let s = (0..v.len()).fold(C::ZERO, |s, j| s + row[k + 1 + j] * v[j]);
            for j in 0..v.len() {
                row[k + 1 + j] = row[k + 1 + j] - (s * v[j].conj()).scale(2.0);
            }
        }
        for i in k + 2..n {
            a[i][k] = C::ZERO;
        }
    }
    let mut out = Vec::with_capacity(n);
    let mut hi = n - 1;
    let mut sweeps = 0;
    loop {
        if hi == 0 {
            out.push(a[0][0]);
            return Some(out);
        }
        let mut l = hi;
        while l > 0 && a[l][l - 1].abs() > f64::EPSILON * (a[l - 1][l - 1].abs() + a[l][l].abs()) {
            l -= 1;
        }
        if l > 0 {
            a[l][l - 1] = C::ZERO;
        }
        if l == hi {
            out.push(a[hi][hi]);
            hi -= 1;
            sweeps = 0;
            continue;
        }
        if sweeps >= 60 {
            return None;
        }
        sweeps += 1;
        let mu = if sweeps % 10 == 0 {
            // Exceptional shift: breaks a cycle of the Wilkinson shifts.
            a[hi][hi] + C::real(a[hi][hi - 1].abs() + if hi >= 2 { a[hi - 1][hi - 2].abs() } else { 0.0 })
        } else {
            // The eigenvalue of the trailing 2 × 2 block closer to its last diagonal entry.
            let (p, q, r, s) = (a[hi - 1][hi - 1], a[hi - 1][hi], a[hi][hi - 1], a[hi][hi]);
            let half = (p - s).scale(0.5);
            let disc = (half * half + q * r).sqrt();
            let (m1, m2) = (s + half + disc, s + half - disc);
            if (m1 - s).abs() < (m2 - s).abs() {
                m1
            } else {
                m2
            }
        };
        for k in l..=hi {
            a[k][k] = a[k][k] - mu;
        }
        let mut rot = Vec::with_capacity(hi - l);
        for k in l..hi {
            let (x, y) = (a[k][k], a[k + 1][k]);
            let r = (x.norm2() + y.norm2()).sqrt();
            let (c, s) = if r == 0.0 { (C::ONE, C::ZERO) } else { (x.scale(1.0 / r), y.scale(1.0 / r)) };
            for j in k..=hi {
                let (u, w) = (a[k][j], a[k + 1][j]);
                a[k][j] = c.conj() * u + s.conj() * w;
                a[k + 1][j] = c * w - s * u;
            }
            rot.push((c, s));
        }
        for (idx, k) in (l..hi).enumerate() {
            let (c, s) = rot[idx];
            for i in l..=(k + 1).min(hi) {
                let (u, w) = (a[i][k], a[i][k + 1]);
                a[i][k] = u * c + w * s;
                a[i][k + 1] = w * c.conj() - u * s.conj();
            }
        }
        for k in l..=hi {
            a[k][k] = a[k][k] + mu;
        }
    }
}

/// The spectral radius max |λ| of `a` (None if the QR did not converge).
pub fn spectral_radius(a: Matrix) -> Option<f64> {
    eigenvalues(a).map(|e| e.iter().map(|c| c.abs()).fold(0.0, f64::max))
}

/// The scheme of T's cells: atoms per cell, MD steps per step of r, φ and S (the zone's
/// `steps`), and the integrator of φ and S.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Scheme {
    pub atoms: usize,
    pub steps: [usize; 3],
    pub integrator: TransitionIntegrator,
}

/// A piece of a linear chain: `Atoms(n)`, n atoms moved by plain velocity Verlet (A's
/// `fix nve`), or one supercell under the [`Scheme`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Block {
    Atoms(usize),
    Cell,
}

/// A linearised chain: its blocks in order, the atom accelerations a = −D u over all its atoms
/// (D complex for a Bloch cell), and the cells' scheme.
#[derive(Debug, Clone)]
pub struct LinearChain {
    pub scheme: Scheme,
    pub blocks: Vec<Block>,
    pub d: Matrix,
}

/// The springs ω_n² = φ''(n a0)/m (ps⁻²) of the chain's n-th neighbours within the cutoff: the
/// harmonic chain about the perfect lattice (whose total atom forces are zero, so that the
/// linearised dynamics is ü = −D u with these springs alone).
pub fn chain_springs(pot: &dyn PairPotential, a0: f64, mass: f64) -> Vec<f64> {
    (1..).map(|n| n as f64 * a0).take_while(|&r| r < pot.cutoff()).map(|r| FTM2V * pot.d2(r) / mass).collect()
}

/// Velocity Verlet's limit 2/ω_max of the atomic chain with `springs`:
/// ω²(k) = Σ_n 2 ω_n² (1 − cos n k a0), maximised over k a0 = π j/1024.
pub fn md_limit(springs: &[f64]) -> f64 {
    let w2 = |x: f64| springs.iter().enumerate().map(|(n, w)| 2.0 * w * (1.0 - ((n + 1) as f64 * x).cos())).sum::<f64>();
    let top = (0..=1024).map(|j| w2(std::f64::consts::PI * j as f64 / 1024.0)).fold(0.0, f64::max);
    2.0 / top.sqrt()
}

/// D(θ) of one cell of `atoms` atoms in the infinite periodic chain of identical cells: the
/// n × n Bloch matrix with a = −D u and u of cell c + j equal to e^{iθj} times that of cell c.
pub fn bloch_dynamical(atoms: usize, springs: &[f64], theta: f64) -> Matrix {
    let mut d = zeros(atoms, atoms);
    for (r, &w2) in springs.iter().enumerate() {
        for i in 0..atoms {
            for j in [i as i64 + r as i64 + 1, i as i64 - r as i64 - 1] {
                let (cell, atom) = (j.div_euclid(atoms as i64), j.rem_euclid(atoms as i64) as usize);
                d[i][i] = d[i][i] + C::real(w2);
                d[i][atom] = d[i][atom] - C::cis(theta * cell as f64).scale(w2);
            }
        }
    }
    d
}

/// D of a finite chain of `n` atoms with free ends.
pub fn finite_dynamical(n: usize, springs: &[f64]) -> Matrix {
    let mut d = zeros(n, n);
    for (r, &w2) in springs.iter().enumerate() {
        for i in 0..n {
            for j in [i as i64 + r as i64 + 1, i as i64 - r as i64 - 1] {
                if (0..n as i64).contains(&j) {
                    d[i][i] = d[i][i] + C::real(w2);
                    d[i][j as usize] = d[i][j as usize] - C::real(w2);
                }
            }
        }
    }
    d
}

/// The affine coordinates S⁰ of a cell's atoms (in units of a0; the scale cancels).
fn affine(n: usize) -> Vec<f64> {
    (0..n).map(|i| i as f64 - 0.5 * (n as f64 - 1.0)).collect()
}

/// The projections P_r, P_φ and P_S = I − P_r − P_φ of a cell's atom values onto its
/// translation, its affine mode and its internal modes (orthogonal: the atoms' masses are equal).
pub fn projections(n: usize) -> [Vec<Vec<f64>>; 3] {
    let s = affine(n);
    let ss: f64 = s.iter().map(|x| x * x).sum();
    let pr: Vec<Vec<f64>> = (0..n).map(|_| vec![1.0 / n as f64; n]).collect();
    let pp: Vec<Vec<f64>> = (0..n).map(|i| (0..n).map(|j| s[i] * s[j] / ss).collect()).collect();
    let ps = (0..n).map(|i| (0..n).map(|j| if i == j { 1.0 } else { 0.0 } - pr[i][j] - pp[i][j]).collect()).collect();
    [pr, pp, ps]
}

/// An orthonormal basis Q of a cell's internal modes (n − 2 vectors of n): Gram–Schmidt on the
/// unit vectors against 1 and S⁰.
pub fn internal_basis(n: usize) -> Vec<Vec<f64>> {
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let s = affine(n);
    let mut basis: Vec<Vec<f64>> = vec![vec![1.0 / (n as f64).sqrt(); n], s.iter().map(|x| x / norm(&s)).collect()];
    for e in 0..n {
        let mut v: Vec<f64> = (0..n).map(|i| if i == e { 1.0 } else { 0.0 }).collect();
        for _ in 0..2 {
            for b in &basis {
                let dot: f64 = v.iter().zip(b).map(|(x, y)| x * y).sum();
                v.iter_mut().zip(b).for_each(|(x, y)| *x -= dot * y);
            }
        }
        let k = norm(&v);
        if k > 1e-6 && basis.len() < n {
            basis.push(v.iter().map(|x| x / k).collect());
        }
    }
    basis.split_off(2)
}

/// Gear's corrector coefficients for second-order equations, 5 values (Allen & Tildesley,
/// appendix E), written out here independently of [`crate::mmmd::gear`].
const GEAR_ALPHA: [f64; 5] = [19.0 / 120.0, 3.0 / 4.0, 1.0, 1.0 / 2.0, 1.0 / 12.0];

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// The fraction of a variable's step of k MD steps reached at MD step n (1 where it is due: the
/// prediction, where its acceleration is evaluated).
fn fraction(n: usize, k: usize) -> f64 {
    match n % k {
        0 => 1.0,
        r => r as f64 / k as f64,
    }
}

/// Σ_k y_k s^k: a Nordsieck vector's value at the fraction s of its step.
fn nordsieck_at(y: &[C], s: f64) -> C {
    (0..5).rev().fold(C::ZERO, |acc, k| acc.scale(s) + y[k])
}

/// Gear's step of a Nordsieck vector: y ← Π y + α (h² q̈/2 − (Π y)₂).
fn gear_correct(y: &mut [C], acc: C, h: f64) {
    let p = [
        y[0] + y[1] + y[2] + y[3] + y[4],
        y[1] + y[2].scale(2.0) + y[3].scale(3.0) + y[4].scale(4.0),
        y[2] + y[3].scale(3.0) + y[4].scale(6.0),
        y[3] + y[4].scale(4.0),
        y[4],
    ];
    let delta = acc.scale(0.5 * h * h) - p[2];
    for k in 0..5 {
        y[k] = p[k] + delta.scale(GEAR_ALPHA[k]);
    }
}

/// Wavenumbers per cell of the Bloch analysis: θ = π j/64, j = 0..=64 (ρ(−θ) = ρ(θ): G(−θ) is
/// the complex conjugate of G(θ)).
pub const THETAS: usize = 64;

/// The round-off tolerance of ρ ≤ 1: at θ = 0 the chain's translation is a Jordan block of
/// eigenvalue 1, which the QR returns as 1 ± O(√ε) ≈ 1 ± 1e-8.
pub const ROUND_OFF: f64 = 1e-6;

impl Scheme {
    /// MD steps of one period: the lcm of the three steps.
    pub fn period(&self) -> usize {
        self.steps.iter().fold(1, |l, &k| l / gcd(l, k) * k)
    }

    /// State values of one cell: (u, v^{n−½}) of its atoms for impulse; for Gear r, ṙ^{n−½},
    /// φ's five Nordsieck values and five per internal mode.
    pub fn cell_dim(&self) -> usize {
        match self.integrator {
            TransitionIntegrator::Impulse => 2 * self.atoms,
            TransitionIntegrator::Gear => 2 + 5 + 5 * (self.atoms - 2),
        }
    }

    /// One cell of the infinite periodic chain at wavenumber θ.
    pub fn bloch(&self, springs: &[f64], theta: f64) -> LinearChain {
        LinearChain { scheme: *self, blocks: vec![Block::Cell], d: bloch_dynamical(self.atoms, springs, theta) }
    }

    /// A finite chain with free ends: `left` atoms, `cells` cells, `right` atoms.
    pub fn finite(&self, springs: &[f64], left: usize, cells: usize, right: usize) -> LinearChain {
        let mut blocks = vec![Block::Atoms(left)];
        blocks.extend(std::iter::repeat_n(Block::Cell, cells));
        blocks.push(Block::Atoms(right));
        blocks.retain(|b| *b != Block::Atoms(0));
        LinearChain { scheme: *self, blocks, d: finite_dynamical(left + cells * self.atoms + right, springs) }
    }

    /// max over θ = π j/[`THETAS`] of ρ(G(θ)) at MD step `dt`, and the θ where it is reached.
    pub fn radius(&self, springs: &[f64], dt: f64) -> (f64, f64) {
        (0..=THETAS)
            .map(|j| std::f64::consts::PI * j as f64 / THETAS as f64)
            .map(|t| (self.bloch(springs, t).radius(dt), t))
            .fold((0.0, 0.0), |best, p| if p.0 > best.0 { p } else { best })
    }

    /// The most negative real eigenvalue of G(θ = 0) (every cell alike), or +∞ if none: the
    /// period-doubling instability sets in where it passes −1.
    pub fn negative_real(&self, springs: &[f64], dt: f64) -> f64 {
        let e = eigenvalues(self.bloch(springs, 0.0).amplification(dt)).expect("the QR of a small matrix converges");
        e.iter().filter(|l| l.im.abs() <= ROUND_OFF && l.re < 0.0).map(|l| l.re).fold(f64::INFINITY, f64::min)
    }

    /// The theory's edges on the chain with `springs`.
    pub fn edges(&self, springs: &[f64]) -> Edges {
        let md = md_limit(springs);
        let strict = first(md, |dt| self.radius(springs, dt).0 > 1.0 + ROUND_OFF);
        let period_doubling = first(md, |dt| self.negative_real(springs, dt) < -1.0 - ROUND_OFF);
        Edges { md_limit: md, strict, period_doubling }
    }
}

/// The linear theory's limits of a [`Scheme`] (ps).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edges {
    /// Velocity Verlet's 2/ω_max of the atomic chain.
    pub md_limit: f64,
    /// The largest Δt below which max_θ ρ(G(θ)) ≤ 1 + [`ROUND_OFF`] at every step.
    pub strict: Option<f64>,
    /// Where the real eigenvalue of G(0) passes −1: the onset of the period-doubling instability
    /// of the cells' affine mode (every cell alike), the first fast instability.
    pub period_doubling: Option<f64>,
}

/// The first unstable Δt on a scan from md/100 to 1.3 md in steps of md/1000, bisected to
/// 1e-9 md; None if none is unstable.
fn first(md: f64, unstable: impl Fn(f64) -> bool) -> Option<f64> {
    super::theory::first_failure(10..=1300, md / 1000.0, 1e-9 * md, |dt| !unstable(dt))
}

impl LinearChain {
    fn atoms(&self, b: Block) -> usize {
        match b {
            Block::Atoms(n) => n,
            Block::Cell => self.scheme.atoms,
        }
    }

    fn dim(&self, b: Block) -> usize {
        match b {
            Block::Atoms(n) => 2 * n,
            Block::Cell => self.scheme.cell_dim(),
        }
    }

    /// Size of the chain's linear state.
    pub fn state_dim(&self) -> usize {
        self.blocks.iter().map(|&b| self.dim(b)).sum()
    }

    /// The atom displacements u^n of `state` at MD step n of the period.
    fn positions(&self, state: &[C], n: usize) -> Vec<C> {
        let sc = &self.scheme;
        let mut u = Vec::with_capacity(self.d.len());
        let mut at = 0;
        for &b in &self.blocks {
            let x = &state[at..at + self.dim(b)];
            match (b, sc.integrator) {
                (Block::Atoms(k), _) => u.extend_from_slice(&x[..k]),
                (Block::Cell, TransitionIntegrator::Impulse) => u.extend_from_slice(&x[..sc.atoms]),
                (Block::Cell, TransitionIntegrator::Gear) => {
                    // x_i = r + φ S⁰_i + S_i at the placements of step n (Eq. 1, linearised).
                    let (s, q) = (affine(sc.atoms), internal_basis(sc.atoms));
                    let phi = nordsieck_at(&x[2..7], fraction(n, sc.steps[1]));
                    let qs: Vec<C> = (0..sc.atoms - 2).map(|m| nordsieck_at(&x[7 + 5 * m..12 + 5 * m], fraction(n, sc.steps[2]))).collect();
                    u.extend(
                        (0..sc.atoms).map(|i| x[0] + phi.scale(s[i]) + (0..sc.atoms - 2).fold(C::ZERO, |a, m| a + qs[m].scale(q[m][i]))),
                    );
                }
            }
            at += self.dim(b);
        }
        u
    }

    /// MD step n of the period applied to `state`: forces at x^n, then each block's update.
    fn step(&self, state: &[C], n: usize, dt: f64) -> Vec<C> {
        let sc = &self.scheme;
        let u = self.positions(state, n);
        let a: Vec<C> = self.d.iter().map(|row| row.iter().zip(&u).fold(C::ZERO, |s, (d, u)| s - *d * *u)).collect();
        let mut out = state.to_vec();
        let (mut at, mut atom) = (0, 0);
        for &b in &self.blocks {
            let (k, x, aa) = (self.atoms(b), &mut out[at..at + self.dim(b)], &a[atom..atom + self.atoms(b)]);
            let leapfrog = |x: &mut [C], w: &dyn Fn(usize) -> C| {
                for i in 0..k {
                    x[k + i] = x[k + i] + w(i).scale(dt);
                    x[i] = x[i] + x[k + i].scale(dt);
                }
            };
            match (b, sc.integrator) {
                (Block::Atoms(_), _) => leapfrog(x, &|i| aa[i]),
                (Block::Cell, TransitionIntegrator::Impulse) => {
                    // v^{n+½} = v^{n−½} + Δt W_n a^n, W_n = Σ_j [n ≡ 0 mod k_j] k_j P_j.
                    let p = projections(k);
                    let w = |i: usize| {
                        (0..3)
                            .filter(|&j| n.is_multiple_of(sc.steps[j]))
                            .fold(C::ZERO, |s, j| s + (0..k).fold(C::ZERO, |t, l| t + aa[l].scale(p[j][i][l])).scale(sc.steps[j] as f64))
                    };
                    leapfrog(x, &w);
                }
                (Block::Cell, TransitionIntegrator::Gear) => {
                    let (s, q) = (affine(k), internal_basis(k));
                    let ss: f64 = s.iter().map(|v| v * v).sum();
                    // r̈ = P_r a, φ̈ = sᵀa/sᵀs, q̈ = Qᵀ a.
                    let r_acc = aa.iter().fold(C::ZERO, |t, v| t + *v).scale(1.0 / k as f64);
                    if n.is_multiple_of(sc.steps[0]) {
                        x[1] = x[1] + r_acc.scale(sc.steps[0] as f64 * dt);
                    }
                    x[0] = x[0] + x[1].scale(dt);
                    if n.is_multiple_of(sc.steps[1]) {
                        let phi_acc = (0..k).fold(C::ZERO, |t, i| t + aa[i].scale(s[i])).scale(1.0 / ss);
                        gear_correct(&mut x[2..7], phi_acc, sc.steps[1] as f64 * dt);
                    }
                    if n.is_multiple_of(sc.steps[2]) {
                        for m in 0..k - 2 {
                            let q_acc = (0..k).fold(C::ZERO, |t, i| t + aa[i].scale(q[m][i]));
                            gear_correct(&mut x[7 + 5 * m..12 + 5 * m], q_acc, sc.steps[2] as f64 * dt);
                        }
                    }
                }
            }
            at += self.dim(b);
            atom += k;
        }
        out
    }

    /// The amplification matrix G of one period at MD step `dt`: column j is the period
    /// applied to the j-th unit state.
    pub fn amplification(&self, dt: f64) -> Matrix {
        let dim = self.state_dim();
        let mut g = zeros(dim, dim);
        for j in 0..dim {
            let mut state = vec![C::ZERO; dim];
            state[j] = C::ONE;
            for n in 0..self.scheme.period() {
                state = self.step(&state, n, dt);
            }
            for i in 0..dim {
                g[i][j] = state[i];
            }
        }
        g
    }

    /// ρ(G) at MD step `dt`.
    pub fn radius(&self, dt: f64) -> f64 {
        spectral_radius(self.amplification(dt)).expect("the QR of the amplification matrix converges")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coupling::TransitionZone;
    use crate::lammps::{ExternalStep, Tag};
    use crate::material::AnalyticPotential;

    const A0: f64 = 2.878;
    const MASS: f64 = 26.98;

    /// wave1d's Morse chain (nearest neighbours): its springs.
    fn springs() -> Vec<f64> {
        let pot = AnalyticPotential::Morse { d: 0.0965, a: 2.71, r0: A0, cutoff: 4.317 }.build();
        chain_springs(pot.as_ref(), A0, MASS)
    }

    fn scheme(steps: [usize; 3], integrator: TransitionIntegrator) -> Scheme {
        Scheme { atoms: 5, steps, integrator }
    }

    #[test]
    fn eigenvalues_of_a_companion_matrix_are_its_roots() {
        // p(z) = Π (z − z_k) for complex roots, some of equal modulus and some on the unit circle
        // as in an amplification matrix; the companion matrix's eigenvalues are the roots.
        let roots = [C::new(2.0, 0.0), C::new(-1.0, 0.0), C::new(0.5, 0.5), C::new(0.5, -0.5), C::new(0.0, 3.0), C::cis(2.0), C::cis(-2.0)];
        let mut coef = vec![C::ONE];
        for &z in &roots {
            let mut next = vec![C::ZERO; coef.len() + 1];
            for (k, &c) in coef.iter().enumerate() {
                next[k + 1] = next[k + 1] + c;
                next[k] = next[k] - c * z;
            }
            coef = next;
        }
        let n = roots.len();
        let mut a = zeros(n, n);
        for i in 1..n {
            a[i][i - 1] = C::ONE;
        }
        for i in 0..n {
            a[i][n - 1] = -coef[i];
        }
        let e = eigenvalues(a).unwrap();
        for z in roots {
            let near = e.iter().map(|l| (*l - z).abs()).fold(f64::INFINITY, f64::min);
            assert!(near < 1e-9, "root {z:?} not among {e:?}");
        }
    }

    /// Velocity Verlet on one harmonic oscillator ω² = 4 ps⁻² (an atom block of one atom): stable
    /// up to ω Δt = 2 and no further.
    #[test]
    fn verlet_on_one_oscillator_is_stable_up_to_two_over_omega() {
        let osc = LinearChain {
            scheme: scheme([1, 1, 1], TransitionIntegrator::Impulse),
            blocks: vec![Block::Atoms(1)],
            d: vec![vec![C::real(4.0)]],
        };
        assert!(osc.radius(0.999) <= 1.0 + 1e-12);
        // Beyond, the characteristic λ² − (2 − x) λ + 1 = 0 (x = (ωΔt)²) has the root
        // λ = ((2 − x) − √((2 − x)² − 4))/2 < −1: −1.0936 at ωΔt = 2.002.
        let x = 4.0 * 1.001f64.powi(2);
        let lambda = 0.5 * ((2.0 - x) - ((2.0 - x).powi(2) - 4.0).sqrt());
        assert!((osc.radius(1.001) / lambda.abs() - 1.0).abs() < 1e-12, "{} against {lambda}", osc.radius(1.001));
    }

    /// One-rate cells are MD: their edge is Verlet's 2/ω_max of the chain, 1/ω₀ for nearest
    /// neighbours, to the bisection's 1e-9.
    #[test]
    fn one_rate_cells_have_mds_limit() {
        let w = springs();
        let md = 1.0 / w[0].sqrt();
        assert!((md_limit(&w) / md - 1.0).abs() < 1e-12);
        let e = scheme([1, 1, 1], TransitionIntegrator::Impulse).edges(&w);
        assert!((e.strict.unwrap() / md - 1.0).abs() < 1e-8, "{e:?}");
    }

    /// The code's own transition zone ([`TransitionZone`], driven as LAMMPS's `post_force`
    /// drives it) on a periodic ring of `cells` 5-atom cells of harmonic springs φ''(a0), seeded
    /// with a deterministic 1e-7 Å displacement at rest, over `periods` periods at MD step `dt`:
    /// the RMS displacement at each period's end (stopping at 1e-3 Å, still linear).
    fn zone_ring(sc: Scheme, cells: usize, dt: f64, periods: usize) -> Vec<f64> {
        let pot = AnalyticPotential::Morse { d: 0.0965, a: 2.71, r0: A0, cutoff: 4.317 }.build();
        let k = pot.d2(A0);
        let n = 5 * cells;
        let x0: Vec<[f64; 3]> = (0..n).map(|i| [i as f64 * A0, 0.0, 0.0]).collect();
        let mut seed = 12345u64;
        let mut x: Vec<[f64; 3]> = x0
            .iter()
            .map(|p| {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                [p[0] + 1e-7 * ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5), 0.0, 0.0]
            })
            .collect();
        let mut v = vec![[0.0; 3]; n];
        let init = (0..cells)
            .map(|c| {
                let idx: Vec<usize> = (5 * c..5 * c + 5).collect();
                (
                    idx.iter().map(|&i| i as Tag + 1).collect(),
                    idx.iter().map(|&i| x0[i]).collect(),
                    vec![MASS; 5],
                    idx.iter().map(|&i| x[i]).collect(),
                    idx.iter().map(|&i| v[i]).collect(),
                )
            })
            .collect();
        let mut zone = TransitionZone::builder(1, init, dt)
            .steps(sc.steps.map(|k| k as i64))
            .gear(sc.integrator == TransitionIntegrator::Gear)
            .atomwise(false)
            .build()
            .expect("positive steps");
        let ids: Vec<Tag> = (1..=n as Tag).collect();
        let rms = |x: &[[f64; 3]]| (x.iter().zip(&x0).map(|(p, q)| (p[0] - q[0]).powi(2)).sum::<f64>() / n as f64).sqrt();
        let mut out = vec![rms(&x)];
        for step in 0..=(periods * sc.period()) as i64 {
            // LAMMPS's forces at x^n (the ring closed over its length), then the zone's step n,
            // which writes x^{n+1}.
            let u: Vec<f64> = x.iter().zip(&x0).map(|(p, q)| p[0] - q[0]).collect();
            let mut f: Vec<[f64; 3]> = (0..n).map(|i| [k * (u[(i + 1) % n] - 2.0 * u[i] + u[(i + n - 1) % n]), 0.0, 0.0]).collect();
            let mut s = ExternalStep { timestep: step, ids: &ids, x: &mut x, v: &mut v, f: &mut f };
            crate::coupling::step(&mut zone, None, &mut s).unwrap();
            if step > 0 && (step + 1) % sc.period() as i64 == 0 {
                out.push(rms(&x));
                if *out.last().unwrap() > 1e-3 {
                    break;
                }
            }
        }
        out
    }

    /// ln ρ per period measured from a [`zone_ring`]: the slope of ln RMS over its second half.
    fn measured_rate(rms: &[f64]) -> f64 {
        let h = rms.len() / 2;
        (rms[rms.len() - 1] / rms[h]).ln() / (rms.len() - 1 - h) as f64
    }

    /// The finite zone (docs/stability.md): wave1d's 40 cells between 40 atoms on the left
    /// (A) and 10 on the right (M's side), free ends; ρ of the whole chain's amplification
    /// matrix (480 and 960 states) around the measured edges, and the impulse edge bisected.
    /// A few minutes: `cargo test --release --lib finite_zone -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn finite_zone() {
        let w = springs();
        let md = md_limit(&w);
        let impulse = scheme([2, 2, 1], TransitionIntegrator::Impulse);
        for cells in [40, 20] {
            let chain = impulse.finite(&w, 40, cells, 10);
            let (mut lo, mut hi) = (0.6320, 0.6340);
            while hi - lo > 2e-6 {
                let mid = 0.5 * (lo + hi);
                if chain.radius(mid * md) > 1.0 + ROUND_OFF {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            eprintln!("impulse, 40 atoms + {cells} cells + 10 atoms: rho <= 1 up to {lo:.6}, > 1 from {hi:.6} of 2/omega_max");
        }
        let gear = scheme([2, 2, 1], TransitionIntegrator::Gear);
        let chain = gear.finite(&w, 40, 40, 10);
        let line: Vec<String> = [0.3860, 0.3870, 0.3880, 0.3885, 0.3890, 0.3895, 0.3900, 0.3985]
            .iter()
            .map(|f| format!("{f}: {:.3e}", chain.radius(f * md) - 1.0))
            .collect();
        eprintln!("Gear, 40 atoms + 40 cells + 10 atoms: rho - 1 at dt/md {}", line.join(", "));
    }

    /// max over a ring of `cells` cells' wavenumbers θ = 2πj/cells of ln ρ(G(θ)).
    fn ring_rate(sc: Scheme, cells: usize, dt: f64) -> f64 {
        (0..cells).map(|j| sc.bloch(&springs(), std::f64::consts::TAU * j as f64 / cells as f64).radius(dt)).fold(0.0, f64::max).ln()
    }

    /// The theory against the code's own integrator: [`TransitionZone`] on a ring of 4 cells
    /// (θ = 0, π/2, π, the first unstable θ = 0 among them), just either side of the theory's
    /// edge. Impulse, ±0.1 %: below, ρ = 1 and the seed must not grow (the map is not normal,
    /// so its amplitude may swing by a bounded factor: 1.03 measured; 1.5 allowed, where the
    /// theory's growth beyond the edge would give e^26); above, the zone's growth per period is
    /// the theory's ln ρ to 1 % (measured 5e-5: the fit over the run's second half leaves the
    /// dominant real eigenvalue −1.07 alone). Gear, ±2 % of the period-doubling onset: above,
    /// ln ρ to 1 % (measured 1e-4, over the last quarter of the run); below, growth only at
    /// Gear's weak rate, not above the theory's max ln ρ there (5e-3 per period; measured
    /// 3e-3, whose slowest-converging modes are that close) and a seventh of the rate above.
    #[test]
    fn the_zones_own_cells_grow_at_the_theorys_rate_either_side_of_its_edge() {
        let w = springs();
        let impulse = scheme([2, 2, 1], TransitionIntegrator::Impulse);
        let edge = impulse.edges(&w).strict.unwrap();
        let below = zone_ring(impulse, 4, 0.999 * edge, 400);
        let peak = below.iter().fold(0.0f64, |a, b| a.max(*b)) / below[0];
        assert!(below.len() == 401 && peak < 1.5, "impulse at 0.999 of the edge: peak/seed {peak} over {} periods", below.len() - 1);
        let (theory, zone) = (ring_rate(impulse, 4, 1.001 * edge), measured_rate(&zone_ring(impulse, 4, 1.001 * edge, 400)));
        assert!((zone / theory - 1.0).abs() < 1e-2, "impulse at 1.001 of the edge: zone {zone}, theory {theory}");

        let gear = scheme([2, 2, 1], TransitionIntegrator::Gear);
        let edge = gear.edges(&w).period_doubling.unwrap();
        let late = |r: &[f64]| {
            let q = 3 * r.len() / 4;
            (r[r.len() - 1] / r[q]).ln() / (r.len() - 1 - q) as f64
        };
        let (theory_up, zone_up) = (ring_rate(gear, 4, 1.02 * edge), late(&zone_ring(gear, 4, 1.02 * edge, 2000)));
        assert!((zone_up / theory_up - 1.0).abs() < 1e-2, "Gear at 1.02 of the onset: zone {zone_up}, theory {theory_up}");
        let (theory_down, zone_down) = (ring_rate(gear, 4, 0.98 * edge), late(&zone_ring(gear, 4, 0.98 * edge, 2000)));
        assert!(zone_down < 1.05 * theory_down && 7.0 * theory_down < theory_up, "Gear at 0.98: zone {zone_down}, theory {theory_down}");
    }

    /// The theory's edges on wave1d's chain: impulse ρ ≤ 1 up to √(2/5) of 2/ω_max, where the
    /// period doubling sets in; Gear's onset; and its weak growth below it, of high order in Δt
    /// (ρ − 1 = 2.2e-5 per period at 0.1 × 2/ω_max, 6.6e-4 at 0.2: at least Δt⁴).
    #[test]
    fn multirate_edges_of_the_wave1d_chain() {
        let w = springs();
        let md = md_limit(&w);
        let impulse = scheme([2, 2, 1], TransitionIntegrator::Impulse).edges(&w);
        assert!((impulse.strict.unwrap() / md - 0.4f64.sqrt()).abs() < 1e-8, "{impulse:?}");
        assert_eq!(impulse.strict, impulse.period_doubling);
        let gear = scheme([2, 2, 1], TransitionIntegrator::Gear);
        let e = gear.edges(&w);
        assert!((e.period_doubling.unwrap() / md - 0.386795).abs() < 1e-6, "{e:?}");
        let (g1, g2) = (gear.radius(&w, 0.1 * md).0 - 1.0, gear.radius(&w, 0.2 * md).0 - 1.0);
        eprintln!("Gear's weak growth: {:e} at 0.05, {g1:e} at 0.1, {g2:e} at 0.2", gear.radius(&w, 0.05 * md).0 - 1.0);
        assert!(g1 > 1e-6 && g2 > 16.0 * g1, "{g1:e} {g2:e}");
    }
}
