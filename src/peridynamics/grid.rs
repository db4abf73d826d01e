//! Material-point grids: the simple-cubic grids of 3-D bodies. (The macro region of a scene is
//! made a body by the set-up layer, `run::macro_body`.)

use crate::tensor::V3;

/// Points of an n₀ × n₁ × n₂ simple-cubic grid of spacing `h`.
pub fn simple_cubic(n: [usize; 3], h: f64) -> Vec<V3> {
    let mut x = Vec::with_capacity(n.iter().product());
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                x.push([i as f64 * h, j as f64 * h, k as f64 * h]);
            }
        }
    }
    x
}
