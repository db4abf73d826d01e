//! The profile (skyline) Cholesky factorisation the absorbers' spline fits and M's line
//! correction solve with: symmetric positive definite matrices whose nonzeros sit near the
//! diagonal, factored once, solved every step.

/// The Cholesky factor L (L Lᵀ = A) of a symmetric positive definite matrix whose row i has
/// no entries left of column `first[i]` (its profile: the factor fills within it), row i stored
/// as `L[i][first[i] ..= i]` from `offset[i]` on in one array, the diagonal's inverse apart (a
/// solve divides nothing).
pub struct ProfileCholesky {
    first: Vec<usize>,
    offset: Vec<usize>,
    data: Vec<f64>,
    inv_diag: Vec<f64>,
}

impl ProfileCholesky {
    /// Factors A + ridge I, A given by its entries `a(i, j)` in the profile (`first[i]` ≤ j ≤ i).
    pub fn factor(first: Vec<usize>, a: impl Fn(usize, usize) -> f64, ridge: f64) -> Self {
        let n = first.len();
        let (mut offset, mut data) = (Vec::with_capacity(n), Vec::new());
        for i in 0..n {
            let fi = first[i];
            offset.push(data.len());
            data.resize(data.len() + i - fi + 1, 0.0);
            for j in fi..=i {
                let k0 = fi.max(first[j]);
                let s: f64 = (k0..j).map(|k| data[offset[i] + k - fi] * data[offset[j] + k - first[j]]).sum();
                let aij = a(i, j) + if i == j { ridge } else { 0.0 } - s;
                data[offset[i] + j - fi] = if i == j { aij.sqrt() } else { aij / data[offset[j] + j - first[j]] };
            }
        }
        let inv_diag = (0..n).map(|i| 1.0 / data[offset[i] + i - first[i]]).collect();
        ProfileCholesky { first, offset, data, inv_diag }
    }

    /// The matrix's order.
    pub fn len(&self) -> usize {
        self.first.len()
    }

    pub fn is_empty(&self) -> bool {
        self.first.is_empty()
    }

    /// Solves A x = c in place for one right-hand side.
    pub fn solve_one(&self, c: &mut [f64]) {
        self.solve(c.as_chunks_mut::<1>().0)
    }

    /// Solves A x = c in place for K right-hand sides at once (`c[i][k]`: row i of the k-th):
    /// L y = c, then Lᵀ x = y, within the profile.
    pub fn solve<const K: usize>(&self, c: &mut [[f64; K]]) {
        for i in 0..c.len() {
            let (fi, row) = (self.first[i], &self.data[self.offset[i]..]);
            let mut s = c[i];
            for j in fi..i {
                for k in 0..K {
                    s[k] -= row[j - fi] * c[j][k];
                }
            }
            c[i] = s.map(|s| s * self.inv_diag[i]);
        }
        for i in (0..c.len()).rev() {
            let (fi, row) = (self.first[i], &self.data[self.offset[i]..]);
            let ci = c[i].map(|c| c * self.inv_diag[i]);
            c[i] = ci;
            for j in fi..i {
                for k in 0..K {
                    c[j][k] -= row[j - fi] * ci[k];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 40 × 40 matrix with an irregular profile (rows reaching back 1–4 columns, some to
    /// column 0): the solution of A x = b, multiplied back by A, gives b to 1e-12, for one and
    /// for two right-hand sides; with a ridge r, (A + r I) x = b to the same.
    #[test]
    fn profile_cholesky_solves_its_matrix() {
        let n: usize = 40;
        let first: Vec<usize> = (0..n).map(|i| if i % 7 == 3 { 0 } else { i.saturating_sub(1 + i % 4) }).collect();
        let a = |i: usize, j: usize| -> f64 {
            let (i, j) = (i.max(j), i.min(j));
            if j < first[i] {
                0.0
            } else if i == j {
                10.0 + i as f64 * 0.1
            } else {
                ((i * 31 + j * 17) % 11) as f64 / 11.0 - 0.5
            }
        };
        for ridge in [0.0, 0.3] {
            let l = ProfileCholesky::factor(first.clone(), a, ridge);
            let b: Vec<[f64; 2]> = (0..n).map(|i| [(i as f64 * 0.37).sin(), (i as f64 * 0.11).cos()]).collect();
            let mut c = b.clone();
            l.solve(&mut c);
            let mut one: Vec<[f64; 1]> = b.iter().map(|b| [b[0]]).collect();
            l.solve(&mut one);
            for (i, bi) in b.iter().enumerate() {
                for k in 0..2 {
                    let ac: f64 = (0..n).map(|j| a(i, j) * c[j][k]).sum::<f64>() + ridge * c[i][k];
                    assert!((ac - bi[k]).abs() < 1e-12, "ridge {ridge}, row {i}: {ac} vs {}", bi[k]);
                }
                assert_eq!(one[i][0], c[i][0]);
            }
        }
    }
}
