//! Velocity Verlet for a PD body, its blow-up guard, and the stable time step.

use rayon::prelude::*;

use super::body::{PdBody, PARALLEL_MIN};
use crate::tensor::V3;
use crate::units::FTM2V;

/// A body whose state left the finite or physical range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{body} blew up at step {step}: point {point} (X = {x:?}) has {what} = {value:e} (accepted: finite, |u| ≤ {bound} Å)")]
pub struct BlowUp {
    /// What blew up: "peridynamics" (the PD body) or "M's Cauchy–Born mesh" (2-D M).
    pub body: &'static str,
    pub step: u64,
    pub point: usize,
    pub x: V3,
    pub what: &'static str,
    pub value: f64,
    pub bound: f64,
}

/// One velocity-Verlet step of length `dt` (forces must be current on entry; they are on exit).
pub fn verlet_step(body: &mut PdBody, dt: f64) {
    kick(body, dt, true);
    body.compute_forces();
    kick(body, dt, false);
}

/// v += ½Δt a, then (if `drift`) u += Δt v, over all points in parallel.
fn kick(body: &mut PdBody, dt: f64, drift: bool) {
    let small = body.len() < PARALLEL_MIN;
    let (u, v, f, m) = (&mut body.u, &mut body.v, &body.force, &body.mass);
    let point = |((u, v), (f, m)): ((&mut V3, &mut V3), (&V3, &f64))| {
        let c = 0.5 * dt * FTM2V / m;
        for k in 0..3 {
            v[k] += c * f[k];
            if drift {
                u[k] += dt * v[k];
            }
        }
    };
    if small {
        u.iter_mut().zip(v.iter_mut()).zip(f.iter().zip(m.iter())).for_each(point);
    } else {
        u.par_iter_mut().zip(v.par_iter_mut()).zip(f.par_iter().zip(m.par_iter())).with_min_len(1024).for_each(point);
    }
}

/// Checks every point for non-finite or out-of-bound displacement and velocity.
pub fn guard(body: &PdBody, step: u64, bound: f64) -> Result<(), BlowUp> {
    if body.material().take_out_of_range() {
        let a = (0..body.len()).max_by(|&a, &b| norm_h(body, a).total_cmp(&norm_h(body, b))).unwrap_or(0);
        return Err(BlowUp {
            body: "peridynamics",
            step,
            point: a,
            x: body.x[a],
            what: "strain beyond the Cauchy-Born table's range at",
            value: norm_h(body, a),
            bound,
        });
    }
    guard_state("peridynamics", &body.x, &body.u, &body.v, step, bound)
}

/// The state part of the guard: every u and v finite and |u| ≤ `bound` (points at `x`) of
/// the body named `body`.
pub fn guard_state(body: &'static str, x: &[V3], u: &[V3], v: &[V3], step: u64, bound: f64) -> Result<(), BlowUp> {
    for a in 0..x.len() {
        for (what, vals) in [("u", u[a]), ("v", v[a])] {
            for val in vals {
                let bad = !val.is_finite() || (what == "u" && val.abs() > bound);
                if bad {
                    return Err(BlowUp { body, step, point: a, x: x[a], what, value: val, bound });
                }
            }
        }
    }
    Ok(())
}

/// Largest angular frequency ω_max (rad/ps) of the body linearised about its current state,
/// by power iteration on M⁻¹K (K applied as a finite difference of the forces). Verlet is
/// stable for Δt < 2/ω_max.
pub fn max_frequency(body: &mut PdBody, iterations: usize) -> f64 {
    let n = body.len();
    let dim = body.dim;
    let u0 = body.u.clone();
    body.compute_forces();
    let f0 = body.force.clone();
    // A deterministic start that excites every point and component.
    let mut w: Vec<V3> =
        (0..n).map(|a| [0, 1, 2].map(|k| if k < dim { (((a * 7919 + k * 104729) % 1000) as f64 / 500.0) - 1.0 } else { 0.0 })).collect();
    let eps = 1e-7;
    let mut lambda = 0.0;
    for _ in 0..iterations {
        let norm = w.iter().flatten().map(|x| x * x).sum::<f64>().sqrt();
        w.iter_mut().flatten().for_each(|x| *x /= norm);
        for a in 0..n {
            for k in 0..3 {
                body.u[a][k] = u0[a][k] + eps * w[a][k];
            }
        }
        body.compute_forces();
        let next: Vec<V3> =
            (0..n).map(|a| [0, 1, 2].map(|k| -(body.force[a][k] - f0[a][k]) / eps * crate::units::FTM2V / body.mass[a])).collect();
        let rq: f64 = next.iter().zip(&w).map(|(x, y)| x[0] * y[0] + x[1] * y[1] + x[2] * y[2]).sum();
        let converged = (rq - lambda).abs() <= 1e-9 * rq.abs();
        lambda = rq;
        w = next;
        if converged {
            break;
        }
    }
    body.u = u0;
    body.compute_forces();
    lambda.max(0.0).sqrt()
}

/// The stable macro step 2/ω_max of `body` about its current state (power iteration, up to
/// 3000 iterations: the Rayleigh quotient approaches ω_max² from below, so the step is an upper
/// estimate converged to ~1e-9).
pub fn stable_step(body: &mut PdBody) -> f64 {
    2.0 / max_frequency(body, 3000)
}

/// Largest |H_ij| of point `a`.
fn norm_h(body: &PdBody, a: usize) -> f64 {
    body.displacement_gradient(a).iter().flatten().fold(0.0, |m: f64, v| m.max(v.abs()))
}
