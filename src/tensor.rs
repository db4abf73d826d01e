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
}
