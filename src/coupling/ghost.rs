//! The paper's two T ↔ M joins (Sec. 2.4), as [`Join`]s: T's last cell centre is a [`Ghost`]
//! point of M's body at half energy weight (the weight that leaves M's end without a ghost
//! force, as for the bond), placed at the cell's centre of mass and never integrated.
//! [`Traction`]: the ghost's PD force is the traction on the cell's r_α (Eq. 14), given to its
//! atoms in proportion to their masses, which moves r_α alone (Σ m S = 0); it is a slow force,
//! so it comes as an impulse k f at macro steps. [`Displacement`]: the ghost's force is
//! dropped, and virtual atoms beyond T follow the PD field ([`Pad`]).

use super::body::MacroBody;
use super::interface::Join;
use crate::tensor::V3;

/// A virtual atom of the displacement join at reference position `x_ref`, moved with the PD
/// field interpolated linearly between body points `a` and `b`: u = (1 − w) u_a + w u_b.
#[derive(Debug, Clone, Copy)]
pub struct Pad {
    pub x_ref: V3,
    pub a: usize,
    pub b: usize,
    pub w: f64,
}

/// The ghost point of the paper's joins: body point `point` at the centre of T's cell `cell`,
/// whose atoms weigh `weights` (m_i / M_α).
#[derive(Debug, Clone)]
pub struct Ghost {
    pub point: usize,
    pub cell: usize,
    pub weights: Vec<f64>,
}

impl Ghost {
    /// Centre-of-mass displacement of the cell from its atoms' positions `x` and references.
    fn displacement(&self, x: &[V3], x_ref: &[V3]) -> V3 {
        let mut u = [0.0; 3];
        for ((xa, xr), w) in x.iter().zip(x_ref).zip(&self.weights) {
            for k in 0..3 {
                u[k] += w * (xa[k] - xr[k]);
            }
        }
        u
    }

    /// The ghost at its cell's centre of mass (T's atoms at `x_t`, by cell).
    fn hold(&self, body: &mut dyn MacroBody, x_t: &[Vec<V3>], x_ref_t: &[Vec<V3>]) {
        body.state_mut().0[self.point] = self.displacement(&x_t[self.cell], &x_ref_t[self.cell]);
    }
}

/// The traction join (Sec. 2.4, option 1): the ghost's PD force on the cell's r_α (Eq. 14).
#[derive(Debug, Clone)]
pub struct Traction(pub Ghost);

impl Join for Traction {
    fn held(&self) -> &[usize] {
        std::slice::from_ref(&self.0.point)
    }

    fn hold(&self, body: &mut dyn MacroBody, x_t: &[Vec<V3>], x_ref_t: &[Vec<V3>]) {
        self.0.hold(body, x_t, x_ref_t)
    }

    /// The ghost's force f on the cell's atoms, k m_i / M_α f each.
    fn slow_impulse(&self, body: &dyn MacroBody, k: f64, f_t: &mut [Vec<V3>]) {
        let f = body.force()[self.0.point];
        for (fa, w) in f_t[self.0.cell].iter_mut().zip(&self.0.weights) {
            for q in 0..3 {
                fa[q] += k * w * f[q];
            }
        }
    }
}

/// The displacement join (Sec. 2.4, option 2): the ghost's force dropped, the virtual atoms
/// `pads` beyond T moved with the PD field.
#[derive(Debug, Clone)]
pub struct Displacement {
    pub ghost: Ghost,
    pub pads: Vec<Pad>,
}

impl Join for Displacement {
    fn held(&self) -> &[usize] {
        std::slice::from_ref(&self.ghost.point)
    }

    fn hold(&self, body: &mut dyn MacroBody, x_t: &[Vec<V3>], x_ref_t: &[Vec<V3>]) {
        self.ghost.hold(body, x_t, x_ref_t)
    }

    /// The pads' body points.
    fn drifting(&self) -> Vec<usize> {
        self.pads.iter().flat_map(|p| [p.a, p.b]).collect()
    }

    /// The PD field at x^{n+1}, the ghost at its cell's new centre of mass.
    fn pad_positions(&self, body: &dyn MacroBody, x_t: &[Vec<V3>], x_ref_t: &[Vec<V3>], out: &mut [V3]) {
        let g = &self.ghost;
        let ug = g.displacement(&x_t[g.cell], &x_ref_t[g.cell]);
        let u = |a: usize| if a == g.point { ug } else { body.u()[a] };
        for (p, x) in self.pads.iter().zip(out) {
            let (ua, ub) = (u(p.a), u(p.b));
            *x = std::array::from_fn(|k| p.x_ref[k] + (1.0 - p.w) * ua[k] + p.w * ub[k]);
        }
    }
}
