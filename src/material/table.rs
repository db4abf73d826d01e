//! A Cauchy–Born material fitted once to a LAMMPS potential: W as a polynomial of
//! degree 1–4 in the independent components e of the Green–Lagrange strain E = (FᵀF − I)/2 — a
//! frame-invariant variable, so rotations cost nothing; scaled by the range, so the normal
//! equations are well conditioned — fitted by least squares to LAMMPS's
//! W and second Piola–Kirchhoff stress S = F⁻¹ P at random strains |e_k| ≤ `range`, with the
//! error measured on held-out strains. Stresses follow analytically: S = ∂W/∂E, P = F S.
//! Strains outside the fitted range are flagged (a PD body checks the flag after each force
//! evaluation and stops with a message) rather than extrapolated silently.

use std::sync::atomic::{AtomicBool, Ordering};

use serde::{Deserialize, Serialize};

use super::lammps_cell::LammpsCell;
use crate::tensor::{mat_mul, M3, ZERO};

/// The strain components a dimension has: (I, J) pairs of E.
fn components(dim: usize) -> &'static [(usize, usize)] {
    match dim {
        1 => &[(0, 0)],
        2 => &[(0, 0), (1, 1), (0, 1)],
        _ => &[(0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1)],
    }
}

/// Powers x_k^0..x_k^4 of the scaled strain components (the hot path's only pow calls).
fn powers(x: &[f64]) -> [[f64; 5]; 6] {
    let mut p = [[1.0; 5]; 6];
    for (k, &v) in x.iter().enumerate() {
        for q in 1..5 {
            p[k][q] = p[k][q - 1] * v;
        }
    }
    p
}

/// Exponent vectors of every monomial of degree 1..=4 in `n` variables.
fn monomials(n: usize) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    fn rec(n: usize, k: usize, left: u8, cur: &mut Vec<u8>, out: &mut Vec<Vec<u8>>) {
        if k == n {
            let deg: u8 = cur.iter().sum();
            if deg >= 1 {
                out.push(cur.clone());
            }
            return;
        }
        for p in 0..=left {
            cur.push(p);
            rec(n, k + 1, left - p, cur, out);
            cur.pop();
        }
    }
    rec(n, 0, 4, &mut Vec::new(), &mut out);
    out
}

/// Most monomials of degree ≤ 3 in 6 variables: C(9, 3).
const MAX_BASIS: usize = 84;

/// ∂W/∂x as a dense cubic: the monomials of degree ≤ 3 (the basis), each built as its parent
/// basis monomial times one variable, and for basis monomial b the row of its coefficients in
/// the six components ∂W/∂x_k. Evaluating it is 83 products and one 84 × 6 multiply-add
/// sweep that vectorises, the PD's hot path.
#[derive(Debug, Default)]
struct Derivative {
    /// (parent, variable) of basis monomials 1.. (monomial 0 is 1).
    build: Vec<(usize, usize)>,
    rows: Vec<[f64; 6]>,
}

impl Derivative {
    fn new(n: usize, exponents: &[Vec<u8>], coefficients: &[f64]) -> Self {
        let mut basis: Vec<Vec<u8>> = vec![vec![0; n]];
        let mut build = Vec::new();
        let mut i = 0;
        while i < basis.len() {
            let m = basis[i].clone();
            let deg: u8 = m.iter().sum();
            // Children x_v · m with v ≥ the last variable of m: every monomial exactly once.
            let last = m.iter().rposition(|&p| p > 0).unwrap_or(0);
            for v in last..n {
                if deg < 3 {
                    let mut c = m.clone();
                    c[v] += 1;
                    basis.push(c);
                    build.push((i, v));
                }
            }
            i += 1;
        }
        let mut rows = vec![[0.0; 6]; basis.len()];
        for (m, c) in exponents.iter().zip(coefficients) {
            for k in (0..n).filter(|&k| m[k] > 0) {
                let mut d = m.clone();
                d[k] -= 1;
                let b = basis.iter().position(|x| *x == d).expect("a derivative of a quartic is a cubic");
                rows[b][k] += c * m[k] as f64;
            }
        }
        Derivative { build, rows }
    }

    /// ∂W/∂x_k at the scaled strain x (the basis on the stack at its size for 1, 2 and 3-D:
    /// zeroing 84 entries for a chain's 4 doubled its cost).
    fn at(&self, x: &[f64]) -> [f64; 6] {
        match self.rows.len() {
            4 => self.at_sized::<4>(x),
            10 => self.at_sized::<10>(x),
            20 => self.at_sized::<20>(x),
            _ => self.at_sized::<MAX_BASIS>(x),
        }
    }

    fn at_sized<const NB: usize>(&self, x: &[f64]) -> [f64; 6] {
        let mut m = [0.0; NB];
        m[0] = 1.0;
        for (b, &(parent, v)) in self.build.iter().enumerate() {
            m[b + 1] = m[parent] * x[v];
        }
        let mut g = [0.0; 6];
        for (row, &mb) in self.rows.iter().zip(&m) {
            for k in 0..6 {
                g[k] += row[k] * mb;
            }
        }
        g
    }
}

/// A fitted W(E) and its accuracy.
#[derive(Debug, Serialize, Deserialize)]
pub struct FittedMaterial {
    pub dim: usize,
    /// Largest |e_k| fitted.
    pub range: f64,
    exponents: Vec<Vec<u8>>,
    coefficients: Vec<f64>,
    /// Largest stress error on held-out strains, relative to the largest stress there.
    pub stress_error: f64,
    /// LAMMPS evaluations used and the seconds the fit took.
    pub samples: usize,
    pub build_seconds: f64,
    #[serde(skip)]
    out_of_range: AtomicBool,
    /// ∂W/∂x_k as a dense cubic, built on first use (the hot path).
    #[serde(skip)]
    derivative: std::sync::OnceLock<Derivative>,
}

/// E = (H + Hᵀ + HᵀH)/2 from the displacement gradient, without cancellation.
fn green_lagrange(h: &M3) -> M3 {
    std::array::from_fn(|i| std::array::from_fn(|j| 0.5 * (h[i][j] + h[j][i] + (0..3).map(|k| h[k][i] * h[k][j]).sum::<f64>())))
}

/// F = (I + 2E)^{1/2}, the symmetric stretch of a strain (Denman–Beavers iteration).
fn stretch_of(e: &M3, dim: usize) -> M3 {
    let mut y: M3 = std::array::from_fn(|i| std::array::from_fn(|j| 2.0 * e[i][j] + if i == j { 1.0 } else { 0.0 }));
    let mut z = crate::tensor::IDENTITY;
    for _ in 0..30 {
        let (yi, zi) = (crate::tensor::inverse(&y, dim).expect("stretch"), crate::tensor::inverse(&z, dim).expect("stretch"));
        let ny: M3 = std::array::from_fn(|i| std::array::from_fn(|j| 0.5 * (y[i][j] + zi[i][j])));
        let nz: M3 = std::array::from_fn(|i| std::array::from_fn(|j| 0.5 * (z[i][j] + yi[i][j])));
        (y, z) = (ny, nz);
    }
    y
}

/// A deterministic uniform sequence in [−1, 1).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

impl FittedMaterial {
    /// Fits W(E) to `cell` over |e_k| ≤ `range`.
    pub fn build(cell: &mut LammpsCell, dim: usize, range: f64) -> crate::lammps::Result<Self> {
        Self::fit(dim, range, |f| cell.evaluate(f))
    }

    /// Fits W(E) to any `evaluate(F) → (W, P)` over |e_k| ≤ `range`.
    pub fn fit(dim: usize, range: f64, mut evaluate: impl FnMut(&M3) -> crate::lammps::Result<(f64, M3)>) -> crate::lammps::Result<Self> {
        let t0 = std::time::Instant::now();
        let comps = components(dim);
        let exponents = monomials(comps.len());
        let nc = exponents.len();
        let n_fit = (3 * nc / (comps.len() + 1)).max(12) + 8;
        let mut rng = Lcg(0x5DEECE66D);
        // Strains on three scales (±range, ±range/4, ±range/16), so that the small strains of
        // waves are fitted as well as the large ones, and the reference itself.
        let mut count = 0usize;
        let mut sample = |rng: &mut Lcg| -> crate::lammps::Result<(Vec<f64>, f64, Vec<f64>)> {
            let scale = if count == 0 { 0.0 } else { range / [1.0, 4.0, 16.0][count % 3] };
            count += 1;
            let e: Vec<f64> = comps.iter().map(|_| scale * rng.next()).collect();
            let mut em = ZERO;
            for (k, &(i, j)) in comps.iter().enumerate() {
                em[i][j] = e[k];
                em[j][i] = e[k];
            }
            let f = stretch_of(&em, dim);
            let (w, p) = evaluate(&f)?;
            let s = mat_mul(&crate::tensor::inverse(&f, dim).expect("F"), &p);
            // ∂W/∂e_k: S_II for normal components, S_IJ + S_JI for shear.
            let g = comps.iter().map(|&(i, j)| if i == j { s[i][i] } else { s[i][j] + s[j][i] }).collect();
            Ok((e, w, g))
        };
        let data: Vec<_> = (0..n_fit).map(|_| sample(&mut rng)).collect::<crate::lammps::Result<_>>()?;
        let held: Vec<_> = (0..20).map(|_| sample(&mut rng)).collect::<crate::lammps::Result<_>>()?;
        // Weighted least squares on W and its gradient; the gradient rows carry the stress
        // scale so that both count.
        let sscale = data.iter().flat_map(|d| d.2.iter()).fold(1e-300f64, |m, v| m.max(v.abs()));
        let wscale = data.iter().fold(1e-300f64, |m, d| m.max(d.1.abs()));
        let mut ata = vec![vec![0.0; nc]; nc];
        let mut atb = vec![0.0; nc];
        let mut add = |row: &[f64], rhs: f64| {
            for a in 0..nc {
                atb[a] += row[a] * rhs;
                for b in 0..nc {
                    ata[a][b] += row[a] * row[b];
                }
            }
        };
        // The polynomial is in x = e / range ∈ [−1, 1]: well conditioned.
        for (n, (e, w, g)) in data.iter().enumerate() {
            // The reference (the first sample) pins the residual stress: a wrong one would push
            // a free end and shift the whole body.
            let weight = if n == 0 { 100.0 } else { 1.0 };
            let x: Vec<f64> = e.iter().map(|v| v / range).collect();
            let row: Vec<f64> = exponents.iter().map(|m| weight * monomial(m, &x) / wscale).collect();
            add(&row, weight * w / wscale);
            for k in 0..comps.len() {
                let row: Vec<f64> = exponents.iter().map(|m| weight * d_monomial(m, &x, k) / (range * sscale)).collect();
                add(&row, weight * g[k] / sscale);
            }
        }
        let coefficients = solve(ata, atb);
        let mut fitted = FittedMaterial {
            dim,
            range,
            exponents,
            coefficients,
            stress_error: 0.0,
            samples: data.len() + held.len(),
            build_seconds: 0.0,
            out_of_range: AtomicBool::new(false),
            derivative: std::sync::OnceLock::new(),
        };
        let (mut err, mut scale) = (0.0f64, 1e-300f64);
        for (e, _, g) in &held {
            for k in 0..comps.len() {
                err = err.max((fitted.gradient(e)[k] - g[k]).abs());
                scale = scale.max(g[k].abs());
            }
        }
        fitted.stress_error = err / scale;
        fitted.build_seconds = t0.elapsed().as_secs_f64();
        Ok(fitted)
    }

    /// The scaled strain components x = e / range (no allocation: this is the PD's hot path).
    fn scaled_strain(&self, h: &M3) -> ([f64; 6], usize) {
        let e = green_lagrange(h);
        let comps = components(self.dim);
        let mut x = [0.0; 6];
        for (k, &(i, j)) in comps.iter().enumerate() {
            x[k] = e[i][j] / self.range;
            if x[k].abs() > 1.0 {
                self.out_of_range.store(true, Ordering::Relaxed);
            }
        }
        (x, comps.len())
    }

    /// ∂W/∂e_k at the scaled strain `x`.
    fn gradient_scaled(&self, x: &[f64]) -> [f64; 6] {
        let d = self.derivative.get_or_init(|| Derivative::new(x.len(), &self.exponents, &self.coefficients));
        d.at(x).map(|g| g / self.range)
    }

    fn gradient(&self, e: &[f64]) -> Vec<f64> {
        let x: Vec<f64> = e.iter().map(|v| v / self.range).collect();
        self.gradient_scaled(&x)[..e.len()].to_vec()
    }

    /// Whether a strain outside the fitted range has been asked for since the last call.
    pub fn take_out_of_range(&self) -> bool {
        self.out_of_range.swap(false, Ordering::Relaxed)
    }

    /// W(I + H) − W(I) per reference volume.
    pub fn energy(&self, h: &M3) -> f64 {
        let (x, n) = self.scaled_strain(h);
        let p = powers(&x[..n]);
        self.exponents
            .iter()
            .zip(&self.coefficients)
            .map(|(m, c)| c * m.iter().enumerate().map(|(q, &pq)| p[q][pq as usize]).product::<f64>())
            .sum()
    }

    /// Second Piola–Kirchhoff stress S = ∂W/∂E.
    pub fn second_piola(&self, h: &M3) -> M3 {
        let (x, n) = self.scaled_strain(h);
        let g = self.gradient_scaled(&x[..n]);
        let mut s = ZERO;
        for (k, &(i, j)) in components(self.dim).iter().enumerate() {
            if i == j {
                s[i][i] = g[k];
            } else {
                s[i][j] = 0.5 * g[k];
                s[j][i] = 0.5 * g[k];
            }
        }
        s
    }

    /// P = F S.
    pub fn stress(&self, h: &M3) -> M3 {
        let f: M3 = std::array::from_fn(|i| std::array::from_fn(|j| h[i][j] + if i == j { 1.0 } else { 0.0 }));
        mat_mul(&f, &self.second_piola(h))
    }

    /// Elastic constants C_IJKL = ∂²W/∂E_IJ ∂E_KL at E = 0, in Voigt order (11, 22, 33, 23, 13, 12).
    pub fn elastic_constants(&self) -> Vec<Vec<f64>> {
        let n = components(self.dim).len();
        let zero = vec![0.0; n];
        (0..n)
            .map(|a| {
                (0..n)
                    .map(|b| {
                        let c: f64 =
                            self.exponents.iter().zip(&self.coefficients).map(|(m, c)| c * dd_monomial(m, &zero, a, b)).sum::<f64>()
                                / (self.range * self.range);
                        // ∂/∂e of a shear component counts E_IJ and E_JI: C_1212 = ¼ ∂²W/∂e²…
                        c / (if a >= self.dim { 2.0 } else { 1.0 } * if b >= self.dim { 2.0 } else { 1.0 })
                    })
                    .collect()
            })
            .collect()
    }
}

fn monomial(m: &[u8], e: &[f64]) -> f64 {
    m.iter().zip(e).map(|(&p, &x)| x.powi(p as i32)).product()
}

fn d_monomial(m: &[u8], e: &[f64], k: usize) -> f64 {
    if m[k] == 0 {
        return 0.0;
    }
    m.iter().zip(e).enumerate().map(|(i, (&p, &x))| if i == k { p as f64 * x.powi(p as i32 - 1) } else { x.powi(p as i32) }).product()
}

fn dd_monomial(m: &[u8], e: &[f64], a: usize, b: usize) -> f64 {
    let mut m2 = m.to_vec();
    if m2[a] == 0 {
        return 0.0;
    }
    let ca = m2[a] as f64;
    m2[a] -= 1;
    if m2[b] == 0 {
        return 0.0;
    }
    let cb = m2[b] as f64;
    m2[b] -= 1;
    ca * cb * monomial(&m2, e)
}

/// Solves the (symmetric positive-definite) normal equations by Cholesky.
fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    let ridge = 1e-14 * (0..n).map(|i| a[i][i]).fold(0.0, f64::max);
    for (i, row) in a.iter_mut().enumerate() {
        row[i] += ridge;
    }
    for j in 0..n {
        let d = (a[j][j] - (0..j).map(|k| a[j][k] * a[j][k]).sum::<f64>()).sqrt();
        a[j][j] = d;
        for i in j + 1..n {
            a[i][j] = (a[i][j] - (0..j).map(|k| a[i][k] * a[j][k]).sum::<f64>()) / d;
        }
    }
    for i in 0..n {
        b[i] = (b[i] - (0..i).map(|k| a[i][k] * b[k]).sum::<f64>()) / a[i][i];
    }
    for i in (0..n).rev() {
        b[i] = (b[i] - (i + 1..n).map(|k| a[k][i] * b[k]).sum::<f64>()) / a[i][i];
    }
    b
}

/// Elastic constants measured directly on the LAMMPS cell: C_IJKL = ∂S_IJ/∂E_KL by central
/// differences of LAMMPS's stress at strains ±`eps` of each component (Voigt order, as
/// [`FittedMaterial::elastic_constants`]).
pub fn direct_elastic_constants(cell: &mut LammpsCell, dim: usize, eps: f64) -> crate::lammps::Result<Vec<Vec<f64>>> {
    let comps = components(dim);
    let n = comps.len();
    let mut c = vec![vec![0.0; n]; n];
    for b in 0..n {
        let mut s_pm = [ZERO; 2];
        for (side, sign) in [1.0, -1.0].iter().enumerate() {
            let mut e = ZERO;
            let (k, l) = comps[b];
            e[k][l] = sign * eps;
            e[l][k] = sign * eps;
            let f = stretch_of(&e, dim);
            let (_, p) = cell.evaluate(&f)?;
            s_pm[side] = mat_mul(&crate::tensor::inverse(&f, dim).expect("F"), &p);
        }
        for (a, &(i, j)) in comps.iter().enumerate() {
            // A shear strain component moves E_KL and E_LK together: half the derivative each.
            let d = (s_pm[0][i][j] - s_pm[1][i][j]) / (2.0 * eps);
            c[a][b] = d / if b >= dim { 2.0 } else { 1.0 };
        }
    }
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stretch_squares_to_the_strain() {
        let mut e = ZERO;
        (e[0][0], e[1][1], e[2][2], e[0][1], e[1][0], e[1][2], e[2][1]) = (0.02, -0.01, 0.015, 0.007, 0.007, -0.004, -0.004);
        let f = stretch_of(&e, 3);
        let c = mat_mul(&f, &f);
        for i in 0..3 {
            for j in 0..3 {
                let expect = 2.0 * e[i][j] + if i == j { 1.0 } else { 0.0 };
                assert!((c[i][j] - expect).abs() < 1e-14, "{c:?}");
            }
        }
    }

    #[test]
    fn monomial_derivatives_match_finite_differences() {
        // The 34 monomials of degree 1–4 in 3 variables, and their analytic derivatives.
        let m = monomials(3);
        assert_eq!(m.len(), 34);
        let e = [0.3, -0.2, 0.5];
        for mono in &m {
            for k in 0..3 {
                let h = 1e-6;
                let mut ep = e;
                ep[k] += h;
                let mut em = e;
                em[k] -= h;
                let fd = (monomial(mono, &ep) - monomial(mono, &em)) / (2.0 * h);
                assert!((fd - d_monomial(mono, &e, k)).abs() < 1e-8, "{mono:?} {k}");
            }
        }
    }
}

/// The table of a scene's potential and lattice, fitted once and cached on disk in
/// `runs/.cache/` under a key of everything it depends on (pair lines, potential file sizes,
/// lattice and its ordering, a0, range); a cache file that does not parse is rebuilt.
pub fn cached(crystal: &super::Crystal) -> anyhow::Result<(FittedMaterial, bool)> {
    use std::hash::{Hash, Hasher};
    let range = crystal.table_range;
    // The pair_coeff lines (files by their full path), as the cache's key has always held them.
    let lines: Vec<String> = crystal.potential.iter().filter_map(|l| l.strip_prefix("pair_coeff ")).map(str::to_string).collect();
    let mut hasher = std::collections::hash_map::DefaultHasher::new();
    let key = (&crystal.pair_style, &lines, format!("{:?}", crystal.kind), crystal.a0.to_bits(), range.to_bits());
    (key, crystal.relax_basis, 2u32).hash(&mut hasher);
    // Hashed only when present, so that the tables of one species keep their keys.
    if let Some(o) = crystal.ordering {
        format!("{o:?}").hash(&mut hasher);
    }
    for line in &lines {
        for word in line.split_whitespace() {
            if let Ok(m) = std::fs::metadata(word) {
                m.len().hash(&mut hasher);
            }
        }
    }
    let path = std::path::PathBuf::from(format!("runs/.cache/cauchy-born-{:016x}.json", hasher.finish()));
    if let Some(fit) = std::fs::read_to_string(&path).ok().and_then(|t| serde_json::from_str::<FittedMaterial>(&t).ok()) {
        return Ok((fit, true));
    }
    let dim = crate::lattice::Lattice::new(crystal.kind, crystal.a0).dim();
    let mut cell = LammpsCell::new(crystal, LammpsCell::reach(crystal))?;
    let fit = FittedMaterial::build(&mut cell, dim, range)?;
    anyhow::Context::context(std::fs::create_dir_all("runs/.cache"), "creating runs/.cache")?;
    crate::files::write_atomic(&path, &serde_json::to_string(&fit)?)?;
    Ok((fit, false))
}

/// What `peribridge material` reports for a scene.
#[derive(Debug, serde::Serialize)]
pub struct Report {
    pub table: Vec<Vec<f64>>,
    pub direct: Vec<Vec<f64>>,
    /// Second Piola–Kirchhoff stress at F = I (the lattice's residual stress; 0 at equilibrium).
    pub residual_stress: Vec<f64>,
    /// The nearest-neighbour distance at which LAMMPS's mean normal stress under dilation
    /// vanishes (stable side), if within a0 × [0.6, 1.6].
    pub equilibrium_a0: Option<f64>,
    pub stress_error: f64,
    pub samples: usize,
    pub build_seconds: f64,
    pub from_cache: bool,
}

/// The strain step of [`report`]'s direct elastic constants, the derivative at E = 0. A
/// tabulated EAM's stiffness varies on the strain scale of its knots, so a wider step truncates
/// it: CoAl.eam.alloy's C11 is 267.30 GPa at ±1e-4 and 270.407 at both ±1e-5 and ±1e-6,
/// Fe_mm.eam.fs's 243.98, 244.286 and 244.305 (tests/crystals.rs). LAMMPS's lookup in such a
/// table keeps ~1e-12 of the stress scale C, 5e-8 of the stress difference at ±1e-5.
pub const DIRECT_STEP: f64 = 1e-5;

/// The crystal's Cauchy–Born response from the table and from LAMMPS directly.
pub fn report(crystal: &super::Crystal) -> anyhow::Result<Report> {
    let (fit, from_cache) = cached(crystal)?;
    let dim = fit.dim;
    let mut cell = LammpsCell::new(crystal, LammpsCell::reach(crystal))?;
    let direct = direct_elastic_constants(&mut cell, dim, DIRECT_STEP)?;
    let (_, p0) = cell.evaluate(&crate::tensor::IDENTITY)?;
    let residual_stress = components(dim).iter().map(|&(i, j)| p0[i][j]).collect();
    let equilibrium_a0 = super::equilibrium::equilibrium_stretch(&mut cell, dim)?.map(|l| l * crystal.a0);
    Ok(Report {
        table: fit.elastic_constants(),
        direct,
        residual_stress,
        equilibrium_a0,
        stress_error: fit.stress_error,
        samples: fit.samples,
        build_seconds: fit.build_seconds,
        from_cache,
    })
}
