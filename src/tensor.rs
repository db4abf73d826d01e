//! Small fixed 3×3 tensors for 1-, 2- and 3-D alike: unused dimensions hold the identity.

pub type V3 = [f64; 3];
pub type M3 = [[f64; 3]; 3];

pub const ZERO: M3 = [[0.0; 3]; 3];
pub const IDENTITY: M3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

#[inline]
/// The smallest and largest coordinate along each axis of `points` (±∞ for none).
pub fn bounding_box<'a>(points: impl IntoIterator<Item = &'a V3>) -> (V3, V3) {
    points.into_iter().fold(([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]), |(lo, hi), p| {
        (std::array::from_fn(|d| lo[d].min(p[d])), std::array::from_fn(|d| hi[d].max(p[d])))
    })
}

pub fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
pub fn mat_vec(m: &M3, v: V3) -> V3 {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}

#[inline]
pub fn mat_mul(a: &M3, b: &M3) -> M3 {
    let mut c = ZERO;
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    c
}

/// a ⊗ b scaled by s, added to m.
#[inline]
pub fn add_outer(m: &mut M3, s: f64, a: V3, b: V3) {
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] += s * a[i] * b[j];
        }
    }
}

pub fn trace(m: &M3) -> f64 {
    m[0][0] + m[1][1] + m[2][2]
}

/// Inverse of the leading `dim`×`dim` block (the rest stays the identity); None if singular.
pub fn inverse(m: &M3, dim: usize) -> Option<M3> {
    if dim == 1 {
        let mut inv = IDENTITY;
        inv[0][0] = 1.0 / m[0][0];
        return (m[0][0] != 0.0 && inv[0][0].is_finite()).then_some(inv);
    }
    let mut a = IDENTITY;
    for i in 0..dim {
        for j in 0..dim {
            a[i][j] = m[i][j];
        }
    }
    let det = a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
    let scale = a.iter().flatten().fold(0.0f64, |s, v| s.max(v.abs())).powi(3);
    if det.abs() <= 1e-12 * scale {
        return None;
    }
    let mut inv = ZERO;
    for i in 0..3 {
        for j in 0..3 {
            let (r0, r1) = ((j + 1) % 3, (j + 2) % 3);
            let (c0, c1) = ((i + 1) % 3, (i + 2) % 3);
            inv[i][j] = (a[r0][c0] * a[r1][c1] - a[r0][c1] * a[r1][c0]) / det;
        }
    }
    Some(inv)
}

/// The eigenvalues (ascending) and unit eigenvectors (the rows, in the same order) of a
/// symmetric 3 × 3 matrix, by cyclic Jacobi rotations until the off-diagonal part is below
/// 1e-15 of the matrix's norm.
pub fn symmetric_eigen(m: &M3) -> ([f64; 3], M3) {
    let (mut a, mut v) = (*m, IDENTITY);
    let norm = m.iter().flatten().map(|x| x * x).sum::<f64>().sqrt();
    for _ in 0..50 {
        let off = (a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2)).sqrt();
        if off <= 1e-15 * norm {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            // The rotation in the (p, q) plane that zeroes a_pq (Golub & Van Loan, 8.5.2).
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for k in 0..3 {
                let (akp, akq) = (a[k][p], a[k][q]);
                a[k][p] = c * akp - s * akq;
                a[k][q] = s * akp + c * akq;
            }
            for k in 0..3 {
                let (apk, aqk) = (a[p][k], a[q][k]);
                a[p][k] = c * apk - s * aqk;
                a[q][k] = s * apk + c * aqk;
            }
            for k in 0..3 {
                let (vkp, vkq) = (v[k][p], v[k][q]);
                v[k][p] = c * vkp - s * vkq;
                v[k][q] = s * vkp + c * vkq;
            }
        }
    }
    let mut order = [0, 1, 2];
    order.sort_by(|&i, &j| a[i][i].total_cmp(&a[j][j]));
    (order.map(|i| a[i][i]), order.map(|i| [v[0][i], v[1][i], v[2][i]]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_of_a_general_matrix() {
        let m = [[2.0, 0.3, -0.1], [0.5, 1.5, 0.2], [0.0, -0.4, 3.0]];
        let p = mat_mul(&m, &inverse(&m, 3).unwrap());
        for i in 0..3 {
            for j in 0..3 {
                assert!((p[i][j] - IDENTITY[i][j]).abs() < 1e-14);
            }
        }
        // Only the 1×1 block is inverted in 1-D.
        assert_eq!(inverse(&[[4.0, 0.0, 0.0], [0.0; 3], [0.0; 3]], 1).unwrap()[0][0], 0.25);
    }

    /// A V diag(λ) Vᵀ of a known rotation V comes back as λ and V's columns (to sign), to 1e-13.
    #[test]
    fn symmetric_eigen_recovers_a_known_decomposition() {
        let (c, s) = (0.6f64, 0.8f64);
        let r: M3 = [[c, -s, 0.0], [s * 0.6, c * 0.6, 0.8], [-s * 0.8, -c * 0.8, 0.6]];
        let lambda = [-1.5, 0.25, 4.0];
        let m: M3 = std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| r[i][k] * lambda[k] * r[j][k]).sum()));
        let (w, v) = symmetric_eigen(&m);
        for k in 0..3 {
            assert!((w[k] - lambda[k]).abs() < 1e-13, "{w:?}");
            let overlap = (0..3).map(|i| v[k][i] * r[i][k]).sum::<f64>();
            assert!((overlap.abs() - 1.0).abs() < 1e-13, "eigenvector {k}: {:?}", v[k]);
        }
    }
}
