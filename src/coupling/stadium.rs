//! The 2-D absorber's layout ([`crate::mmmd::Absorber2`]): which atoms it damps and how
//! strongly, and which of M's points it reads. The damping rate ramps quadratically in the
//! distance d of an atom to M's nearest point, from 0 at `filter_cells` PD spacings inside
//! T's outermost atoms to γ at them, so a corner, where two sides' ramps meet, takes the
//! ramp of its distance to the nearer side, without an overlap rule. M's points within
//! `READ_KNOTS` knots of T's bounding box are data of the fit too, damped at γ (1 − d/reach)²
//! in their distance d to T's nearest atom: the smooth field they carry closes the fit on M's
//! side of the interface, which the 1-D absorber has to taper off instead, and being damped
//! they weigh in the passive fit (`mmmd::Absorber2`).

use crate::mmmd::Absorber2;
use crate::tensor::{bounding_box, V3};

/// Knots beyond T's bounding box within which M's points are read (the quintic B-spline's
/// support is six knots, so three reach every function that touches T).
const READ_KNOTS: f64 = 3.0;

/// The absorber over T's atoms `x` (masses `mass`) and M's points `points` (masses
/// `point_mass`), absorbing over the outer `band` Å of T with rate `gamma` (ps⁻¹), knots
/// `knot_spacing` Å apart, applied every `dt` ps; with the indices of the points it reads. On a strip's periodic axis
/// (`periodic`, lengths as the seam's; 0 free) the distances take the nearest image; the fit
/// itself is not periodic (the box holds every atom once, and the strip's plane waves are
/// uniform along it).
#[allow(clippy::too_many_arguments)]
pub fn plane_absorber(
    x: &[V3],
    mass: &[f64],
    points: &[V3],
    point_mass: &[f64],
    band: f64,
    gamma: f64,
    knot_spacing: f64,
    periodic: [f64; 2],
    dt: f64,
) -> (Absorber2, Vec<usize>) {
    let (lo, hi) = bounding_box(x);
    let reach = READ_KNOTS * knot_spacing;
    let read: Vec<usize> =
        (0..points.len()).filter(|&a| (0..2).all(|d| points[a][d] >= lo[d] - reach && points[a][d] <= hi[d] + reach)).collect();
    // Distance of each atom to M's nearest point; T's outermost atoms sit at the smallest.
    let near: Vec<usize> =
        read.iter().copied().filter(|&a| (0..2).all(|d| points[a][d] >= lo[d] - band && points[a][d] <= hi[d] + band)).collect();
    let image = |d: f64, l: f64| if l > 0.0 { d - l * (d / l).round() } else { d };
    let dist: Vec<f64> = x
        .iter()
        .map(|p| {
            near.iter()
                .map(|&a| image(p[0] - points[a][0], periodic[0]).hypot(image(p[1] - points[a][1], periodic[1])))
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let d0 = dist.iter().copied().fold(f64::INFINITY, f64::min);
    let rates = dist
        .iter()
        .map(|&d| {
            let s = ((d0 + band - d) / band).clamp(0.0, 1.0);
            gamma * s * s
        })
        .collect();
    let px: Vec<V3> = read.iter().map(|&a| points[a]).collect();
    let pm: Vec<f64> = read.iter().map(|&a| point_mass[a]).collect();
    let point_rates = px
        .iter()
        .map(|p| {
            let d = x.iter().map(|q| image(p[0] - q[0], periodic[0]).hypot(image(p[1] - q[1], periodic[1]))).fold(f64::INFINITY, f64::min);
            gamma * (1.0 - d / reach).clamp(0.0, 1.0).powi(2)
        })
        .collect();
    (Absorber2::new(x, mass, rates, &px, &pm, point_rates, knot_spacing, dt), read)
}
